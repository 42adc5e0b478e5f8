"""Latency and CPU of ``uwbphase live``: ``uwbphase emulate`` over a pty (or, ``--link tcp``, TCP
loopback) into ``uwbphase live``, each its own process, as a robot would run them.

    .venv/bin/python benches/live_latency.py [--duration S] [--particles N] [--mcap] [--link tcp]

The scene: the plate of scene ``static`` (3.38 m), held for ``--duration`` + 5 s (default 65 s:
the first 5 s are not measured, so that the window is ``--duration`` seconds of steady state).
The simulated radar interleaves channels 5 and 9, 125 captures/s in all, and the emulator sends
each capture at its recorded time. ``uwbphase live serial:PTY`` tracks with 1000 particles and
writes a track CSV (``-o``) and a UDP datagram per estimate (``--udp``, the last sink) to a
socket of this process.

Latency: from the host time the emulator began writing a frame's bytes to the pty
(``emulate --timestamps``, ``time.time()``) to the kernel's receive time of that capture's
datagram on the loopback socket (``SO_TIMESTAMPNS``, the same CLOCK_REALTIME), which is taken
inside the sink's ``send``: the estimate has then left the CSV and the UDP sinks. Captures are
matched by device time. It includes the pty, the source thread's read and decoding, the
hand-off, the tracker, both sinks, and every wake-up in between; nothing of this process's own
scheduling (the kernel stamps the datagram). It is also split in two at the ``arrival_s`` of
the datagram (``live``'s host time of the read that completed the frame): the emulator's write
to that read (the pty and its kernel worker, the reader's wake-up), and that read to the
datagram out of the last sink.

CPU: the live process's utime + stime (``/proc/PID/stat``, every thread) over the measured
window, divided by its wall time; the emulator's likewise (it is not part of ``live``'s budget).
A program, not a test: it prints what it measures.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from uwbphase.io import write_recording
from uwbphase.simulator import SCENES, simulate
from uwbphase.simulator.scenes import SceneSpec
from uwbphase.simulator.trajectories import Hold, Trajectory

#: Linux's SO_TIMESTAMPNS (Python does not export it everywhere): receive time as a timespec.
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_TICKS_PER_S = os.sysconf("SC_CLK_TCK")
WARMUP_S = 5.0


def cpu_s(pid: int) -> np.ndarray:
    """utime and stime (user, kernel) of every thread of ``pid``, seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return np.array([int(fields[11]), int(fields[12])]) / _TICKS_PER_S


def long_static_scene(duration_s: float):
    """Scene ``static`` (the plate still at 3.38 m) held for ``duration_s``."""
    base = SCENES["static"]
    traj = Trajectory(3.38, (Hold(duration_s),), 1.5)
    spec = SceneSpec("static-long", base.description, duration_s, base.default_seed, traj)
    return simulate(spec, 0)


def write_config(path: Path, rec, particles: int) -> None:
    tx = ", ".join(map(repr, rec.tx_position_m.tolist()))
    rx = ", ".join(map(repr, rec.rx_position_m.tolist()))
    path.write_text(
        f"[radar]\ntx_position_m = [{tx}]\nrx_position_m = [{rx}]\n"
        f"[filter]\nn_particles = {particles}\n"
    )


def receive(listener, live, emu, start_s, on_start):
    """Every datagram until the stream stops: (device t_s, kernel receive time), and the CPU
    samples (monotonic time, live CPU, emulator CPU) taken once a second from ``start_s``
    (monotonic); ``on_start()`` is called at the first."""
    got: list[tuple[float, float, float]] = []
    nan = float("nan")
    samples: list[tuple[float, np.ndarray, np.ndarray]] = []
    next_sample = start_s
    listener.settimeout(0.5)
    while True:
        try:
            data, anc, _, _ = listener.recvmsg(65536, socket.CMSG_SPACE(16))
        except TimeoutError:
            if emu.poll() is not None or live.poll() is not None:
                return got, samples
            continue
        stamp = time.time()
        for level, kind, raw in anc:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                sec, nsec = struct.unpack("qq", raw[:16])
                stamp = sec + 1e-9 * nsec
        msg = json.loads(data)
        got.append((msg["t_s"], stamp, msg["arrival_s"] if msg["arrival_s"] is not None else nan))
        now = time.monotonic()
        if now >= next_sample and emu.poll() is None:
            if not samples:
                on_start()
            samples.append((now, cpu_s(live.pid), cpu_s(emu.pid)))
            next_sample = now + 1.0


def free_tcp() -> str:
    """HOST:PORT of a loopback port free at this moment (the emulator listens on it)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"127.0.0.1:{probe.getsockname()[1]}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="measured seconds (default 60)")
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--mcap", action="store_true", help="also write a ROS 2 bag (extra [ros])")
    ap.add_argument(
        "--chrt",
        type=int,
        metavar="PRIO",
        help="run emulate and live with real-time priority PRIO (chrt -f; needs the privilege)",
    )
    ap.add_argument(
        "--link",
        choices=("pty", "tcp"),
        default="pty",
        help="emulate -> live over a pty (a serial device's kernel path, default) or TCP loopback",
    )
    ap.add_argument("--py-spy", metavar="OUT", help="profile live with py-spy (raw stacks)")
    ap.add_argument("--perf", metavar="OUT", help="profile live with perf record (perf.data)")
    args = ap.parse_args()

    rec = long_static_scene(args.duration + WARMUP_S + 1.0)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        write_recording(tmp / "scene.h5", rec)
        write_config(tmp / "radar.toml", rec, args.particles)
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        listener.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        listener.bind(("127.0.0.1", 0))
        link, sent_csv = tmp / "ttyUWB", tmp / "sent.csv"
        uwb = [sys.executable, "-m", "uwbphase"]
        if args.chrt is not None:
            uwb = ["chrt", "-f", str(args.chrt), *uwb]
        to = ["pty", "--link", str(link)] if args.link == "pty" else [f"tcp://{free_tcp()}"]
        emu = subprocess.Popen(
            [*uwb, "emulate", str(tmp / "scene.h5"), "--to", *to]
            + ["--realtime", "--timestamps", str(sent_csv)],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        # its first line names what to connect to: "emulate: SCENE -> TARGET"
        source = emu.stdout.readline().strip().rsplit(" -> ", 1)[-1]
        if args.link == "pty":
            source = f"serial:{link}"
        live_cmd = [*uwb, "live", source, "--config", str(tmp / "radar.toml")]
        live_cmd += ["-o", str(tmp / "live.csv"), "--reconnect-timeout", "1"]
        live_cmd += ["--udp", f"127.0.0.1:{listener.getsockname()[1]}"]
        if args.mcap:
            live_cmd += ["--mcap", str(tmp / "live.mcap")]
        live = subprocess.Popen(live_cmd, stderr=subprocess.PIPE, text=True, env=env)
        profiler: list[subprocess.Popen] = []

        def start_profiler() -> None:
            # (started with the measured window: the start-up's imports are not profiled)
            cmd = None
            if args.py_spy:
                cmd = ["py-spy", "record", "--pid", str(live.pid), "--format", "raw"]
                cmd += ["--rate", "200", "--output", args.py_spy, "--nonblocking"]
            elif args.perf:
                cmd = [
                    "perf",
                    "record",
                    "-F",
                    "999",
                    "--call-graph",
                    "dwarf,16384",
                    "-p",
                    str(live.pid),
                    "-o",
                    args.perf,
                ]
            if cmd:
                out = subprocess.DEVNULL
                profiler.append(subprocess.Popen(cmd, stdout=out, stderr=out))

        try:
            got, samples = receive(listener, live, emu, time.monotonic() + WARMUP_S, start_profiler)
            emu.wait(timeout=30)
            live.send_signal(signal.SIGTERM)
            _, err = live.communicate(timeout=30)
        finally:
            for proc in profiler:
                proc.send_signal(signal.SIGINT)  # (a profiler writes its file on SIGINT)
                proc.wait(timeout=60)
            for proc in (emu, live):
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        sent = np.genfromtxt(sent_csv, delimiter=",", names=True)
        listener.close()
    summary = [line for line in err.splitlines() if line.startswith("live: ")]
    captures = sent[sent["kind"] == 1]
    sent_at = dict(
        zip(
            np.round(captures["t_s"] * 1e6).astype(np.int64).tolist(),
            captures["sent_unix_s"].tolist(),
            strict=True,
        )
    )
    matched = [
        (sent_at[round(t * 1e6)], arrival, stamp)
        for t, stamp, arrival in got
        if round(t * 1e6) in sent_at
    ]
    sent_s, arrival_s, out_s = (np.array(x) for x in zip(*matched, strict=True))
    lat_ms = 1e3 * (out_s - sent_s)
    # the two legs: the emulator's write to live's read of the frame's last byte (the pty, its
    # kernel worker and the reader's wake-up), then that read to the datagram out of live
    link_ms, inside_ms = 1e3 * (arrival_s - sent_s), 1e3 * (out_s - arrival_s)
    (w0, l0, e0), (w1, l1, e1) = samples[0], samples[-1]
    wall = w1 - w0
    (live_user, live_sys), emu_cpu = l1 - l0, float(np.sum(e1 - e0))
    print(
        f"emulate -> {args.link} -> live: {len(got)} estimates of {len(captures)} captures sent, "
        f"{args.particles} particles, sinks: CSV, UDP{', MCAP' if args.mcap else ''}"
        + (f", real-time priority {args.chrt}" if args.chrt is not None else "")
    )
    print(
        f"latency (emulator's write -> datagram out of live's last sink, {lat_ms.size} captures): "
        f"p50 {np.percentile(lat_ms, 50):.3f} ms, p99 {np.percentile(lat_ms, 99):.3f} ms, "
        f"p99.9 {np.percentile(lat_ms, 99.9):.3f} ms, max {lat_ms.max():.3f} ms"
    )
    for name, leg in (("write -> live's read", link_ms), ("live's read -> datagram", inside_ms)):
        leg = leg[np.isfinite(leg)]
        if leg.size:
            print(
                f"  {name}: p50 {np.percentile(leg, 50):.3f} ms, "
                f"p99 {np.percentile(leg, 99):.3f} ms, p99.9 {np.percentile(leg, 99.9):.3f} ms"
            )
    print(
        f"CPU over {wall:.1f} s: live {100 * (live_user + live_sys) / wall:.2f} % of one core "
        f"({live_user:.2f} s user + {live_sys:.2f} s kernel), "
        f"the emulator {100 * emu_cpu / wall:.2f} % ({emu_cpu:.2f} s)"
    )
    print(summary[0] if summary else f"(no summary from live: {err.strip()[-300:]})")
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
