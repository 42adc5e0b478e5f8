"""Physics and code tests of the built-in DW3000 bistatic radar simulator (uwbphase.simulator)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uwbphase.constants import (
    CHANNEL_CENTER_FREQUENCY_HZ,
    DW_CIR_SAMPLE_PERIOD_S,
    SPEED_OF_LIGHT_AIR_MPS,
    wavelength_m,
)
from uwbphase.simulator import SCENES, RadarModel, list_scenes, simulate, simulate_plate

TX = np.array([0.186, 0.0, 0.181])
BIN_M = SPEED_OF_LIGHT_AIR_MPS * DW_CIR_SAMPLE_PERIOD_S  # path length per CIR bin, ~0.30 m


def wrap(x):
    return (np.asarray(x) + np.pi) % (2.0 * np.pi) - np.pi


def plate_path_m(d):
    # L(d) = sqrt((2d - tx_x - rx_x)^2 + (tx_y - rx_y)^2 + (tx_z - rx_z)^2), rx = 0
    return np.sqrt((2.0 * np.asarray(d) - TX[0]) ** 2 + TX[1] ** 2 + TX[2] ** 2)


def parabolic(a, k):
    den = a[k - 1] - 2.0 * a[k] + a[k + 1]
    return k + (0.0 if den == 0 else float(np.clip(0.5 * (a[k - 1] - a[k + 1]) / den, -0.5, 0.5)))


def los_and_target_bins(cir, fp, min_excess_bins=3.0):
    """Per capture: LOS bin (argmax in [fp - 2, fp + 4]) and strongest bin after LOS + margin."""
    a = np.abs(cir)
    los = np.empty(len(cir), dtype=int)
    tgt = np.empty(len(cir), dtype=int)
    for i in range(len(cir)):
        lo = int(round(fp[i] - 2))
        los[i] = lo + int(np.argmax(a[i, lo : int(round(fp[i] + 4)) + 1]))
        start = los[i] + int(np.ceil(min_excess_bins))
        tgt[i] = start + int(np.argmax(a[i, start:-1]))
    return los, tgt


def clean_radar(**kw):
    return dataclasses.replace(RadarModel().clean(), **kw)


@pytest.mark.parametrize("channel", [5, 9])
def test_quarter_wavelength_move_flips_los_referenced_phase(channel):
    # bistatic: dd = lambda / 4 changes the path by ~lambda / 2, the phase by ~pi
    lam = wavelength_m(CHANNEL_CENTER_FREQUENCY_HZ[channel])
    n = 40
    d0 = 3.7  # away from the Fresnel fades (ch 5 ~2.3 m, ch 9 ~1.4 and ~3.0 m)
    d = np.r_[np.full(n, d0), np.full(n, d0 + lam / 4)]
    rec = simulate_plate(d, np.arange(2 * n) / 125.0, np.full(2 * n, channel), clean_radar(), 1)
    los, tgt = los_and_target_bins(rec.cir, rec.fp_index)
    rows = np.arange(2 * n)
    phi = np.angle(rec.cir[rows, tgt] * np.conj(rec.cir[rows, los]))
    raw = np.angle(rec.cir[rows, tgt])
    before = np.angle(np.mean(np.exp(1j * phi[:n])))
    after = np.angle(np.mean(np.exp(1j * phi[n:])))
    assert abs(abs(wrap(after - before)) - np.pi) < 0.35
    # within each group the referenced phase is stable although the raw phase is random
    assert np.median(np.abs(wrap(phi[:n] - before))) < 0.1
    assert np.median(np.abs(wrap(np.diff(raw[:n])))) > 1.0


def test_static_scene_raw_phase_uniform_los_referenced_stable():
    rec = simulate("static", duration_s=20.0)
    for channel, limit in ((5, 0.15), (9, 0.3)):
        sel = rec.channel == channel
        cir = rec.cir[sel].astype(np.complex128)
        los, tgt = los_and_target_bins(cir, rec.fp_index[sel], min_excess_bins=15)
        rows = np.arange(cir.shape[0])
        # the plate of the static trial sits ~21 bins after the LOS (CIR bin ~28)
        assert 26 <= np.median(tgt) <= 30
        raw = np.angle(cir[rows, tgt])
        ref = np.angle(cir[rows, tgt] * np.conj(cir[rows, los]))
        raw_med = np.median(np.abs(wrap(np.diff(raw))))
        ref_med = np.median(np.abs(wrap(np.diff(ref))))
        assert abs(raw_med - np.pi / 2) < 0.25, raw_med  # uniform on (-pi, pi]: median pi/2
        assert ref_med < limit, (channel, ref_med)


def test_fresnel_fades_differ_between_channels():
    d = np.arange(1.3, 5.6, 0.002)
    n = d.size
    minima = {}
    for channel in (5, 9):
        radar = clean_radar(los_bin_jitter_bins=0.0)
        rec = simulate_plate(d, np.arange(n) / 125.0, np.full(n, channel), radar, 2)
        a = np.abs(rec.cir)
        los_bin = radar.los_bin
        pos = los_bin + (plate_path_m(d) - np.linalg.norm(TX)) / BIN_M
        k = np.round(pos).astype(int)
        amp = np.max(np.stack([a[np.arange(n), k + j] for j in (-1, 0, 1)]), axis=0)
        norm = amp * plate_path_m(d)  # remove the 1/L spreading: what is left is interference
        assert norm.min() < 0.5 * norm.max()  # a deep (> 6 dB) fade in range
        minima[channel] = d[np.argmin(norm)]
    assert abs(minima[5] - minima[9]) > 0.2, minima


@pytest.mark.parametrize("distance_m", [1.8, 3.8, 4.6, 5.6])  # high SNR: outside the fades
def test_strongest_non_los_peak_is_where_geometry_puts_the_plate(distance_m):
    rec = simulate_plate(
        np.full(20, distance_m), np.arange(20) / 125.0, np.tile([5, 9], 10), clean_radar(), 3
    )
    # beyond LOS + 3 bins: past the LOS floor bounce (+2.5 bins)
    los, tgt = los_and_target_bins(rec.cir, rec.fp_index, min_excess_bins=3.0)
    expected_excess = (plate_path_m(distance_m) - np.linalg.norm(TX)) / BIN_M
    for i in range(20):
        a = np.abs(rec.cir[i])
        excess = parabolic(a, tgt[i]) - parabolic(a, los[i])
        assert abs(excess - expected_excess) < 0.5, (i, excess, expected_excess)


def test_reproducible_from_seed_and_trajectory_independent_of_seed():
    a = simulate("traj3-fast", seed=3, duration_s=2.0)
    b = simulate("traj3-fast", seed=3, duration_s=2.0)
    c = simulate("traj3-fast", seed=4, duration_s=2.0)
    for name in ("t_s", "channel", "cir", "fp_index"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.ground_truth.distance_m, b.ground_truth.distance_m)
    assert not np.array_equal(a.cir, c.cir)
    np.testing.assert_array_equal(a.ground_truth.t_s, c.ground_truth.t_s)
    # same trajectory: ground truths differ only by sub-mm MOCAP noise
    assert np.max(np.abs(a.ground_truth.distance_m - c.ground_truth.distance_m)) < 3e-3
    assert a.source == "uwbphase simulator 0.1, scene traj3-fast, seed 3"


def test_recording_layout_and_ground_truth_at_100_hz():
    calls = []
    rec = simulate(
        "traj1-approach", duration_s=3.0, progress=lambda done, tot: calls.append((done, tot))
    )
    n = rec.t_s.shape[0]
    assert rec.cir.shape == (n, 50) and rec.cir.dtype == np.complex64
    assert rec.channel.dtype == np.uint8 and set(rec.channel.tolist()) == {5, 9}
    assert np.all(rec.channel[::2] == 5) and np.all(rec.channel[1::2] == 9)
    assert np.all(np.diff(rec.t_s) >= 0)
    assert abs(np.median(np.diff(rec.t_s)) - 1 / 125) < 1e-4
    assert rec.channels == {5: 6489.6e6, 9: 7987.2e6}
    assert np.allclose(rec.fp_index * 64, np.round(rec.fp_index * 64))
    assert 5.0 <= rec.fp_index.min() and rec.fp_index.max() <= 8.5
    assert calls and calls[-1] == (n, n)
    gt = rec.ground_truth
    assert np.allclose(np.diff(gt.t_s), 0.01)
    assert gt.t_s[0] <= rec.t_s[0] and gt.t_s[-1] >= rec.t_s[-1] - 0.01
    truth = SCENES["traj1-approach"].distance_m(gt.t_s)
    assert np.std(gt.distance_m - truth) < 1e-3


def test_scene_set_ranges_speeds_and_durations():
    scenes = list_scenes()
    assert [s.name for s in scenes][-1] == "static" and len(scenes) == 9
    assert "fine-motion" in SCENES
    lo, hi, speeds = np.inf, -np.inf, []
    for spec in scenes:
        t = np.arange(0.0, spec.duration_s, 0.002)
        d = spec.distance_m(t)
        v = spec.velocity_mps(t)
        acc = spec.trajectory.acceleration_mps2(t)
        assert d.min() >= 1.29 - 1e-9 and d.max() <= 5.65 + 1e-9, spec.name
        assert np.abs(v).max() <= 1.7 + 1e-9 and np.abs(acc).max() <= 2.0 + 1e-9, spec.name
        # the velocity is the derivative of the distance
        np.testing.assert_allclose(np.gradient(d, t)[1:-1], v[1:-1], atol=2e-3)
        if spec.name == "static":
            assert spec.duration_s == 55.0 and np.ptp(d) == 0.0
        else:
            assert 15.0 <= spec.duration_s <= 40.0, spec.name
            speeds.append(np.abs(v))
        lo, hi = min(lo, d.min()), max(hi, d.max())
        rec = simulate(spec, duration_s=0.5)
        assert rec.n_captures == 63 and np.all(np.isfinite(rec.cir))
    assert lo == pytest.approx(1.29) and hi == pytest.approx(5.65)
    speeds = np.concatenate(speeds)
    moving = speeds[speeds > 0.02]
    for a, b in ((0.02, 0.59), (0.59, 0.72), (0.72, 1.71)):
        assert np.mean((moving > a) & (moving <= b)) > 0.03, (a, b)
    assert speeds.max() == pytest.approx(1.7)
    fine = SCENES["fine-motion"].distance_m(np.arange(0, 30, 0.01))
    assert np.ptp(fine) <= 0.25


def test_channel_9_noise_floor_above_channel_5():
    radar = dataclasses.replace(RadarModel().clean(), noise_std=RadarModel().noise_std)
    n = 400
    rec = simulate_plate(np.full(n, 2.0), np.arange(n) / 125.0, np.tile([5, 9], n // 2), radar, 4)
    tail = np.abs(rec.cir[:, 40:])  # plate at bin ~19: the tail is noise only
    floor5 = np.mean(tail[rec.channel == 5])
    floor9 = np.mean(tail[rec.channel == 9])
    assert 20 * np.log10(floor9 / floor5) > 2.0


def test_unknown_scene_lists_known_names():
    with pytest.raises(ValueError, match="traj1-approach.*static"):
        simulate("no-such-scene")


def test_simulate_plate_validates_inputs():
    with pytest.raises(ValueError, match="one length"):
        simulate_plate(np.ones(3), np.zeros(2), np.full(3, 5), RadarModel(), 0)
    with pytest.raises(ValueError, match="not in radar.channels"):
        simulate_plate(np.ones(2), np.zeros(2), np.full(2, 2), RadarModel(), 0)


def test_top_level_simulate_is_the_function():
    # the package is uwbphase.simulator: importing it leaves uwbphase.simulate the function
    import uwbphase
    import uwbphase.simulator

    first = uwbphase.simulate("traj1-approach", 0, duration_s=0.1)
    assert uwbphase.simulate is uwbphase.simulator.simulate
    again = uwbphase.simulate("traj1-approach", 0, duration_s=0.1)
    np.testing.assert_array_equal(first.cir, again.cir)


def test_old_subpackage_name_warns_and_still_works(monkeypatch):
    import importlib
    import sys

    import uwbphase

    # importing a subpackage binds it on the parent: keep the function for the other tests
    monkeypatch.setattr(uwbphase, "simulate", uwbphase.simulate)
    for name in [m for m in sys.modules if m.split(".")[:2] == ["uwbphase", "simulate"]]:
        monkeypatch.delitem(sys.modules, name)
    with pytest.warns(DeprecationWarning, match="uwbphase.simulator"):
        old = importlib.import_module("uwbphase.simulate")
    from uwbphase.simulate.scenes import SCENES as old_scenes

    assert old.SCENES is SCENES and old_scenes is SCENES
    with pytest.warns(DeprecationWarning, match="call the function"):
        rec = old("traj1-approach", 0, duration_s=0.1)
    assert rec.n_captures == simulate("traj1-approach", 0, duration_s=0.1).n_captures
