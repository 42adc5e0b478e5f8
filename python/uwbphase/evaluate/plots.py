"""Figures of the evaluation (PNG, matplotlib's Agg canvas; no pyplot global state).

Each function draws one figure from plain arrays and writes it to ``path`` (atomically:
temporary file in the same directory, then rename), returning the path.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import SPEED_OF_LIGHT_AIR_MPS
from ..extras import MissingExtraError
from ..io.atomic import atomic_path

try:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
except ImportError:
    raise MissingExtraError(
        'the report\'s figures need the [plot] extra: pip install "uwbphase[plot]"'
    ) from None

# 12 distinct colours (the report draws up to 11 series in one figure: 8 main + 3 channel rows)
_COLORS = [
    "#4c72b0",
    "#dd8452",
    "#55a868",
    "#c44e52",
    "#8172b3",
    "#937860",
    "#da8bc3",
    "#8c8c8c",
    "#ccb974",
    "#17becf",
    "#000000",
    "#9edae5",
]
# Errors are drawn on a log axis (a good configuration's centimetres next to a baseline's
# metres); exact zeros are drawn at this floor, cm.
_LOG_FLOOR_CM = 1e-3


def _new(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **kw: Any):
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Figure, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return path


def _thin(x: np.ndarray, n: int = 4000) -> np.ndarray:
    """Indices of at most ``n`` evenly spaced points of ``x`` (for drawing, not statistics)."""
    if x.size <= n:
        return np.arange(x.size)
    return np.unique(np.linspace(0, x.size - 1, n).round().astype(int))


# ---------------------------------------------------------------------------------------------


def expected_target_bin(rec: Any, smooth_captures: int = 25) -> np.ndarray:
    """Per capture, the CIR bin where the truth puts the target: the LOS peak bin plus the
    excess bistatic path ``(L(d) - |tx - rx|) / (c Ts)``, ``L(d)`` the mirror-image path
    (docs/architecture.md). The LOS bin is the strongest tap in ``[fp - 2, fp + 4]`` (the whole
    window where fp_index is NaN), averaged per channel over ``smooth_captures`` captures."""
    tx = np.asarray(rec.tx_position_m, dtype=np.float64)
    rx = np.asarray(rec.rx_position_m, dtype=np.float64)
    d = (
        rec.ground_truth.distance_at(rec.t_s)
        if rec.ground_truth is not None
        else np.full(rec.n_captures, np.nan)
    )
    b2 = (tx[1] - rx[1]) ** 2 + (tx[2] - rx[2]) ** 2
    path = np.sqrt((2.0 * np.asarray(d) - tx[0] - rx[0]) ** 2 + b2)
    direct = float(np.linalg.norm(tx - rx))
    mag = np.abs(np.asarray(rec.cir))
    m = mag.shape[1]
    fp = np.asarray(rec.fp_index, dtype=np.float64)
    k = np.arange(m)[None, :]
    lo = np.where(np.isfinite(fp), np.round(fp - 2.0), 0)[:, None]
    hi = np.where(np.isfinite(fp), np.round(fp + 4.0), m - 1)[:, None]
    los = np.argmax(np.where((k >= lo) & (k <= hi), mag, -1.0), axis=1).astype(np.float64)
    ch = np.asarray(rec.channel)
    w = max(1, int(smooth_captures))
    for c in np.unique(ch):
        sel = np.flatnonzero(ch == c)
        if sel.size >= w > 1:
            pad = np.pad(los[sel], (w // 2, w - 1 - w // 2), mode="edge")
            los[sel] = np.convolve(pad, np.ones(w) / w, mode="valid")
    return los + (path - direct) / (SPEED_OF_LIGHT_AIR_MPS * rec.cir_sample_period_s)


def plot_cir_heatmaps(path: str | os.PathLike[str], rec: Any, title: str = "") -> Path:
    """|CIR| in dB over slow time, one panel per channel, with the truth's expected bin."""
    chans = sorted(int(c) for c in np.unique(rec.channel))
    expected = expected_target_bin(rec)
    fig, axes = _new((10, 3.2 * len(chans)), len(chans), 1, sharex=True)
    for ax, c in zip(axes[:, 0], chans, strict=True):
        sel = np.flatnonzero(np.asarray(rec.channel) == c)
        mag = np.abs(np.asarray(rec.cir)[sel]).astype(np.float64)
        db = 20.0 * np.log10(np.maximum(mag, 1e-12) / max(float(mag.max()), 1e-12))
        t = np.asarray(rec.t_s)[sel]
        m = db.shape[1]
        im = ax.imshow(
            db.T,
            origin="lower",
            aspect="auto",
            cmap="viridis",
            vmin=-40,
            vmax=0,
            extent=(float(t[0]), float(t[-1]), -0.5, m - 0.5),
            interpolation="nearest",
        )
        ax.plot(t, expected[sel], color="w", lw=1.0, ls="--", label="truth (expected bin)")
        ax.set_ylabel("CIR bin")
        ax.set_title(f"channel {c}")
        ax.set_ylim(-0.5, m - 0.5)
        ax.legend(loc="upper right", fontsize=8, framealpha=0.6)
        fig.colorbar(im, ax=ax, label="|CIR| (dB re max)")
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_track_comparison(
    path: str | os.PathLike[str],
    truth_t_s: np.ndarray,
    truth_m: np.ndarray,
    speed_mps: np.ndarray,
    tracks: Mapping[str, tuple[np.ndarray, np.ndarray]],
    shade_above_mps: float | None = None,
    title: str = "",
    limits_mps: Mapping[int, float] | None = None,
) -> Path:
    """Estimate vs truth (top), the error estimate - truth in cm (middle: at the top panel's
    scale centimetres are invisible) and the truth's speed profile (bottom), shading where the
    speed exceeds ``shade_above_mps``."""
    fig, axes = _new((10, 8), 3, 1, sharex=True, height_ratios=[2.2, 1.4, 1])
    ax, axe, axs = axes[0, 0], axes[1, 0], axes[2, 0]
    gt_t = np.asarray(truth_t_s)
    ax.plot(gt_t, truth_m, color="k", lw=1.6, label="ground truth")
    for k, (label, (t, d)) in enumerate(tracks.items()):
        color = _COLORS[k % len(_COLORS)]
        ax.plot(t, d, lw=0.9, color=color, label=label, alpha=0.9)
        err_cm = 100.0 * (np.asarray(d, dtype=np.float64) - _truth_at(gt_t, truth_m, t))
        axe.plot(t, err_cm, lw=0.8, color=color, alpha=0.9)
    axe.axhline(0.0, color="k", lw=0.8)
    axe.set_yscale("symlog", linthresh=5.0)  # linear within +-5 cm, logarithmic beyond
    axe.set_ylabel("error (cm)")
    axe.grid(alpha=0.3, which="both")
    # keep the truth readable when an estimate runs away: clip to the truth's range +- 0.5 m
    fin = np.asarray(truth_m, dtype=np.float64)
    fin = fin[np.isfinite(fin)]
    est_all = [np.asarray(d, dtype=np.float64) for _, d in tracks.values()]
    est_all = np.concatenate(est_all) if est_all else np.zeros(0)
    est_all = est_all[np.isfinite(est_all)]
    ylabel = "distance (m)"
    if fin.size:
        lo_m, hi_m = float(fin.min()) - 0.5, float(fin.max()) + 0.5
        if est_all.size and (est_all.min() < lo_m or est_all.max() > hi_m):
            ax.set_ylim(lo_m, hi_m)
            ylabel = "distance (m), clipped to truth +- 0.5 m"
    ax.set_ylabel(ylabel)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    axs.plot(gt_t, speed_mps, color="k", lw=1.0, label="truth speed")
    if limits_mps:
        for c, v in sorted(limits_mps.items()):
            axs.axhline(v, ls=":", lw=1.0, color="0.4")
            axs.text(gt_t[0], v, f" ch{c} limit {v:.2f} m/s", va="bottom", fontsize=7)
    if shade_above_mps is not None:
        above = np.asarray(speed_mps) > shade_above_mps
        for axx in (ax, axe, axs):
            axx.fill_between(
                gt_t,
                0,
                1,
                where=above,
                color="tab:red",
                alpha=0.12,
                transform=axx.get_xaxis_transform(),
                step="mid",
                label=f"> {shade_above_mps:.2f} m/s" if axx is axs else None,
            )
    axs.set_ylabel("speed (m/s)")
    axs.set_xlabel("time (s)")
    axs.grid(alpha=0.3)
    axs.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def _truth_at(truth_t_s: np.ndarray, truth_m: Any, t_s: Any) -> np.ndarray:
    """Truth linearly interpolated at ``t_s``; NaN outside the truth's span."""
    gt_t = np.asarray(truth_t_s, dtype=np.float64)
    gt_d = np.asarray(truth_m, dtype=np.float64)
    ok = np.isfinite(gt_d)
    t = np.asarray(t_s, dtype=np.float64)
    if ok.sum() < 2:
        return np.full(t.shape, np.nan)
    out = np.interp(t, gt_t[ok], gt_d[ok])
    out[(t < gt_t[ok][0]) | (t > gt_t[ok][-1])] = np.nan
    return out


def plot_error_cdfs(
    path: str | os.PathLike[str],
    abs_errors_m: Mapping[str, np.ndarray],
    title: str = "Absolute error CDF",
    max_cm: float | None = None,
) -> Path:
    """Empirical CDF of |error| (cm) per configuration, log-scaled x."""
    fig, axes = _new((8, 5))
    ax = axes[0, 0]
    for k, (label, e) in enumerate(abs_errors_m.items()):
        a = np.sort(np.abs(np.asarray(e, dtype=np.float64)) * 100.0)
        a = a[np.isfinite(a)]
        if a.size == 0:
            continue
        idx = _thin(a, 3000)
        ax.plot(
            np.maximum(a[idx], 1e-3),
            (idx + 1) / a.size,
            lw=1.4,
            color=_COLORS[k % len(_COLORS)],
            label=label,
        )
    ax.set_xscale("log")
    if max_cm:
        ax.set_xlim(right=max_cm)
    ax.set_xlabel("absolute error (cm)")
    ax.set_ylabel("fraction of samples")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def plot_uncertainty_calibration(
    path: str | os.PathLike[str],
    normalised_errors: Mapping[str, np.ndarray],
    title: str = "Is std_m honest?",
) -> Path:
    """Observed share of |error| <= k(p) std_m against the nominal p of a Gaussian's central
    interval, k(p) = Phi^-1((1 + p) / 2), per configuration; the diagonal is an honest
    std_m, below it the spread is too narrow."""
    from statistics import NormalDist

    nominal = np.linspace(0.05, 0.99, 48)
    k = np.array([NormalDist().inv_cdf((1.0 + p) / 2.0) for p in nominal])
    fig, axes = _new((6, 5.5))
    ax = axes[0, 0]
    ax.plot([0, 1], [0, 1], color="0.5", lw=1, ls="--", label="honest")
    for c, (label, z) in enumerate(normalised_errors.items()):
        z = np.sort(np.asarray(z, dtype=np.float64))
        if z.size == 0:
            continue
        observed = np.searchsorted(z, k, side="right") / z.size
        ax.plot(nominal, observed, lw=1.6, color=_COLORS[c % len(_COLORS)], label=label)
    ax.axvline(0.9, color="0.8", lw=0.8)
    ax.set_xlabel("nominal coverage p (|error| <= k(p) std_m)")
    ax.set_ylabel("observed share of estimates")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def plot_boxplots(
    path: str | os.PathLike[str],
    abs_errors_m: Mapping[str, np.ndarray],
    title: str = "",
    ylabel: str = "absolute error (cm), whiskers 5-95 %",
) -> Path:
    """Boxplots of |error| (cm) per group on a log axis (whiskers 5th-95th percentile, no
    fliers), the median written under each box's label, where no whisker can cover it."""
    labels = [k for k, v in abs_errors_m.items() if np.isfinite(np.asarray(v)).any()]
    data = [np.abs(np.asarray(abs_errors_m[k], dtype=np.float64)) * 100.0 for k in labels]
    data = [np.maximum(d[np.isfinite(d)], _LOG_FLOOR_CM) for d in data]
    fig, axes = _new((max(6.0, 1.5 * len(labels) + 2), 5))
    ax = axes[0, 0]
    if data:
        ax.boxplot(
            data,
            whis=(5, 95),
            showfliers=False,
            widths=0.6,
            medianprops={"color": "tab:red", "lw": 1.5},
        )
        ticks = [
            f"{_wrap(s)}\nmedian {np.median(d):.2f}" for s, d in zip(labels, data, strict=True)
        ]
        ax.set_xticks(range(1, len(labels) + 1), ticks, fontsize=8)
        ax.set_yscale("log")
    ax.set_ylabel(ylabel + ", log scale")
    ax.grid(alpha=0.3, axis="y")
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_grouped_boxplots(
    path: str | os.PathLike[str],
    groups: Mapping[str, Mapping[str, np.ndarray]],
    title: str = "",
    ylabel: str = "absolute error (cm)",
) -> Path:
    """Boxplots of |error| (cm) grouped on the x axis (e.g. speed bins), one box per series
    (e.g. configuration) within each group; medians annotated."""
    group_names = list(groups)
    series = []
    for g in groups.values():
        for s in g:
            if s not in series:
                series.append(s)
    width = 0.8 / max(len(series), 1)
    fig, axes = _new((max(7.0, 2.2 * len(group_names) + 2), 5))
    ax = axes[0, 0]
    top = 0.0
    for k, s in enumerate(series):
        pos, data = [], []
        for gi, g in enumerate(group_names):
            d = np.abs(np.asarray(groups[g].get(s, []), dtype=np.float64)) * 100.0
            d = np.maximum(d[np.isfinite(d)], _LOG_FLOOR_CM)
            if d.size:
                pos.append(gi + (k - (len(series) - 1) / 2) * width)
                data.append(d)
        if not data:
            continue
        color = _COLORS[k % len(_COLORS)]
        ax.boxplot(
            data,
            positions=pos,
            widths=width * 0.85,
            whis=(5, 95),
            showfliers=False,
            patch_artist=True,
            boxprops={"facecolor": color, "alpha": 0.5},
            medianprops={"color": "k", "lw": 1.2},
            manage_ticks=False,
        )
        for p, d in zip(pos, data, strict=True):
            med = float(np.median(d))
            ax.annotate(
                f"{med:.2f}",
                (p, med),
                xytext=(0, 3),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
            )
            top = max(top, float(np.percentile(d, 95)))
        ax.plot([], [], color=color, lw=6, alpha=0.5, label=s)
    ax.set_xticks(range(len(group_names)), group_names)
    ax.set_yscale("log")
    if top > 0:
        ax.set_ylim(top=top * 4.0)  # room for the medians' labels and the legend
    ax.set_ylabel(ylabel + ", log scale")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_drift(path: str | os.PathLike[str], drift: Any, title: str = "Static phase drift") -> Path:
    """Left: inter-capture phase change over time per channel, raw vs LOS-referenced. Right:
    CDF of |dphi| per channel, raw and corrected."""
    chans = sorted(drift.channels)
    n = max(len(chans), 1)
    fig = Figure(figsize=(12, 3.0 * n + 0.5), layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(n, 2, width_ratios=[1.8, 1])
    ax_cdf = fig.add_subplot(gs[:, 1])
    for k, c in enumerate(chans):
        cd = drift.channels[c]
        ax = fig.add_subplot(gs[k, 0])
        t = np.asarray(cd.t_s)
        ax.plot(t, cd.raw_dphi_rad, ".", ms=1.5, color="0.6", label="raw")
        ax.plot(t, cd.corrected_dphi_rad, ".", ms=1.5, color=_COLORS[k], label="LOS-referenced")
        ax.set_ylim(-np.pi, np.pi)
        ax.set_ylabel(f"ch{c} dphi (rad)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, markerscale=5)
        if k == n - 1:
            ax.set_xlabel("time (s)")
        for arr, ls, lab in (
            (cd.raw_dphi_rad, ":", "raw"),
            (cd.corrected_dphi_rad, "-", "corrected"),
        ):
            a = np.sort(np.abs(np.asarray(arr, dtype=np.float64)))
            a = a[np.isfinite(a)]
            if a.size:
                ax_cdf.plot(
                    a,
                    np.arange(1, a.size + 1) / a.size,
                    ls=ls,
                    color=_COLORS[k],
                    label=f"ch{c} {lab}",
                )
    ax_cdf.set_xlabel("|dphi| (rad)")
    ax_cdf.set_ylabel("fraction of captures")
    ax_cdf.set_xlim(0, np.pi)
    ax_cdf.set_ylim(0, 1)
    ax_cdf.grid(alpha=0.3)
    ax_cdf.legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    return _save(fig, path)


def _wrap(label: str, width: int = 16) -> str:
    words, lines, cur = label.split(), [], ""
    for w in words:
        if cur and len(cur) + 1 + len(w) > width:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}".strip()
    if cur:
        lines.append(cur)
    return "\n".join(lines)


def all_figures(
    out_dir: str | os.PathLike[str],
    results: Any,
    drift: Any = None,
    heatmap_recording: Any = None,
    truth: Mapping[str, Any] | None = None,
) -> list[Path]:
    """Every figure of the report into ``out_dir``; returns the paths written.

    ``truth``: recording name -> GroundTruth (for the estimate-vs-truth plots);
    ``heatmap_recording``: a Recording for the CIR heatmaps.
    """
    from .experiments import CHANNEL_CONFIGURATIONS, MAIN_CONFIGURATIONS
    from .metrics import truth_speed_mps

    out = Path(out_dir)
    paths: list[Path] = []
    main = [i for i, c in enumerate(results.configs) if c in MAIN_CONFIGURATIONS]
    chan = [i for i, c in enumerate(results.configs) if c in CHANNEL_CONFIGURATIONS]

    def errs(idx: Sequence[int], recs: Sequence[int] | None = None) -> dict[str, np.ndarray]:
        return {results.configs[i].label: results.errors(i, recs) for i in idx}

    if heatmap_recording is not None and heatmap_recording.ground_truth is not None:
        name = heatmap_recording.source or "trajectory"
        paths.append(
            plot_cir_heatmaps(
                out / "cir_heatmap.png", heatmap_recording, f"CIR magnitude over time: {name}"
            )
        )
    if main:
        paths.append(
            plot_error_cdfs(
                out / "error_cdf.png",
                errs(main + chan),
                "Absolute error CDF (all trajectories, runs pooled)",
            )
        )
        paths.append(
            plot_boxplots(
                out / "boxplot_main.png",
                errs(main),
                "Absolute error per configuration (all trajectories)",
            )
        )
    if chan:
        paths.append(
            plot_boxplots(out / "boxplot_channels.png", errs(chan), "Channel ablation, full system")
        )
    if results.fine_motion is not None and main:
        name = results.recordings[results.fine_motion].name
        paths.append(
            plot_boxplots(
                out / "boxplot_fine_motion.png",
                errs(main, [results.fine_motion]),
                f"Fine-motion trajectory ({name})",
            )
        )
    # speed bins, filter configurations of the main table
    filt = [i for i in main if not results.configs[i].deterministic] or main
    spread = {results.configs[i].label: results.normalised_errors(i) for i in filt}
    spread = {k: z for k, z in spread.items() if z.size}
    if spread:
        paths.append(
            plot_uncertainty_calibration(
                out / "std_calibration.png",
                spread,
                "Is std_m honest? (all trajectories, runs pooled)",
            )
        )
    if filt:
        groups: dict[str, dict[str, np.ndarray]] = {b.label: {} for b in results.bins}
        for i in filt:
            e, s = results.errors(i), results.speeds(i)
            for b in results.bins:
                groups[b.label][results.configs[i].label] = e[b.contains(s)]
        paths.append(
            plot_grouped_boxplots(
                out / "boxplot_speed.png", groups, "Absolute error per truth-speed bin"
            )
        )
    # estimate vs truth
    truth = truth or {}
    # the filter without phase, with phase, and the recommended full system
    pairs = [k for k in ("AD", "ABD", "ABCD") if results.has(k)]
    lo = min(results.limits_mps.values()) if results.limits_mps else None
    for tag, rec_i in (("fine_motion", results.fine_motion), ("high_speed", results.high_speed)):
        if rec_i is None or not pairs:
            continue
        name = results.recordings[rec_i].name
        gt = truth.get(name)
        if gt is None:
            continue
        tracks = {}
        for k in pairs:
            tr = results.track(rec_i, results.config_index(k), 0)
            if tr is not None:
                tracks[results.configs[results.config_index(k)].label + " (seed 0)"] = tr
        speed = truth_speed_mps(gt.t_s, gt.distance_m)
        paths.append(
            plot_track_comparison(
                out / f"track_{tag}.png",
                gt.t_s,
                gt.distance_m,
                speed,
                tracks,
                shade_above_mps=lo,
                limits_mps=results.limits_mps,
                title=f"Estimate vs truth: {name}",
            )
        )
    if drift is not None and getattr(drift, "channels", None):
        paths.append(plot_drift(out / "drift.png", drift))
    return paths


__all__ = [
    "all_figures",
    "expected_target_bin",
    "plot_boxplots",
    "plot_cir_heatmaps",
    "plot_uncertainty_calibration",
    "plot_drift",
    "plot_error_cdfs",
    "plot_grouped_boxplots",
    "plot_track_comparison",
]
