"""Write the captures that ``uwbphase bench`` times to a file for the Rust profiling driver.

``python benches/dump_captures.py OUT.bin`` then
``valgrind --tool=callgrind target/release/examples/profile_ranger OUT.bin`` (see
examples/profile_ranger.rs for the layout: a header, then per capture the complex64 CIR, the
first-path index, the channel and the time, little-endian).
"""

from __future__ import annotations

import struct
import sys

import numpy as np

from uwbphase.bench import _captures


def dump(path: str, n_captures: int = 2000, warmup: int = 200, seed: int = 0) -> int:
    """The bench's captures (default ``uwbphase bench`` arguments) into ``path``; returns n."""
    rec, _, _, _, (cir, fp, ch, t) = _captures(n_captures, 1000, warmup, seed)
    n, m = cir.shape
    numbers = sorted(rec.channels)
    if len(numbers) != 2:
        raise SystemExit(f"error: {path}: the driver takes two channels, got {numbers}")
    head = [*rec.tx_position_m, *rec.rx_position_m, rec.cir_sample_period_s]
    for c in numbers:
        head += [float(c), float(rec.channels[c])]
    rows = np.ascontiguousarray(cir, dtype="<c8")
    with open(path, "wb") as f:
        f.write(struct.pack("<QQ", n, m))
        f.write(struct.pack("<11d", *head))
        for i in range(n):
            f.write(rows[i].tobytes())
            f.write(struct.pack("<dBd", float(fp[i]), int(ch[i]), float(t[i])))
    return n


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python benches/dump_captures.py OUT.bin")
    print(dump(sys.argv[1]), "captures")
