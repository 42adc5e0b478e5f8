"""Output files under hostile conditions (issue 14 items 3, 15-18): full disks, odd targets,
modes, signals, broken pipes."""

from __future__ import annotations

import contextlib
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from uwbphase.cli import main
from uwbphase.errors import OutputError
from uwbphase.io import write_recording, write_track_csv
from uwbphase.io.atomic import TEMP_SUFFIX, atomic_write_text, check_output_target

sys.path.insert(0, str(Path(__file__).parent))
from test_io_recording import make_recording  # noqa: E402

COLUMNS = {"t_s": np.arange(3.0), "distance_m": np.ones(3), "velocity_mps": np.zeros(3)}


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(TEMP_SUFFIX))


# --- item 3: full disk -----------------------------------------------------------------------


@pytest.fixture
def tiny_fs(tmp_path):
    """A 64 KiB tmpfs (needs root and mount permission; skipped otherwise)."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tiny tmpfs needs root")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_full_disk_write_recording_is_one_error_and_leaves_nothing(tiny_fs):
    rec = make_recording(n=2000, m=16)  # ~300 KB: does not fit
    target = tiny_fs / "rec.h5"
    with pytest.raises(OutputError, match=r"rec.h5: cannot write \(No space left on device"):
        write_recording(target, rec)
    assert list(tiny_fs.iterdir()) == []


def test_full_disk_cli_track_one_line(tiny_fs, tmp_path, capsys):
    src = tmp_path / "in.h5"
    write_recording(src, make_recording(n=2000, m=16))
    assert main(["track", str(src), "-q", "-o", str(tiny_fs / "t.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "t.csv: cannot write (No space left" in err
    assert "Exception ignored" not in err and list(tiny_fs.iterdir()) == []
    big = {k: np.zeros(20000) for k in COLUMNS}
    with pytest.raises(OutputError, match="No space left"):
        write_track_csv(tiny_fs / "t.csv", big)
    assert list(tiny_fs.iterdir()) == []


# --- item 15: modes --------------------------------------------------------------------------


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def test_new_files_follow_the_umask(tmp_path, umask_022):
    write_track_csv(tmp_path / "t.csv", COLUMNS)
    write_recording(tmp_path / "r.h5", make_recording())
    for name in ("t.csv", "r.h5"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644
    os.umask(0o077)
    atomic_write_text(tmp_path / "private.txt", "x")
    assert stat.S_IMODE((tmp_path / "private.txt").stat().st_mode) == 0o600


def test_replaced_file_keeps_its_mode(tmp_path, umask_022):
    target = tmp_path / "t.csv"
    target.write_text("old")
    os.chmod(target, 0o640)
    write_track_csv(target, COLUMNS)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert target.read_text().startswith("t_s,")


# --- item 16: targets ------------------------------------------------------------------------


def test_output_equal_to_input_is_refused_before_the_run(tmp_path, capsys):
    rec = tmp_path / "in.h5"
    write_recording(rec, make_recording())
    before = rec.read_bytes()
    assert main(["track", str(rec), "-o", str(rec), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"error: {rec}: is the input {rec}; choose another output file" in err
    assert rec.read_bytes() == before
    link = tmp_path / "link.h5"
    link.symlink_to(rec)
    assert main(["track", str(rec), "-o", str(link), "-q"]) == 2
    assert "is the input" in capsys.readouterr().err


def test_symlink_target_is_written_through(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    write_track_csv(link, COLUMNS)
    assert link.is_symlink() and real.read_text().startswith("t_s,")


@pytest.mark.parametrize("kind", ["fifo", "device", "empty", "directory", "no_dir"])
def test_odd_targets_refused_with_one_line(tmp_path, kind, capsys):
    rec = tmp_path / "in.h5"
    write_recording(rec, make_recording())
    target = {
        "fifo": tmp_path / "out.fifo",
        "device": Path("/dev/null"),
        "empty": "",
        "directory": tmp_path,
        "no_dir": tmp_path / "missing" / "out.csv",
    }[kind]
    if kind == "fifo":
        os.mkfifo(target)
    needle = {
        "fifo": "is a FIFO, not a regular file",
        "device": "is a character device, not a regular file",
        "empty": "'': empty output file name",
        "directory": "is a directory",
        "no_dir": f"output directory {tmp_path / 'missing'} does not exist",
    }[kind]
    with pytest.raises(OutputError, match=needle):
        check_output_target(target)
    t0 = time.perf_counter()
    assert main(["track", str(rec), "-o", str(target), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and needle in err and err.count("\n") == 1
    assert TEMP_SUFFIX not in err
    assert time.perf_counter() - t0 < 30
    if kind == "fifo":
        assert stat.S_ISFIFO(os.stat(target).st_mode)  # not replaced by a regular file


# --- item 17: signals and stale temporary files -----------------------------------------------


def test_stale_temp_files_of_dead_processes_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".t.csv.{dead.pid}-0123abcd{TEMP_SUFFIX}"
    stale.write_text("partial")
    alive = tmp_path / f".t.csv.{os.getppid()}-0123abcd{TEMP_SUFFIX}"
    alive.write_text("someone is writing")
    other = tmp_path / f".other.csv.{dead.pid}-0123abcd{TEMP_SUFFIX}"
    other.write_text("another target's")
    write_track_csv(tmp_path / "t.csv", COLUMNS)
    assert not stale.exists() and alive.exists() and other.exists()


_SLOW_WRITER = """
import sys, time
from uwbphase.cli import main
import uwbphase.io.track_csv as tc
real = tc.atomic_path
import contextlib
@contextlib.contextmanager
def slow(path, **kw):
    with real(path) as tmp:
        tmp.write_text("partial")
        print("writing", flush=True)
        time.sleep(60)
        yield tmp
tc.atomic_path = slow
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_cleans_up_like_sigint(tmp_path, signum):
    rec = tmp_path / "in.h5"
    write_recording(rec, make_recording())
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            _SLOW_WRITER,
            "track",
            str(rec),
            "-q",
            "-o",
            str(tmp_path / "t.csv"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "writing"
        assert _leftovers(tmp_path)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=30)
    finally:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
    assert proc.returncode == (143 if signum == signal.SIGTERM else 130)
    assert "Traceback" not in err and err.startswith("error: ")
    assert _leftovers(tmp_path) == [] and not (tmp_path / "t.csv").exists()


# --- item 18: broken pipe --------------------------------------------------------------------


def test_broken_pipe_ends_quietly(tmp_path):
    rec = tmp_path / "in.h5"
    write_recording(rec, make_recording())
    # `uwbphase info rec | head -1`: stdout closed after the first line
    code = (
        "import sys, os\n"
        "from uwbphase.cli import main\n"
        "r, w = os.pipe(); os.close(r); os.dup2(w, 1)\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, "info", str(rec)], capture_output=True, text=True, timeout=60
    )
    assert done.stderr == "" and done.returncode == 141
