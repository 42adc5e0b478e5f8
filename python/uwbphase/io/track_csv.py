"""Track CSV: one row per processed capture, header first, columns ``t_s,distance_m,velocity_mps``
then any others.

Cells: floats as the shortest text that reads back to the same float64 (``repr``; float32 with
9 significant digits, which round-trips float32), NaN as ``nan``, integers as integers, booleans
as ``0``/``1``. Reading gives int64 columns for cells that are all integers (booleans come back
as 0/1 int64) and float64 otherwise.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .atomic import atomic_path

__all__ = ["REQUIRED_TRACK_COLUMNS", "write_track_csv", "read_track_csv"]

#: The first three columns of every track, in this order.
REQUIRED_TRACK_COLUMNS = ("t_s", "distance_m", "velocity_mps")


def _format_column(name: str, values: np.ndarray) -> list[str]:
    kind = values.dtype.kind
    if kind == "b":
        return np.where(values, "1", "0").tolist()
    if kind in "iu":
        return [str(v) for v in values.tolist()]
    if kind == "f":
        if values.dtype == np.float32 or values.dtype == np.float16:
            return [f"{v:.9g}" for v in values.tolist()]
        # repr(float) is the shortest round-trip text; it spells NaN "nan" and inf "inf".
        # The core writes exactly that, ~8x faster (tests/test_io_track_csv.py checks it).
        from .. import _core  # (here: importing uwbphase.io loads nothing compiled)

        return _core.float_repr(np.ascontiguousarray(values, dtype=np.float64))
    raise InputError(
        f"track column {name!r} has dtype {values.dtype}, expected bool, integer or float"
    )


def write_track_csv(path: str | os.PathLike[str], columns: Mapping[str, Any]) -> None:
    """Write a track CSV atomically (temporary file in the same directory, then ``os.replace``).

    ``columns``: name -> 1-D array, all of one length; must start with ``t_s``, ``distance_m``,
    ``velocity_mps`` in that order. Raises :class:`InputError` (a ``ValueError``) otherwise.
    """
    path = Path(path)
    names = list(columns)
    if tuple(names[:3]) != REQUIRED_TRACK_COLUMNS:
        raise InputError(
            f"track columns must start with {','.join(REQUIRED_TRACK_COLUMNS)}, "
            f"got {','.join(map(str, names[:3])) or '(none)'}"
        )
    arrays: list[np.ndarray] = []
    n_rows: int | None = None
    for name in names:
        if not isinstance(name, str) or not name or any(c in name for c in ',"\r\n'):
            raise InputError(
                f"track column name {name!r} must be non-empty text without "
                "commas, quotes or line breaks"
            )
        a = np.asarray(columns[name])
        if a.ndim != 1:
            raise InputError(f"track column {name!r} has shape {a.shape}, expected 1-D")
        if n_rows is None:
            n_rows = a.shape[0]
        elif a.shape[0] != n_rows:
            raise InputError(f"track column {name!r} has {a.shape[0]} rows, expected {n_rows}")
        arrays.append(a)
    cells = [_format_column(name, a) for name, a in zip(names, arrays, strict=True)]
    body = "\n".join(map(",".join, zip(*cells, strict=True)))
    text = ",".join(names) + "\n" + (body + "\n" if body else "")

    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")


def read_track_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a track CSV into name -> array (int64 where every cell is an integer, else float64).

    Raises :class:`InputError` naming the file if it is missing, empty, ragged or has a
    non-numeric cell.
    """
    path = Path(path)
    name = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{name}: file not found") from None
    except UnicodeDecodeError:
        raise InputError(f"{name}: not a track CSV (not UTF-8 text)") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise InputError(f"{name}: empty file, expected a header line")
    header = [h.strip() for h in lines[0].split(",")]
    if len(set(header)) != len(header):
        raise InputError(f"{name}: duplicate column names in header {lines[0]!r}")
    n_cols, rows = len(header), lines[1:]
    for k, row in enumerate(rows):
        if row.count(",") != n_cols - 1:
            raise InputError(
                f"{name}: line {k + 2} has {row.count(',') + 1} cells, expected {n_cols}"
            )
    if not rows:
        return {col: np.empty(0, dtype=np.float64) for col in header}
    table = np.array(",".join(rows).split(","), dtype=str).reshape(len(rows), n_cols)
    out: dict[str, np.ndarray] = {}
    for j, col in enumerate(header):
        column = np.char.strip(table[:, j])
        try:
            out[col] = column.astype(np.int64)
            continue
        except ValueError:
            pass
        try:
            out[col] = column.astype(np.float64)
        except ValueError:
            bad = next(k for k, v in enumerate(column.tolist()) if not _is_float(v))
            raise InputError(
                f"{name}: line {bad + 2}, column {col!r}: {str(column[bad])!r} is not a number"
            ) from None
    return out


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
