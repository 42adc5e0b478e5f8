"""Hostile recordings (issue 14): damaged HDF5, absurd values, huge declarations, FIFOs.

Every reproducer is built here from a valid small recording; tests/data/crashers/ keeps the
files that once crashed or hung libhdf5 (replayed in test_hostile_corpus.py).
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwbphase.errors import InputError, RecordingFormatError
from uwbphase.io import (
    Recording,
    open_recording,
    probe_recording,
    read_recording,
    write_recording,
)

sys.path.insert(0, str(Path(__file__).parent))
from test_io_recording import make_recording  # noqa: E402

CRASHERS = Path(__file__).parent / "data" / "crashers"


def _good(path: Path, **changes) -> Path:
    rec = make_recording()
    if changes:
        fields = {k: getattr(rec, k) for k in rec.__dataclass_fields__}
        fields.update(changes)
        rec = Recording(**fields)
    write_recording(path, rec)
    return path


def _set_attr(path: Path, key: str, value) -> Path:
    with h5py.File(path, "r+") as f:
        f.attrs[key] = value
    return path


# --- item 1: libhdf5 crashes and hangs ---------------------------------------------------------


def _flip(path: Path, offset: int, value: int) -> Path:
    data = bytearray(path.read_bytes())
    data[offset] = value
    path.write_bytes(bytes(data))
    return path


def test_vlen_sequence_attribute_refused_before_libhdf5_reads_it(tmp_path):
    # The file: the 'source' string's type byte set so that it decodes as a
    # variable-length sequence; reading its value crashed libhdf5 (H5T__conv_vlen).
    path = _good(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        del f.attrs["source"]
        value = np.empty((), dtype=h5py.vlen_dtype(np.uint8))
        value[()] = np.array([120], np.uint8)
        f.attrs.create("source", value)
    with pytest.raises(RecordingFormatError, match=r"'source' is a variable-length sequence"):
        read_recording(path)


def test_segfault_file_is_one_error_in_process():
    path = CRASHERS / "vlen_type_flag_segfault.h5"
    with pytest.raises(RecordingFormatError, match=r"vlen_type_flag_segfault.h5: root attribute"):
        probe_recording(path, timeout_s=30)
    with pytest.raises(RecordingFormatError, match="variable-length sequence"):
        read_recording(path)  # in-process too: the type class is checked before the read


def test_hang_in_libhdf5_becomes_an_error_in_the_probe():
    # a global heap collection with a corrupt size: libhdf5 loops forever reading 'format'
    path = CRASHERS / "global_heap_size_hang.h5"
    with pytest.raises(RecordingFormatError, match="the HDF5 library hung reading it"):
        probe_recording(path, timeout_s=1.0)


def test_probe_reports_a_crash_by_signal(tmp_path, monkeypatch):
    import uwbphase.io.probe as probe

    def crash(path, fd):
        os.kill(os.getpid(), 11)

    monkeypatch.setattr(probe, "_child", crash)
    with pytest.raises(RecordingFormatError, match=r"x.h5: corrupt HDF5 file .*crashed.*SIGSEGV"):
        probe.probe_recording(tmp_path / "x.h5", timeout_s=10)


def test_probe_passes_a_good_file_and_names_errors(tmp_path):
    probe_recording(_good(tmp_path / "ok.h5"))
    with pytest.raises(RecordingFormatError, match="nope.h5: file not found"):
        probe_recording(tmp_path / "nope.h5")


@settings(max_examples=80)
@given(
    edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), min_size=1, max_size=4)
)
def test_byte_mutation_fuzz_gives_only_recording_format_errors(edits, tmp_path_factory):
    # The probe runs the file in a child first (as the CLI does); then, in-process, every
    # failure must be one RecordingFormatError line naming the file.
    base = tmp_path_factory.getbasetemp() / "fuzz_base.h5"
    if not base.exists():
        _good(base)
    data = bytearray(base.read_bytes())
    for offset, value in edits:
        data[offset % len(data)] = value
    path = tmp_path_factory.getbasetemp() / "fuzz.h5"
    path.write_bytes(bytes(data))
    try:
        probe_recording(path, timeout_s=10)
        read_recording(path)
    except RecordingFormatError as exc:
        text = str(exc)
        assert text.startswith(str(path)) and "\n" not in text


# --- item 2: physically absurd values --------------------------------------------------------


@pytest.mark.parametrize(
    "key, value, needle",
    [
        ("tx_position_m", np.array([1e300, 0.0, 0.0]), "more than 100 m"),
        ("rx_position_m", np.array([0.0, -150.0, 0.0]), "more than 100 m"),
        ("cir_sample_period_s", 1e300, "outside"),
        ("cir_sample_period_s", 1e-15, "outside"),
    ],
)
def test_absurd_geometry_refused_by_reader_and_validate(tmp_path, key, value, needle):
    path = _set_attr(_good(tmp_path / "r.h5"), key, value)
    with pytest.raises(RecordingFormatError, match=needle):
        read_recording(path)
    rec = make_recording()
    fields = {k: getattr(rec, k) for k in rec.__dataclass_fields__}
    fields[key] = value
    with pytest.raises(RecordingFormatError, match=needle):
        Recording(**fields).validate()


def test_absurd_center_frequency_refused(tmp_path):
    path = _good(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        f["channels/center_frequency_hz"][0] = 1e300
    with pytest.raises(RecordingFormatError, match="outside the UWB bands"):
        read_recording(path)


# --- item 5: fp_index outside the window -----------------------------------------------------


@pytest.mark.parametrize("fp", [-5.0, 8.0, 500.0])
def test_fp_index_outside_the_window_is_refused(tmp_path, fp):
    rec = make_recording(m=8)
    fp_index = rec.fp_index.copy()
    fp_index[4] = fp
    with pytest.raises(RecordingFormatError, match=r"fp_index is .* at capture 4, outside"):
        _good(tmp_path / "r.h5", fp_index=fp_index)
    path = _good(tmp_path / "ok.h5")
    with h5py.File(path, "r+") as f:
        f["captures/fp_index"][4] = fp
    with pytest.raises(RecordingFormatError, match="outside the CIR window"):
        read_recording(path)


def test_suspicious_content_is_reported_in_notes(tmp_path):
    rec = make_recording(n=10)
    cir = rec.cir.copy()
    cir[2] = 0
    t = rec.t_s.copy()
    t[6:] += 10.0
    path = _good(tmp_path / "r.h5", cir=cir, t_s=t, tx_position_m=np.zeros(3))
    with open_recording(path) as r:
        for _ in r.iter_chunks():
            pass
        notes = " | ".join(r.notes())
    assert "no radar geometry" in notes  # item 6
    assert "1 time gap(s) longer than 1 s (largest 10.004 s after capture 5)" in notes  # item 4
    assert "1 capture(s) have an all-zero CIR" in notes  # item 5
    path = _good(tmp_path / "same.h5", t_s=np.zeros(10))
    with open_recording(path) as r:
        assert "every capture has the same time stamp" in r.notes()


# --- item 7: channel numbers -----------------------------------------------------------------


@pytest.mark.parametrize("key", [5.7, True, "5"])
def test_non_integral_channel_numbers_refused(key):
    with pytest.raises(InputError, match="is not an integer"):
        Recording(**{**_fields(make_recording()), "channels": {key: 6489.6e6, 9: 7987.2e6}})


def _fields(rec: Recording) -> dict:
    return {k: getattr(rec, k) for k in rec.__dataclass_fields__}


# --- item 8: declared sizes beyond what the file holds ---------------------------------------


def _declare_captures(path: Path, n: int, m: int = 8) -> Path:
    """Re-create /captures as empty chunked datasets declaring n captures of m samples: a few
    KB on disk, n * m * 8 bytes if read."""
    with h5py.File(path, "r+") as f:
        del f["captures"]
        cap = f.create_group("captures")
        for key, dtype in (("t_s", "f8"), ("channel", "u1"), ("fp_index", "f8")):
            cap.create_dataset(key, shape=(n,), dtype=dtype, chunks=(min(n, 4096),))
        cap.create_dataset("cir", shape=(n, m), dtype="c8", chunks=(min(n, 1024), m))
    return path


def test_two_billion_declared_captures_is_one_line_error(tmp_path):
    path = _declare_captures(_good(tmp_path / "r.h5"), 2_000_000_000)
    assert path.stat().st_size < 100_000
    with pytest.raises(RecordingFormatError, match=r"/captures/t_s declares shape \(2000000000,\)"):
        open_recording(path)


def test_sparse_cir_width_refused(tmp_path):
    path = _good(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        del f["captures/cir"]
        f["captures"].create_dataset("cir", shape=(10, 2**40), dtype="c8", chunks=(1, 1024))
    with pytest.raises(RecordingFormatError, match=r"/captures/cir declares shape"):
        open_recording(path)


def test_gzip_bomb_is_streamed_in_bounded_reads(tmp_path, monkeypatch):
    # 200k all-zero CIR rows compress ~1000:1: legal, but read_all must refuse what does not
    # fit in memory and iter_chunks must read bounded slices.
    n, m = 200_000, 64
    rec = Recording(
        t_s=np.arange(n) * 0.008,
        channel=np.full(n, 5, np.uint8),
        cir=np.zeros((n, m), np.complex64),
        fp_index=np.full(n, np.nan),
        channels={5: 6489.6e6},
        cir_sample_period_s=1.0016e-9,
        tx_position_m=[0.186, 0, 0.181],
        rx_position_m=[0, 0, 0],
    )
    path = tmp_path / "bomb.h5"
    write_recording(path, rec, compression="gzip")
    assert path.stat().st_size < n * m * 8 / 20
    import uwbphase.io.recording as recording

    monkeypatch.setattr(recording, "_available_memory_bytes", lambda: 10 * 2**20)
    with open_recording(path) as r:
        with pytest.raises(RecordingFormatError, match=r"GiB in memory, more than is available"):
            r.read_all()
        sizes = {c.cir.nbytes for c in r.iter_chunks(10**9)}
    assert max(sizes) <= 16 * 2**20


# --- item 9: FIFO ----------------------------------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "rec.h5"
    os.mkfifo(fifo)
    result: list[BaseException] = []

    def run() -> None:
        try:
            open_recording(fifo)
        except BaseException as exc:  # noqa: BLE001
            result.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(10)
    if thread.is_alive():  # unblock the reader before failing
        with open(fifo, "wb"):
            pass
        pytest.fail("open_recording blocked on a FIFO")
    assert isinstance(result[0], RecordingFormatError)
    assert "not a regular file" in str(result[0])


# --- item 10: h5py errors as RecordingFormatError --------------------------------------------


def test_soft_link_loop_is_a_recording_format_error(tmp_path):
    path = _good(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        del f["channels"]
        f["channels"] = h5py.SoftLink("/loop")
        f["loop"] = h5py.SoftLink("/channels")
    with pytest.raises(RecordingFormatError, match=r"r.h5: .*/channels/number"):
        read_recording(path)


def test_dangling_external_link_is_a_recording_format_error(tmp_path):
    path = _good(tmp_path / "r.h5")
    with h5py.File(path, "r+") as f:
        del f["captures/t_s"]
        f["captures/t_s"] = h5py.ExternalLink("missing.h5", "/x")
    with pytest.raises(RecordingFormatError, match=r"r.h5: .*/captures/t_s"):
        read_recording(path)


def test_truncated_file_names_the_file(tmp_path):
    path = _good(tmp_path / "r.h5")
    path.write_bytes(path.read_bytes()[:3000])
    with pytest.raises(RecordingFormatError, match=r"^.*r.h5: ") as info:
        read_recording(path)
    assert "\n" not in str(info.value)
