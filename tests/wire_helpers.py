"""Shared helpers of the wire-format tests: frames built through the compiled encoder."""

from __future__ import annotations

import numpy as np

from uwbphase import _core


def capture_frame(seq: int, cir: np.ndarray, *, fmt: int = 2, ts: int = 0, **kw) -> bytes:
    fields = dict(
        device_id=0,
        channel=5,
        sample_format=fmt,
        flags=1,
        rx_timestamp=ts,
        first_path_index=745 * 64 + 5,
        window_start=740,
        preamble_symbols=64,
    )
    fields.update(kw)
    return _core.wire_encode_capture(seq, np.asarray(cir, dtype=np.complex64), **fields)


def integer_cir(rng: np.random.Generator, m: int, bits: int = 24) -> np.ndarray:
    lim = 2 ** (bits - 1)
    v = rng.integers(-lim, lim, size=(m, 2))
    return (v[:, 0] + 1j * v[:, 1]).astype(np.complex64)


def stream_of(frames: list[bytes]) -> bytes:
    return b"".join(_core.wire_cobs_encode(f) for f in frames)
