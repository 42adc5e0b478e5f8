"""Configuration: paper defaults, TOML round trip, clear errors."""

from __future__ import annotations

import math

import pytest

from uwbphase.config import PipelineConfig, config_from_dict, load_config
from uwbphase.errors import ConfigError


def test_paper_preset_and_extension_defaults():
    p = PipelineConfig.paper()
    f = p.filter
    assert (f.range_dof, f.range_candidates, f.offset_std_m, f.init_window_s) == (0.0, 1, 0.0, 0.0)
    assert p.phase.association_gate_m == 0.0 and math.isinf(p.phase.continuity_bins)
    assert f.n_particles == 1000 and f.range_std_m == 0.07 and p.stages == "ABCD"
    d = PipelineConfig()
    assert (d.filter.range_dof, d.filter.range_candidates) == (3.0, 4)
    assert (d.filter.offset_std_m, d.filter.init_window_s) == (0.003, 0.5)
    assert (d.phase.association_gate_m, d.phase.continuity_bins) == (0.15, 0.25)
    kw = p.core_kwargs([5])
    assert kw["range_dof"] == 0.0 and math.isinf(kw["phase_continuity_bins"])
    assert "range_outlier_prob" not in kw


def test_toml_round_trip_with_inf(tmp_path):
    for c in (PipelineConfig.paper(), PipelineConfig()):
        text = c.to_toml()
        p = tmp_path / "c.toml"
        p.write_text(text)
        back = load_config(p)
        assert back == c
    assert "continuity_bins = inf" in PipelineConfig.paper().to_toml()
    c = config_from_dict(
        {"phase": {"continuity_bins": math.inf}, "filter": {"range_candidates": 2}}
    )
    assert math.isinf(c.phase.continuity_bins) and c.filter.range_candidates == 2


def test_paper_defaults():
    c = PipelineConfig()
    assert (c.upsample.factor, c.cfar.guard_bins, c.cfar.reference_bins, c.cfar.threshold) == (
        4,
        1,
        6,
        1.7,
    )
    f = c.filter
    assert (f.n_particles, f.range_std_m, f.phase_std_rad, f.process_std_m, f.process_std_mps) == (
        1000,
        0.07,
        0.04,
        0.0012,
        0.06,
    )
    assert (f.init_std_m, f.init_std_mps, f.ess_threshold) == (0.2, 0.05, 0.5)
    r = c.reliability
    assert (r.slope_per_db, r.midpoint_db, r.threshold) == (0.3, 5.0, 0.7)
    assert c.stages == "ABCD"


def test_toml_round_trip(tmp_path):
    c = config_from_dict(
        {
            "stages": "ABD",
            "filter": {"n_particles": 500, "range_std_m": 0.05},
            "reliability": {"channel": {"9": {"midpoint_db": 6}}},
            "max_distance_m": 8,
        }
    )
    p = tmp_path / "c.toml"
    p.write_text(c.to_toml())
    back = load_config(p)
    assert back.to_dict() == c.to_dict()
    assert back.reliability.sigmoid(9) == (0.3, 6.0)
    assert back.reliability.sigmoid(5) == (0.3, 5.0)
    assert back.filter.range_std_m == 0.05 and back.stages == "ABD"


@pytest.mark.parametrize(
    "data, needle",
    [
        ({"stages": "XYZ"}, "stages"),
        ({"filter": {"n_particles": 0}}, "n_particles"),
        ({"filter": {"n_particles": 10.5}}, "n_particles"),
        ({"filter": {"range_std_m": -1}}, "range_std_m"),
        ({"filter": {"bogus": 1}}, "filter.bogus"),
        ({"nonsense": {}}, "nonsense"),
        ({"cfar": {"threshold": True}}, "threshold"),
        ({"reliability": {"threshold": 1.5}}, "threshold"),
        ({"reliability": {"channel": {"x": {}}}}, "channel"),
        ({"reliability": {"channel": {"9": {"slope_per_db": -0.3}}}}, "slope_per_db"),
        ({"reliability": {"channel": {"9": {"midpoint_db": math.nan}}}}, "midpoint_db"),
        ({"filter": {"range_candidates": 0}}, "range_candidates"),
        ({"filter": {"range_dof": -1}}, "range_dof"),
        ({"filter": {"offset_std_m": -0.1}}, "offset_std_m"),
        ({"filter": {"range_bias_std_m": -0.01}}, "range_bias_std_m"),
        ({"filter": {"range_outlier_prob": 0.1}}, "range_outlier_prob"),
        ({"phase": {"continuity_bins": -1}}, "continuity_bins"),
        ({"phase": {"association_gate_m": math.inf}}, "association_gate_m"),
    ],
)
def test_errors_name_the_field(data, needle):
    with pytest.raises(ConfigError, match=needle):
        config_from_dict(data, "my.toml")


def test_load_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("stages = ")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)
    assert isinstance(ConfigError("x"), ValueError)


def test_core_kwargs_per_channel():
    c = config_from_dict({"reliability": {"channel": {"9": {"slope_per_db": 0.5}}}})
    kw = c.core_kwargs([5, 9])
    assert kw["confidence_slope_per_db"] == [0.3, 0.5]
    assert kw["confidence_midpoint_db"] == [5.0, 5.0]
    assert kw["max_distance_m"] != kw["max_distance_m"]  # NaN: no limit
