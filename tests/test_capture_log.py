"""The capture log (.uwbcap): append-only, crash-safe, converted to a recording.

A log cut at every byte offset of its last 3 frames converts to exactly the frames before the
cut; a writer killed mid-stream loses nothing but the torn tail; a file that is not a capture
log is refused with one line.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwbphase import _core
from uwbphase.cli import main
from uwbphase.errors import CaptureLogError
from uwbphase.io import read_recording
from uwbphase.io.capture_log import (
    CaptureLogWriter,
    capture_log_to_recording,
    check_capture_log,
    read_capture_log,
)
from wire_helpers import capture_frame, integer_cir

TICK_S = 1.0 / (128 * 499.2e6)


def _frames(n: int, m: int = 50, start_s: float = 17.1):
    rng = np.random.default_rng(n)
    out = []
    for k in range(n):
        ts = round((start_s + 0.008 * k) / TICK_S) % 2**40
        cir = integer_cir(rng, m)
        out.append((cir, capture_frame(k, cir, ts=ts, channel=5 if k % 2 == 0 else 9)))
    return out


def _write_log(path, frames) -> list[int]:
    """Writes a log; returns the byte offset where each frame's encoding ends (its 0x00)."""
    ends = []
    with CaptureLogWriter(path, source="test", tx_position_m=[0.186, 0, 0.181]) as w:
        for _, f in frames:
            w.write(_core.wire_cobs_encode(f))
            ends.append(w.bytes_written - 1)
    return ends


def test_log_cut_at_every_byte_of_its_last_three_frames(tmp_path):
    frames = _frames(8, m=20)
    full = tmp_path / "full.uwbcap"
    ends = _write_log(full, frames)
    data = full.read_bytes()
    assert len(data) == ends[-1] + 1
    cut_path = tmp_path / "cut.uwbcap"
    first_cut = ends[-4] + 1
    for cut in range(first_cut, len(data) + 1):
        cut_path.write_bytes(data[:cut])
        log = read_capture_log(cut_path)
        # intact: every frame whose bytes (the delimiter aside) lie before the cut
        n_intact = sum(1 for e in ends if e <= cut)
        assert log.n_captures == n_intact, cut
        torn = cut not in [e + 1 for e in ends] and cut not in ends
        assert log.counters["truncated"] == int(torn), cut
        assert sum(log.counters[k] for k in ("crc", "length", "magic", "field")) == 0
        rec, skipped = capture_log_to_recording(log)
        assert not skipped
        np.testing.assert_array_equal(rec.cir, np.stack([c for c, _ in frames[:n_intact]]))


def test_convert_capture_writes_the_recording_and_reports_faults(tmp_path, capsys):
    frames = _frames(20)
    path = tmp_path / "a.uwbcap"
    stream = [_core.wire_cobs_encode(f) for _, f in frames]
    stream[5] = stream[5][:40] + b"\x00"  # a truncated frame
    bad = bytearray(stream[9])
    bad[60] ^= 0x01 if bad[60] != 1 else 0x02
    stream[9] = bytes(bad)  # a corrupted one
    with CaptureLogWriter(
        path, source="unit", tx_position_m=[1, 2, 3], rx_position_m=[0, 0, 0]
    ) as w:
        for s in stream:
            w.write(s)
    out = tmp_path / "a.h5"
    assert main(["convert", "capture", str(path), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "18 captures" in text and "1 crc" in text and "1 truncated" in text
    assert "2 frames_missing" in text
    rec = read_recording(out)
    assert rec.n_captures == 18
    np.testing.assert_array_equal(rec.tx_position_m, [1, 2, 3])
    assert sorted(rec.channels) == [5, 9]
    keep = [k for k in range(20) if k not in (5, 9)]
    np.testing.assert_allclose(rec.t_s, 0.008 * np.array(keep), atol=1e-9)  # across the rollover
    np.testing.assert_array_equal(rec.cir, np.stack([frames[k][0] for k in keep]))


@pytest.mark.parametrize(
    "content",
    [b"", b"hello world\n", b"\x89HDF\r\n\x1a\n" + bytes(100), None],
    ids=["empty", "text", "hdf5", "capture-without-header"],
)
def test_a_file_that_is_not_a_capture_log_is_refused_in_one_line(tmp_path, capsys, content):
    path = tmp_path / "x.uwbcap"
    if content is None:
        content = _core.wire_cobs_encode(_frames(1)[0][1])
    path.write_bytes(content)
    with pytest.raises(CaptureLogError, match="not a capture log"):
        check_capture_log(path)
    out = tmp_path / "x.h5"
    assert main(["convert", "capture", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: not a capture log") and err.count("\n") == 1
    assert not out.exists()
    assert main(["convert", "capture", str(tmp_path / "missing.uwbcap"), "-o", str(out)]) == 2
    assert "file not found" in capsys.readouterr().err


def test_writer_never_overwrites_and_fsyncs_within_half_a_second(tmp_path, monkeypatch):
    path = tmp_path / "w.uwbcap"
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(time.monotonic()), real_fsync(fd)))
    w = CaptureLogWriter(path, source="t")
    t0 = time.monotonic()
    w.write(_core.wire_cobs_encode(_frames(1)[0][1]))
    while not synced and time.monotonic() - t0 < 2.0:
        time.sleep(0.01)
    assert synced and synced[0] - t0 < 0.5
    w.close()
    with pytest.raises(FileExistsError):
        CaptureLogWriter(path, source="t")
    assert check_capture_log(path)["source"] == "t"


def test_a_writer_killed_mid_stream_loses_only_the_torn_tail(tmp_path):
    path = tmp_path / "k.uwbcap"
    script = textwrap.dedent(f"""
        import numpy as np, sys
        from uwbphase import _core
        from uwbphase.io.capture_log import CaptureLogWriter
        rng = np.random.default_rng(0)
        w = CaptureLogWriter({str(path)!r}, source="kill test")
        k = 0
        print("ready", flush=True)
        while True:
            cir = (rng.integers(-1000, 1000, 50) + 1j * rng.integers(-1000, 1000, 50))
            enc = _core.wire_cobs_encode(_core.wire_encode_capture(
                k, cir.astype(np.complex64), device_id=0, channel=5, sample_format=2, flags=0,
                rx_timestamp=k * 1000, first_path_index=0, window_start=0,
                preamble_symbols=64))
            # two writes per frame: a kill can land inside a frame
            w.write(enc[:100]); w.write(enc[100:])
            k += 1
    """)
    with subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE) as proc:
        assert proc.stdout.readline().strip() == b"ready"
        time.sleep(0.4)
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
    log = read_capture_log(path)
    assert log.n_captures > 10
    np.testing.assert_array_equal(log.columns["seq"], np.arange(log.n_captures))
    faults = sum(log.counters[k] for k in ("crc", "magic", "length", "field", "truncated"))
    assert faults == log.counters["truncated"] <= 1


def test_log_marks_resolve_a_gap_longer_than_the_clock_rollover(tmp_path):
    """A device silent for 40 s (more than two 17.2 s rollovers): the host-time mark the writer
    puts before the next bytes tells the converter how many rollovers passed."""
    rollover_s = 2**40 * TICK_S
    path = tmp_path / "gap.uwbcap"

    def header(host_s):
        text = (
            f'{{"host_start_unix_s":1000.0,"host_time_unix_s":{host_s},"source":"t",'
            '"tx_position_m":[0,0,0],"rx_position_m":[0,0,0]}'
        )
        return _core.wire_cobs_encode(_core.wire_encode_log_header(0, text))

    def cap(seq, t_dev):
        cir = np.ones(4, np.complex64)
        return _core.wire_cobs_encode(
            capture_frame(seq, cir, ts=round(t_dev / TICK_S) % 2**40, channel=5)
        )

    gap = 40.0
    data = header(1000.0) + cap(0, 3.0) + cap(1, 3.008) + header(1000.008 + gap + 0.3)
    data += cap(2, 3.008 + gap) + cap(3, 3.016 + gap)
    path.write_bytes(data)
    rec, _ = capture_log_to_recording(read_capture_log(path))
    np.testing.assert_allclose(rec.t_s, [0, 0.008, 0.008 + gap, 0.016 + gap], atol=1e-9)
    assert gap > 2 * rollover_s
    # the same log without the mark cannot tell: it loses the whole rollovers
    path.write_bytes(header(1000.0) + cap(0, 3.0) + cap(1, 3.008) + cap(2, 3.008 + gap))
    rec, _ = capture_log_to_recording(read_capture_log(path))
    assert abs(rec.t_s[2] - (0.008 + gap - 2 * rollover_s)) < 1e-9


def test_writer_marks_a_silence_and_closes_a_torn_frame_before_a_mark(tmp_path, monkeypatch):
    import uwbphase.io.capture_log as cl

    monkeypatch.setattr(cl, "SILENCE_MARK_S", 0.05)
    frames = _frames(3)
    path = tmp_path / "m.uwbcap"
    with CaptureLogWriter(path, source="t") as w:
        w.write(_core.wire_cobs_encode(frames[0][1]))
        time.sleep(0.1)
        w.write(_core.wire_cobs_encode(frames[1][1])[:50])  # torn by a broken link
        w.mark()
        w.write(_core.wire_cobs_encode(frames[2][1]))
    log = read_capture_log(path)
    assert log.counters["log_headers"] == 3  # start, silence, reconnect
    assert log.n_captures == 2 and log.counters["truncated"] == 1
    assert all("host_time_unix_s" in h for h in [log.header])


@given(st.binary(max_size=3000), st.integers(0, 5))
@settings(max_examples=40)
def test_any_bytes_after_a_log_header_read_without_raising(tail, n_good):
    """Fuzz: a header, some intact frames, then anything: the reader never raises, keeps the
    intact frames, and conversion either works or says in one line why it cannot."""
    import tempfile
    from pathlib import Path

    frames = _frames(n_good, m=8)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "f.uwbcap"
        with CaptureLogWriter(path, source="fuzz") as w:
            for _, f in frames:
                w.write(_core.wire_cobs_encode(f))
            w.write(b"\x00" + tail)
        log = read_capture_log(path)
        assert log.n_captures >= n_good
        try:
            rec, _ = capture_log_to_recording(log)
        except CaptureLogError as exc:
            assert str(exc).startswith(f"{path}: ")
        else:
            assert rec.n_captures >= n_good
