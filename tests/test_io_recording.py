"""Recording format v1: round trips, streaming, every validation error, atomic writes."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwbphase.errors import RecordingFormatError
from uwbphase.io import (
    GroundTruth,
    Recording,
    open_recording,
    read_recording,
    write_recording,
)

N_EXAMPLES = int(os.environ.get("UWBPHASE_HYPOTHESIS_EXAMPLES", "25"))


def make_recording(
    n: int = 10, m: int = 8, *, seed: int = 0, ground_truth: bool = True
) -> Recording:
    rng = np.random.default_rng(seed)
    cir = (rng.standard_normal((n, m)) + 1j * rng.standard_normal((n, m))).astype(np.complex64)
    fp = rng.uniform(0, m - 1, n)
    fp[::3] = np.nan
    gt = None
    if ground_truth:
        t_gt = np.linspace(0.0, 0.008 * n, 2 * n + 1)
        d = 1.0 + 0.1 * np.sin(t_gt)
        d[3] = np.nan
        gt = GroundTruth(t_gt, d)
    return Recording(
        t_s=np.arange(n) * 0.004,
        channel=np.where(np.arange(n) % 2 == 0, 5, 9).astype(np.uint8),
        cir=cir,
        fp_index=fp,
        channels={5: 6489.6e6, 9: 7987.2e6},
        cir_sample_period_s=1.0 / (2 * 499.2e6),
        tx_position_m=np.array([0.186, 0.0, 0.181]),
        rx_position_m=np.zeros(3),
        source="unit test",
        ground_truth=gt,
    )


def assert_same(a: Recording, b: Recording) -> None:
    np.testing.assert_array_equal(a.t_s, b.t_s)
    np.testing.assert_array_equal(a.channel, b.channel)
    np.testing.assert_array_equal(a.cir, b.cir)
    np.testing.assert_array_equal(a.fp_index, b.fp_index)
    assert a.channels == b.channels
    assert a.cir_sample_period_s == b.cir_sample_period_s
    np.testing.assert_array_equal(a.tx_position_m, b.tx_position_m)
    np.testing.assert_array_equal(a.rx_position_m, b.rx_position_m)
    assert a.source == b.source
    assert (a.ground_truth is None) == (b.ground_truth is None)
    if a.ground_truth is not None:
        np.testing.assert_array_equal(a.ground_truth.t_s, b.ground_truth.t_s)
        np.testing.assert_array_equal(a.ground_truth.distance_m, b.ground_truth.distance_m)


# --- round trips -----------------------------------------------------------------------------


@pytest.mark.parametrize("compression", [None, "gzip", "lzf"])
def test_round_trip(tmp_path: Path, compression: str | None) -> None:
    rec = make_recording()
    path = tmp_path / "rec.h5"
    write_recording(path, rec, compression=compression)
    back = read_recording(path)
    assert_same(rec, back)
    assert back.cir.dtype == np.complex64 and back.channel.dtype == np.uint8
    assert back.n_captures == 10 and back.cir_length == 8
    assert back.duration_s == pytest.approx(0.036)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def test_round_trip_without_ground_truth_and_empty(tmp_path: Path) -> None:
    rec = make_recording(ground_truth=False)
    write_recording(tmp_path / "a.h5", rec)
    assert read_recording(tmp_path / "a.h5").ground_truth is None
    empty = rec.select(np.zeros(rec.n_captures, dtype=bool))
    write_recording(tmp_path / "b.h5", empty)
    back = read_recording(tmp_path / "b.h5")
    assert back.n_captures == 0 and back.cir.shape == (0, 8) and back.duration_s == 0.0


def test_file_layout_follows_spec(tmp_path: Path) -> None:
    path = tmp_path / "rec.h5"
    write_recording(path, make_recording())
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "uwbphase.recording"
        assert int(f.attrs["version"]) == 1
        assert f.attrs["tx_position_m"].shape == (3,)
        assert f["captures/t_s"].dtype == np.float64
        assert f["captures/channel"].dtype == np.uint8
        assert f["captures/cir"].dtype == np.complex64
        assert f["captures/fp_index"].dtype == np.float64
        assert f["channels/number"][()].tolist() == [5, 9]
        assert f["channels/center_frequency_hz"][()].tolist() == [6489.6e6, 7987.2e6]
        assert f["ground_truth/t_s"].dtype == np.float64


@settings(derandomize=True, deadline=None, max_examples=N_EXAMPLES)
@given(
    n=st.integers(0, 12),
    m=st.integers(2, 9),
    seed=st.integers(0, 2**32 - 1),
    with_gt=st.booleans(),
    chunk=st.integers(1, 5),
    compression=st.sampled_from([None, "gzip", "lzf"]),
)
def test_round_trip_property(
    n: int, m: int, seed: int, with_gt: bool, chunk: int, compression: str | None
) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.choice([0.0, 0.001, 0.5], size=n))  # repeated times are allowed
    rec = Recording(
        t_s=t,
        channel=rng.choice([5, 9], size=n).astype(np.uint8),
        cir=(rng.normal(size=(n, m)) * 1e3 + 1j * rng.normal(size=(n, m))).astype(np.complex64),
        fp_index=np.where(rng.random(n) < 0.2, np.nan, rng.uniform(0, m, n)),
        channels={5: 6489.6e6, 9: 7987.2e6},
        cir_sample_period_s=float(rng.uniform(1e-10, 1e-8)),
        tx_position_m=rng.normal(size=3),
        rx_position_m=rng.normal(size=3),
        source="prop ✓",
        ground_truth=GroundTruth(np.sort(rng.normal(size=n)), rng.normal(size=n))
        if with_gt
        else None,
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "r.h5"
        write_recording(path, rec, compression=compression)
        back = read_recording(path)
        assert_same(rec, back)
        with open_recording(path) as reader:
            chunks = list(reader.iter_chunks(chunk))
        assert [c.start for c in chunks] == list(range(0, n, chunk))
        cir = np.concatenate([c.cir for c in chunks]) if chunks else np.empty((0, m))
        np.testing.assert_array_equal(cir.reshape(n, m), rec.cir)


# --- streaming -------------------------------------------------------------------------------


def test_streaming_chunks_equal_read_all(tmp_path: Path) -> None:
    rec = make_recording(n=37, m=5)
    path = tmp_path / "rec.h5"
    write_recording(path, rec, extra_datasets={"note": np.arange(4)})
    with open_recording(path) as reader:
        assert reader.version == 1 and reader.n_captures == 37 and reader.cir_length == 5
        assert reader.channels == {5: 6489.6e6, 9: 7987.2e6}
        assert reader.source == "unit test" and reader.ground_truth is not None
        np.testing.assert_array_equal(reader.tx_position_m, rec.tx_position_m)
        chunks = list(reader.iter_chunks(chunk_size=8))
        everything = reader.read_all()
    assert [c.start for c in chunks] == [0, 8, 16, 24, 32]
    assert [c.cir.shape[0] for c in chunks] == [8, 8, 8, 8, 5]
    for name in ("t_s", "channel", "cir", "fp_index"):
        np.testing.assert_array_equal(
            np.concatenate([getattr(c, name) for c in chunks]), getattr(everything, name)
        )
    assert_same(rec, everything)


def test_streaming_reads_cir_per_chunk(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "rec.h5"
    write_recording(path, make_recording(n=20, m=4))
    with open_recording(path) as reader:
        requested: list[object] = []
        original = type(reader._cir).__getitem__

        def spy(self: h5py.Dataset, key: object) -> object:
            requested.append(key)
            return original(self, key)

        monkeypatch.setattr(h5py.Dataset, "__getitem__", spy)
        for _ in reader.iter_chunks(6):
            pass
    assert requested == [slice(0, 6), slice(6, 12), slice(12, 18), slice(18, 20)]


def test_complex128_cir_accepted(tmp_path: Path) -> None:
    path = tmp_path / "rec.h5"
    rec = make_recording(n=6, m=4)
    write_recording(path, rec)
    with h5py.File(path, "a") as f:
        data = f["captures/cir"][()].astype(np.complex128)
        del f["captures/cir"]
        f["captures/cir"] = data
    with open_recording(path) as reader:
        chunk = next(reader.iter_chunks(4))
        assert chunk.cir.dtype == np.complex64
    np.testing.assert_array_equal(read_recording(path).cir, rec.cir)


def test_unknown_datasets_and_attributes_ignored(tmp_path: Path) -> None:
    path = tmp_path / "rec.h5"
    rec = make_recording()
    write_recording(path, rec, extra_datasets={"mocap/raw": np.ones((3, 3))})
    with h5py.File(path, "a") as f:
        f.attrs["firmware"] = "v9"
        f["captures/rssi_dbm"] = np.zeros(rec.n_captures)
        f["captures"].attrs["comment"] = "hello"
        f.create_group("calibration")["offset"] = 1.0
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["extra/mocap/raw"][()], np.ones((3, 3)))
    assert_same(rec, read_recording(path))


# --- the Recording object --------------------------------------------------------------------


def test_select_keeps_metadata() -> None:
    rec = make_recording(n=10)
    sub = rec.select(rec.channel == 9)
    assert sub.n_captures == 5 and set(sub.channel.tolist()) == {9}
    assert sub.channels == rec.channels and sub.ground_truth is rec.ground_truth
    assert sub.source == rec.source
    np.testing.assert_array_equal(sub.cir, rec.cir[1::2])
    np.testing.assert_array_equal(rec.select([0, 2]).t_s, rec.t_s[[0, 2]])
    with pytest.raises(ValueError, match="boolean mask has shape"):
        rec.select(np.ones(3, dtype=bool))


def test_recordings_compare_by_identity() -> None:
    rec = make_recording()
    assert rec == rec and rec != make_recording()
    assert len({rec, rec}) == 1


def test_recording_normalises_dtypes() -> None:
    rec = make_recording()
    rec2 = Recording(
        t_s=rec.t_s.astype(np.float32),
        channel=rec.channel.astype(np.int64),
        cir=rec.cir.astype(np.complex128),
        fp_index=rec.fp_index,
        channels={5: 1e9, 9: 2e9},
        cir_sample_period_s=1e-9,
        tx_position_m=[0, 0, 0],
        rx_position_m=(1, 2, 3),
    )
    assert rec2.t_s.dtype == np.float64 and rec2.channel.dtype == np.uint8
    assert rec2.cir.dtype == np.complex64 and rec2.rx_position_m.dtype == np.float64
    rec2.validate()


def test_ground_truth_interpolation() -> None:
    gt = GroundTruth(
        np.array([0.0, 1.0, 2.0, 3.0, 3.0, 4.0]), np.array([1.0, 2.0, np.nan, 4.0, 5.0, 6.0])
    )
    got = gt.distance_at(np.array([-0.1, 0.0, 0.25, 1.0, 1.5, 2.5, 3.0, 3.5, 4.0, 4.1]))
    expected = [np.nan, 1.0, 1.25, 2.0, np.nan, np.nan, 5.0, 5.5, 6.0, np.nan]
    np.testing.assert_array_equal(got, expected)
    assert gt.distance_at(0.5).shape == ()
    assert np.isnan(GroundTruth(np.empty(0), np.empty(0)).distance_at([1.0])).all()


# --- validation: bad files built with h5py ---------------------------------------------------


def _good_file(path: Path) -> Path:
    write_recording(path, make_recording(n=20, m=6))
    return path


def _edit(path: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    with h5py.File(path, "a") as f:
        edit(f)
    return path


def _replace(key: str, value: object):  # type: ignore[no-untyped-def]
    def edit(f: h5py.File) -> None:
        del f[key]
        f[key] = value

    return edit


def _set_attr(key: str, value: object):  # type: ignore[no-untyped-def]
    def edit(f: h5py.File) -> None:
        f.attrs[key] = value

    return edit


def _del_attr(key: str):  # type: ignore[no-untyped-def]
    def edit(f: h5py.File) -> None:
        del f.attrs[key]

    return edit


def _del(key: str):  # type: ignore[no-untyped-def]
    def edit(f: h5py.File) -> None:
        del f[key]

    return edit


def _decreasing_t(f: h5py.File) -> None:
    t = f["captures/t_s"][()]
    t[17] = t[16] - 1e-3
    f["captures/t_s"][...] = t


def _nonfinite_cir(*rows: int):  # type: ignore[no-untyped-def]
    def edit(f: h5py.File) -> None:
        cir = f["captures/cir"][()]
        for k, row in enumerate(rows):
            cir[row, k % 6] = np.complex64(complex(np.nan, 0.0) if k % 2 else complex(0, np.inf))
        f["captures/cir"][...] = cir

    return edit


def _unknown_channel(f: h5py.File) -> None:
    ch = f["captures/channel"][()]
    ch[4] = 9
    ch[5] = 7
    f["captures/channel"][...] = ch
    del f["channels/number"]
    del f["channels/center_frequency_hz"]
    f["channels/number"] = np.array([5, 7], dtype=np.uint8)
    f["channels/center_frequency_hz"] = np.array([6489.6e6, 6489.6e6])


def _decreasing_gt(f: h5py.File) -> None:
    t = f["ground_truth/t_s"][()]
    t[5] = -1.0
    f["ground_truth/t_s"][...] = t


BAD_FILES = {
    "missing cir": (_del("captures/cir"), "missing dataset /captures/cir"),
    "missing t_s": (_del("captures/t_s"), "missing dataset /captures/t_s"),
    "missing channels": (_del("channels"), "missing dataset /channels/number"),
    "float cir": (
        _replace("captures/cir", np.zeros((20, 6), np.float32)),
        r"/captures/cir has dtype float32, expected complex64 \(complex128 accepted\)",
    ),
    "float32 t_s": (
        _replace("captures/t_s", np.arange(20, dtype=np.float32)),
        "/captures/t_s has dtype float32, expected float64",
    ),
    "int64 channel": (
        _replace("captures/channel", np.full(20, 5, np.int64)),
        "/captures/channel has dtype int64, expected uint8",
    ),
    "decreasing t": (
        _decreasing_t,
        r"/captures/t_s is not non-decreasing \(first decrease at capture 17\)",
    ),
    "nan t": (
        _replace("captures/t_s", np.r_[np.arange(19.0), np.nan]),
        r"/captures/t_s holds non-finite values \(first at index 19\)",
    ),
    "version 2": (
        _set_attr("version", 2),
        r"unsupported recording version 2 \(this reader supports 1\)",
    ),
    "no version": (_del_attr("version"), "missing root attribute 'version'"),
    "text version": (
        _set_attr("version", "1"),
        "root attribute 'version' is a string, expected a number",
    ),
    "no period": (_del_attr("cir_sample_period_s"), "missing root attribute 'cir_sample_period_s'"),
    "format": (_set_attr("format", "x"), "format attribute is 'x', expected 'uwbphase.recording'"),
    "no format": (_del_attr("format"), "missing root attribute 'format'"),
    "unknown channel": (
        _unknown_channel,
        "channel 9 appears in /captures/channel but has no center frequency in /channels",
    ),
    "short fp_index": (
        _replace("captures/fp_index", np.zeros(19)),
        r"/captures/fp_index has shape \(19,\), expected \(20,\)",
    ),
    "short channel": (
        _replace("captures/channel", np.full(21, 5, np.uint8)),
        r"/captures/channel has shape \(21,\), expected \(20,\)",
    ),
    "cir rows": (
        _replace("captures/cir", np.zeros((19, 6), np.complex64)),
        r"/captures/cir has shape \(19, 6\), expected \(20, m\)",
    ),
    "cir 1-D": (
        _replace("captures/cir", np.zeros(20, np.complex64)),
        r"/captures/cir has shape \(20,\), expected \(20, m\)",
    ),
    "cir m=1": (
        _replace("captures/cir", np.zeros((20, 1), np.complex64)),
        "1 samples per capture, expected >= 2",
    ),
    "tx shape": (
        _set_attr("tx_position_m", np.zeros(2)),
        r"tx_position_m has shape \(2,\), expected \(3,\)",
    ),
    "rx shape": (
        _set_attr("rx_position_m", np.zeros((3, 1))),
        r"rx_position_m has shape \(3, 1\), expected \(3,\)",
    ),
    "zero period": (_set_attr("cir_sample_period_s", 0.0), "cir_sample_period_s must be positive"),
    "negative period": (
        _set_attr("cir_sample_period_s", -1e-9),
        "cir_sample_period_s must be positive",
    ),
    "inf fp": (
        _replace("captures/fp_index", np.r_[np.zeros(7), np.inf, np.zeros(12)]),
        r"/captures/fp_index holds infinite values \(first at capture 7\)",
    ),
    "bad frequency": (
        _replace("channels/center_frequency_hz", np.array([6489.6e6, -1.0])),
        "channel 9 has center frequency -1.0 Hz",
    ),
    "gt decreasing": (_decreasing_gt, "/ground_truth/t_s is not non-decreasing"),
    "gt lengths": (
        _replace("ground_truth/distance_m", np.zeros(3)),
        "/ground_truth/t_s has shape .* and /ground_truth/distance_m",
    ),
    "gt missing distance": (
        _del("ground_truth/distance_m"),
        "missing dataset /ground_truth/distance_m",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_files_rejected(tmp_path: Path, case: str) -> None:
    edit, message = BAD_FILES[case]
    path = _edit(_good_file(tmp_path / "bad.h5"), edit)
    with pytest.raises(RecordingFormatError, match=message) as info:
        read_recording(path)
    assert str(info.value).startswith(f"{path}: ")
    with pytest.raises(RecordingFormatError, match=message):
        with open_recording(path) as reader:
            list(reader.iter_chunks())


def test_nonfinite_cir_detected_per_chunk(tmp_path: Path) -> None:
    path = _edit(_good_file(tmp_path / "bad3.h5"), _nonfinite_cir(3, 11))
    with pytest.raises(
        RecordingFormatError, match=r"/captures/cir holds non-finite values \(first at capture 3\)"
    ):
        read_recording(path)
    path = _edit(_good_file(tmp_path / "bad11.h5"), _nonfinite_cir(11, 13))
    with pytest.raises(RecordingFormatError, match="first at capture 11"):
        read_recording(path)
    with open_recording(path) as reader:  # metadata is fine: open succeeds
        chunks = reader.iter_chunks(4)
        assert [next(chunks).start for _ in range(2)] == [0, 4]  # captures 0-7 are clean
        with pytest.raises(RecordingFormatError, match="first at capture 11"):
            next(chunks)


def test_missing_and_non_hdf5_files(tmp_path: Path) -> None:
    with pytest.raises(RecordingFormatError, match="file not found"):
        read_recording(tmp_path / "nope.h5")
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    with pytest.raises(RecordingFormatError, match=f"{junk}: not an HDF5 file"):
        read_recording(junk)
    with pytest.raises(RecordingFormatError, match="is a directory"):
        open_recording(tmp_path)


def test_validate_names_the_recording() -> None:
    rec = make_recording()
    t = rec.t_s.copy()
    t[4] = -1.0
    bad = Recording(
        t,
        rec.channel,
        rec.cir,
        rec.fp_index,
        rec.channels,
        rec.cir_sample_period_s,
        rec.tx_position_m,
        rec.rx_position_m,
    )
    with pytest.raises(
        RecordingFormatError,
        match=r"^sim: /captures/t_s is not non-decreasing \(first decrease at "
        r"capture 4\)",
    ):
        bad.validate("sim")
    nan_cir = rec.cir.copy()
    nan_cir[6, 1] = np.nan
    bad = Recording(
        rec.t_s,
        rec.channel,
        nan_cir,
        rec.fp_index,
        rec.channels,
        rec.cir_sample_period_s,
        rec.tx_position_m,
        rec.rx_position_m,
    )
    with pytest.raises(RecordingFormatError, match=r"^<recording>: .*first at capture 6"):
        bad.validate()
    bad = Recording(
        rec.t_s,
        rec.channel,
        rec.cir,
        rec.fp_index,
        {5: 6489.6e6},
        rec.cir_sample_period_s,
        rec.tx_position_m,
        rec.rx_position_m,
    )
    with pytest.raises(RecordingFormatError, match="channel 9 appears"):
        bad.validate()


# --- atomic writes ---------------------------------------------------------------------------


def test_no_file_written_for_invalid_recording(tmp_path: Path) -> None:
    rec = make_recording()
    bad = Recording(
        rec.t_s,
        rec.channel,
        rec.cir,
        rec.fp_index,
        rec.channels,
        -1.0,
        rec.tx_position_m,
        rec.rx_position_m,
    )
    with pytest.raises(RecordingFormatError, match="cir_sample_period_s"):
        write_recording(tmp_path / "out.h5", bad)
    assert list(tmp_path.iterdir()) == []


def test_no_partial_file_when_writing_fails(tmp_path: Path) -> None:
    rec = make_recording()
    path = tmp_path / "out.h5"
    with pytest.raises(TypeError):
        # An object array cannot be stored: the failure happens mid-write.
        write_recording(path, rec, extra_datasets={"bad": np.array([object()], dtype=object)})
    assert list(tmp_path.iterdir()) == []
    # An existing file is left untouched by a failed overwrite.
    write_recording(path, rec)
    before = path.read_bytes()
    with pytest.raises(TypeError):
        write_recording(path, rec, extra_datasets={"bad": np.array([object()], dtype=object)})
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def test_bad_write_arguments(tmp_path: Path) -> None:
    rec = make_recording()
    with pytest.raises(ValueError, match="compression"):
        write_recording(tmp_path / "a.h5", rec, compression="zstd")
    with pytest.raises(ValueError, match="extra dataset name"):
        write_recording(tmp_path / "a.h5", rec, extra_datasets={"/abs": np.zeros(1)})
    assert list(tmp_path.iterdir()) == []
    with open_recording(_good_file(tmp_path / "g.h5")) as reader:
        with pytest.raises(ValueError, match="chunk_size"):
            next(reader.iter_chunks(0))
