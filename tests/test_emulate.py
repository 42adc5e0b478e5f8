"""``uwbphase emulate``, the virtual device, end to end through every transport.

With faults at 1 % of frames every intact frame is recovered bit-exact and every faulty one is
counted (over a pty and over a file); a scene streamed through the emulator into a capture log
and converted gives the same track as the scene's recording. Network only on 127.0.0.1, every
wait bounded.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import uwbphase
from uwbphase import _core
from uwbphase.cli import main
from uwbphase.emulate import (
    FileTarget,
    PtyTarget,
    TcpTarget,
    UdpTarget,
    inject_faults,
    run_emulator,
    scene_frames,
)
from uwbphase.io import read_recording, write_recording
from uwbphase.io.capture_log import CaptureLogWriter, read_capture_log
from uwbphase.sources import open_source
from uwbphase.sources.capture import CORRUPT_KINDS
from uwbphase.sources.network import UdpSource


@pytest.fixture(scope="module")
def scene():
    return uwbphase.simulate("traj1-approach", 0, duration_s=8.0)


@pytest.fixture(scope="module")
def frames(scene):
    return scene_frames(scene)


def _clean_cirs(frames) -> dict[int, np.ndarray]:
    """seq -> CIR of each capture frame, decoded from the fault-free stream."""
    dec = _core.WireDecoder()
    cols, _ = dec.feed(b"".join(_core.wire_cobs_encode(f.raw) for f in frames))
    return {
        int(s): cols["samples"][o : o + n]
        for s, o, n in zip(cols["seq"], cols["offsets"], cols["n_samples"], strict=True)
    }


def _check_recovered(caps, counters, frames, report) -> None:
    """Every intact capture recovered bit for bit; every faulty frame counted once."""
    expected = {f.seq for f in frames if f.kind == 1} - report.corrupted - report.late
    got = [c.seq for c in caps]
    assert got == sorted(expected)
    clean = _clean_cirs(frames)
    for c in caps:
        np.testing.assert_array_equal(c.cir.view(np.uint32), clean[c.seq].view(np.uint32))
    assert sum(counters[k] for k in CORRUPT_KINDS) == len(report.corrupted)
    assert counters["duplicates"] == len(report.duplicated)
    assert counters["reordered"] == len(report.late)


def _emulate_in_thread(payloads, target, **kw):
    errors = []

    def run():
        try:
            run_emulator(payloads, target, **kw)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)
        finally:
            target.close()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, errors


def _read_until(src, done, timeout_s=20.0):
    """Reads until ``done()`` and then nothing more arrives for 0.3 s (or the source ends)."""
    caps, deadline, quiet_since = [], time.monotonic() + timeout_s, None
    while time.monotonic() < deadline and not src.ended:
        got = src.read(0.05)
        caps += got
        if got or not done():
            quiet_since = None
        elif quiet_since is None:
            quiet_since = time.monotonic()
        elif time.monotonic() - quiet_since > 0.3:
            break
    return caps


def test_faults_at_one_percent_over_a_file(frames, scene, tmp_path):
    payloads, report = inject_faults(frames, 0.01, seed=11)
    assert report.corrupted and report.duplicated
    target = FileTarget(tmp_path / "f.uwbcap", "test", scene)
    run_emulator(payloads, target)
    target.close()
    with open_source(f"file:{tmp_path / 'f.uwbcap'}") as src:
        caps = list(src)
        _check_recovered(caps, src.counters, frames, report)


def test_faults_at_one_percent_over_a_pty(frames, tmp_path):
    payloads, report = inject_faults(frames, 0.01, seed=12)
    target = PtyTarget(wait_s=10.0, settle_s=0.2)
    src = open_source(f"serial:{target.path}", reconnect_timeout_s=0.3)
    t, errors = _emulate_in_thread(payloads, target)
    with src:
        caps = _read_until(src, lambda: not t.is_alive())
        t.join(5)
        assert not errors
        _check_recovered(caps, src.counters, frames, report)
        assert src.devices[0].firmware.startswith("uwbphase-emulate")


def test_serial_source_reopens_the_port_when_the_device_comes_back(frames, tmp_path):
    link = tmp_path / "ttyUWB"
    payloads, report = inject_faults(frames[:400], 0.0)
    target = PtyTarget(link=link, wait_s=10.0, settle_s=0.2)
    src = open_source(f"serial:{link}", reconnect_timeout_s=0.5)
    t, errors = _emulate_in_thread(payloads, target, disconnect_at_s=1.0, report=report)
    with src:
        caps = _read_until(src, lambda: not t.is_alive())
        t.join(5)
        assert not errors and report.disconnects == 1
        assert src.counters["reconnects"] == 1
        _check_recovered(caps, src.counters, frames[:400], report)


def test_tcp_with_a_disconnect_and_reconnect(frames):
    payloads, report = inject_faults(frames[:400], 0.01, seed=13)
    target = TcpTarget("127.0.0.1", 0, wait_s=10.0)
    src = open_source(f"tcp://127.0.0.1:{target.port}", reconnect_timeout_s=0.5)
    t, errors = _emulate_in_thread(payloads, target, disconnect_at_s=1.0, report=report)
    with src:
        caps = _read_until(src, lambda: not t.is_alive())
        t.join(5)
        assert not errors
        assert src.counters["reconnects"] == 1
        _check_recovered(caps, src.counters, frames[:400], report)


def test_udp_with_reordering(frames):
    payloads, report = inject_faults(
        frames[:300],
        0.03,
        kinds=("bitflip", "truncate", "duplicate", "reorder"),
        datagram=True,
        seed=14,
    )
    assert report.late
    src = UdpSource("127.0.0.1", 0)
    target = UdpTarget("127.0.0.1", src.address[1])
    got = []
    with src:
        for _, p in payloads:
            target.send(p)
            got += src.read(0.0005)
        got += _read_until(src, lambda: True, timeout_s=1.0)
        target.close()
        _check_recovered(got, src.counters, frames[:300], report)


def test_scene_through_emulate_and_a_capture_log_gives_the_same_track(tmp_path):
    """emulate -> pty -> capture log -> convert capture -> track == track of the scene."""
    from uwbphase.config import PipelineConfig
    from uwbphase.pipeline import track

    rec = uwbphase.simulate("traj1-approach", 0, duration_s=3.0)
    write_recording(tmp_path / "scene.h5", rec)
    payloads, _ = inject_faults(scene_frames(rec, sample_format="float32"), 0.0)
    target = PtyTarget(wait_s=10.0, settle_s=0.2)
    t, errors = _emulate_in_thread(payloads, target)
    log = tmp_path / "run.uwbcap"
    with open_source(f"serial:{target.path}", reconnect_timeout_s=0.3) as src:
        with CaptureLogWriter(
            log, source=src.name, tx_position_m=rec.tx_position_m, rx_position_m=rec.rx_position_m
        ) as writer:
            src.record = writer
            _read_until(src, lambda: not t.is_alive())
    t.join(5)
    assert not errors
    assert main(["convert", "capture", str(log), "-o", str(tmp_path / "conv.h5")]) == 0
    conv = read_recording(tmp_path / "conv.h5")
    assert conv.n_captures == rec.n_captures
    # device time: 15.65 ps ticks from the first capture
    np.testing.assert_allclose(conv.t_s, rec.t_s - rec.t_s[0], atol=2e-11, rtol=0)
    np.testing.assert_array_equal(conv.cir, rec.cir)
    np.testing.assert_array_equal(conv.fp_index, rec.fp_index)
    a = track(rec, PipelineConfig(), seed=0).columns()
    b = track(conv, PipelineConfig(), seed=0).columns()
    np.testing.assert_allclose(b["distance_m"], a["distance_m"], atol=1e-6, rtol=0)
    # (the device time's rounding, 1e-11 s, reaches the mean velocity at ~1e-5 m/s in a few
    # captures with the merged-echo stage on: measured 1.6e-5 at one of 376)
    np.testing.assert_allclose(b["velocity_mps"], a["velocity_mps"], atol=1e-4, rtol=0)


def test_emulate_command_to_a_file_reports_its_faults(tmp_path, capsys):
    out = tmp_path / "e.uwbcap"
    assert (
        main(
            [
                "emulate",
                "traj3-fast",
                "--to",
                str(out),
                "--duration",
                "1.5",
                "--faults",
                "0.05",
                "--seed",
                "2",
                "-q",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "sent" in text and "faults:" in text and "none" not in text.split("faults:")[1]
    log = read_capture_log(out)
    assert log.counters["captures"] > 150
    assert log.header["source"].startswith("emulate traj3-fast")
    assert main(["emulate", "nope", "--to", str(out)]) == 2
    assert "nope: unknown scene" in capsys.readouterr().err
    assert main(["emulate", "static", "--to", "ftp://x"]) == 2
    assert "ftp://x: unknown target" in capsys.readouterr().err


def test_help_of_the_live_input_commands():
    for cmd in ("emulate", "record", "convert"):
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0


def test_realtime_pacing_follows_the_device_clock(frames):
    """--realtime: frames leave at their device times, counted from the first frame sent."""

    class Clock(UdpTarget):
        def __init__(self):
            self.sent_at = []

        def send(self, payload):
            self.sent_at.append(time.monotonic())

    target = Clock()
    few = inject_faults(frames[:40], 0.0, datagram=True)[0]
    run_emulator(few, target, realtime=True)
    elapsed = np.array(target.sent_at) - target.sent_at[0]
    t = np.array([f.t_s for f, _ in few])
    assert np.all(elapsed >= t - t[0] - 1e-3)
    assert elapsed[-1] < (t[-1] - t[0]) + 0.1
