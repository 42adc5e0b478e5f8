"""Track CSV: round trip, formatting, column rules, atomic write, 100k rows, repr cells."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from uwbphase.io import read_track_csv, write_track_csv

N_EXAMPLES = int(os.environ.get("UWBPHASE_HYPOTHESIS_EXAMPLES", "25"))


def test_round_trip_and_format(tmp_path: Path) -> None:
    path = tmp_path / "track.csv"
    cols = {
        "t_s": np.array([0.0, 0.008, 1234.567891234]),
        "distance_m": np.array([1.5, np.nan, 0.1]),
        "velocity_mps": np.array([np.nan, -0.25, 1e-12]),
        "channel": np.array([5, 9, 5], dtype=np.uint8),
        "detected": np.array([True, False, True]),
        "snr_db": np.array([12.5, 3.0, np.inf], dtype=np.float32),
    }
    write_track_csv(path, cols)
    lines = path.read_text().splitlines()
    assert lines[0] == "t_s,distance_m,velocity_mps,channel,detected,snr_db"
    assert lines[1] == "0.0,1.5,nan,5,1,12.5"
    assert lines[2] == "0.008,nan,-0.25,9,0,3"
    assert lines[3] == "1234.567891234,0.1,1e-12,5,1,inf"
    back = read_track_csv(path)
    assert list(back) == list(cols)
    for name in ("t_s", "distance_m", "velocity_mps", "snr_db"):
        assert back[name].dtype == np.float64
        np.testing.assert_array_equal(back[name], cols[name].astype(np.float64))
    assert back["channel"].dtype == np.int64 and back["channel"].tolist() == [5, 9, 5]
    assert back["detected"].tolist() == [1, 0, 1]
    assert list(tmp_path.iterdir()) == [path]


def test_empty_track(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    write_track_csv(path, {"t_s": [], "distance_m": [], "velocity_mps": []})
    assert path.read_text() == "t_s,distance_m,velocity_mps\n"
    back = read_track_csv(path)
    assert list(back) == ["t_s", "distance_m", "velocity_mps"]
    assert all(v.shape == (0,) for v in back.values())


@pytest.mark.parametrize(
    "cols, message",
    [
        ({"distance_m": [1.0], "t_s": [0.0], "velocity_mps": [0.0]}, "must start with"),
        ({"t_s": [0.0], "distance_m": [1.0]}, "must start with"),
        ({"t_s": [0.0], "distance_m": [1.0], "velocity_mps": [0.0, 1.0]}, "has 2 rows"),
        ({"t_s": [[0.0]], "distance_m": [1.0], "velocity_mps": [0.0]}, "expected 1-D"),
        ({"t_s": [0.0], "distance_m": [1.0], "velocity_mps": [0.0], "a,b": [1]}, "column name"),
        ({"t_s": [0.0], "distance_m": [1.0], "velocity_mps": [0.0], "s": ["x"]}, "dtype"),
    ],
)
def test_bad_columns_rejected_without_a_file(tmp_path: Path, cols: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        write_track_csv(tmp_path / "t.csv", cols)
    assert list(tmp_path.iterdir()) == []


def test_failed_overwrite_keeps_old_file(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    good = {"t_s": [0.0], "distance_m": [1.0], "velocity_mps": [0.0]}
    write_track_csv(path, good)
    before = path.read_bytes()
    with pytest.raises(ValueError):
        write_track_csv(path, {**good, "bad": np.array(["x"])})
    assert path.read_bytes() == before and list(tmp_path.iterdir()) == [path]


def test_read_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="file not found"):
        read_track_csv(tmp_path / "missing.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(ValueError, match="empty file"):
        read_track_csv(tmp_path / "empty.csv")
    (tmp_path / "ragged.csv").write_text("t_s,distance_m,velocity_mps\n0,1,2\n0,1\n")
    with pytest.raises(ValueError, match="line 3 has 2 cells, expected 3"):
        read_track_csv(tmp_path / "ragged.csv")
    (tmp_path / "text.csv").write_text("t_s,distance_m,velocity_mps\n0,1,2\n0,abc,2\n")
    with pytest.raises(ValueError, match="line 3, column 'distance_m': 'abc' is not a number"):
        read_track_csv(tmp_path / "text.csv")


def test_100k_rows_round_trip(tmp_path: Path) -> None:
    n = 100_000
    rng = np.random.default_rng(1)
    cols = {
        "t_s": np.arange(n) * 0.004,
        "distance_m": rng.normal(1.0, 0.1, n),
        "velocity_mps": rng.normal(0.0, 0.1, n),
        "channel": np.where(np.arange(n) % 2 == 0, 5, 9).astype(np.uint8),
        "phase_used": rng.random(n) < 0.5,
        "std_m": rng.random(n),
    }
    path = tmp_path / "big.csv"
    write_track_csv(path, cols)
    back = read_track_csv(path)
    np.testing.assert_array_equal(back["distance_m"], cols["distance_m"])
    np.testing.assert_array_equal(back["phase_used"], cols["phase_used"].astype(np.int64))


@settings(derandomize=True, deadline=None, max_examples=N_EXAMPLES)
@given(
    data=hnp.arrays(
        np.float64, st.integers(0, 20), elements=st.floats(allow_nan=True, allow_infinity=True)
    ),
    ints=st.lists(st.integers(-(2**62), 2**62), min_size=20, max_size=20),
)
def test_round_trip_property(data: np.ndarray, ints: list[int]) -> None:
    n = data.shape[0]
    cols = {
        "t_s": data,
        "distance_m": data[::-1].copy(),
        "velocity_mps": -data,
        "k": np.array(ints[:n], dtype=np.int64),
    }
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.csv"
        write_track_csv(path, cols)
        back = read_track_csv(path)
    for name in ("t_s", "distance_m", "velocity_mps"):
        np.testing.assert_array_equal(back[name], cols[name])  # exact, NaN == NaN
    if n:
        np.testing.assert_array_equal(back["k"], cols["k"])


@settings(max_examples=max(N_EXAMPLES, 200), deadline=None)
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            # arbitrary bit patterns: every exponent, subnormals, both zeros
            st.integers(0, 2**64 - 1).map(lambda b: float(np.uint64(b).view(np.float64))),
        ),
        max_size=50,
    )
)
def test_float_cells_are_python_repr(xs: list[float]) -> None:
    from uwbphase import _core

    got = _core.float_repr(np.array(xs, dtype=np.float64))
    assert got == [repr(float(x)) for x in xs]
