"""The DW3000 bistatic radar: antennas, oscillators, CIR window, AGC and noise.

One capture ``i`` on channel ``c`` (centre frequency ``f_c``, CFO ``df_c``) gives the complex
baseband CIR, bins ``n = 0..m-1``:

    h_i[n] = g_i exp(j theta_i) exp(-j Phi_cfo,c(t_i))
             * sum_k G_k a_k exp(-j 2 pi (f_c + df_c) tau_k) p(n - x_ik)  +  g_i w_i[n]

* ``a_k``, ``tau_k = L_k / c_air``: path amplitude (reflections x spreading) and delay from
  :mod:`.environment`; a path of length ``L`` has carrier phase ``-2 pi L / lambda``.
* ``G_k = g(cos theta_dep) g(cos theta_arr)``: antenna gains, forward-looking patterns
  ``g(u) = b + (1 - b) ((1 + u) / 2)^q`` (``b`` back-lobe amplitude); the LOS is further scaled
  by the foam absorber between the antennas (``los_attenuation``).
* ``x_ik = n_los,i + (L_k - L_los) / (c_air Ts)``: the CIR window starts at ``t0_i = tau_los -
  n_los,i Ts``, with the LOS bin ``n_los,i ~ los_bin + U(-j, j)`` (fractional, per capture).
* ``theta_i ~ U(-pi, pi)``: the chips re-lock their PLLs for every frame (unsynchronised
  oscillators); ``Phi_cfo,c(t) = 2 pi int_0^t df_c(t') dt'`` with ``df_c(t) = (e0 + e1 t) 1e-6 f_c``
  (crystal offset ``e0 ~ N(0, cfo_ppm_std)`` ppm shared by both channels, slow thermal drift
  ``e1`` ppm/s): tens of kHz, different in Hz on each channel.
* ``g_i = 10^(G_i / 20)``, ``G_i = N(0, agc_jitter_db) + sum of steps`` (+-agc_step_db at
  Poisson times, rate ``agc_step_rate_hz``): the automatic gain control.
* ``w_i[n]``: complex Gaussian receiver noise, std ``noise_std(c)`` per bin, coloured by the
  pulse's band limit (neighbouring bins correlated), added before the AGC.
* ``fp_index_i = round(64 (n_los,i - fp_lead_bins + N(0, fp_jitter_bins^2))) / 64``: the chip's
  leading-edge first-path index, slightly before the LOS peak, in 1/64 sample.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..constants import (
    CHANNEL_CENTER_FREQUENCY_HZ,
    DW_CIR_SAMPLE_PERIOD_S,
    SPEED_OF_LIGHT_AIR_MPS,
)
from ..io import GroundTruth, Recording
from .environment import PATH_LOS, PATH_PLATE, Environment, PathSet, hall, propagation_paths
from .pulse import noise_colouring_kernel, pulse

__all__ = [
    "RadarModel",
    "antenna_gain",
    "capture_schedule",
    "simulate_plate",
    "specular_echo_amplitude",
]

#: Captures synthesised per vectorised block (bounds memory to ~ chunk x paths x bins floats).
CHUNK_CAPTURES = 192


@dataclass(frozen=True)
class RadarModel:
    """All physical knobs of the simulated radar, with the defaults of the benchmark scenes."""

    # capture schedule
    channels: tuple[int, ...] = (5, 9)
    capture_rate_hz: float = 125.0  # all channels together (62.5 Hz per channel)
    capture_time_jitter_s: float = 30e-6
    # CIR window and pulse
    m_bins: int = 50
    cir_sample_period_s: float = DW_CIR_SAMPLE_PERIOD_S
    pulse_bandwidth_times_period: float = 0.5  # B Ts = 499.2 MHz / 998.4 MS/s
    pulse_window_sigma_bins: float = 2.0
    los_bin: float = 7.0
    los_bin_jitter_bins: float = 1.0  # n_los ~ los_bin + U(-j, j)
    fp_lead_bins: float = 0.75
    fp_jitter_bins: float = 0.06
    # geometry (the paper's rover)
    tx_position_m: tuple[float, float, float] = (0.186, 0.0, 0.181)
    rx_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_height_m: float = 0.25  # rx above the floor: the floor is the plane z = -0.25 m
    # antennas
    antenna_back_gain: float = 0.2
    antenna_pattern_exponent: float = 2.0
    los_attenuation: float = 0.6  # foam absorber between tx and rx (amplitude)
    # propagation switches
    floor_bounces: bool = True
    target_scatterers: bool = True
    static_clutter: bool = True
    diffuse_count: int = 200
    # receiver
    noise_std: tuple[tuple[int, float], ...] = ((5, 0.008), (9, 0.0115))
    noise_colouring: bool = True
    # oscillators
    random_phase: bool = True
    cfo_ppm_std: float = 3.0
    cfo_drift_ppm_per_s: float = 0.004
    # automatic gain control
    agc_jitter_db: float = 0.3
    agc_step_rate_hz: float = 0.05
    agc_step_db: float = 1.5
    amplitude_scale: float = 1000.0  # accumulator-like units
    # motion capture
    ground_truth_rate_hz: float = 100.0
    ground_truth_noise_m: float = 0.0003

    def __post_init__(self) -> None:
        unknown = [c for c in self.channels if c not in CHANNEL_CENTER_FREQUENCY_HZ]
        if unknown or not self.channels:
            raise ValueError(
                f"channels must be among {sorted(CHANNEL_CENTER_FREQUENCY_HZ)}, got {self.channels}"
            )
        known = dict(self.noise_std)
        missing = [c for c in self.channels if c not in known]
        if missing:
            raise ValueError(f"noise_std has no entry for channel(s) {missing}: {self.noise_std}")
        if self.m_bins < 2:
            raise ValueError(f"m_bins must be >= 2, got {self.m_bins}")
        if self.capture_rate_hz <= 0:
            raise ValueError(f"capture_rate_hz must be > 0, got {self.capture_rate_hz}")
        if self.diffuse_count < 0:
            raise ValueError(f"diffuse_count must be >= 0, got {self.diffuse_count}")

    def noise_std_of(self, channel: int) -> float:
        """Receiver noise std per CIR bin (before AGC) of ``channel``."""
        return float(dict(self.noise_std)[int(channel)])

    @property
    def center_frequencies_hz(self) -> dict[int, float]:
        return {int(c): float(CHANNEL_CENTER_FREQUENCY_HZ[c]) for c in self.channels}

    def clean(self) -> RadarModel:
        """Plate + LOS (+ their floor bounces) only: no noise, clutter, diffuse, edges or AGC.

        Random carrier phase, CFO and CIR timing jitter stay: they are what LOS referencing
        removes.
        """
        return replace(
            self,
            noise_std=tuple((c, 0.0) for c, _ in self.noise_std),
            static_clutter=False,
            diffuse_count=0,
            target_scatterers=False,
            agc_jitter_db=0.0,
            agc_step_rate_hz=0.0,
        )


def antenna_gain(cos_theta: np.ndarray, back_gain: float, exponent: float) -> np.ndarray:
    """Amplitude pattern g(u) = b + (1 - b) ((1 + u) / 2)^q of an antenna looking along +x."""
    return back_gain + (1.0 - back_gain) * (0.5 * (1.0 + cos_theta)) ** exponent


def specular_echo_amplitude(
    distance_m: np.ndarray, radar: RadarModel | None = None, environment: Environment | None = None
) -> np.ndarray:
    """Amplitude of the plate's specular echo at each distance along its normal, as the CIR
    carries it before the AGC: ``|Gamma_p| / L(d) g(cos dep) g(cos arr)`` (spreading over the
    true image path, both antenna gains). A turned plate's echo leaves and enters the
    forward-looking antennas off their axis, so at the same distance it is weaker."""
    radar = radar or RadarModel()
    paths = propagation_paths(
        environment or hall(),
        np.asarray(distance_m, dtype=np.float64),
        tx_position_m=np.asarray(radar.tx_position_m, dtype=np.float64),
        rx_position_m=np.asarray(radar.rx_position_m, dtype=np.float64),
        mount_height_m=radar.mount_height_m,
        floor_bounces=False,
        target_scatterers=False,
        static_clutter=False,
    )
    k = paths.kind == PATH_PLATE
    b, q = radar.antenna_back_gain, radar.antenna_pattern_exponent
    gain = antenna_gain(paths.cos_departure[:, k], b, q) * antenna_gain(
        paths.cos_arrival[:, k], b, q
    )
    return (np.abs(paths.amplitude[:, k]) * gain)[:, 0]


def capture_schedule(
    duration_s: float, radar: RadarModel, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Interleaved capture times and channels: ``t_i = i / rate + N(0, jitter^2)``, channels in
    round-robin order (5, 9, 5, 9, ...); times sorted (the jitter is << 1 / rate)."""
    n = int(np.floor(duration_s * radar.capture_rate_hz)) + 1
    t = np.arange(n) / radar.capture_rate_hz
    t = t + rng.normal(0.0, radar.capture_time_jitter_s, n)
    t = np.sort(np.clip(t, 0.0, None))
    ch = np.asarray(radar.channels, dtype=np.uint8)[np.arange(n) % len(radar.channels)]
    return t, ch


def _as_seed_sequence(seed: int | np.random.SeedSequence | None) -> np.random.SeedSequence:
    return seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)


def simulate_plate(
    distance_m: np.ndarray,
    t_s: np.ndarray,
    channels: np.ndarray,
    radar: RadarModel | None = None,
    seed: int | np.random.SeedSequence | None = 0,
    *,
    environment: Environment | None = None,
    ground_truth: GroundTruth | None = None,
    source: str = "",
    progress: Callable[[int, int], None] | None = None,
    path_gain: Callable[[np.ndarray, PathSet], np.ndarray] | None = None,
) -> Recording:
    """Simulate captures with the plate at ``distance_m[i]`` at time ``t_s[i]`` on ``channels[i]``.

    ``path_gain(t_s, paths)``, if given, returns a real ``(c, K)`` factor on each path's
    amplitude for a block of ``c`` captures at times ``t_s``: time-varying scenes (a target
    hidden for a while, a reflector that comes and goes).

    ``environment`` defaults to :func:`.environment.hall` (the benchmark hall); the robot sits
    at world ``x = plate.x_m - d / cos(plate.tilt_deg)`` (``d`` along the plate's normal, which
    the recording carries as ``target_normal``). Randomness comes only from ``seed`` (numpy
    PCG64 streams spawned from ``np.random.SeedSequence(seed)``): same inputs and seed give
    identical arrays.
    """
    radar = radar or RadarModel()
    env = environment or hall()
    d = np.ascontiguousarray(distance_m, dtype=np.float64).reshape(-1)
    t = np.ascontiguousarray(t_s, dtype=np.float64).reshape(-1)
    ch = np.ascontiguousarray(channels).reshape(-1).astype(np.uint8)
    n = d.shape[0]
    if t.shape[0] != n or ch.shape[0] != n:
        raise ValueError(
            f"distance_m, t_s and channels must have one length; got {n}, "
            f"{t.shape[0]}, {ch.shape[0]}"
        )
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ValueError("distance_m must be finite and > 0")
    bad = sorted(set(ch.tolist()) - set(radar.channels))
    if bad:
        raise ValueError(f"channels {bad} are not in radar.channels {radar.channels}")

    ss = _as_seed_sequence(seed)
    rng_hw, rng_noise = (np.random.default_rng(s) for s in ss.spawn(2))
    m = radar.m_bins
    ts = radar.cir_sample_period_s
    c_air = SPEED_OF_LIGHT_AIR_MPS
    tx = np.asarray(radar.tx_position_m, dtype=np.float64)
    rx = np.asarray(radar.rx_position_m, dtype=np.float64)
    fc = np.array([CHANNEL_CENTER_FREQUENCY_HZ[int(c)] for c in ch])
    sigma = np.array([radar.noise_std_of(int(c)) for c in ch])

    # --- per-capture hardware state, drawn up front (independent of chunking) ---
    theta = rng_hw.uniform(-np.pi, np.pi, n) if radar.random_phase else np.zeros(n)
    n_los = radar.los_bin + rng_hw.uniform(-1.0, 1.0, n) * radar.los_bin_jitter_bins
    fp = n_los - radar.fp_lead_bins + rng_hw.normal(0.0, 1.0, n) * radar.fp_jitter_bins
    fp = np.round(fp * 64.0) / 64.0  # the chip reports 1/64 sample
    # AGC: G_i = N(0, jitter) + cumulative +-step at Poisson times (dB)
    steps = rng_hw.uniform(size=n) < radar.agc_step_rate_hz / radar.capture_rate_hz
    step_db = np.where(steps, rng_hw.choice([-1.0, 1.0], n) * radar.agc_step_db, 0.0)
    gain_db = rng_hw.normal(0.0, 1.0, n) * radar.agc_jitter_db + np.cumsum(step_db)
    gain = radar.amplitude_scale * 10.0 ** (gain_db / 20.0)
    # CFO: df(t) = (e0 + e1 t) 1e-6 f_c;  Phi_cfo(t) = 2 pi 1e-6 f_c (e0 t + e1 t^2 / 2)
    e0 = rng_hw.normal(0.0, radar.cfo_ppm_std)
    e1 = radar.cfo_drift_ppm_per_s * rng_hw.choice([-1.0, 1.0])
    cfo_hz = (e0 + e1 * t) * 1e-6 * fc
    phi_cfo = 2.0 * np.pi * 1e-6 * fc * (e0 * t + 0.5 * e1 * t**2)
    # common per-capture factor g_i exp(j theta_i) exp(-j Phi_cfo(t_i))
    common = gain * np.exp(1j * (theta - np.mod(phi_cfo, 2.0 * np.pi)))

    kernel = noise_colouring_kernel(
        radar.pulse_bandwidth_times_period, radar.pulse_window_sigma_bins
    )
    half = kernel.shape[0] // 2
    los_length_m = float(np.linalg.norm(tx - rx))
    bins = np.arange(m, dtype=np.float64)
    cir = np.empty((n, m), dtype=np.complex64)
    n_chunks = max(1, -(-n // CHUNK_CAPTURES))
    for ci in range(n_chunks):
        sl = slice(ci * CHUNK_CAPTURES, min(n, (ci + 1) * CHUNK_CAPTURES))
        paths = propagation_paths(
            env,
            d[sl],
            tx_position_m=tx,
            rx_position_m=rx,
            mount_height_m=radar.mount_height_m,
            floor_bounces=radar.floor_bounces,
            target_scatterers=radar.target_scatterers,
            static_clutter=radar.static_clutter,
            diffuse_count=radar.diffuse_count,
        )
        # G_k = g(cos dep) g(cos arr), LOS x foam attenuation
        g_ant = antenna_gain(
            paths.cos_departure, radar.antenna_back_gain, radar.antenna_pattern_exponent
        ) * antenna_gain(paths.cos_arrival, radar.antenna_back_gain, radar.antenna_pattern_exponent)
        g_ant = np.where(paths.kind[None, :] == PATH_LOS, g_ant * radar.los_attenuation, g_ant)
        # carrier phase -2 pi (f_c + df_c) tau_k, tau_k = L_k / c_air (reduced mod 2 pi in cycles)
        cycles = paths.length_m * ((fc[sl] + cfo_hz[sl]) / c_air)[:, None]
        carrier = np.exp(-2j * np.pi * (cycles - np.round(cycles)))
        w = (g_ant * paths.amplitude * carrier) * common[sl, None]  # (c, K) complex weights
        if path_gain is not None:
            w = w * path_gain(t[sl], paths)
        # pulse position x_ik = n_los,i + (L_k - L_los) / (c_air Ts), then h[n] = sum_k w p(n - x)
        x = n_los[sl, None] + (paths.length_m - los_length_m) / (c_air * ts)
        p = pulse(
            bins[None, None, :] - x[:, :, None],
            radar.pulse_bandwidth_times_period,
            radar.pulse_window_sigma_bins,
        )  # (c, K, m) real
        h = (np.matmul(w.real[:, None, :], p) + 1j * np.matmul(w.imag[:, None, :], p))[:, 0, :]
        # receiver noise: complex Gaussian, std sigma_c per bin, coloured by the band limit
        c = h.shape[0]
        if np.any(sigma[sl] > 0):
            white = (
                rng_noise.standard_normal((c, m + 2 * half))
                + 1j * rng_noise.standard_normal((c, m + 2 * half))
            ) / np.sqrt(2.0)
            if radar.noise_colouring:
                noise = sum(kernel[j] * white[:, j : j + m] for j in range(kernel.shape[0]))
            else:
                noise = white[:, half : half + m]
            h = h + (gain[sl] * sigma[sl])[:, None] * noise
        cir[sl] = h
        if progress is not None:
            progress(sl.stop, n)

    return Recording(
        t_s=t,
        channel=ch,
        cir=cir,
        fp_index=fp,
        channels=radar.center_frequencies_hz,
        cir_sample_period_s=ts,
        tx_position_m=tx,
        rx_position_m=rx,
        source=source or "uwbphase simulator 0.1, simulate_plate",
        ground_truth=ground_truth,
        # the plate's face is the plane n . p = d of the ground truth's distances
        target_normal=env.plate.normal,
    )
