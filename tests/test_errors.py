"""Every public function and method, called with bad arguments, raises uwbphase.UwbPhaseError.

The table below has one or more bad calls for each callable in ``uwbphase.__all__`` and for each
public method of the public classes; a test fails when a new public name has no entry, so the
promise "``except uwbphase.UwbPhaseError`` catches every bad-input error" stays checked.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable

import numpy as np
import pytest

import uwbphase
from synthetic import FREQ, RX, TX, point_target_recording

NAN = math.nan
BAD_ARRAY = "not an array"


@pytest.fixture(scope="module")
def rec():
    return point_target_recording(lambda t: np.full_like(np.asarray(t, float), 3.0), duration_s=0.2)


def _ranger(rec):
    return uwbphase.Ranger.for_recording(rec)


def _pf():
    return uwbphase.ParticleFilter([FREQ[5]], TX, RX)


def _track(rec):
    return uwbphase.track(rec, stages="A")


# name -> bad calls, each a function of the fixture recording and a scratch directory
BAD_CALLS: dict[str, list[Callable]] = {
    # functions
    "bistatic_path_m": [
        lambda r, p: uwbphase.bistatic_path_m(1.0, [0.0, 0.0], RX),
        lambda r, p: uwbphase.bistatic_path_m(BAD_ARRAY, TX, RX),
    ],
    "distance_from_path_m": [
        lambda r, p: uwbphase.distance_from_path_m(1.0, TX, [1.0]),
        lambda r, p: uwbphase.distance_from_path_m(BAD_ARRAY, TX, RX),
    ],
    "upsample": [
        lambda r, p: uwbphase.upsample(np.zeros(8, complex), 0),
        lambda r, p: uwbphase.upsample(BAD_ARRAY),
        lambda r, p: uwbphase.upsample(np.zeros(8, complex), "4"),
    ],
    "cfar_detect": [
        lambda r, p: uwbphase.cfar_detect(np.ones(30, complex), factor=0),
        lambda r, p: uwbphase.cfar_detect(np.ones(30, complex), guard_bins=-1),
        lambda r, p: uwbphase.cfar_detect(np.ones(30, complex), threshold=NAN),
        lambda r, p: uwbphase.cfar_detect(np.ones(30, complex), smoothing="x"),
        lambda r, p: uwbphase.cfar_detect(np.ones((2, 30), complex)),
    ],
    "find_los": [
        lambda r, p: uwbphase.find_los(np.ones(30, complex), factor=0),
        lambda r, p: uwbphase.find_los(np.ones(30, complex), relative_threshold=NAN),
        lambda r, p: uwbphase.find_los(np.ones(30, complex), before_bins=None),
        lambda r, p: uwbphase.find_los(BAD_ARRAY),
    ],
    "confidence": [
        lambda r, p: uwbphase.confidence([1.0, 2.0], slope_per_db=math.inf),
        lambda r, p: uwbphase.confidence([1.0], midpoint_db=NAN),
        lambda r, p: uwbphase.confidence(BAD_ARRAY),
        lambda r, p: uwbphase.confidence([1.0], slope_per_db="x"),
    ],
    "wavelength_m": [
        lambda r, p: uwbphase.wavelength_m(0.0),
        lambda r, p: uwbphase.wavelength_m("x"),
    ],
    "load_config": [
        lambda r, p: uwbphase.load_config(p / "missing.toml"),
        lambda r, p: uwbphase.load_config(_write(p / "bad.toml", "stages = 3\n")),
        lambda r, p: uwbphase.load_config(_write(p / "broken.toml", "[[[\n")),
    ],
    "open_recording": [
        lambda r, p: uwbphase.open_recording(p / "missing.h5"),
        lambda r, p: uwbphase.open_recording(_write(p / "text.h5", "not hdf5")),
    ],
    "read_recording": [
        lambda r, p: uwbphase.read_recording(p / "missing.h5"),
        lambda r, p: uwbphase.read_recording(_write(p / "text.h5", "not hdf5")),
    ],
    "read_decaranging": [
        lambda r, p: uwbphase.read_decaranging(p / "missing.log"),
        lambda r, p: uwbphase.read_decaranging(_write(p / "empty.log", "")),
        lambda r, p: uwbphase.read_decaranging(_write(p / "x.log", "hello\n"), channel=-1),
    ],
    "write_recording": [
        lambda r, p: uwbphase.write_recording(p / "r.h5", "not a recording"),
        lambda r, p: uwbphase.write_recording(p / "r.h5", r, compression="zip"),
        lambda r, p: uwbphase.write_recording(p / "r.h5", r, extra_datasets={"/abs": [1]}),
    ],
    "write_track_csv": [
        lambda r, p: uwbphase.write_track_csv(p / "t.csv", {"a": [1.0], "b": [1.0, 2.0]}),
        lambda r, p: uwbphase.write_track_csv(p / "t.csv", {}),
        lambda r, p: uwbphase.write_track_csv(p / "t.csv", "not a mapping"),
    ],
    "simulate": [
        lambda r, p: uwbphase.simulate("no-such-scene"),
        lambda r, p: uwbphase.simulate("static", seed=-1),
        lambda r, p: uwbphase.simulate("static", duration_s=-1.0),
    ],
    "track": [
        lambda r, p: uwbphase.track(r, stages="XYZ"),
        lambda r, p: uwbphase.track(r, method="magic"),
        lambda r, p: uwbphase.track(r, channels=[7]),
        lambda r, p: uwbphase.track(r, seed=-1),
        lambda r, p: uwbphase.track(p / "missing.h5"),
        lambda r, p: uwbphase.track("not a recording object or path"),
        lambda r, p: uwbphase.track(r, chunk_size=0),
    ],
    # classes
    "CfarConfig": [
        lambda r, p: uwbphase.CfarConfig(guard_bins=-1),
        lambda r, p: uwbphase.CfarConfig(threshold="x"),
    ],
    "FilterConfig": [
        lambda r, p: uwbphase.FilterConfig(n_particles=0),
        lambda r, p: uwbphase.FilterConfig(range_std_m=-1.0),
    ],
    "LosConfig": [lambda r, p: uwbphase.LosConfig(relative_threshold=2.0)],
    "PhaseConfig": [lambda r, p: uwbphase.PhaseConfig(association_gate_m=-1.0)],
    "ReliabilityConfig": [lambda r, p: uwbphase.ReliabilityConfig(threshold=2.0)],
    "TrackingConfig": [
        lambda r, p: uwbphase.TrackingConfig(min_support=1.5),
        lambda r, p: uwbphase.TrackingConfig(recovery=1),
        lambda r, p: uwbphase.TrackingConfig(max_speed_mps=-1.0),
    ],
    "CalibrationConfig": [
        lambda r, p: uwbphase.CalibrationConfig({5: 3.0}),
        lambda r, p: uwbphase.CalibrationConfig({"five": 0.01}),
        lambda r, p: uwbphase.CalibrationConfig([0.01]),
    ],
    "CalibrationConfig.offset_m": [lambda r, p: uwbphase.CalibrationConfig().offset_m("x")],
    # the core's states as an enum: a value record, nothing to check
    "TrackState": [],
    "UpsampleConfig": [
        lambda r, p: uwbphase.UpsampleConfig(factor=0),
        lambda r, p: uwbphase.UpsampleConfig(factor="4"),
    ],
    "PipelineConfig": [
        lambda r, p: uwbphase.PipelineConfig(stages="XYZ"),
        lambda r, p: uwbphase.PipelineConfig(cfar="not a CfarConfig"),
    ],
    # result records the package fills in; they hold what they are given and check nothing
    "Detections": [],
    "Estimate": [],
    "Track": [],
    # in-memory containers: built as given, checked by Recording.validate() (and by the writer)
    "GroundTruth": [
        lambda r, p: _with_truth(r, uwbphase.GroundTruth(np.zeros(3), np.zeros(2))).validate(),
        lambda r, p: _with_truth(r, uwbphase.GroundTruth([1.0, 0.0], [3.0, 3.0])).validate(),
    ],
    "Recording": [
        lambda r, p: _recording_like(r, channels="not a mapping"),
        lambda r, p: _recording_like(r, cir_sample_period_s="x"),
        lambda r, p: _recording_like(r, t_s=r.t_s[:2]).validate(),
    ],
    "ParticleFilter": [
        lambda r, p: uwbphase.ParticleFilter([FREQ[5]], TX[:2], RX),
        lambda r, p: uwbphase.ParticleFilter([-1.0], TX, RX),
        lambda r, p: uwbphase.ParticleFilter([FREQ[5]], TX, RX, seed=-1),
        lambda r, p: uwbphase.ParticleFilter([FREQ[5]], TX, RX, config="not a config"),
    ],
    "Ranger": [
        lambda r, p: uwbphase.Ranger({5: FREQ[5]}, TX[:2], RX, 1e-9),
        lambda r, p: uwbphase.Ranger({5: FREQ[5]}, TX, RX, -1.0),
        lambda r, p: uwbphase.Ranger({5: FREQ[5]}, TX, RX, 1e-9, stages="Q"),
        lambda r, p: uwbphase.Ranger({}, TX, RX, 1e-9),
    ],
    # methods
    "FilterConfig.particle_filter_kwargs": [],  # takes no argument: nothing to get wrong
    "GroundTruth.distance_at": [
        lambda r, p: r.ground_truth.distance_at(BAD_ARRAY),
    ],
    "ParticleFilter.initialize": [
        lambda r, p: _pf().initialize(NAN),
        lambda r, p: _pf().initialize("x"),
    ],
    "ParticleFilter.predict": [
        lambda r, p: _pf().predict(1.0),  # before initialize
        lambda r, p: _initialized_pf().predict(-1.0),
        lambda r, p: _initialized_pf().predict("x"),
    ],
    "ParticleFilter.update": [
        lambda r, p: _initialized_pf().update(3, 1.0),
        lambda r, p: _initialized_pf().update(0, np.zeros(17)),
        lambda r, p: _initialized_pf().update(0, [1.0, 2.0], range_weights=[1.0]),
        lambda r, p: _initialized_pf().update(0, BAD_ARRAY),
        lambda r, p: _initialized_pf().update("x", 1.0),
    ],
    "ParticleFilter.resample_if_needed": [],  # no argument
    "ParticleFilter.estimate": [],  # no argument
    "ParticleFilter.particles": [],  # no argument
    "PipelineConfig.paper": [],  # no argument
    "PipelineConfig.replace": [
        lambda r, p: uwbphase.PipelineConfig().replace(no_such_field=1),
        lambda r, p: uwbphase.PipelineConfig().replace(stages="XYZ"),
    ],
    "PipelineConfig.core_kwargs": [],  # internal use: the channels come from a Ranger
    "PipelineConfig.to_dict": [],  # no argument
    "PipelineConfig.to_toml": [],  # no argument
    "Ranger.for_recording": [
        lambda r, p: uwbphase.Ranger.for_recording("not a recording"),
        lambda r, p: uwbphase.Ranger.for_recording(r, channels=[7]),
    ],
    "Ranger.process": [
        lambda r, p: _ranger(r).process(r.cir[0], r.fp_index[0], 7, 0.0),
        lambda r, p: _ranger(r).process(BAD_ARRAY, 0.0, 5, 0.0),
        lambda r, p: _ranger(r).process(r.cir[0], 0.0, 5, NAN),
        lambda r, p: _ranger(r).process(r.cir[0], "x", 5, 0.0),
        lambda r, p: _ranger(r).process(r.cir[0], 0.0, 300, 0.0),
    ],
    "Ranger.process_batch": [
        lambda r, p: _ranger(r).process_batch(r.cir, r.fp_index, r.channel, r.t_s[::-1]),
        lambda r, p: _ranger(r).process_batch(r.cir, r.fp_index[:3], r.channel, r.t_s),
        lambda r, p: _ranger(r).process_batch(BAD_ARRAY, r.fp_index, r.channel, r.t_s),
        lambda r, p: _ranger(r).process_batch(r.cir, r.fp_index, r.channel + 1, r.t_s),
    ],
    "Recording.select": [
        lambda r, p: r.select(np.zeros(3, bool)),
        lambda r, p: r.select([10**9]),
        lambda r, p: r.select(BAD_ARRAY),
    ],
    "Recording.validate": [
        lambda r, p: _broken_recording(r).validate(),
    ],
    "ReliabilityConfig.sigmoid": [],  # any channel: those without an override use the default
    "Track.columns": [],  # no argument
}


def _write(path, text: str):
    path.write_text(text)
    return path


def _initialized_pf():
    pf = _pf()
    pf.initialize(3.0)
    return pf


def _recording_like(r, **changes):
    fields = {
        "t_s": r.t_s,
        "channel": r.channel,
        "cir": r.cir,
        "fp_index": r.fp_index,
        "channels": r.channels,
        "cir_sample_period_s": r.cir_sample_period_s,
        "tx_position_m": r.tx_position_m,
        "rx_position_m": r.rx_position_m,
    }
    return uwbphase.Recording(**{**fields, **changes})


def _with_truth(r, truth):
    return dataclasses.replace(r, ground_truth=truth)


def _broken_recording(r):
    # validate() is the check for arrays changed after construction
    bad = r.select(np.arange(r.n_captures))
    bad.t_s[1] = NAN
    return bad


def public_callables() -> list[str]:
    names = []
    for name in uwbphase.__all__:
        obj = getattr(uwbphase, name)
        if isinstance(obj, type) and issubclass(obj, BaseException) or not callable(obj):
            continue
        names.append(name)
        if isinstance(obj, type):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, classmethod | staticmethod) or inspect.isfunction(member):
                    names.append(f"{name}.{attr}")
    return names


def test_every_public_callable_has_bad_calls_listed():
    missing = sorted(set(public_callables()) - set(BAD_CALLS))
    assert not missing, f"add bad calls for {missing} to BAD_CALLS"
    stale = sorted(set(BAD_CALLS) - set(public_callables()))
    assert not stale, f"{stale} are not public any more"


CASES = [(name, i) for name, calls in BAD_CALLS.items() for i in range(len(calls))]


@pytest.mark.parametrize(("name", "i"), CASES, ids=[f"{n}-{i}" for n, i in CASES])
def test_bad_input_raises_uwbphase_error(name, i, rec, tmp_path):
    with pytest.raises(uwbphase.UwbPhaseError) as info:
        BAD_CALLS[name][i](rec, tmp_path)
    # one line naming the argument or the file and what is wrong
    message = str(info.value)
    assert message and "\n" not in message.strip()


def test_core_errors_are_the_errors_module_classes():
    from uwbphase import _core
    from uwbphase.errors import InputError

    with pytest.raises(InputError) as info:
        _core.upsample(np.zeros(4, complex), 0)
    assert type(info.value) is InputError and isinstance(info.value, ValueError)
    assert str(info.value) == "factor: expected an integer >= 1, got 0"
