"""Cost of the live view: the CIR datagram on the tracker's side, the drawing on the viewer's.

    .venv/bin/python benches/live_view.py [--scene NAME] [--duration S]

Tracker side (what ``--udp-cir`` adds per capture): ``CirUdpSink.write`` beside the JSON
``UdpSink.write`` of the same captures, both to a loopback listener, for the emulator's
50-sample CIRs and for a DW3000's full 1016-sample accumulator; and the datagram sizes.
Viewer side: one frame of a 10 s window (the scene's estimates and CIR datagrams ingested),
drawn in full and blitted (``Blitter``), on the Agg canvas. A program, not a test: it prints
what it measures (median and range over repeats; say the load, ``uptime``, with the numbers).
"""

from __future__ import annotations

import argparse
import json
import socket
import time

import numpy as np

from uwbphase.constants import DW_CIR_SAMPLE_PERIOD_S
from uwbphase.live.cir_datagram import CirUdpSink
from uwbphase.live.sinks import UdpSink
from uwbphase.pipeline import Ranger
from uwbphase.simulator import simulate


class _Capture:
    def __init__(self, cir, channel, t_s, fp_index):
        self.cir, self.channel, self.t_s, self.fp_index = cir, channel, t_s, fp_index
        self.device_id = 0


class _LiveEstimate:
    """What the sinks read of a LiveEstimate: the Estimate's fields and device_id, arrival_s."""

    def __init__(self, est):
        self.__dict__.update(est._asdict(), device_id=0, arrival_s=float("nan"))


def _per_call_us(fn, items, between, repeats=7) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for item in items:
            fn(item)
        out.append((time.perf_counter() - t0) / len(items) * 1e6)
        between()
    return sorted(out)


def _tracker_side(rec, ests) -> list[tuple[bytes, ...]]:
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.setblocking(False)
    port = listener.getsockname()[1]
    cir_sink = CirUdpSink("127.0.0.1", port, rec.tx_position_m, rec.rx_position_m,
                          DW_CIR_SAMPLE_PERIOD_S)  # fmt: skip
    json_sink = UdpSink("127.0.0.1", port)
    caps = [
        _Capture(rec.cir[k].astype(np.complex64), e.channel, e.t_s, float(rec.fp_index[k]))
        for k, e in enumerate(ests)
    ]
    full = [_Capture(np.concatenate([c.cir, np.zeros(1016 - c.cir.size, np.complex64)]),
                     c.channel, c.t_s, c.fp_index) for c in caps]  # fmt: skip
    live = [_LiveEstimate(e) for e in ests]
    received: list[bytes] = []

    def drain():
        while True:
            try:
                received.append(listener.recv(65536))
            except BlockingIOError:
                return

    n = min(100, len(caps))  # (a burst the listener's buffer holds: none lost)
    for name, captures in (("50-sample CIR", caps), ("1016-sample CIR", full)):
        drain()
        received.clear()
        pairs = list(zip(captures[:n], ests[:n], strict=True))
        ts = _per_call_us(cir_sink.write, pairs, drain)
        sizes = {len(d) for d in received if d[:4] == b"UWCR"}
        print(f"CIR datagram, {name}: {ts[3]:.1f} us/capture (range {ts[0]:.1f}-{ts[-1]:.1f}), "
              f"{min(sizes)}-{max(sizes)} bytes")  # fmt: skip
    ts = _per_call_us(json_sink.write, live[:n], drain)
    print(f"JSON estimate datagram (UdpSink, the default): {ts[3]:.1f} us/estimate "
          f"(range {ts[0]:.1f}-{ts[-1]:.1f})")  # fmt: skip
    drain()
    received.clear()
    for c, e, le in zip(caps, ests, live, strict=True):
        json_sink.write(le)
        cir_sink.write((c, e))
        drain()
    print(f"(CIR datagrams the kernel had no room for: {cir_sink.dropped})")
    listener.close()
    return received


def _viewer_side(datagrams, window_s: float) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from uwbphase.live.view import Blitter, LiveView, ViewData

    data = ViewData(window_s)
    t0 = time.perf_counter()
    for d in datagrams:
        data.ingest(d)
    ingest_us = (time.perf_counter() - t0) / len(datagrams) * 1e6
    print(f"view: ingest {ingest_us:.1f} us/datagram ({len(datagrams)} datagrams)")
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    view = LiveView(fig)
    blitter = Blitter(fig, view.animated)
    blitter.frame(view.update(data))
    for name, full in (("full redraw", True), ("blitted frame", False)):
        ts = []
        for _ in range(9):
            t0 = time.perf_counter()
            view.update(data)
            blitter.frame(full)
            ts.append((time.perf_counter() - t0) * 1e3)
        ts.sort()
        print(f"view: {name} {ts[4]:.0f} ms (range {ts[0]:.0f}-{ts[-1]:.0f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="traj4-shuttle")
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    rec = simulate(args.scene, 0, duration_s=args.duration)
    ranger = Ranger.for_recording(rec)
    ests = [
        ranger.process(rec.cir[k], float(rec.fp_index[k]), int(rec.channel[k]), float(rec.t_s[k]))
        for k in range(rec.n_captures)
    ]
    print(f"{args.scene}, {rec.n_captures} captures over {rec.duration_s:.1f} s")
    received = _tracker_side(rec, ests)
    assert all(d[:1] == b"{" or d[:4] == b"UWCR" for d in received)
    json.loads(next(d for d in received if d[:1] == b"{"))
    _viewer_side(received, args.duration)


if __name__ == "__main__":
    main()
