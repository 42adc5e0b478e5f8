"""DecaRanging AllAccum importer: the three real DW1000 logs and synthetic broken logs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uwbphase.constants import DW_CIR_SAMPLE_PERIOD_S
from uwbphase.errors import ImportFormatError
from uwbphase.io import DW1000_TIMER_PERIOD_S, read_decaranging, read_recording, write_recording

# file -> ("Accum Len" blocks, imported "RX OK" blocks) of the shipped 40-block excerpts
REAL_COUNTS = {"1.log": (40, 40), "3.log": (40, 39), "6.log": (40, 39)}


@pytest.mark.parametrize("name", sorted(REAL_COUNTS))
def test_real_logs(real_logs: Path, name: str) -> None:
    result = read_decaranging(real_logs / name)
    n_blocks, n_ok = REAL_COUNTS[name]
    rec = result.recording
    assert result.n_blocks == n_blocks
    assert rec.n_captures == n_ok
    assert result.n_skipped == n_blocks - n_ok
    assert result.skipped == ({"rx_error": n_blocks - n_ok} if n_blocks > n_ok else {})
    assert rec.cir.shape == (n_ok, 1016) and rec.cir.dtype == np.complex64
    assert set(rec.channel.tolist()) == {2}
    assert rec.channels == {2: 3993.6e6}
    assert rec.cir_sample_period_s == DW_CIR_SAMPLE_PERIOD_S
    np.testing.assert_array_equal(rec.tx_position_m, np.zeros(3))
    np.testing.assert_array_equal(rec.rx_position_m, np.zeros(3))
    assert "tag-based, no radar geometry" in rec.source and name in rec.source
    # first path near sample 745 of the 1016-sample accumulator window
    assert np.all(np.isfinite(rec.fp_index))
    assert 740 < np.median(rec.fp_index) < 755
    assert np.all((rec.fp_index > 700) & (rec.fp_index < 830))
    # Rx time: strictly increasing after unwrapping the 17.2 s DW1000 timer
    dt = np.diff(rec.t_s)
    assert np.all(dt > 0.3) and np.all(dt < 2.0)
    assert "unwrapped" in rec.source and "sorted" not in rec.source
    # raw accumulator integers, not all zero; the first-path region is the strong part
    assert np.all(rec.cir.real == np.round(rec.cir.real))
    power = np.abs(rec.cir) ** 2
    assert power[:, 740:800].mean() > 10 * power[:, :600].mean()
    rec.validate()


def test_real_log_first_block_values(real_logs: Path) -> None:
    rec = read_decaranging(real_logs / "1.log").recording
    assert rec.t_s[0] == 1.003088395769168e001  # "Rx time =", not "Rx time(un) ="
    assert rec.t_s[1] == 1.038088357919546e001
    assert rec.fp_index[0] == 745.3125 and rec.fp_index[1] == 751.2969
    np.testing.assert_array_equal(rec.cir[0, :3], np.array([-24 + 100j, -242 + 87j, -55 + 64j]))


def test_real_log_converts_to_recording(real_logs: Path, tmp_path: Path) -> None:
    rec = read_decaranging(real_logs / "6.log").recording
    write_recording(tmp_path / "6.h5", rec)
    back = read_recording(tmp_path / "6.h5")
    np.testing.assert_array_equal(back.cir, rec.cir)
    assert back.source == rec.source


# --- synthetic logs --------------------------------------------------------------------------

HEADER = (
    "File:x_DecaWaveAllAccum.log, created by DecaRanging MP Version 3.05\r\n"
    "Mode: 2, Chan {chan}, Code 9, PRF 64, Plength 1024, DataRate 1, PAC 2\r\n\r\n"
)


def block(
    t_s: float | None,
    hlp: float | None,
    samples: list[tuple[int, int]] | None = None,
    *,
    status: str = "OK",
    length: int | None = None,
) -> str:
    samples = samples if samples is not None else [(k, -k) for k in range(4)]
    out = []
    if t_s is not None:
        out.append(f"21 4B Rx time = {t_s:.15e} 953B8FDBD7\r\n\r\n")
        out.append(f"21 4B Rx time(un) = {t_s + 1:.15e} 953B901800\r\n\r\n")
    out.append("txdly 4045 rxdly 4045\r\nRX DATA: 41cc4bca\r\n\r\n")
    if status == "OK":
        hlp_text = f"HLP({hlp:09.4f}), " if hlp is not None else ""
        out.append(f"RX OK WInd(0735), {hlp_text}PSC(0274), RSL(-078.9641)\r\n")
    else:
        out.append(f"RX {status} WInd(0735), PSC(0264), CE(0000), RSL(-078.4136)\r\n")
    out.append(f"Accum Len {len(samples) if length is None else length}\r\n")
    out.extend(f"{re}, {im}\r\n" for re, im in samples)
    out.append("TX Frame TimeStamp Raw  = 97 76DA1A45\r\n05 Tx time = 1.018e+001\r\n\r\n")
    return "".join(out)


def write_log(tmp_path: Path, *blocks: str, chan: int = 2, name: str = "s.log") -> Path:
    path = tmp_path / name
    path.write_bytes((HEADER.format(chan=chan) + "".join(blocks)).encode("latin-1"))
    return path


def test_synthetic_complete_blocks(tmp_path: Path) -> None:
    path = write_log(
        tmp_path, block(1.0, 2.5), block(1.5, 1.25, [(7, 8), (-9, 10), (0, 0), (1, 1)])
    )
    result = read_decaranging(path)
    rec = result.recording
    assert (result.n_blocks, result.n_skipped, result.skipped) == (2, 0, {})
    np.testing.assert_array_equal(rec.t_s, [1.0, 1.5])
    np.testing.assert_array_equal(rec.fp_index, [2.5, 1.25])
    np.testing.assert_array_equal(rec.cir[0], [0, 1 - 1j, 2 - 2j, 3 - 3j])
    np.testing.assert_array_equal(rec.cir[1], [7 + 8j, -9 + 10j, 0, 1 + 1j])
    assert "unwrapped" not in rec.source


def test_synthetic_incomplete_and_error_blocks(tmp_path: Path) -> None:
    path = write_log(
        tmp_path,
        block(1.0, 2.0),
        block(None, None, status="E\x00"),  # receive error, NUL byte as in the real logs
        block(None, None, status="EC"),
        block(2.0, None),  # RX OK without HLP
        block(None, 3.0),  # no Rx time since the previous block
        block(3.0, 2.0, length=5),  # 4 sample lines for Accum Len 5, then a text line
        block(4.0, 2.0, [(1, 2), (3, 4)]),  # complete but a different length
        block(5.0, 2.0, [(1, 2), (3, 4), (5, 6)], length=4)[:-80],  # cut off at end of file
    )
    result = read_decaranging(path)
    assert result.recording.n_captures == 1
    assert result.n_blocks == 8
    assert result.skipped == {
        "length_mismatch": 1,
        "missing_first_path": 1,
        "missing_rx_time": 1,
        "rx_error": 2,
        "truncated": 2,
    }
    assert result.n_skipped == 7


def test_non_numeric_line_inside_samples_resumes_parsing(tmp_path: Path) -> None:
    broken = block(1.0, 2.0).replace("2, -2\r\n", "2, x\r\n")
    result = read_decaranging(write_log(tmp_path, broken, block(2.0, 3.0)))
    assert result.skipped == {"truncated": 1}
    np.testing.assert_array_equal(result.recording.t_s, [2.0])


def test_timer_wrap_unwrapped_and_disorder_sorted(tmp_path: Path) -> None:
    wrap = DW1000_TIMER_PERIOD_S
    path = write_log(tmp_path, block(16.9, 1.0), block(0.2, 2.0), block(0.6, 3.0))
    rec = read_decaranging(path).recording
    np.testing.assert_allclose(rec.t_s, [16.9, 0.2 + wrap, 0.6 + wrap])
    assert "unwrapped across 1 DW1000 timer wraps" in rec.source
    path = write_log(tmp_path, block(5.0, 1.0), block(4.0, 2.0), block(6.0, 3.0), name="d.log")
    rec = read_decaranging(path).recording
    np.testing.assert_array_equal(rec.t_s, [4.0, 5.0, 6.0])
    np.testing.assert_array_equal(rec.fp_index, [2.0, 1.0, 3.0])
    assert "sorted by time" in rec.source


def test_channel_argument_and_header(tmp_path: Path) -> None:
    rec = read_decaranging(write_log(tmp_path, block(1.0, 2.0), chan=5)).recording
    assert rec.channels == {5: 6489.6e6} and rec.channel.tolist() == [5]
    rec = read_decaranging(write_log(tmp_path, block(1.0, 2.0), chan=2), channel=9).recording
    assert rec.channels == {9: 7987.2e6} and "header says 2" in rec.source


def test_bad_headers(tmp_path: Path) -> None:
    path = write_log(tmp_path, block(1.0, 2.0), chan=6)
    with pytest.raises(ImportFormatError, match=f"{path}: unknown UWB channel 6"):
        read_decaranging(path)
    headerless = tmp_path / "noheader.log"
    headerless.write_bytes(block(1.0, 2.0).encode())
    with pytest.raises(ImportFormatError, match="no 'Mode: ..., Chan N' header"):
        read_decaranging(headerless)
    assert read_decaranging(headerless, channel=2).recording.n_captures == 1
    with pytest.raises(ImportFormatError, match="no complete CIR block .*rx_error: 1"):
        read_decaranging(write_log(tmp_path, block(None, None, status="E"), name="e.log"))
    with pytest.raises(ImportFormatError, match="file not found"):
        read_decaranging(tmp_path / "missing.log")
    with pytest.raises(ImportFormatError, match="no complete CIR block"):
        read_decaranging(write_log(tmp_path, block(1.0, 2.0, length=1), name="l.log"))
