"""The lean runtime: tracking without the extras, and a one-line error where one is needed.

Each check runs in a subprocess whose import system refuses matplotlib and scipy, as in an
install without `[eval]` (the wheel smoke test checks the same in a real lean venv).
"""

from __future__ import annotations

import subprocess
import sys

BLOCK = """
import sys
class _Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("matplotlib", "scipy"):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return None
sys.meta_path.insert(0, _Refuse())
"""


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", BLOCK + code], capture_output=True, text=True, timeout=120
    )


def test_tracking_needs_no_extra(tmp_path):
    done = _run(
        "import uwbphase\n"
        "rec = uwbphase.simulate('traj1-approach', 0, duration_s=1.0)\n"
        "trk = uwbphase.track(rec)\n"
        "assert len(trk.distance_m) == rec.n_captures\n"
        "assert not {'matplotlib', 'scipy'} & set(sys.modules)\n"
        "print('ok')\n"
    )
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr


def test_commands_that_need_an_extra_say_so_in_one_line(tmp_path):
    for command, extra in [("demo", "eval"), ("evaluate", "eval")]:
        args = [command, "--out", str(tmp_path / command)]
        if command == "evaluate":
            args.insert(1, str(tmp_path / "missing.h5"))
        done = _run(f"from uwbphase.cli import main; sys.exit(main({args!r}))")
        assert done.returncode == 2
        assert done.stderr.strip() == (
            f'error: uwbphase {command} needs the [{extra}] extra: pip install "uwbphase[{extra}]"'
        )


def test_the_api_names_the_extra_too():
    done = _run(
        "import uwbphase\n"
        "from uwbphase.extras import MissingExtraError\n"
        "rec = uwbphase.simulate('traj1-approach', 0, duration_s=0.2)\n"
        "try:\n"
        "    uwbphase.track(rec, method='giurea')\n"
        "except MissingExtraError as e:\n"
        "    assert isinstance(e, uwbphase.UwbPhaseError)\n"
        "    print(e)\n"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == (
        "track(method='giurea') needs the [eval] extra: pip install \"uwbphase[eval]\""
    )
