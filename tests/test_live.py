"""``uwbphase live`` and ``uwbphase.live`` with the virtual device (python/uwbphase/emulate.py).

Every source is a file, a pseudo-terminal or a loopback socket; every wait is bounded. A scene
through live gives the offline track of the same captures; with 1 % faults live counts them and
keeps its accuracy; a 2 s unplug loses the track and re-acquires it; SIGTERM and SIGKILL leave
a valid CSV and capture log; a failing sink does not stop the others.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import uwbphase
import uwbphase.live
from uwbphase.cli import LIVE_GATHER_S, main
from uwbphase.config import PipelineConfig, RadarConfig, config_from_dict
from uwbphase.emulate import (
    FileTarget,
    PtyTarget,
    TcpTarget,
    inject_faults,
    run_emulator,
    scene_frames,
)
from uwbphase.errors import ConfigError
from uwbphase.evaluate.metrics import truth_at
from uwbphase.io import read_track_csv
from uwbphase.io.capture_log import capture_log_to_recording, read_capture_log
from uwbphase.live import CsvSink, UdpSink
from uwbphase.live.sinks import estimate_json
from uwbphase.pipeline import TRACK_COLUMNS, TrackState, track
from uwbphase.sources.capture import CORRUPT_KINDS


@pytest.fixture(scope="module")
def scene():
    return uwbphase.simulate("traj1-approach", 0, duration_s=4.0)


@pytest.fixture(scope="module")
def frames(scene):
    return scene_frames(scene)


def _log(tmp_path, scene, frames, rate=0.0, name="scene.uwbcap"):
    """The virtual device's stream (with faults at ``rate``) in a capture log."""
    payloads, report = inject_faults(frames, rate, seed=21)
    target = FileTarget(tmp_path / name, "test", scene)
    run_emulator(payloads, target)
    target.close()
    return tmp_path / name, report


def _emulate_in_thread(payloads, target, **kw):
    errors: list[BaseException] = []

    def body():
        try:
            run_emulator(payloads, target, **kw)
            target.close()
        except BaseException as exc:  # (reported by the test)
            errors.append(exc)

    t = threading.Thread(target=body, daemon=True)
    t.start()
    return t, errors


def _medae_mm(scene, t_live_s, d_m) -> float:
    """Median absolute error against the scene's truth (live time: from the first capture)."""
    gt = scene.ground_truth
    truth = truth_at(np.asarray(t_live_s) + scene.t_s[0], gt.t_s, gt.distance_m)
    err = np.abs(np.asarray(d_m) - truth)
    return 1e3 * float(np.median(err[np.isfinite(err)]))


def test_live_on_a_capture_log_is_the_offline_track_of_its_captures(tmp_path, scene, frames):
    log, _ = _log(tmp_path, scene, frames)
    csv = tmp_path / "live.csv"
    with uwbphase.live.open(f"file:{log}", sinks=[CsvSink(csv)]) as live:
        got = list(live)
    rec, _ = capture_log_to_recording(read_capture_log(log))
    offline = track(rec, PipelineConfig(), seed=0)
    assert len(got) == len(offline) == scene.n_captures
    assert {e.device_id for e in got} == {0}
    np.testing.assert_array_equal([e.distance_m for e in got], offline.distance_m)
    np.testing.assert_array_equal([e.state for e in got], offline.state)
    cols = read_track_csv(csv)
    assert tuple(cols) == (*TRACK_COLUMNS, "device_id")
    np.testing.assert_array_equal(cols["distance_m"], offline.distance_m)
    np.testing.assert_array_equal(cols["state"], offline.state)
    assert live.stats.dropped_backpressure == 0 and live.stats.corrupt == 0


def _radar_config(scene):
    """The default pipeline with the scene's antenna positions (what ``live`` needs)."""
    return PipelineConfig(
        radar=RadarConfig(
            tx_position_m=tuple(scene.tx_position_m), rx_position_m=tuple(scene.rx_position_m)
        )
    )


def test_one_percent_faults_over_a_pty_are_counted_and_cost_no_accuracy(scene, frames):
    payloads, report = inject_faults(frames, 0.01, seed=12)
    assert report.corrupted
    target = PtyTarget(wait_s=10.0, settle_s=0.2)
    cfg = _radar_config(scene)
    t, errors = _emulate_in_thread(payloads, target)
    got = []
    with uwbphase.live.open(f"serial:{target.path}", cfg, queue_size=100_000) as live:
        deadline = time.monotonic() + 15.0
        while t.is_alive() and time.monotonic() < deadline:
            got += live.poll(0.05)
        t.join(5)
        time.sleep(0.3)
        got += live.poll(0.2)
    assert not errors
    counters = live.stats.source
    assert sum(counters[k] for k in CORRUPT_KINDS) == len(report.corrupted)
    assert live.stats.corrupt == len(report.corrupted)
    lost = len(report.corrupted)
    assert len(got) == scene.n_captures - lost
    offline = track(scene, PipelineConfig(), seed=0)
    live_mm = _medae_mm(scene, [e.t_s for e in got], [e.distance_m for e in got])
    off_mm = _medae_mm(scene, scene.t_s - scene.t_s[0], offline.distance_m)
    assert live_mm < off_mm + 3.0, (live_mm, off_mm)


def test_an_unplugged_device_loses_the_track_then_tracks_again(tmp_path, scene, frames):
    """The device is away from 1.5 s to 3.5 s of its time (its captures then are lost): the
    serial source reopens the port, the state goes lost (no estimate while the core
    re-acquires: docs/robustness.md, Recovery), then tracking again."""
    sc = uwbphase.simulate("traj1-approach", 0, duration_s=6.0)
    payloads, report = inject_faults(scene_frames(sc), 0.0)
    payloads = [(f, p) for f, p in payloads if not 1.5 <= f.t_s < 3.5]
    link = tmp_path / "ttyUWB"
    target = PtyTarget(link=link, wait_s=10.0, settle_s=0.2)
    cfg = _radar_config(sc)
    t, errors = _emulate_in_thread(payloads, target, disconnect_at_s=1.5, report=report)
    csv, log = tmp_path / "live.csv", tmp_path / "live.uwbcap"
    states = []
    with uwbphase.live.open(
        f"serial:{link}",
        cfg,
        sinks=[CsvSink(csv)],
        queue_size=100_000,
        reconnect_timeout_s=5.0,
        record=log,
    ) as live:
        deadline = time.monotonic() + 15.0
        while t.is_alive() and time.monotonic() < deadline:
            states += [e.state for e in live.poll(0.05)]
        t.join(5)
        time.sleep(0.3)
        states += [e.state for e in live.poll(0.2)]
    assert not errors and report.disconnects == 1
    assert live.stats.source["reconnects"] == 1
    runs = [s for k, s in enumerate(states) if k == 0 or s != states[k - 1]]
    lost_at = runs.index(TrackState.LOST)
    assert TrackState.TRACKING in runs[:lost_at]
    assert runs[-1] == TrackState.TRACKING
    cols = read_track_csv(csv)
    assert cols["t_s"].size == len(states)
    lost = cols["state"] == TrackState.LOST
    assert np.isnan(cols["distance_m"][lost]).all()
    # the track is lost right at the gap, and re-acquired within a second after it
    first_lost = cols["t_s"][np.argmax(lost)]
    assert 1.4 <= first_lost <= 3.6, first_lost
    last_lost = cols["t_s"][np.flatnonzero(lost)[-1]]
    assert last_lost < 4.5, last_lost
    # the capture log holds every capture tracked, and the reconnect's host-time mark
    logged = read_capture_log(log)
    assert logged.n_captures == len(states)
    assert logged.counters["log_headers"] >= 2


def _live_process(tmp_path, scene, frames, *extra):
    payloads, _ = inject_faults(frames, 0.0)
    target = TcpTarget("127.0.0.1", 0, wait_s=10.0)
    t, errors = _emulate_in_thread(payloads, target, realtime=True)
    cfg = tmp_path / "radar.toml"
    tx = ", ".join(map(repr, scene.tx_position_m.tolist()))
    rx = ", ".join(map(repr, scene.rx_position_m.tolist()))
    cfg.write_text(f"[radar]\ntx_position_m = [{tx}]\nrx_position_m = [{rx}]\n")
    csv, log = tmp_path / "live.csv", tmp_path / "live.uwbcap"
    cmd = [sys.executable, "-m", "uwbphase", "live", f"tcp://127.0.0.1:{target.port}"]
    cmd += ["-o", str(csv), "--record", str(log), "--config", str(cfg), *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and proc.poll() is None:
        if csv.exists() and csv.read_text().count("\n") > 61:  # header + 60 rows
            break
        time.sleep(0.05)
    return proc, csv, log, _Emulator(t, target)


class _Emulator:
    """The emulator thread and its target: ``stop`` closes the listening socket, so that the
    thread does not wait for a client that will not come back."""

    def __init__(self, thread, target):
        self.thread, self.target = thread, target

    def join(self, timeout_s):
        import contextlib
        import socket

        with contextlib.suppress(OSError):  # (wakes a thread blocked in accept, on Linux)
            self.target._server.shutdown(socket.SHUT_RDWR)
        self.target._server.close()
        self.thread.join(timeout_s)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_signal_leaves_a_valid_csv_and_capture_log(tmp_path, scene, frames, sig):
    proc, csv, log, t = _live_process(tmp_path, scene, frames)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=10)
    if sig == signal.SIGTERM:
        assert proc.returncode == 0, err
        assert "live: " in err and "captures" in err
    else:
        assert proc.returncode == -signal.SIGKILL
    cols = read_track_csv(csv)
    assert cols["t_s"].size > 60 and np.isfinite(cols["t_s"]).all()
    conv = tmp_path / "conv.h5"
    assert main(["convert", "capture", str(log), "-o", str(conv)]) == 0
    assert uwbphase.io.read_recording(conv).n_captures >= cols["t_s"].size
    t.join(10)


def test_duration_stops_cleanly_with_a_summary(tmp_path, scene, frames):
    proc, csv, log, t = _live_process(tmp_path, scene, frames, "--duration", "1.0")
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "dropped 0 (backpressure)" in err
    assert read_track_csv(csv)["t_s"].size > 0
    t.join(10)


def test_a_failing_udp_sink_does_not_stop_the_csv(tmp_path, scene, frames):
    import socket

    log, _ = _log(tmp_path, scene, frames)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nobody listens there: the datagrams are refused
    warnings: list[str] = []
    csv = tmp_path / "t.csv"
    sinks = [UdpSink("127.0.0.1", port), CsvSink(csv)]
    with uwbphase.live.open(f"file:{log}", sinks=sinks, warn=warnings.append) as live:
        n = sum(1 for _ in live)
    assert n == scene.n_captures
    assert read_track_csv(csv)["t_s"].size == n
    assert len(warnings) == 1 and "refused" in warnings[0].lower()


def test_a_failing_csv_sink_is_reported_once(tmp_path, scene, frames):
    log, _ = _log(tmp_path, scene, frames)
    warnings: list[str] = []
    bad = CsvSink(tmp_path / "t.csv")
    os.close(bad._fd)  # as if the disk went away: every write fails
    bad._fd = os.open(os.devnull, os.O_RDONLY)
    got = []
    with uwbphase.live.open(f"file:{log}", sinks=[bad], warn=warnings.append) as live:
        got = list(live)
    assert len(got) == scene.n_captures and len(warnings) == 1


def test_the_callback_form_stops_when_told(tmp_path, scene, frames):
    log, _ = _log(tmp_path, scene, frames)
    seen = []

    def on_estimate(est):
        seen.append(est)
        return not (est.state == TrackState.TRACKING and len(seen) > 200)

    stats = uwbphase.live.run(f"file:{log}", on_estimate)
    assert 200 < len(seen) < scene.n_captures
    assert stats.estimates >= len(seen)  # (the queued rest still goes to the other sinks)
    assert math.isfinite(seen[-1].distance_m)


def test_backpressure_drops_the_oldest_and_counts_it(tmp_path, scene, frames):
    log, _ = _log(tmp_path, scene, frames)

    def slow(est):
        time.sleep(0.002)

    stats = uwbphase.live.run(f"file:{log}", slow, queue_size=8, lossless=False)
    assert stats.dropped_backpressure > 0
    assert stats.estimates + stats.dropped_backpressure == scene.n_captures


def test_no_geometry_is_a_one_line_error(capsys):
    target = TcpTarget("127.0.0.1", 0, wait_s=1.0)
    try:
        assert main(["live", f"tcp://127.0.0.1:{target.port}", "--duration", "1"]) == 2
    finally:
        target.close()
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: tcp://127.0.0.1:{target.port}: no radar geometry")
    assert "\n" not in err


def test_a_bad_source_is_a_one_line_error(tmp_path, capsys):
    assert main(["live", f"file:{tmp_path / 'none.uwbcap'}"]) == 2
    assert (
        capsys.readouterr().err.strip() == f"error: file:{tmp_path / 'none.uwbcap'}: no such file"
    )
    assert main(["live", "carrier-pigeon:1"]) == 2
    assert "malformed source" in capsys.readouterr().err


def test_radar_positions_in_the_config():
    cfg = config_from_dict(
        {"radar": {"tx_position_m": [0.186, 0, 0.181], "rx_position_m": [0, 0, 0]}}
    )
    assert cfg.radar.tx_position_m == (0.186, 0.0, 0.181)
    import tomllib

    assert config_from_dict(tomllib.loads(cfg.to_toml())) == cfg
    for bad in ([1, 2], [0, 0, math.inf], [0, 0, 1e3], "x"):
        with pytest.raises(ConfigError, match="radar.tx_position_m"):
            config_from_dict({"radar": {"tx_position_m": bad}})


def test_one_tracker_per_device_on_a_shared_link(tmp_path, scene, frames):
    """Two radars on one link (device ids 0 and 7, different scenes): each device's estimates
    are those of its own stream alone."""
    other = scene_frames(uwbphase.simulate("traj2-recede", 0, duration_s=4.0), device_id=7)

    def live_of(name, stream):
        payloads, _ = inject_faults(sorted(stream, key=lambda f: f.t_s), 0.0)
        target = FileTarget(tmp_path / name, "test", scene)
        run_emulator(payloads, target)
        target.close()
        with uwbphase.live.open(f"file:{tmp_path / name}") as live:
            return list(live), live

    got, live = live_of("two.uwbcap", frames + other)
    assert set(live.rangers) == {0, 7}
    for device, stream in ((0, frames), (7, other)):
        alone, _ = live_of(f"{device}.uwbcap", stream)
        mine = [e.distance_m for e in got if e.device_id == device]
        assert len(mine) == len(alone) > 400
        np.testing.assert_array_equal(mine, [e.distance_m for e in alone])


def test_mcap_holds_a_range_and_an_estimate_per_capture(tmp_path, scene, frames):
    pytest.importorskip("mcap_ros2", reason="the [ros] extra (mcap, mcap-ros2-support)")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    log, _ = _log(tmp_path, scene, frames)
    bag = tmp_path / "live.mcap"
    assert main(["live", f"file:{log}", "--mcap", str(bag)]) == 0
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msgs = [(s.name, c.topic, m) for s, c, _, m in reader.iter_decoded_messages()]
    ranges = [m for name, _, m in msgs if name == "sensor_msgs/msg/Range"]
    ests = [m for _, topic, m in msgs if topic == "/uwbphase/device0/estimate"]
    assert len(ranges) == len(ests) == scene.n_captures
    assert {e.state for e in ests} >= {TrackState.ACQUIRING, TrackState.TRACKING}
    last = ests[-1]
    assert math.isfinite(last.distance_m) and last.channel in (5, 9)
    assert abs(ranges[-1].range - last.distance_m) < 1e-6


def test_a_sigkilled_live_leaves_an_mcap_whose_messages_read(tmp_path, scene, frames):
    """SIGKILL: no summary is written, yet every estimate written before the kill reads back
    (the file has no chunks: each message is its own record; a poll's records are written
    together, so the bag lags the CSV by at most one gathering, ``LIVE_GATHER_S``)."""
    pytest.importorskip("mcap_ros2", reason="the [ros] extra (mcap, mcap-ros2-support)")
    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / "killed.mcap"
    proc, csv, _, t = _live_process(tmp_path, scene, frames, "--mcap", str(bag))
    assert proc.poll() is None, proc.communicate()
    proc.kill()
    proc.communicate(timeout=10)
    track = read_track_csv(csv)
    rows = track["t_s"].size
    # (no footer, so no summary to seek to: the records are read in file order, as a stream,
    # to the end of the file, where the reader says it ended early; in log-time order it
    # would sort them first, and so yield nothing before that end)
    msgs = []
    with open(bag, "rb") as f, pytest.raises(EndOfFile):
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        for _, c, _, m in reader.iter_decoded_messages(log_time_order=False):
            msgs.append((c.topic, m))
    ests = [m for topic, m in msgs if topic == "/uwbphase/device0/estimate"]
    ranges = [m for topic, m in msgs if topic == "/uwbphase/device0/range"]
    # (the CSV rows leave the core as each capture is tracked; the bag gets a poll's
    # estimates together: it lags by at most one gathering's worth, and one more estimate if
    # the kill fell between the rows and the bag's messages)
    rate_hz = (rows - 1) / (track["t_s"][-1] - track["t_s"][0])
    lag = math.ceil(LIVE_GATHER_S * rate_hz) + 1
    assert rows - lag <= len(ests) <= rows and len(ranges) == len(ests) > 60 - lag
    assert {e.state for e in ests} >= {TrackState.ACQUIRING}
    assert all(e.channel in (5, 9) for e in ests)
    t.join(10)


def test_the_hand_off_drops_the_oldest_batches_or_waits():
    from uwbphase.live.handoff import BatchQueue

    q = BatchQueue(4)
    assert q.put_many([1, 2]) == 0 and q.put_many([3, 4]) == 0 and len(q) == 4
    assert q.put_many([5]) == 2  # the oldest batch goes, never the new one
    assert q.take_all(0.0) == [3, 4, 5] and len(q) == 0
    assert q.put_many(range(10)) == 6 and q.take_all(1.0) == [6, 7, 8, 9]
    q.wake()
    t0 = time.monotonic()
    assert q.take_all(5.0) == [] and time.monotonic() - t0 < 1.0
    # lossless: the producer waits until the consumer took something
    q.put_many([0, 1, 2, 3], lossless=True)
    taken: list[int] = []
    threading.Timer(0.2, lambda: taken.extend(q.take_all(0.0))).start()
    assert q.put_many([4], lossless=True) == 0
    assert taken == [0, 1, 2, 3] and q.take_all(0.0) == [4]


def test_the_sinks_templates_write_what_json_and_the_track_csv_write(tmp_path):
    """The JSON and CSV row templates against json.dumps of the estimate's dict and the track
    CSV's cells, on values with NaN, infinities, signed zeros and huge and tiny magnitudes."""
    import json
    import random

    from uwbphase.live.loop import LiveEstimate
    from uwbphase.live.sinks import LIVE_TRACK_COLUMNS, estimate_dict, estimate_json

    rng = random.Random(7)
    specials = [math.nan, math.inf, -math.inf, -0.0, 1e-300, 1e16, 0.1]

    def f() -> float:
        return rng.choice([rng.uniform(-1e3, 1e3), *specials])

    ests = []
    for _ in range(400):
        fields = [f() for _ in LiveEstimate._fields]
        fields[1], fields[4], fields[10] = (
            rng.choice([5, 9]),
            rng.random() < 0.5,
            rng.random() < 0.5,
        )
        fields[15], fields[16], fields[17], fields[18] = False, rng.randrange(4), "ABCD", 3
        ests.append(LiveEstimate(*fields))
    for est in ests:
        assert estimate_json(est) == json.dumps(estimate_dict(est), separators=(",", ":"))
    sink = CsvSink(tmp_path / "t.csv")
    for est in ests:
        sink.write(est)
    sink.close()
    back = read_track_csv(tmp_path / "t.csv")
    for name in LIVE_TRACK_COLUMNS:
        want = np.array([float(getattr(e, name)) for e in ests])
        np.testing.assert_array_equal(back[name], want)  # (bit for bit, NaN where NaN)


def test_emulate_writes_when_it_sent_each_frame(tmp_path):
    sent = tmp_path / "sent.csv"
    log = tmp_path / "x.uwbcap"
    args = ["emulate", "traj1-approach", "--to", str(log), "--duration", "1"]
    assert main([*args, "--timestamps", str(sent)]) == 0
    rows = np.genfromtxt(sent, delimiter=",", names=True)
    n_captures = read_capture_log(log).n_captures
    assert (rows["kind"] == 1).sum() == n_captures > 100
    assert np.all(np.diff(rows["seq"]) == 1) and np.all(np.diff(rows["sent_unix_s"]) >= 0)
    assert abs(rows["sent_unix_s"][-1] - time.time()) < 60


def _pty_run(scene, frames, *, until_s=15.0, lag_s=0.0, **options):
    """The scene's frames over a pty into ``uwbphase.live.open`` (``lag_s``: the consumer
    sleeps that long after each poll); returns (estimates, session)."""
    payloads, _ = inject_faults(frames, 0.0)
    target = PtyTarget(wait_s=10.0, settle_s=0.2)
    cfg = _radar_config(scene)
    t, errors = _emulate_in_thread(payloads, target)
    got = []
    with uwbphase.live.open(f"serial:{target.path}", cfg, **options) as live:
        deadline = time.monotonic() + until_s
        while t.is_alive() and time.monotonic() < deadline:
            got += live.poll(0.05)
            time.sleep(lag_s)
        t.join(5)
        time.sleep(0.3)
        got += live.poll(0.2)
    assert not errors
    return got, live


def _datagrams(sock):
    out = []
    sock.settimeout(0.5)
    with contextlib.suppress(TimeoutError):
        while True:
            out.append(sock.recv(65536))
    return out


@pytest.mark.skipif(os.name != "posix", reason="the compiled reader reads a POSIX descriptor")
def test_the_compiled_reader_gives_what_the_python_reader_gives(tmp_path, scene, frames):
    """A serial link is read, decoded and tracked in Rust (live/compiled.py), its CSV and UDP
    sinks written there: the same estimates, field for field, as the Python source thread's,
    the same CSV bytes, and each datagram the text of the Python sink's JSON."""
    import socket

    runs = {}
    for compiled in (True, False):
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        listener.bind(("127.0.0.1", 0))
        csv = tmp_path / f"compiled-{compiled}.csv"
        sinks = [CsvSink(csv), UdpSink(*listener.getsockname())]
        got, live = _pty_run(scene, frames, queue_size=100_000, compiled=compiled, sinks=sinks)
        assert live.compiled == compiled
        runs[compiled] = (got, live, csv.read_bytes(), _datagrams(listener))
        listener.close()
    (fast, live, fast_csv, fast_udp), (slow, _, slow_csv, slow_udp) = runs[True], runs[False]
    assert live.devices == [0] and live.sinks.native == {0, 1}
    assert len(fast) == len(slow) == scene.n_captures
    values = [[np.array(e.estimate[:-1], float) for e in run] for run in (fast, slow)]
    np.testing.assert_array_equal(*values)  # (NaN where the other has NaN)
    assert {(e.stages, e.device_id) for e in fast} == {(slow[0].stages, 0)}
    assert all(0 < e.arrival_s <= time.time() for e in fast)
    assert fast_csv == slow_csv
    assert fast_udp == [estimate_json(e).encode() for e in fast]
    assert len(slow_udp) == len(fast_udp)
    assert live.stats.source["captures"] == scene.n_captures
    assert live.stats.latency_ms(50) > 0


@pytest.mark.skipif(os.name != "posix", reason="the compiled reader reads a POSIX descriptor")
def test_a_failing_compiled_sink_is_reported_once_and_the_others_go_on(tmp_path, scene, frames):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nobody listens there: the datagrams are refused
    bad = CsvSink(tmp_path / "bad.csv")
    os.close(bad._fd)  # as if the disk went away: every write fails
    bad._fd = os.open(os.devnull, os.O_RDONLY)
    good, warnings = tmp_path / "good.csv", []
    sinks = [UdpSink("127.0.0.1", port), bad, CsvSink(good)]
    got, live = _pty_run(scene, frames, queue_size=100_000, sinks=sinks, warn=warnings.append)
    assert live.compiled and live.sinks.native == {0, 1, 2}
    assert len(got) == scene.n_captures
    assert read_track_csv(good)["t_s"].size == len(got)
    assert len(warnings) == 2, warnings
    udp = [w for w in warnings if w.startswith(f"udp 127.0.0.1:{port}")]
    assert len(udp) == 1 and "refused" in udp[0].lower() and "will keep trying" in udp[0]
    csv = [w for w in warnings if "bad.csv" in w]
    assert len(csv) == 1 and "no more output" in csv[0]


@pytest.mark.skipif(os.name != "posix", reason="the compiled reader reads a POSIX descriptor")
def test_a_lagging_consumer_drops_captures_but_the_log_keeps_every_frame(tmp_path, scene, frames):
    """The compiled reader's queue is bounded: a consumer that lags loses its oldest captures
    (counted), never silently, and the capture log still gets every frame."""
    log = tmp_path / "lag.uwbcap"
    got, live = _pty_run(scene, frames, queue_size=8, lag_s=0.05, record=log)
    assert live.compiled
    dropped = live.stats.dropped_backpressure
    assert dropped > 0
    assert len(got) + dropped == scene.n_captures
    rec, _ = capture_log_to_recording(read_capture_log(log))
    assert rec.n_captures == scene.n_captures


@pytest.mark.skipif(os.name != "posix", reason="the compiled reader reads a POSIX descriptor")
def test_a_compiled_session_closes_from_another_thread(scene, frames):
    """An application iterating in a worker thread, stopped by ``close`` from its main
    thread: the iteration ends, nothing raises."""
    payloads, _ = inject_faults(frames, 0.0)
    target = PtyTarget(wait_s=10.0, settle_s=0.2)
    cfg = _radar_config(scene)
    t, errors = _emulate_in_thread(payloads, target)
    live = uwbphase.live.open(f"serial:{target.path}", cfg, queue_size=100_000)
    got, failures = [], []

    def consume():
        try:
            got.extend(live)
        except BaseException as exc:  # (reported below)
            failures.append(exc)

    worker = threading.Thread(target=consume, daemon=True)
    worker.start()
    deadline = time.monotonic() + 15.0
    while len(got) < scene.n_captures and time.monotonic() < deadline:
        time.sleep(0.05)
    live.close()  # (the link is gone by now: the source would wait for the device forever)
    worker.join(5.0)
    t.join(5.0)
    assert live.compiled and not worker.is_alive() and not failures and not errors
    assert len(got) == scene.n_captures
