"""The CLI on hostile input (issue 14 items 1, 5, 6, 9, 12): one line `error: <file>: <what>`,
warnings for valid but suspicious recordings, and the corpus of past crashers replayed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwbphase.cli import main
from uwbphase.errors import ImportFormatError
from uwbphase.io import Recording, read_decaranging, write_recording

sys.path.insert(0, str(Path(__file__).parent))
from synthetic import point_target_recording  # noqa: E402
from test_io_recording import make_recording  # noqa: E402

CRASHERS = Path(__file__).parent / "data" / "crashers"


def _cli(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, UWBPHASE_PROBE_TIMEOUT_S="3")
    return subprocess.run(
        [sys.executable, "-m", "uwbphase", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


@pytest.mark.parametrize("name", sorted(p.name for p in CRASHERS.glob("*.h5")))
@pytest.mark.parametrize("command", ["info", "track"])
def test_crasher_recordings_give_one_line(tmp_path, name, command):
    path = CRASHERS / name
    argv = [command, str(path)] + (["-o", str(tmp_path / "t.csv")] if command == "track" else [])
    done = _cli(*argv, "-q")
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"error: {path}: ") and done.stderr.count("\n") == 1
    assert "corrupt" in done.stderr or "expected a string" in done.stderr, done.stderr
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("name", sorted(p.name for p in CRASHERS.glob("*.toml")))
def test_crasher_configs_give_one_line(tmp_path, name, capsys):
    rec = tmp_path / "in.h5"
    write_recording(rec, make_recording())
    path = CRASHERS / name
    assert main(["track", str(rec), "-o", str(tmp_path / "t.csv"), "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: ") and err.count("\n") == 1


def test_unknown_channel_error_names_the_file(tmp_path, capsys):
    rec = tmp_path / "in.h5"
    write_recording(rec, make_recording())
    assert main(["track", str(rec), "-o", str(tmp_path / "t.csv"), "--channels", "7"]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {rec}: channels [7] not in the recording (it has [5, 9])\n"


def test_convert_decaranging_on_an_hdf5_file(tmp_path, capsys):
    rec = tmp_path / "in.h5"
    write_recording(rec, make_recording())
    assert main(["convert", "decaranging", str(rec), "-o", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err
    assert "is an HDF5 file (a recording?), not a DecaRanging text log" in err
    assert "channel" not in err
    text = tmp_path / "notes.txt"
    text.write_text("hello\nworld\n")
    with pytest.raises(ImportFormatError, match="not a DecaRanging AllAccum log"):
        read_decaranging(text)
    with pytest.raises(ImportFormatError, match="channel must be an integer"):
        read_decaranging(text, channel=5.7)


def test_fifo_input_is_refused(tmp_path, capsys):
    fifo = tmp_path / "in.h5"
    os.mkfifo(fifo)
    assert main(["info", str(fifo)]) == 2
    assert "is not a regular file" in capsys.readouterr().err


def test_track_warns_about_missing_geometry_and_empty_tracks(tmp_path, capsys):
    rec = point_target_recording(lambda t: 2.0 + 0.1 * t, duration_s=0.4)
    fields = {k: getattr(rec, k) for k in rec.__dataclass_fields__}
    fields.update(tx_position_m=np.zeros(3), rx_position_m=np.zeros(3))
    path = tmp_path / "tag.h5"
    write_recording(path, Recording(**fields))
    assert main(["track", str(path), "-o", str(tmp_path / "t.csv"), "-q"]) == 0
    err = capsys.readouterr().err
    assert f"warning: {path}: tx_position_m equals rx_position_m" in err
    fields.update(
        tx_position_m=rec.tx_position_m,
        rx_position_m=rec.rx_position_m,
        cir=np.zeros_like(rec.cir),
    )
    path = tmp_path / "zero.h5"
    write_recording(path, Recording(**fields))
    assert main(["track", str(path), "-o", str(tmp_path / "t.csv"), "-q"]) == 0
    err = capsys.readouterr().err
    assert "have an all-zero CIR" in err and "the track is all NaN" in err


_LOG_HEADER = b"Mode: 110k, Chan 5, PRF 64M\r\n"
_BLOCK = (
    b"21 4B Rx time = 1.003088395769168e+001 953B8FDBD7\r\n"
    b"RX OK WInd(0735), HLP(0003.3125), PSC(0274)\r\n"
    b"Accum Len 6\r\n" + b"".join(b"%d, %d\r\n" % (k, -k) for k in range(6))
)


@settings(max_examples=150)
@given(
    edits=st.lists(st.tuples(st.integers(0, 10**4), st.binary(max_size=6)), max_size=6),
    blocks=st.integers(0, 3),
)
def test_decaranging_fuzz_raises_only_import_format_errors(tmp_path_factory, edits, blocks):
    data = bytearray(_LOG_HEADER + _BLOCK * blocks)
    for offset, chunk in edits:
        at = offset % (len(data) + 1)
        data[at : at + len(chunk)] = chunk
    path = tmp_path_factory.getbasetemp() / "fuzz.log"
    path.write_bytes(bytes(data))
    try:
        imported = read_decaranging(path)
    except ImportFormatError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
    else:
        imported.recording.validate()
