"""A simple point-target recording for pipeline tests (no simulator): LOS + one plate return.

CIR model, per capture i and channel c:
h[n] = g exp(j theta_i) sum_k a_k exp(-j 2 pi f_c tau_k) p(n Ts + t0_i - tau_k) + noise,
with a random carrier phase theta_i (unsynchronised oscillators) and a random window offset t0_i.
"""

from __future__ import annotations

import numpy as np

from uwbphase.constants import DW_CIR_SAMPLE_PERIOD_S, SPEED_OF_LIGHT_AIR_MPS
from uwbphase.geometry import bistatic_path_m
from uwbphase.io import GroundTruth, Recording

TX = np.array([0.186, 0.0, 0.181])
RX = np.zeros(3)
FREQ = {5: 6489.6e6, 9: 7987.2e6}


def pulse(t_s: np.ndarray) -> np.ndarray:
    """Band-limited ~500 MHz pulse: sinc(B t) in a Gaussian window."""
    b = 499.2e6
    return np.sinc(b * t_s) * np.exp(-((t_s / 2.5e-9) ** 2))


def point_target_recording(
    distance_fn,
    duration_s: float = 10.0,
    rate_hz: float = 125.0,
    channels=(5, 9),
    m: int = 50,
    target_amplitude: float = 0.35,
    noise_std: float = 0.01,
    seed: int = 0,
) -> Recording:
    rng = np.random.default_rng(seed)
    ts = DW_CIR_SAMPLE_PERIOD_S
    n = int(duration_s * rate_hz)
    t = np.arange(n) / rate_hz
    ch = np.array([channels[i % len(channels)] for i in range(n)], dtype=np.uint8)
    fc = np.array([FREQ[int(c)] for c in ch])
    d = distance_fn(t)
    los_path = float(np.linalg.norm(TX - RX))
    tau = (
        np.stack([np.full(n, los_path), bistatic_path_m(d, TX, RX)], axis=1)
        / SPEED_OF_LIGHT_AIR_MPS
    )
    amp = np.stack([np.ones(n), target_amplitude * 2.0 / bistatic_path_m(d, TX, RX)], axis=1)
    los_bin = rng.uniform(6.0, 8.0, n)
    t0 = tau[:, 0] - los_bin * ts
    theta = rng.uniform(-np.pi, np.pi, n)
    grid = np.arange(m) * ts
    delay = grid[None, None, :] + t0[:, None, None] - tau[:, :, None]
    paths = (
        amp[:, :, None] * np.exp(-2j * np.pi * fc[:, None, None] * tau[:, :, None]) * pulse(delay)
    )
    cir = np.exp(1j * theta)[:, None] * paths.sum(axis=1)
    cir += noise_std * (rng.normal(size=cir.shape) + 1j * rng.normal(size=cir.shape))
    fp = np.round((los_bin - 0.3 + rng.normal(0, 0.05, n)) * 64) / 64
    gt_t = np.arange(0, duration_s, 0.01)
    return Recording(
        t_s=t,
        channel=ch,
        cir=(cir * 1000).astype(np.complex64),
        fp_index=fp,
        channels={int(c): FREQ[int(c)] for c in channels},
        cir_sample_period_s=ts,
        tx_position_m=TX,
        rx_position_m=RX,
        source="tests/synthetic.py point target",
        ground_truth=GroundTruth(gt_t, distance_fn(gt_t)),
    )


def smooth_motion(t):
    """From rest at 1.7 m, 2.5 m +- 0.8 m with a period of 8 s: up to 0.63 m/s."""
    return 2.5 - 0.8 * np.cos(2 * np.pi * np.asarray(t) / 8.0)


def recording_file(tmp_path_factory, name: str, duration_s: float, seed: int):
    """A point-target recording of ``smooth_motion`` written to a fresh temporary directory."""
    from uwbphase.io import write_recording

    path = tmp_path_factory.mktemp(name) / "rec.h5"
    write_recording(path, point_target_recording(smooth_motion, duration_s=duration_s, seed=seed))
    return path
