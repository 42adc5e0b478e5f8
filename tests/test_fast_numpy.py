"""benches/fast_numpy.py does the reference's work: stage A exactly, the track statistically.

(The bench's honest ratio is only honest if the fast version computes the same thing.)
"""

from __future__ import annotations

import numpy as np

from uwbphase import simulate
from uwbphase.bench import _fast_numpy_module
from uwbphase.config import CfarConfig, PipelineConfig
from uwbphase.reference import ReferenceRanger


def test_fast_numpy_matches_the_reference():
    fast_numpy = _fast_numpy_module()
    assert fast_numpy is not None, "run from the checkout: benches/fast_numpy.py"
    rec = simulate("traj1-approach", 2, duration_s=4.0)
    channels = sorted(rec.channels)
    args = (
        channels,
        [rec.channels[c] for c in channels],
        rec.tx_position_m,
        rec.rx_position_m,
        rec.cir_sample_period_s,
        "ABCD",
    )
    # the fast version is the cell-averaging pipeline before the robustness work (the bench
    # compares the cost of the same kind of work): compare it on the CA-CFAR
    kwargs = PipelineConfig(cfar=CfarConfig(side_ratio=0.0, resolve_merged=False)).core_kwargs(
        channels
    )
    fast = fast_numpy.FastNumpyRanger(*args, seed=1, **kwargs)
    ref = ReferenceRanger(*args, seed=1, **kwargs)
    z_fast, z_ref, d_fast, d_ref = [], [], [], []
    for i in range(rec.n_captures):
        inputs = (float(rec.fp_index[i]), int(rec.channel[i]), float(rec.t_s[i]))
        out = fast.process(rec.cir[i], *inputs)
        r = ref.process(rec.cir[i].astype(np.complex128), *inputs)
        z_fast.append(out[0])
        z_ref.append(r["coarse_distance_m"])
        d_fast.append(out[2])
        d_ref.append(r["distance_m"])
    # stage A is deterministic: the same coarse ranges
    np.testing.assert_allclose(z_fast, z_ref, rtol=0, atol=1e-12)
    # stage D: another generator's draws, so the same accuracy, not the same numbers
    gt = rec.ground_truth
    truth = np.interp(rec.t_s, gt.t_s, gt.distance_m)
    tail = slice(rec.n_captures // 4, None)
    rms = [
        float(np.sqrt(np.mean((np.asarray(d)[tail] - truth[tail]) ** 2))) for d in (d_fast, d_ref)
    ]
    assert rms[0] < 0.05, rms
    assert abs(rms[0] - rms[1]) < 0.01, rms
