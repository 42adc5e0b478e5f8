"""The optional extras and the one-line error a command gives when its extra is missing.

``pip install uwbphase`` is the lean runtime a robot needs (numpy, h5py: tracking and
recordings). The rest is optional: ``[plot]`` (matplotlib), ``[eval]`` (the demo and the
evaluation: matplotlib for the report's figures, scipy for the Giurea et al. baseline),
``[ros]`` (ROS 2 bags via mcap), ``[dask]`` (a Dask cluster for the evaluation and tuning).
"""

from __future__ import annotations

import importlib

from .errors import UwbPhaseError

#: extra -> the modules it provides
EXTRAS: dict[str, tuple[str, ...]] = {
    "plot": ("matplotlib",),
    "eval": ("matplotlib", "scipy"),
    "ros": ("mcap", "mcap_ros2"),
    "dask": ("distributed",),
}


class MissingExtraError(UwbPhaseError, ImportError):
    """A feature needs an optional extra that is not installed."""


def require(extra: str, what: str) -> None:
    """Raise :class:`MissingExtraError` naming ``what`` unless every module of ``extra``
    imports."""
    for module in EXTRAS[extra]:
        try:
            importlib.import_module(module)
        except ImportError:
            raise MissingExtraError(
                f'{what} needs the [{extra}] extra: pip install "uwbphase[{extra}]"'
            ) from None


__all__ = ["EXTRAS", "MissingExtraError", "require"]
