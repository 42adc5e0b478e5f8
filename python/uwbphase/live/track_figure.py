"""The live view's picture of a whole track, offline (``uwbphase plot TRACK.csv``).

The track CSV (``uwbphase track``'s or ``uwbphase live``'s) gives the distance, its band, the
stage-A ranges and the state; a recording of the same captures (``--recording``) adds the
``|CIR|`` heatmap, put on the distance axis through the same CIR datagram code the live view
uses, and its ground truth when it has one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .cir_datagram import cir_geometry, decode_cir_datagram, encode_cir_datagram

#: the heatmap reaches this far without a config's max_distance_m (as CirUdpSink)
_FAR_BINS = 512


def _rows(track: dict[str, np.ndarray], name: str) -> list[dict[str, Any]]:
    needed = ("t_s", "distance_m", "std_m", "state")
    missing = [c for c in needed if c not in track]
    if missing:
        raise InputError(f"{name}: not a track CSV (no column {missing[0]!r})")
    n = track["t_s"].size
    cols = {c: track[c] for c in ("t_s", "distance_m", "std_m", "coarse_distance_m",
                                  "channel", "state", "device_id") if c in track}  # fmt: skip
    return [{c: v[k].item() for c, v in cols.items()} for k in range(n)]


def _add_cirs(data: Any, rec: Any, track: dict[str, np.ndarray], config: Any) -> None:
    """Each capture's CIR, its LOS from the track row of the same time (else the device's
    first-path index), into the heatmap."""
    normal = config.radar.target_normal_for(getattr(rec, "target_normal", None))
    geo = cir_geometry(rec.tx_position_m, rec.rx_position_m, rec.cir_sample_period_s, normal)
    t_track = np.asarray(track["t_s"], dtype=np.float64)
    los_track = np.asarray(track.get("los_position_bins", np.full(t_track.size, np.nan)))
    order = np.argsort(t_track, kind="stable")
    for k in range(rec.n_captures):
        t = float(rec.t_s[k])
        j = int(np.searchsorted(t_track[order], t)) if t_track.size else 0
        los = math.nan
        if j < t_track.size and abs(t_track[order][j] - t) <= 1e-9:
            los = float(los_track[order][j])
        if not math.isfinite(los):
            los = float(rec.fp_index[k])
        ch = int(rec.channel[k])
        datagram = encode_cir_datagram(
            np.asarray(rec.cir[k]), los, ch, 0, t, geo, n_after=_FAR_BINS,
            range_offset_m=config.calibration.offset_m(ch),
        )  # fmt: skip
        if datagram is not None:
            data.add_cir(decode_cir_datagram(datagram))


def track_view(
    track_csv: str | Path, *, recording: str | Path | None = None, config: Any = None
) -> tuple[Any, Any, Any]:
    """The figure, its :class:`~.view.LiveView` and :class:`~.view.ViewData` of a track."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..config import PipelineConfig
    from ..io import read_recording, read_track_csv
    from .view import LiveView, ViewData

    config = config or PipelineConfig()
    track = read_track_csv(track_csv)
    rows = _rows(track, str(track_csv))
    if not rows:
        raise InputError(f"{track_csv}: no estimates in the track")
    t = np.asarray(track["t_s"], dtype=np.float64)
    t = t[np.isfinite(t)]
    if t.size == 0:
        raise InputError(f"{track_csv}: no estimate has a time (t_s)")
    span_s = max(float(t.max() - t.min()), 1e-3)
    data = ViewData(span_s * 1.01, device=rows[0].get("device_id", 0), restart=False)
    for row in rows:
        data.add_estimate(row)
    rec = read_recording(recording) if recording is not None else None
    if rec is not None:
        _add_cirs(data, rec, track, config)
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    view = LiveView(fig, relative_time=False)
    gt = getattr(rec, "ground_truth", None)
    if gt is not None:
        view.add_truth(gt.t_s, gt.distance_m)
    name = Path(track_csv).name + (f" · {Path(recording).name}" if recording else "")
    view.update(data, f"uwbphase plot {name} · {len(rows)} estimates over {span_s:.1f} s")
    return fig, view, data


def plot_track_file(
    track_csv: str | Path,
    out_png: str | Path,
    *,
    recording: str | Path | None = None,
    config: Any = None,
) -> Path:
    """Draws the track (and the recording's heatmap and truth) to ``out_png``; returns it."""
    from .view import save_png

    fig, _, _ = track_view(track_csv, recording=recording, config=config)
    return save_png(fig, out_png)
