"""Latency and CPU of ``uwbphase live``: the virtual device over a pty into the live loop.

    .venv/bin/python benches/live_latency.py [--duration S] [--scene NAME] [--particles N]

``uwbphase emulate SCENE --to pty --realtime`` runs in its own process (its CPU is not counted)
and sends the scene at its recorded pace (the simulated radar interleaves channels 5 and 9,
125 captures/s in all). This process runs the live loop on ``serial:`` that pty with a track
CSV and a UDP sink (to a loopback listener). Latency: from the host's read of a frame's last
byte (``Capture.arrival_s``) to its estimate having left every sink; CPU: this process's CPU
time (every thread) over the run's wall time. A program, not a test: it prints what it measures.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import time
from collections import deque
from pathlib import Path

import numpy as np

import uwbphase.live
from uwbphase.config import FilterConfig, PipelineConfig, RadarConfig
from uwbphase.live import CsvSink, UdpSink
from uwbphase.simulator import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of scene (default 20)")
    ap.add_argument("--scene", default="traj1-approach")
    ap.add_argument("--particles", type=int, default=1000)
    args = ap.parse_args()

    rec = simulate(args.scene, 0, duration_s=args.duration)
    cfg = PipelineConfig(
        filter=FilterConfig(n_particles=args.particles),
        radar=RadarConfig(
            tx_position_m=tuple(rec.tx_position_m), rx_position_m=tuple(rec.rx_position_m)
        ),
    )
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "ttyUWB"
        emu = subprocess.Popen(
            [sys.executable, "-m", "uwbphase", "emulate", args.scene, "--to", "pty"]
            + ["--link", str(link), "--realtime", "--duration", str(args.duration)],
            stdout=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 30
        while not link.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        listener.bind(("127.0.0.1", 0))
        sinks = [CsvSink(Path(tmp) / "live.csv"), UdpSink("127.0.0.1", listener.getsockname()[1])]
        latencies: list[float] = []
        wall0, cpu0, main0 = time.monotonic(), time.process_time(), time.thread_time()
        source = f"serial:{link}"
        with uwbphase.live.open(source, cfg, sinks=sinks, reconnect_timeout_s=1.0) as live:
            live.stats.latency_s = deque()  # every capture's, not the status line's window
            while emu.poll() is None or not live.ended:
                live.poll(0.1)
                if emu.poll() is not None and live.stats.queue_depth == 0:
                    break
            latencies = list(live.stats.latency_s)
        wall, cpu = time.monotonic() - wall0, time.process_time() - cpu0
        tracker_cpu = time.thread_time() - main0
        listener.close()
    lat_ms = 1e3 * np.asarray(latencies)
    n = live.stats.estimates
    print(
        f"live over a pty: {n} captures in {wall:.1f} s ({n / wall:.0f}/s; "
        f"{dict(live.stats.captures)} by channel), {args.particles} particles, "
        f"dropped {live.stats.dropped_backpressure}, corrupt {live.stats.corrupt}"
    )
    print(
        f"latency (last byte read -> estimate out of the CSV and UDP sinks): "
        f"p50 {np.percentile(lat_ms, 50):.3f} ms, p99 {np.percentile(lat_ms, 99):.3f} ms, "
        f"max {lat_ms.max():.3f} ms ({lat_ms.size} captures)"
    )
    print(
        f"CPU: {100 * cpu / wall:.1f} % of one core ({cpu:.2f} s over {wall:.1f} s), of which "
        f"the tracking thread (tracker and sinks) {100 * tracker_cpu / wall:.1f} %, the source "
        f"thread (serial reads, decoding) and the rest {100 * (cpu - tracker_cpu) / wall:.1f} %"
    )


if __name__ == "__main__":
    main()
