"""Shared test setup: a deterministic hypothesis profile for CI, example counts from the env,
and the shipped excerpts of real DW1000 logs."""

from __future__ import annotations

import lzma
import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

_EXAMPLES = int(os.environ.get("HYPOTHESIS_MAX_EXAMPLES", "60"))
settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=_EXAMPLES,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=_EXAMPLES)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

#: excerpts of three real DW1000 logs, xz-compressed (tests/data/uwb-cirs-2018/README.md)
REAL_LOGS_XZ = Path(__file__).resolve().parent / "data" / "uwb-cirs-2018"
REAL_LOG_NAMES = ("1.log", "3.log", "6.log")


@pytest.fixture(scope="session")
def real_logs(tmp_path_factory) -> Path:
    """A directory holding 1.log, 3.log and 6.log (the shipped excerpts, decompressed)."""
    out = tmp_path_factory.mktemp("uwb-cirs-2018")
    for name in REAL_LOG_NAMES:
        with lzma.open(REAL_LOGS_XZ / f"{name}.xz") as src, open(out / name, "wb") as dst:
            shutil.copyfileobj(src, dst)
    return out
