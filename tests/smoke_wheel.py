"""Smoke test of an installed wheel (run by .ci/smoke-wheel in a fresh venv, not by pytest).

The venv has the lean runtime only (no matplotlib, scipy or Rust toolchain). It simulates a
short scene, tracks it through the `uwbphase track` command, and checks the error against the
simulated truth; it also checks that a command needing an extra says so in one line, and that
tracking imported no plotting or scipy module.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def main() -> int:
    import uwbphase
    from uwbphase import _core
    from uwbphase.io import read_track_csv, write_recording

    core = Path(_core.__file__).name
    assert ".abi3." in core or core.endswith(".pyd"), f"not an abi3 extension: {core}"
    assert shutil.which("cargo") is None, "a Rust toolchain is on PATH"
    cli = Path(sys.executable).with_name("uwbphase")
    with tempfile.TemporaryDirectory() as tmp:
        rec_path, csv_path = Path(tmp) / "approach.h5", Path(tmp) / "track.csv"
        rec = uwbphase.simulate("traj1-approach", 4, duration_s=6.0)
        write_recording(rec_path, rec)
        subprocess.run([str(cli), "track", str(rec_path), "-o", str(csv_path), "-q"], check=True)
        track = read_track_csv(csv_path)
        gt = rec.ground_truth
        truth = np.interp(track["t_s"], gt.t_s, gt.distance_m)
        tail = track["t_s"] > 2.0
        rms_m = float(np.sqrt(np.mean((track["distance_m"][tail] - truth[tail]) ** 2)))
        assert rms_m < 0.05, f"rms error {rms_m:.4f} m"
        # without the [eval] extra, the demo refuses in one line
        demo = subprocess.run(
            [str(cli), "demo", "--quick", "--out", str(Path(tmp) / "report")],
            capture_output=True,
            text=True,
        )
        expect = 'error: uwbphase demo needs the [eval] extra: pip install "uwbphase[eval]"'
        assert demo.returncode == 2 and demo.stderr.strip() == expect, demo.stderr
    heavy = sorted(m for m in ("matplotlib", "scipy") if m in sys.modules)
    assert not heavy, f"tracking imported {heavy}"
    print(
        f"wheel smoke ok: Python {sys.version.split()[0]}, {core}, isa {_core.isa()}, "
        f"{int(tail.sum())} captures tracked, rms error {1000 * rms_m:.1f} mm"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
