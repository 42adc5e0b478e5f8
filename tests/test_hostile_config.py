"""Hostile configurations (issue 14 items 7 and 11): wrong TOML types, deep nesting, non-UTF-8,
extreme values; a hypothesis fuzz of the loader; the bounds keep the core's weights finite."""

from __future__ import annotations

import math
import string
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwbphase.config import (
    FilterConfig,
    PipelineConfig,
    ReliabilityConfig,
    UpsampleConfig,
    config_from_dict,
    load_config,
)
from uwbphase.errors import ConfigError

sys.path.insert(0, str(Path(__file__).parent))
from synthetic import point_target_recording  # noqa: E402


def _load(tmp_path: Path, text: str | bytes) -> PipelineConfig:
    path = tmp_path / "c.toml"
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return load_config(path)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("max_distance_m = true", "max_distance_m: expected a number, got true"),
        ("max_distance_m = [1]", "max_distance_m: expected a number, got an array"),
        ("max_distance_m = {a=1}", "max_distance_m: expected a number, got a table"),
        ("max_distance_m = 1979-05-27", "expected a number, got a date/time (1979-05-27)"),
        ("max_distance_m = 07:32:00", "expected a number, got a date/time"),
        ('max_distance_m = "3"', "expected a number, got the text '3'"),
        ("stages = 4", "stages: expected text, got 4"),
        ("[reliability.channel.9]\nmidpoint_db = [1]", "channel.9.midpoint_db: expected a number"),
        ("[reliability.channel.9]\nslope_per_db = true", "expected a number, got true"),
        ("[reliability.channel.300]\nslope_per_db = 1", "channel must be an integer"),
        ("[filter]\nn_particles = true", "n_particles: expected an integer, got true"),
        ("[filter]\nn_particles = 100.0", "n_particles: expected an integer, got 100.0"),
        ("[upsample]\nfactor = 4.5", "expected an integer, got 4.5"),
        ("[filter]\nrange_std_m = 5e-324", "range_std_m"),
        ("[filter]\nprocess_std_m = 1e308", "process_std_m"),
        ("[filter]\nrange_dof = 1e-300", "range_dof"),
        ("[filter]\ninit_std_mps = 1e30", "init_std_mps"),
        ("[cfar]\nthreshold = 1e300", "threshold"),
        ("[reliability]\nmidpoint_db = 1e300", "midpoint_db"),
        ("[phase]\ncontinuity_bins = 1e300", "continuity_bins"),
        ("filter = 3", "[filter] must be a table, got 3"),
    ],
)
def test_wrong_types_and_absurd_values_are_one_line_config_errors(tmp_path, text, needle):
    with pytest.raises(ConfigError) as info:
        _load(tmp_path, text)
    message = str(info.value)
    assert message.startswith(str(tmp_path / "c.toml")) and "\n" not in message
    assert needle in message


def test_api_refuses_bools_and_non_integral_numbers():
    for bad in (
        lambda: FilterConfig(range_std_m=True),
        lambda: UpsampleConfig(factor=True),
        lambda: ReliabilityConfig(threshold=False),
        lambda: PipelineConfig(max_distance_m=True),
        lambda: FilterConfig(n_particles=np.float64(100.0)),
    ):
        with pytest.raises(ConfigError):
            bad()
    assert FilterConfig(n_particles=np.int64(100)).n_particles == 100


def test_deep_nesting_non_utf8_fifo_and_huge_files(tmp_path):
    with pytest.raises(ConfigError, match="nested too deeply"):
        _load(tmp_path, "x = " + "[" * 5000 + "]" * 5000)
    with pytest.raises(ConfigError, match=r"c.toml: not UTF-8 text \(byte 0xff at offset 12\)"):
        _load(tmp_path, b'stages = "AB\xff\xfeCD"\n')
    fifo = tmp_path / "fifo.toml"
    import os

    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="fifo.toml: not a regular file"):
        load_config(fifo)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (2 << 20))
    with pytest.raises(ConfigError, match="big.toml: .* bytes; a configuration is at most"):
        load_config(big)


_keys = st.sampled_from(
    ["stages", "max_distance_m", "filter", "cfar", "los", "reliability", "phase", "upsample"]
    + ["n_particles", "range_std_m", "threshold", "channel", "9", "factor", "midpoint_db"]
)
_scalars = st.one_of(
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(string.printable, max_size=8),
    st.dates(),
)
_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(_keys, inner, max_size=4)),
    max_leaves=12,
)


@settings(max_examples=200)
@given(data=st.dictionaries(_keys, _values, max_size=5))
def test_config_from_dict_fuzz_raises_only_config_errors(data):
    try:
        config_from_dict(data, "fuzz.toml")
    except ConfigError as exc:
        assert str(exc).startswith("fuzz.toml") and "\n" not in str(exc)


@settings(max_examples=150)
@given(text=st.text(alphabet=string.printable + "[]{}=.\"'#\u00e9", max_size=120))
def test_load_config_fuzz_on_text(tmp_path_factory, text):
    path = tmp_path_factory.getbasetemp() / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    try:
        load_config(path)
    except ConfigError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)


# Every parameter at the edge of its bound still runs: the core's log weights stay finite.
_EDGES = {
    "range_std_m": (1e-4, 100.0),
    "phase_std_rad": (1e-4, 10.0),
    "process_std_m": (0.0, 10.0),
    "process_std_mps": (0.0, 100.0),
    "init_std_m": (1e-4, 100.0),
    "init_std_mps": (0.0, 100.0),
    "range_dof": (0.0, 0.1, 1e6),
    "offset_std_m": (0.0, 10.0),
    "process_noise_ref_dt_s": (1e-6, 10.0),
}


@settings(max_examples=30)
@given(
    choice=st.fixed_dictionaries({k: st.sampled_from(v) for k, v in _EDGES.items()}),
    stages=st.sampled_from(["AD", "ABCD"]),
)
def test_parameters_at_their_bounds_never_fail_later(choice, stages):
    from uwbphase import track

    rec = point_target_recording(lambda t: 2.0 + 0.1 * t, duration_s=0.5)
    cfg = PipelineConfig(stages=stages, filter=FilterConfig(n_particles=64, **choice))
    trk = track(rec, cfg, seed=1)
    assert len(trk) == rec.n_captures
    assert not np.isinf(trk.distance_m).any()
    assert math.isfinite(float(np.nanmax(np.abs(trk.coarse_distance_m))))
