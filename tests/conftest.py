"""Shared test setup: a deterministic hypothesis profile for CI, example counts from the env."""

from __future__ import annotations

import os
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

#: shared/ sits beside the repository clone (developers and CI alike)
SHARED = Path(__file__).resolve().parents[1].parent / "shared"
REAL_LOGS = SHARED / "data" / "uwb-cirs-2018"


@pytest.fixture(scope="session")
def real_logs() -> Path:
    if not (REAL_LOGS / "1.log").exists():
        pytest.skip(f"real DW1000 logs not found at {REAL_LOGS}")
    return REAL_LOGS
