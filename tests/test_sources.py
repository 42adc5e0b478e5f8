"""Sources behind one interface, and their one-line errors (``error: <source>: <what>``, exit 2).

Network only on 127.0.0.1; every wait bounded.
"""

from __future__ import annotations

import errno
import os
import socket
import time

import numpy as np
import pytest

import uwbphase
from uwbphase.cli import main
from uwbphase.emulate import FileTarget, inject_faults, run_emulator, scene_frames
from uwbphase.errors import SourceError
from uwbphase.io import write_recording
from uwbphase.sources import open_source, parse_source


@pytest.fixture(scope="module")
def short_scene():
    return uwbphase.simulate("traj2-recede", 0, duration_s=1.0)


@pytest.fixture(scope="module")
def log_path(short_scene, tmp_path_factory):
    path = tmp_path_factory.mktemp("src") / "s.uwbcap"
    payloads, _ = inject_faults(scene_frames(short_scene), 0.0)
    target = FileTarget(path, "test", short_scene)
    run_emulator(payloads, target)
    target.close()
    return path


def _error_of(argv, capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.strip()


@pytest.mark.parametrize(
    "text, parts",
    [
        ("serial:/dev/ttyACM0", ("serial", "/dev/ttyACM0", "", 0, None)),
        ("serial:/dev/ttyUSB1?baud=460800", ("serial", "/dev/ttyUSB1", "", 0, 460800)),
        ("tcp://192.168.4.1:5000", ("tcp", "", "192.168.4.1", 5000, None)),
        ("udp://:9000", ("udp", "", "", 9000, None)),
        ("udp://[::1]:9000", ("udp", "", "::1", 9000, None)),
        ("file:run.uwbcap", ("file", "run.uwbcap", "", 0, None)),
    ],
)
def test_source_strings_parse(text, parts):
    s = parse_source(text)
    assert (s.scheme, s.path, s.host, s.port, s.baud) == parts


@pytest.mark.parametrize(
    "text",
    [
        "ttyACM0",
        "serial:",
        "serial:/dev/x?baud=fast",
        "serial:/dev/x?speed=1",
        "tcp://host",
        "tcp://:5000",
        "tcp://h:70000",
        "udp://h",
        "file:",
        "http://x:1",
    ],
)
def test_a_malformed_source_is_one_line(text, capsys, tmp_path):
    with pytest.raises(SourceError, match="malformed source"):
        parse_source(text)
    err = _error_of(["record", text, "-o", str(tmp_path / "o.uwbcap")], capsys)
    assert err.startswith(f"error: {text}: malformed source")
    assert not (tmp_path / "o.uwbcap").exists()


def test_a_port_that_does_not_exist(capsys, tmp_path):
    err = _error_of(
        ["record", "serial:/dev/uwbphase-none", "-o", str(tmp_path / "o.uwbcap")], capsys
    )
    assert err == "error: serial:/dev/uwbphase-none: no such port"
    assert not (tmp_path / "o.uwbcap").exists()


def test_a_port_already_in_use(capsys, tmp_path):
    master, slave = os.openpty()
    path = os.ttyname(slave)
    try:
        with open_source(f"serial:{path}"):
            err = _error_of(["record", f"serial:{path}", "-o", str(tmp_path / "o.uwbcap")], capsys)
        assert err == f"error: serial:{path}: port already in use by another program"
    finally:
        os.close(master)
        os.close(slave)


def test_a_port_without_permission(capsys, tmp_path, monkeypatch):
    """As an unprivileged user a real device node; as root (who may open anything) the OS
    answer is stood in for at pyserial's open."""
    if os.geteuid() != 0:
        master, slave = os.openpty()
        path = os.ttyname(slave)
        os.chmod(path, 0)
    else:
        import serial

        path = "/dev/ttyS-protected"

        def refuse(*a, **k):
            raise serial.SerialException(errno.EACCES, f"could not open port {path}: denied")

        monkeypatch.setattr(serial, "Serial", refuse)
    err = _error_of(["record", f"serial:{path}", "-o", str(tmp_path / "o.uwbcap")], capsys)
    assert err.startswith(f"error: serial:{path}: permission denied")


def test_tcp_refused_and_udp_address_in_use(capsys, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound, not listening: connections are refused
        err = _error_of(
            ["record", f"tcp://127.0.0.1:{port}", "-o", str(tmp_path / "o.uwbcap")], capsys
        )
    assert err.startswith(f"error: tcp://127.0.0.1:{port}: connection refused")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u:
        u.bind(("127.0.0.1", 0))
        port = u.getsockname()[1]
        err = _error_of(
            ["record", f"udp://127.0.0.1:{port}", "-o", str(tmp_path / "o.uwbcap")], capsys
        )
    assert err == f"error: udp://127.0.0.1:{port}: address already in use"


def test_a_file_that_is_not_a_capture_log(tmp_path):
    bad = tmp_path / "bad.uwbcap"
    bad.write_bytes(b"not a log\x00")
    with pytest.raises(SourceError) as e:
        open_source(f"file:{bad}")
    assert str(e.value).startswith(f"file:{bad}: not a capture log")
    with pytest.raises(SourceError) as e:
        open_source(f"file:{tmp_path / 'none'}")
    assert str(e.value) == f"file:{tmp_path / 'none'}: no such file"


def test_capture_log_replay_fast_and_paced_give_the_same_captures(log_path, short_scene):
    with open_source(f"file:{log_path}") as src:
        fast = list(src)
        assert src.counters["captures"] == short_scene.n_captures
        # the log header's host time is the first capture's arrival; the rest are unknown
        assert fast[0].arrival_s == pytest.approx(src.header["host_time_unix_s"])
        assert np.isnan(fast[1].arrival_s)
    start = time.monotonic()
    with open_source(f"file:{log_path}", realtime=True) as src:
        paced = list(src)
    elapsed = time.monotonic() - start
    span = fast[-1].t_s - fast[0].t_s
    assert elapsed >= 0.9 * span
    assert [c.seq for c in paced] == [c.seq for c in fast]
    arrivals = np.array([c.arrival_s for c in paced])
    # released at the device times: arrival gaps follow t_s gaps (scheduler slack aside)
    assert np.all(np.diff(arrivals) >= np.diff([c.t_s for c in paced]) - 0.02)
    for a, b in zip(fast, paced, strict=True):
        np.testing.assert_array_equal(a.cir, b.cir)


def test_recording_replay_yields_its_captures(short_scene, tmp_path):
    path = tmp_path / "r.h5"
    write_recording(path, short_scene)
    with open_source(f"file:{path}", realtime=False) as src:
        caps = list(src)
    assert len(caps) == short_scene.n_captures
    np.testing.assert_array_equal(np.stack([c.cir for c in caps]), short_scene.cir)
    np.testing.assert_array_equal([c.t_s for c in caps], short_scene.t_s)
    assert src.counters["crc"] == 0


def test_record_command_reports_hello_and_writes_the_log(short_scene, tmp_path, capsys):
    """``uwbphase record`` over TCP from the emulator: notices (hello) on stderr, the raw
    frames in the log, a one-line summary."""
    import threading

    from uwbphase.emulate import TcpTarget
    from uwbphase.io.capture_log import read_capture_log

    payloads, _ = inject_faults(scene_frames(short_scene), 0.0)
    target = TcpTarget("127.0.0.1", 0, wait_s=10.0)

    def device():
        run_emulator(payloads, target)
        target.close()

    t = threading.Thread(target=device, daemon=True)
    t.start()
    out = tmp_path / "rec.uwbcap"
    argv = ["record", f"tcp://127.0.0.1:{target.port}", "-o", str(out), "--count", "50"]
    assert main(argv) == 0
    t.join(10)
    captured = capsys.readouterr()
    assert "DW3000" in captured.err and captured.out.startswith(f"wrote {out}: ")
    assert read_capture_log(out).n_captures >= 50
    err = _error_of(["record", "tcp://127.0.0.1:9", "-o", str(out)], capsys)
    assert err.endswith("already exists (a capture log is never overwritten)")
    err = _error_of(["record", f"file:{out}", "-o", str(tmp_path / "o2.uwbcap")], capsys)
    assert err.endswith("record takes a live source (serial, tcp, udp)")


def test_a_read_returns_within_its_timeout_while_the_device_is_away(tmp_path):
    """While a port is gone, read(timeout) keeps returning (empty) within about its timeout,
    so a live loop stays in control; the source ends once the reconnect timeout passes."""
    from uwbphase.emulate import PtyTarget

    target = PtyTarget(link=tmp_path / "tty", wait_s=5.0, settle_s=0.0)
    src = open_source(f"serial:{tmp_path / 'tty'}", reconnect_timeout_s=1.0)
    target.close()  # the device goes away
    with src:
        longest, start = 0.0, time.monotonic()
        while not src.ended and time.monotonic() - start < 5.0:
            t0 = time.monotonic()
            assert src.read(0.05) == []
            longest = max(longest, time.monotonic() - t0)
        assert src.ended and longest < 0.5
        assert src.counters["disconnects"] == 1 and src.counters["reconnects"] == 0
