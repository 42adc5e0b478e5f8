"""What a pseudo-terminal adds to a frame's trip, against a pipe: the first leg of
``benches/live_latency.py`` (the emulator's write to ``live``'s read) without ``live``.

    .venv/bin/python benches/pty_latency.py [--duration S] [--rate HZ] [--bytes N] [--chrt PRIO]

A writer process writes an N-byte frame (its host time inside) ``--rate`` times a second to a
pty's master (raw mode) or a pipe; a reader process waits in ``poll`` on the slave (the pipe's
read end), reads, and takes ``time.time()`` when the read returns. Both processes do the same
on both links, so the difference between the two is the pty's own: on Linux a pty's bytes
reach the slave through a kernel worker thread (``flush_to_ldisc``), a pipe's directly in the
writer's ``write``. Prints the one-way latency (p50 / p99 / p99.9) of each link and the load.
A program, not a test.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import select
import struct
import time
import tty

import numpy as np


def _reader(fd: int, n_frames: int, size: int, out) -> None:
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    buf, lat = b"", []
    while len(lat) < n_frames:
        if not poller.poll(2000):
            break
        buf += os.read(fd, 65536)
        now = time.time()
        while len(buf) >= size:
            (sent,) = struct.unpack_from("d", buf)
            lat.append(now - sent)
            buf = buf[size:]
    out.send(lat)


def _writer(fd: int, n_frames: int, size: int, rate_hz: float) -> None:
    pad = b"\x55" * (size - 8)
    start = time.monotonic()
    for k in range(n_frames):
        delay = start + k / rate_hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        os.write(fd, struct.pack("d", time.time()) + pad)


def one_way_ms(link: str, n_frames: int, size: int, rate_hz: float, prio: int | None):
    if link == "pty":
        write_fd, read_fd = os.openpty()
        tty.setraw(read_fd)
    else:
        read_fd, write_fd = os.pipe()
    ctx = mp.get_context("fork")
    here, there = ctx.Pipe()

    def reader() -> None:
        if prio is not None:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        _reader(read_fd, n_frames, size, there)

    proc = ctx.Process(target=reader)
    proc.start()
    time.sleep(0.2)
    if prio is not None:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    try:
        _writer(write_fd, n_frames, size, rate_hz)
        lat = here.recv()
    finally:
        if prio is not None:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        proc.join(5)
        os.close(write_fd)
        os.close(read_fd)
    return 1e3 * np.array(lat)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per link")
    ap.add_argument("--rate", type=float, default=125.0, help="frames per second")
    ap.add_argument("--bytes", type=int, default=420, help="frame size (a 50-sample int24 CIR)")
    ap.add_argument("--chrt", type=int, metavar="PRIO", help="both processes SCHED_FIFO PRIO")
    args = ap.parse_args()
    n = int(args.duration * args.rate)
    for link in ("pty", "pipe"):
        ms = one_way_ms(link, n, args.bytes, args.rate, args.chrt)
        print(
            f"{link:4s}: {ms.size} frames, one way p50 {np.percentile(ms, 50):.3f} ms, "
            f"p99 {np.percentile(ms, 99):.3f} ms, p99.9 {np.percentile(ms, 99.9):.3f} ms"
        )
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
