"""Hostile use of the public API (issue 14 items 7, 12, 14, 23)."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import uwbphase
from uwbphase import Ranger, Recording, track
from uwbphase.errors import ConcurrentUseError, InputError, RecordingFormatError

sys.path.insert(0, str(Path(__file__).parent))
from synthetic import point_target_recording  # noqa: E402


@pytest.fixture(scope="module")
def rec() -> Recording:
    return point_target_recording(lambda t: 2.0 + 0.1 * t, duration_s=0.4)


def _with(rec: Recording, **changes) -> Recording:
    fields = {k: getattr(rec, k) for k in rec.__dataclass_fields__}
    fields.update(changes)
    return Recording(**fields)


# --- item 7: in-memory recordings are validated like files ------------------------------------


def test_track_validates_in_memory_recordings(rec):
    short_fp = _with(rec, fp_index=rec.fp_index[:-3])
    with pytest.raises(RecordingFormatError, match=r"<recording>: /captures/fp_index has shape"):
        track(short_fp)
    unknown = _with(rec, channel=np.full(rec.n_captures, 7, np.uint8))
    with pytest.raises(RecordingFormatError, match="channel 7 appears in /captures/channel"):
        track(unknown)
    far_fp = rec.fp_index.copy()
    far_fp[0] = -5.0
    with pytest.raises(RecordingFormatError, match="outside the CIR window"):
        track(_with(rec, fp_index=far_fp))


def test_channel_5_7_is_not_channel_5(rec):
    with pytest.raises(InputError, match="5.7"):
        track(rec, channels=[5.7])
    ranger = Ranger.for_recording(rec)
    with pytest.raises(InputError, match="5.7"):
        ranger.process(rec.cir[0], rec.fp_index[0], 5.7, rec.t_s[0])
    with pytest.raises(InputError, match="True"):
        ranger.process(rec.cir[0], rec.fp_index[0], True, rec.t_s[0])
    with pytest.raises(InputError, match="5.7"):
        Ranger({5.7: 6489.6e6}, rec.tx_position_m, rec.rx_position_m, rec.cir_sample_period_s)
    est = ranger.process(rec.cir[0], rec.fp_index[0], np.uint8(5), rec.t_s[0])
    assert est.channel == 5


# --- item 12: one-line errors of the API ------------------------------------------------------


def test_channels_given_as_a_number_is_a_one_line_error(rec):
    with pytest.raises(InputError, match=r"channels: expected a list of channel numbers"):
        track(rec, channels=5)
    with pytest.raises(InputError, match=r"channels \[7\] not in the recording"):
        track(rec, channels=[7])


def test_missing_channel_error_names_the_file(rec, tmp_path):
    path = tmp_path / "r.h5"
    uwbphase.write_recording(path, rec)
    with pytest.raises(InputError, match=rf"^{path}: channels \[7\] not in the recording"):
        track(path, channels=[7])


def test_missing_file_wording_is_the_same_in_api_and_cli(tmp_path, capsys):
    from uwbphase.cli import main

    with pytest.raises(RecordingFormatError, match="missing.h5: file not found"):
        uwbphase.read_recording(tmp_path / "missing.h5")
    assert main(["info", str(tmp_path / "missing.h5")]) == 2
    assert "missing.h5: file not found" in capsys.readouterr().err


# --- item 14: one Ranger, two threads ---------------------------------------------------------


def test_ranger_shared_between_threads_is_a_clear_error():
    n, m = 4000, 64
    rng = np.random.default_rng(0)
    cir = (rng.normal(size=(n, m)) + 1j * rng.normal(size=(n, m))).astype(np.complex64)
    fp = np.full(n, 5.0)
    ch = np.full(n, 5, np.uint8)
    t = np.arange(n) * 0.008
    errors: list[BaseException] = []
    for _attempt in range(5):  # two 4000-capture batches at once overlap (GIL released)
        ranger = Ranger({5: 6489.6e6}, [0.186, 0, 0.181], [0, 0, 0], 1.0016e-9)
        start = threading.Barrier(2)

        def work(k: int, ranger: Ranger = ranger, start: threading.Barrier = start) -> None:
            start.wait()
            try:
                for i in range(3):
                    ranger.process_batch(cir, fp, ch, t + (3 * k + i) * n * 0.008)
            except BaseException as exc:  # noqa: BLE001
                errors.append(exc)

        threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
        for th in threads:
            th.start()
        for th in threads:
            th.join(120)
        if errors:
            break
    assert errors, "the two threads never overlapped"
    for exc in errors:
        assert isinstance(exc, ConcurrentUseError), repr(exc)
        assert "not shared between threads" in str(exc)
    assert "one thread at a time" in (Ranger.__doc__ or "")


def test_already_borrowed_is_translated(monkeypatch):
    import uwbphase.pipeline as pipeline

    exc = pipeline._concurrent_use(RuntimeError("Already borrowed"))
    assert isinstance(exc, ConcurrentUseError)
    other = RuntimeError("something else")
    assert pipeline._concurrent_use(other) is other


# --- item 23: dir() hygiene --------------------------------------------------------------------


def test_dir_lists_the_api_not_the_implementation():
    names = dir(uwbphase)
    for leaked in ("TYPE_CHECKING", "annotations", "importlib", "version", "PackageNotFoundError"):
        assert leaked not in names
    assert {"track", "Ranger", "OutputError", "ConcurrentUseError", "__version__"} <= set(names)
    assert set(uwbphase.__all__) <= set(names)


def test_a_license_ships():
    root = Path(__file__).resolve().parents[1]
    text = (root / "LICENSE").read_text()
    assert "MIT License" in text


# --- item 2 (the Python side): absurd geometry never reaches the core -------------------------


@pytest.mark.parametrize(
    "tx, period, needle",
    [
        ([1e300, 0.0, 0.0], 1.0016e-9, "more than 100 m"),
        ([0.186, 0.0, 0.181], 1e300, "outside"),
    ],
)
def test_ranger_refuses_absurd_geometry(rec, tx, period, needle):
    with pytest.raises(InputError, match=needle):
        Ranger({5: 6489.6e6}, tx, [0, 0, 0], period)
    fields = {k: getattr(rec, k) for k in rec.__dataclass_fields__}
    fields.update(tx_position_m=np.array(tx), cir_sample_period_s=period)
    with pytest.raises(RecordingFormatError, match=needle):
        track(Recording(**fields))
