"""A target plane with any normal: core vs numpy twin vs brute force, the +x reduction, the
config / recording / pipeline threading of the normal, and a wall met at 15 degrees."""

from __future__ import annotations

import dataclasses
import itertools
import math

import h5py
import numpy as np
import pytest

from uwbphase import _core, reference
from uwbphase.config import PipelineConfig, RadarConfig, config_from_dict
from uwbphase.errors import ConfigError, RecordingFormatError
from uwbphase.evaluate.metrics import ErrorStats, track_errors, truth_at
from uwbphase.geometry import (
    bistatic_path_m,
    distance_from_path_m,
    image_of_tx_m,
    path_slope,
    plane_geometry,
    unit_normal,
)
from uwbphase.io import read_recording, write_recording
from uwbphase.pipeline import Ranger, track
from uwbphase.simulator import (
    EXTRA_SCENES,
    SCENES,
    WALL_PANEL,
    RadarModel,
    propagation_paths,
    simulate,
    specular_echo_amplitude,
    tilted,
)
from uwbphase.simulator.environment import PATH_PLATE, PATH_TARGET_SCATTERER

ROVER_TX = np.array([0.186, 0.0, 0.181])
ROVER_RX = np.zeros(3)


def _random_case(rng: np.random.Generator):
    """A normal within 60 degrees of +x (uniform on the cap, random length), antennas within
    +-0.3 m, a plane 0.05-10 m beyond the nearer-facing antenna."""
    c = 1.0 - rng.random() * (1.0 - math.cos(math.radians(60.0)))
    s, phi = math.sqrt(1.0 - c * c), rng.uniform(0.0, 2.0 * math.pi)
    normal = np.array([c, s * math.cos(phi), s * math.sin(phi)]) * rng.uniform(0.1, 5.0)
    tx, rx = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)
    n = normal / np.linalg.norm(normal)
    d = max(n @ tx, n @ rx) + rng.uniform(0.05, 10.0)
    return normal, tx, rx, d


def _fermat_path_m(tx, rx, n, d) -> float:
    """min over points p of the plane n . p = d of |tx - p| + |p - rx|, by brute force: a
    21 x 21 grid of plane points, re-centred on the best one and shrunk 0.3x, 45 times (the sum
    of distances is convex in p, so the grid closes in on its minimum)."""
    e1 = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    centre, half = np.zeros(2), 20.0
    grid = np.linspace(-1.0, 1.0, 21)
    for _ in range(45):
        s = centre[0] + half * grid[:, None]
        t = centre[1] + half * grid[None, :]
        p = d * n + s[..., None] * e1 + t[..., None] * e2
        f = np.linalg.norm(p - tx, axis=-1) + np.linalg.norm(p - rx, axis=-1)
        i, j = np.unravel_index(np.argmin(f), f.shape)
        best = float(f[i, j])
        centre = np.array([s[i, 0], t[0, j]])
        half *= 0.3
    return best


def test_tilted_planes_core_twin_image_and_fermat_agree_to_1e12():
    rng = np.random.default_rng(12)
    for _ in range(40):
        normal, tx, rx, d = _random_case(rng)
        n = normal / np.linalg.norm(normal)
        # brute-force image: reflect tx in the plane with vector arithmetic, measure |tx' - rx|
        image = tx - 2.0 * (n @ tx - d) * n
        brute = float(np.linalg.norm(image - rx))
        twin = float(bistatic_path_m(np.array([d]), tx, rx, normal)[0])
        core = float(_core._testing.bistatic_path_m(np.array([d]), tx, rx, normal)[0])
        fermat = _fermat_path_m(tx, rx, n, d)
        assert abs(twin - brute) < 1e-12
        assert abs(core - brute) < 1e-12
        assert abs(fermat - brute) < 1e-12, (fermat, brute)
        np.testing.assert_allclose(image_of_tx_m(np.array([d]), tx, normal)[0], image, atol=1e-12)
        # the inverse round-trips to the plane beyond the antennas, in both implementations
        for inverse in (distance_from_path_m, _core._testing.distance_from_path_m):
            back = float(inverse(np.array([brute]), tx, rx, normal)[0])
            assert abs(back - d) < 1e-12
            assert back >= max(n @ tx, n @ rx)
        # dL/dd: a central difference
        h = 1e-6
        numeric = (twin - float(bistatic_path_m(np.array([d - h]), tx, rx, normal)[0])) / h
        assert abs(float(path_slope(d - h / 2, tx, rx, normal)) - numeric) < 1e-6
        # ... which is 2 cos(beta), beta between the image ray and the normal (positive)
        cos_beta = n @ (image - rx) / brute
        assert cos_beta > 0
        assert abs(float(path_slope(d, tx, rx, normal)) - 2.0 * cos_beta) < 1e-12


def test_many_distances_core_vs_twin():
    rng = np.random.default_rng(5)
    for _ in range(20):
        normal, tx, rx, d0 = _random_case(rng)
        d = d0 + rng.uniform(0.0, 10.0, 200)
        np.testing.assert_allclose(
            _core._testing.bistatic_path_m(d, tx, rx, normal),
            bistatic_path_m(d, tx, rx, normal),
            rtol=0,
            atol=1e-12,
        )
        path = bistatic_path_m(d, tx, rx, normal)
        np.testing.assert_allclose(
            _core._testing.distance_from_path_m(path, tx, rx, normal), d, rtol=0, atol=1e-12
        )


def test_plus_x_reduces_to_the_perpendicular_formulas_bit_for_bit():
    rng = np.random.default_rng(3)
    d = rng.uniform(0.6, 12.0, 500)
    path = rng.uniform(0.0, 25.0, 500)
    for _ in range(20):
        tx, rx = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5, 3)
        b2 = (tx[1] - rx[1]) ** 2 + (tx[2] - rx[2]) ** 2
        old_l = np.sqrt((2.0 * d - (tx[0] + rx[0])) ** 2 + b2)
        old_d = 0.5 * (tx[0] + rx[0] + np.sqrt(np.maximum(path**2 - b2, 0.0)))
        for normal in (None, [1.0, 0.0, 0.0], [4.0, 0.0, 0.0]):
            np.testing.assert_array_equal(_core._testing.bistatic_path_m(d, tx, rx, normal), old_l)
            np.testing.assert_array_equal(bistatic_path_m(d, tx, rx, normal), old_l)
            np.testing.assert_array_equal(
                _core._testing.distance_from_path_m(path, tx, rx, normal), old_d
            )
            np.testing.assert_array_equal(distance_from_path_m(path, tx, rx, normal), old_d)


@pytest.mark.parametrize("bad", [[0.0, 0.0, 0.0], [1.0, math.nan, 0.0], [math.inf, 0, 0], [1, 0]])
def test_bad_normals_are_refused_by_core_and_twin(bad):
    with pytest.raises(ValueError, match="target_normal"):
        _core._testing.bistatic_path_m(np.array([1.0]), ROVER_TX, ROVER_RX, bad)
    with pytest.raises(ValueError, match="target_normal"):
        bistatic_path_m(np.array([1.0]), ROVER_TX, ROVER_RX, bad)


def test_planes_with_an_antenna_beyond_them_are_refused():
    n = [1.0, 0.3, 0.0]
    nearest = plane_geometry(ROVER_TX, ROVER_RX, n).nearest_plane_m
    assert nearest == pytest.approx(0.186 / math.hypot(1.0, 0.3))
    ok = np.array([nearest, 2.0, math.nan])
    assert np.isnan(_core._testing.bistatic_path_m(ok, ROVER_TX, ROVER_RX, n)[2])
    assert np.isnan(bistatic_path_m(ok, ROVER_TX, ROVER_RX, n)[2])
    for fn in (_core._testing.bistatic_path_m, bistatic_path_m):
        with pytest.raises(ValueError, match="distance_m"):
            fn(np.array([2.0, nearest - 1e-3]), ROVER_TX, ROVER_RX, n)


def test_unit_normal_is_normalised_and_exact_for_plus_x():
    assert unit_normal([1e-300, 0, 0]).tolist() == [1.0, 0.0, 0.0]
    assert np.linalg.norm(unit_normal([3.0, -4.0, 12.0])) == pytest.approx(1.0, abs=1e-15)


# --- configuration and recording ------------------------------------------------------------


def test_config_radar_target_normal_parses_round_trips_and_validates():
    import tomllib

    cfg = config_from_dict({"radar": {"target_normal": [1, 0.5, 0]}}, "c.toml")
    assert cfg.radar.target_normal == (1.0, 0.5, 0.0)
    assert cfg.core_kwargs([5])["target_normal"] == [1.0, 0.5, 0.0]
    assert config_from_dict(tomllib.loads(cfg.to_toml())) == cfg
    assert PipelineConfig().core_kwargs([5])["target_normal"] == [1.0, 0.0, 0.0]
    assert "radar" not in PipelineConfig().to_dict()
    for bad in ([0, 0, 0], [1, 2], [1, "x", 0], [1, math.nan, 0], [True, 0, 0], 3.0):
        with pytest.raises(ConfigError, match=r"c\.toml: radar\.target_normal"):
            config_from_dict({"radar": {"target_normal": bad}}, "c.toml")
    with pytest.raises(ConfigError, match=r"c\.toml: unknown key radar\.normal"):
        config_from_dict({"radar": {"normal": [1, 0, 0]}}, "c.toml")
    with pytest.raises(ConfigError, match=r"c\.toml: \[radar\] must be a table"):
        config_from_dict({"radar": 1}, "c.toml")


def test_precedence_config_then_recording_then_plus_x():
    assert RadarConfig().target_normal_for(None) == (1.0, 0.0, 0.0)
    assert RadarConfig().target_normal_for(np.array([0.0, 1.0, 0.0])) == (0.0, 1.0, 0.0)
    assert RadarConfig((1, 0, 1)).target_normal_for(np.array([0.0, 1.0, 0.0])) == (1.0, 0.0, 1.0)


def test_recording_attribute_round_trips_and_is_checked(tmp_path):
    rec = simulate("traj1-approach", 1, duration_s=0.2)
    np.testing.assert_array_equal(rec.target_normal, [1.0, 0.0, 0.0])
    tilted_rec = dataclasses.replace(rec, target_normal=np.array([0.9, 0.1, 0.0]))
    write_recording(tmp_path / "t.h5", tilted_rec)
    np.testing.assert_array_equal(read_recording(tmp_path / "t.h5").target_normal, [0.9, 0.1, 0])
    write_recording(tmp_path / "n.h5", dataclasses.replace(rec, target_normal=None))
    with h5py.File(tmp_path / "n.h5") as f:
        assert "target_normal" not in f.attrs
    assert read_recording(tmp_path / "n.h5").target_normal is None
    for bad in ([0.0, 0.0, 0.0], [1.0, np.nan, 0.0], [1.0, 0.0]):
        with h5py.File(tmp_path / "t.h5", "a") as f:
            f.attrs["target_normal"] = np.array(bad)
        with pytest.raises(RecordingFormatError, match=r"t\.h5: target_normal"):
            read_recording(tmp_path / "t.h5")
    with pytest.raises(RecordingFormatError, match="target_normal"):
        dataclasses.replace(rec, target_normal=np.zeros(3)).validate()


# --- the simulator's tilted plate ------------------------------------------------------------


def test_tilted_plate_specular_path_and_scatterers_use_one_plane():
    spec = EXTRA_SCENES["tilted-wall"]
    plate = spec.environment.plate
    assert plate.tilt_deg == 15.0
    n = plate.normal
    d = np.array([1.6, 3.0, 4.8])
    paths = propagation_paths(
        spec.environment,
        d,
        tx_position_m=ROVER_TX,
        rx_position_m=ROVER_RX,
        mount_height_m=0.25,
        floor_bounces=False,
        static_clutter=False,
    )
    plate_l = paths.length_m[:, paths.kind == PATH_PLATE][:, 0]
    np.testing.assert_allclose(plate_l, bistatic_path_m(d, ROVER_TX, ROVER_RX, n), atol=1e-12)
    # an attached scatterer on the face (dx = 0, the left edge) lies on the plane n . p = d:
    # its bistatic path is |s - tx| + |s - rx| with s on that plane
    x_robot = plate.robot_x_m(d)
    edge = np.array(plate.attached_m[0])
    s_world = np.array([plate.x_m, 0.0, 0.0]) + edge[1] * np.array([-n[1], n[0], 0.0])
    s_world = s_world + np.array([0.0, 0.0, edge[2]])
    s = s_world - np.stack([x_robot, np.zeros(3), np.full(3, 0.25)], axis=1)
    np.testing.assert_allclose(s @ n, d, atol=1e-12)
    expect = np.linalg.norm(s - ROVER_TX, axis=1) + np.linalg.norm(s - ROVER_RX, axis=1)
    got = paths.length_m[:, paths.kind == PATH_TARGET_SCATTERER][:, 0]
    np.testing.assert_allclose(got, expect, atol=1e-12)


def test_untilted_plate_paths_are_unchanged_bit_for_bit():
    """Tilt 0 keeps the perpendicular arithmetic: M_p(x, y, z) = (2d - x, y, z) exactly."""
    env = SCENES["traj1-approach"].environment
    d = np.linspace(1.3, 5.6, 7)
    paths = propagation_paths(
        env, d, tx_position_m=ROVER_TX, rx_position_m=ROVER_RX, mount_height_m=0.25
    )
    old = np.sqrt((2.0 * d - ROVER_TX[0]) ** 2 + ROVER_TX[1] ** 2 + ROVER_TX[2] ** 2)
    np.testing.assert_array_equal(paths.length_m[:, paths.kind == PATH_PLATE][:, 0], old)


# --- tracking a wall met at 15 degrees -------------------------------------------------------


def _errors_m(trk, rec) -> np.ndarray:
    """The track's signed errors as the evaluation counts them (first moving second out)."""
    gt = rec.ground_truth
    return track_errors(trk.t_s, trk.distance_m, gt.t_s, gt.distance_m).valid_error_m


#: Plate, floor bounces and receiver noise only: no clutter, diffuse scatterers or plate edges,
#: so a tilted and a perpendicular scene differ in their geometry alone.
BARE = dataclasses.replace(
    RadarModel(), static_clutter=False, diffuse_count=0, target_scatterers=False
)


def _bare_pair(seed: int, duration_s: float = 8.0):
    """traj1-approach (3 s at 5.6 m, then 0.5 m/s) in the bare room: the 4 m wall panel turned
    15 degrees, and the panel perpendicular with its reflectivity scaled to the turned panel's
    echo (antenna gains off-axis: about -0.5 dB), same radar seed: the same echo SNR."""
    spec = SCENES["traj1-approach"]
    wall = tilted(spec, 15.0)
    d = spec.distance_m(np.linspace(0.0, duration_s, 50))
    ratio = np.mean(specular_echo_amplitude(d, BARE, wall.environment)) / np.mean(
        specular_echo_amplitude(d, BARE, tilted(spec, 0.0).environment)
    )
    assert -0.6 < 20.0 * np.log10(ratio) < -0.4  # g(cos 15 deg)^2 of the forward antennas
    panel = dataclasses.replace(WALL_PANEL, reflectivity=WALL_PANEL.reflectivity * ratio)
    flat = simulate(tilted(spec, 0.0, panel), seed, duration_s=duration_s, radar=BARE)
    return flat, simulate(wall, seed, duration_s=duration_s, radar=BARE)


def test_a_wall_at_15_degrees_tracks_as_the_perpendicular_one_when_the_normal_is_named():
    """Geometry alone, at matched echo SNR, pooled over three radar seeds and two filter
    seeds: the turned wall with its normal named tracks within 1.5 mm MAE and 2 mm bias of the
    perpendicular one (their per-seed spread is ~1 mm); taken as +x it is biased by d_x(L) -
    d_n(L) (+3.2 mm of coarse range) and its MAE grows by more than 1 mm: the test fails if the
    normal is lost. (Measured: +4.6 mm of bias and +3.3 mm of MAE; with filter seed 0 alone
    the bias difference ranged over +2.7..+6.6 mm for filter seeds 0-3 once the continuity
    test counted the track's motion, hence the two seeds; +2.0 and +1.5 mm at seed 0 before
    that, +5.6 and +4.5 mm before the companion echoes: in this bare room the numpy ranger
    marks companions at -0.45..-0.4 and +0.35..+0.45 m, the pulse's sidelobes (~2.9 bins of
    path either side) and the plate's floor paths, which no longer enter the range term.)
    The velocity is the rate along the normal (0.5 m/s), not the robot's speed along x
    (0.5 / cos 15 = 0.518 m/s)."""
    flat_e, named_e, plus_x_e = [], [], []
    spec = SCENES["traj1-approach"]
    for seed, filter_seed in itertools.product((1, 2, 3), (0, 1)):
        rec_flat, rec_wall = _bare_pair(seed)
        unnamed = dataclasses.replace(rec_wall, target_normal=None)
        named = PipelineConfig(radar=RadarConfig(tuple(rec_wall.target_normal)))
        flat_e.append(_errors_m(track(rec_flat, seed=filter_seed), rec_flat))
        trk_named = track(unnamed, named, seed=filter_seed)
        named_e.append(_errors_m(trk_named, rec_wall))
        plus_x_e.append(_errors_m(track(unnamed, seed=filter_seed), rec_wall))
        moving = (trk_named.t_s > 4.0) & (trk_named.t_s < 7.9)  # at 0.5 m/s from 3.33 s on
        v_true = spec.velocity_mps(trk_named.t_s[moving])
        assert np.all(np.abs(v_true + 0.5) < 1e-9)
        assert abs(np.mean(trk_named.velocity_mps[moving]) + 0.5) < 0.005
    flat, named, plus_x = (
        ErrorStats.from_errors(np.concatenate(e)) for e in (flat_e, named_e, plus_x_e)
    )
    print(
        f"MAE/AE90/bias: perpendicular {flat.mae_cm:.2f}/{flat.ae90_cm:.2f}/{flat.bias_cm:+.2f} cm,"
        f" 15 deg named {named.mae_cm:.2f}/{named.ae90_cm:.2f}/{named.bias_cm:+.2f} cm, "
        f"taken as +x {plus_x.mae_cm:.2f}/{plus_x.ae90_cm:.2f}/{plus_x.bias_cm:+.2f} cm"
    )
    assert flat.mae_cm < 1.0 and named.mae_cm < 1.0
    assert abs(named.mae_cm - flat.mae_cm) < 0.15
    assert abs(named.ae90_cm - flat.ae90_cm) < 0.3
    assert abs(named.bias_cm - flat.bias_cm) < 0.2
    assert plus_x.mae_cm > named.mae_cm + 0.1
    assert 0.1 < plus_x.bias_cm - named.bias_cm < 0.6


def test_a_wall_at_15_degrees_in_the_benchmark_hall_and_where_the_normal_comes_from():
    """In the benchmark hall the turned wall puts the robot elsewhere among the diffuse
    scatterers (x = 7 - d / cos 15), so its multipath is another draw (benches/tilted_wall.py
    pools several halls); here: same accuracy class, the recording's normal is used, a
    config naming +x overrides it and is worse."""
    duration = 8.0
    wall = EXTRA_SCENES["tilted-wall"]
    flat = tilted(SCENES["traj1-approach"], 0.0)  # the same wall panel, perpendicular to x
    rec_flat = simulate(flat, wall.default_seed, duration_s=duration)
    rec_wall = simulate(wall, wall.default_seed, duration_s=duration)
    n = tuple(float(x) for x in rec_wall.target_normal)
    assert n == pytest.approx((math.cos(math.radians(15)), math.sin(math.radians(15)), 0.0))
    unnamed = dataclasses.replace(rec_wall, target_normal=None)
    named = PipelineConfig(radar=RadarConfig(n))

    flat_s = ErrorStats.from_errors(_errors_m(track(rec_flat, seed=0), rec_flat))
    trk_named = track(unnamed, named, seed=0)
    trk_plus_x = track(unnamed, seed=0)
    named_s = ErrorStats.from_errors(_errors_m(trk_named, rec_wall))
    plus_x_s = ErrorStats.from_errors(_errors_m(trk_plus_x, rec_wall))
    np.testing.assert_array_equal(track(rec_wall, seed=0).distance_m, trk_named.distance_m)
    plus_x = PipelineConfig(radar=RadarConfig((1.0, 0.0, 0.0)))
    np.testing.assert_array_equal(track(rec_wall, plus_x, seed=0).distance_m, trk_plus_x.distance_m)
    assert named_s.mae_cm < 2.0 and flat_s.mae_cm < 2.0
    assert plus_x_s.mae_cm > named_s.mae_cm
    # (d_x(L) - d_n(L) predicts +0.32 cm; one draw of the hall's multipath: at least a third)
    assert plus_x_s.bias_cm - named_s.bias_cm > 0.1


def test_tilted_takes_another_hall_and_keeps_the_benchmark_hall_by_default():
    spec = SCENES["traj1-approach"]
    default, other = tilted(spec, 15.0), tilted(spec, 15.0, hall_seed=3)
    assert (
        default.environment.name == "hall(seed=2025)" and other.environment.name == "hall(seed=3)"
    )
    np.testing.assert_array_equal(default.environment.clutter_m, other.environment.clutter_m)
    assert not np.array_equal(default.environment.diffuse_m, other.environment.diffuse_m)
    assert other.environment.plate == default.environment.plate
    assert default.name == "traj1-approach-tilt15deg" and other.name.endswith("-hall3")


def test_phase_likelihood_core_and_twin_agree_on_tilted_planes():
    """The filter's phase term -2 pi (L(d) - L(prev_d)) / lambda with the plane's own L."""
    rng = np.random.default_rng(15)
    d = rng.uniform(1.0, 6.0, 400)
    prev = d + rng.normal(0.0, 0.004, 400)
    prev[::7] = np.nan
    for tilt_deg in (0.0, 15.0, -40.0):
        t = math.radians(tilt_deg)
        n = [math.cos(t), math.sin(t), 0.1]
        args = (d, prev, 0.7, 0.0462, 0.3, ROVER_TX, ROVER_RX)
        got = _core._testing.pf_log_likelihood_phase(*args, n)
        want = reference.pf_log_likelihood_phase(*args, n)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # the normal reaches it: a tilted plane's phase term differs from +x's
    plus_x = _core._testing.pf_log_likelihood_phase(*args)
    assert np.max(np.abs(plus_x - got)) > 1e-3


def test_numpy_reference_tracks_the_bare_tilted_wall_like_the_core():
    """The numpy twin, given the normal by the recording, tracks the turned wall as the core
    does (different generators: the twin's statistics must fall within the spread of the
    core's over five filter seeds, widened by 0.15 cm; the normal dropped moves the bias by
    ~0.3 cm)."""
    _, rec = _bare_pair(1, duration_s=3.0)  # 3 s still at 5.6 m
    ref = reference.ReferenceRanger.for_recording(rec, "ABCD", seed=1)
    est = np.array([row["distance_m"] for row in ref.process_recording(rec)])
    gt = rec.ground_truth
    keep = rec.t_s >= 1.0
    truth = truth_at(rec.t_s, gt.t_s, gt.distance_m)[keep]
    ref_s = ErrorStats.from_errors(est[keep] - truth)
    core = [ErrorStats.from_errors(track(rec, seed=s).distance_m[keep] - truth) for s in range(5)]
    assert ref_s.mae_cm < 1.0 and all(c.mae_cm < 1.0 for c in core)
    for field in ("bias_cm", "mae_cm"):
        lo, hi = min(getattr(c, field) for c in core), max(getattr(c, field) for c in core)
        assert lo - 0.15 < getattr(ref_s, field) < hi + 0.15, (field, getattr(ref_s, field), lo, hi)


def test_reference_ranger_and_core_agree_on_a_tilted_wall():
    rec = simulate("tilted-wall", duration_s=0.8)
    trk = track(rec, stages="A")
    rows = reference.ReferenceRanger.for_recording(rec, "A").process_recording(rec)
    np.testing.assert_allclose(
        trk.coarse_distance_m, [r["coarse_distance_m"] for r in rows], rtol=1e-6, atol=1e-9
    )
    # and the normal matters: taken as +x the coarse ranges move by d_x(L) - d_n(L)
    flat_cfg = PipelineConfig(radar=RadarConfig((1.0, 0.0, 0.0)))
    shift = track(rec, flat_cfg, stages="A").coarse_distance_m - trk.coarse_distance_m
    # (the wall's ranges at 3-6 m; the side-test CFAR's strongest peak is at times the radar's
    # own floor bounce at ~0.55 m, where the shift is another)
    ok = np.isfinite(shift) & (trk.coarse_distance_m > 2.0)
    assert ok.any()
    n = rec.target_normal
    path = bistatic_path_m(np.array([3.0]), rec.tx_position_m, rec.rx_position_m, n)
    expect = distance_from_path_m(path, rec.tx_position_m, rec.rx_position_m)[0] - 3.0
    np.testing.assert_allclose(shift[ok], expect, atol=2e-4)  # about +3.2 mm at 3-6 m


@pytest.mark.parametrize("bad", [[0.0, 0.0, 0.0], [1.0, 0.0], ["a", "b", "c"], [math.nan, 1, 0]])
def test_ranger_refuses_bad_normals_with_input_error(bad):
    from uwbphase.errors import InputError

    with pytest.raises(InputError, match="target_normal"):
        Ranger({5: 6489.6e6}, ROVER_TX, ROVER_RX, 1.0016e-9, target_normal=bad)


def test_cli_track_takes_the_normal_from_the_config(tmp_path, capsys):
    from uwbphase.cli import main
    from uwbphase.io import read_track_csv

    main(["simulate", "--list"])
    assert "tilted-wall" in capsys.readouterr().out
    rec = dataclasses.replace(simulate("tilted-wall", duration_s=1.5), target_normal=None)
    write_recording(tmp_path / "r.h5", rec)
    n = (math.cos(math.radians(15)), math.sin(math.radians(15)), 0.0)
    (tmp_path / "c.toml").write_text(f"[radar]\ntarget_normal = [{n[0]!r}, {n[1]!r}, 0]\n")
    out = tmp_path / "t.csv"
    args = ["track", str(tmp_path / "r.h5"), "-o", str(out), "--config", str(tmp_path / "c.toml")]
    assert main([*args, "-q"]) == 0
    expect = track(rec, PipelineConfig(radar=RadarConfig(n)), seed=0).distance_m
    np.testing.assert_array_equal(read_track_csv(out)["distance_m"], expect)
    (tmp_path / "bad.toml").write_text("[radar]\ntarget_normal = [0, 0, 0]\n")
    assert main([*args[:-1], str(tmp_path / "bad.toml"), "-q"]) == 2
    assert "bad.toml: radar.target_normal: expected a non-zero vector" in capsys.readouterr().err
    write_recording(tmp_path / "n.h5", dataclasses.replace(rec, target_normal=np.array(n)))
    assert main(["info", str(tmp_path / "n.h5")]) == 0
    assert "target normal   [0.9659, 0.2588, 0.0]" in capsys.readouterr().out
