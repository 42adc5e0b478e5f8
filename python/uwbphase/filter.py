"""Stage D: the particle filter, configured from FilterConfig (compiled core)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import _core
from .arguments import as_float, as_float_array, as_int
from .config import FilterConfig
from .constants import wavelength_m
from .errors import ConfigError


class ParticleFilter:
    """Constant-velocity particle filter fusing coarse range and wrapped phase changes.

    State per particle: distance d, velocity v and, per channel slot, the particle's distance
    at that channel's previous update (the phase likelihood compares the measured phase change
    with -2 pi (L(d) - L(d_prev)) / lambda). Weights are kept in the log domain; systematic
    resampling when ESS < ess_threshold N. Same seed, same inputs -> identical output.
    """

    def __init__(
        self,
        center_frequencies_hz: Sequence[float],
        tx_position_m,
        rx_position_m,
        config: FilterConfig | None = None,
        seed: int = 0,
    ) -> None:
        cfg = config or FilterConfig()
        if not isinstance(cfg, FilterConfig):
            raise ConfigError(f"config: expected a FilterConfig, got {cfg!r:.60}")
        self.config = cfg
        self.wavelengths_m = [wavelength_m(f) for f in center_frequencies_hz]
        self._pf = _core.ParticleFilter(
            cfg.n_particles,
            self.wavelengths_m,
            as_float_array("tx_position_m", tx_position_m),
            as_float_array("rx_position_m", rx_position_m),
            **cfg.particle_filter_kwargs(),
            seed=as_int("seed", seed),
        )

    @property
    def initialized(self) -> bool:
        return self._pf.initialized

    @property
    def ess(self) -> float:
        return self._pf.ess

    def initialize(self, distance_m: float, velocity_mps: float = 0.0) -> None:
        self._pf.initialize(
            as_float("distance_m", distance_m), as_float("velocity_mps", velocity_mps)
        )

    def predict(self, dt_s: float) -> None:
        self._pf.predict(as_float("dt_s", dt_s))

    def update(
        self,
        slot: int,
        range_m=float("nan"),
        dphi_rad: float = float("nan"),
        range_weights=None,
    ) -> float:
        """Weight by the range and the phase change (NaN: none, e.g. gated); returns the ESS.

        ``range_m``: one coarse range (NaN: no range term) or an array of candidates (empty:
        none), mixed with ``range_weights`` (None: equal weights; normalised to sum 1).
        """
        if range_weights is not None:
            range_weights = np.ascontiguousarray(
                np.atleast_1d(as_float_array("range_weights", range_weights))
            )
        if np.ndim(range_m) == 0:
            ranges = as_float("range_m", range_m)
            if range_weights is not None:
                ranges = np.atleast_1d(np.asarray(ranges, dtype=np.float64))
        else:
            ranges = np.ascontiguousarray(as_float_array("range_m", range_m))
        return self._pf.update(
            as_int("slot", slot), ranges, as_float("dphi_rad", dphi_rad), range_weights
        )

    def resample_if_needed(self) -> bool:
        return self._pf.resample_if_needed()

    def estimate(self) -> tuple[float, float, float]:
        """(mean distance m, mean velocity m/s, distance std m)."""
        return self._pf.estimate()

    def particles(self) -> dict[str, np.ndarray]:
        return self._pf.particles()


__all__ = ["ParticleFilter"]
