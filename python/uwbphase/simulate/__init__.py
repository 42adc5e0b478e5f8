"""Deprecated: the simulator package is :mod:`uwbphase.simulator`; this alias goes in 0.3.

``uwbphase.simulate`` is the function (``uwbphase.simulate("traj1-approach")``). Until 0.1 the
package had that name and made itself callable; importing this alias still gives the old
package (its names and submodules) and, called, still simulates, each time with a
DeprecationWarning.
"""

from __future__ import annotations

import importlib
import sys
import types
import warnings

from ..simulator import *  # noqa: F403 (the old package's names)
from ..simulator import __all__ as __all__
from ..simulator import simulate

_SUBMODULES = ("environment", "pulse", "radar", "scenes", "trajectories")

warnings.warn(
    "the subpackage uwbphase.simulate is deprecated: import uwbphase.simulator "
    "(the function uwbphase.simulate stays)",
    DeprecationWarning,
    stacklevel=2,
)

for _name in _SUBMODULES:
    sys.modules[f"{__name__}.{_name}"] = importlib.import_module(f"uwbphase.simulator.{_name}")


class _DeprecatedCallableModule(types.ModuleType):
    """The old ``uwbphase.simulate(scene, seed)`` on the package object, for one release."""

    def __call__(self, scene, seed=None, **kwargs):
        warnings.warn(
            "calling the module uwbphase.simulate is deprecated: call the function "
            "(from uwbphase import simulate, or uwbphase.simulator.simulate)",
            DeprecationWarning,
            stacklevel=2,
        )
        return simulate(scene, seed, **kwargs)


sys.modules[__name__].__class__ = _DeprecatedCallableModule
