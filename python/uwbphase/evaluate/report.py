"""The evaluation report: ``report.md`` (tables beside the paper's numbers and a reading of the
differences generated from what was measured), ``metrics.json`` (every number plus the run
settings) and the main error table as text for stdout. Files are written atomically (a
temporary file in the same directory, then ``os.replace``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..io.atomic import atomic_write_text
from .experiments import (
    CHANNEL_CONFIGURATIONS,
    MAIN_CONFIGURATIONS,
    PAPER_CHANNEL_MEDAE_CM,
    PAPER_FINE_MOTION_MEDAE_CM,
    PAPER_HIGH_SPEED_CM,
    PAPER_MAIN_TABLE,
    PAPER_SPEED_BIN_MEDAE_BOUND_CM,
    ExperimentResults,
)
from .metrics import ErrorStats

#: Paper VI-A: corrected median and 90th percentile of |dphi| (rad) on the static trial.
PAPER_DRIFT_RAD: dict[int, dict[str, float]] = {
    5: {"corrected_median_rad": 0.041, "corrected_p90_rad": 0.100},
    9: {"corrected_median_rad": 0.121, "corrected_p90_rad": 0.349},
}

STD_DEFINITION = (
    "Std is the standard deviation of the signed error (estimate - truth), population "
    "(ddof = 0); MAE, MedAE and AE90 are the mean, median and 90th percentile of the absolute "
    "error. The paper's PF (A+D) row (MedAE/MAE = 0.72, AE90/MAE = 2.02: Gaussian-like) "
    "matches the signed reading (Std ~ 1.25 MAE) and not std(|e|) (~ 0.76 MAE). "
    "metrics.json also holds std_abs_cm, rmse_cm and bias_cm."
)


# ---------------------------------------------------------------------------------------------
# formatting


def _f(x: float | None, nd: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def _stat_cells(s: ErrorStats) -> list[str]:
    return [_f(s.mae_cm), _f(s.medae_cm), _f(s.ae90_cm), _f(s.std_cm)]


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|",
    ]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main_table_text(results: ExperimentResults) -> str:
    """The main error table (cm) as aligned plain text, ours beside the paper's."""
    rows = []
    for i, cfg in enumerate(results.configs):
        if cfg not in MAIN_CONFIGURATIONS:
            continue
        s = results.stats(i)
        p = PAPER_MAIN_TABLE.get(cfg.key, {})
        rows.append((cfg.label, s, p))
    w = max([len("configuration")] + [len(r[0]) for r in rows])
    head = (
        f"{'configuration':<{w}}  {'MAE':>6} {'MedAE':>6} {'AE90':>6} {'Std':>6} "
        f"{'n':>8}   paper: {'MAE':>6} {'MedAE':>6} {'AE90':>6} {'Std':>6}"
    )
    lines = ["Ranging error (cm), pooled over runs and trajectories", head, "-" * len(head)]
    for label, s, p in rows:
        lines.append(
            f"{label:<{w}}  {_f(s.mae_cm):>6} {_f(s.medae_cm):>6} {_f(s.ae90_cm):>6} "
            f"{_f(s.std_cm):>6} {s.n:>8}   paper: {_f(p.get('mae_cm')):>6} "
            f"{_f(p.get('medae_cm')):>6} {_f(p.get('ae90_cm')):>6} {_f(p.get('std_cm')):>6}"
        )
    return "\n".join(lines)


def _drift_channels(drift: Any) -> dict[int, dict[str, float]]:
    if drift is None:
        return {}
    data = drift.to_json() if hasattr(drift, "to_json") else drift
    chans = data.get("channels", data)
    return {int(k): dict(v) for k, v in chans.items()}


# ---------------------------------------------------------------------------------------------
# the reading


def _stat(
    results: ExperimentResults, key: str, recs: Sequence[int] | None = None
) -> ErrorStats | None:
    if not results.has(key):
        return None
    s = results.stats(results.config_index(key), recs)
    return s if s.n else None


def _better(a: float, b: float) -> str:
    return "lower" if a < b else ("higher" if a > b else "equal")


def reading(results: ExperimentResults, drift: Any = None) -> list[str]:
    """Sentences comparing the measured numbers with each other and with the paper. Every
    claim is computed from the measurements; nothing is asserted that was not measured."""
    out: list[str] = []
    full, cfar, pf, pfp, gi = (_stat(results, k) for k in ("ABCD", "A", "AD", "ABD", "giurea"))
    if full and cfar:
        verb = "beats" if full.medae_cm < cfar.medae_cm else "does not beat"
        out.append(
            f"The full pipeline {verb} the CFAR baseline on MedAE "
            f"({_f(full.medae_cm)} vs {_f(cfar.medae_cm)} cm; paper 1.69 vs 6.09 cm) "
            f"and its Std is {_better(full.std_cm, cfar.std_cm)} "
            f"({_f(full.std_cm)} vs {_f(cfar.std_cm)} cm)."
        )
    if pf and cfar:
        out.append(
            f"The particle filter on the coarse ranges alone (A+D) has a "
            f"{_better(pf.medae_cm, cfar.medae_cm)} MedAE than CFAR ({_f(pf.medae_cm)} vs "
            f"{_f(cfar.medae_cm)} cm) and a {_better(pf.std_cm, cfar.std_cm)} Std "
            f"({_f(pf.std_cm)} vs {_f(cfar.std_cm)} cm)."
        )
    if pfp and pf:
        red = 100.0 * (pf.medae_cm - pfp.medae_cm) / pf.medae_cm if pf.medae_cm else math.nan
        if pfp.medae_cm < pf.medae_cm:
            out.append(
                f"Adding phase (A+B+D) lowers the MedAE by {_f(red, 0)} % "
                f"({_f(pf.medae_cm)} -> {_f(pfp.medae_cm)} cm; paper: 23 %, "
                "2.34 -> 1.81 cm)."
            )
        else:
            out.append(
                f"Adding phase (A+B+D) does not lower the MedAE here "
                f"({_f(pf.medae_cm)} -> {_f(pfp.medae_cm)} cm), unlike the paper "
                "(2.34 -> 1.81 cm)."
            )
    if full and pfp:
        std_txt = "reduces" if full.std_cm < pfp.std_cm else "does not reduce"
        out.append(
            f"Reliability gating {std_txt} the Std ({_f(pfp.std_cm)} -> "
            f"{_f(full.std_cm)} cm; paper 6.54 -> 3.39 cm) and moves the MedAE from "
            f"{_f(pfp.medae_cm)} to {_f(full.medae_cm)} cm and the AE90 from "
            f"{_f(pfp.ae90_cm)} to {_f(full.ae90_cm)} cm (paper: 1.81 -> 1.69 and "
            "4.45 -> 4.76 cm)."
        )
    if gi and full:
        out.append(
            f"The Giurea et al. amplitude baseline reaches {_f(gi.medae_cm)} cm MedAE and "
            f"{_f(gi.mae_cm)} cm MAE (paper 8.44 / 16.97 cm), "
            f"{'worse' if gi.medae_cm > full.medae_cm else 'not worse'} than the full "
            f"system's {_f(full.medae_cm)} / {_f(full.mae_cm)} cm."
        )
    if gi and cfar:
        out.append(
            f"Against our CFAR baseline, Giurea et al. is "
            f"{'worse' if gi.medae_cm > cfar.medae_cm else 'better or equal'} on MedAE "
            f"({_f(gi.medae_cm)} vs {_f(cfar.medae_cm)} cm; paper: worse, 8.44 vs 6.09)."
        )
    if full:
        ratio = full.medae_cm / PAPER_MAIN_TABLE["ABCD"]["medae_cm"]
        if 0.8 <= ratio <= 1.25:
            where = "within 25 % of"
        elif ratio < 0.8:
            where = f"{_f(1 / ratio, 1)}x lower than"
        else:
            where = f"{_f(ratio, 1)}x higher than"
        out.append(
            f"Our full-system MedAE ({_f(full.medae_cm)} cm) is {where} the paper's 1.69 cm."
        )
    # channels
    dual = _stat(results, "ch59_62hz")
    c5, c9 = _stat(results, "ch5"), _stat(results, "ch9")
    if dual and c5 and c9:
        best_single = min(c5.medae_cm, c9.medae_cm)
        verb = "improves on" if dual.medae_cm < best_single else "does not improve on"
        out.append(
            f"At equal total capture rate, dual-channel fusion {verb} the best single "
            f"channel (MedAE {_f(dual.medae_cm)} cm vs CH5 {_f(c5.medae_cm)} and CH9 "
            f"{_f(c9.medae_cm)} cm; paper 2.2 vs 3.7 and 4.0 cm); CH9 is "
            f"{'worse' if c9.medae_cm > c5.medae_cm else 'not worse'} than CH5 "
            "(paper: worse)."
        )
    # speed
    if results.has("ABCD"):
        sb = results.speed_stats(results.config_index("ABCD"))
        med = {k: v.medae_cm for k, v in sb.items() if v.n}
        if med:
            worst = max(med, key=lambda k: med[k])
            bound = PAPER_SPEED_BIN_MEDAE_BOUND_CM
            if all(v < bound for v in med.values()):
                out.append(
                    f"The full system's MedAE stays below {bound} cm in every speed bin "
                    f"(worst: {_f(med[worst])} cm in {worst}), as in the paper."
                )
            else:
                out.append(
                    f"The full system's MedAE exceeds the paper's {bound} cm bound in at "
                    f"least one speed bin (worst: {_f(med[worst])} cm in {worst})."
                )
            labels = [b.label for b in results.bins]
            if labels[0] in med and labels[-1] in med:
                lo, hi = med[labels[0]], med[labels[-1]]
                trend = "degrades" if hi > 1.25 * lo else "does not degrade"
                out.append(
                    f"Above both ambiguity limits the MedAE {trend} relative to the "
                    f"unambiguous bin ({_f(hi)} vs {_f(lo)} cm)."
                )
        missing = [b.label for b in results.bins if not sb[b.label].n]
        if missing:
            out.append("No samples fell in the speed bin(s) " + ", ".join(missing) + ".")
    # fine motion
    if results.fine_motion is not None:
        fm = [results.fine_motion]
        a, b, c = (_stat(results, k, fm) for k in ("AD", "ABD", "ABCD"))
        name = results.recordings[results.fine_motion].name
        if a and b:
            red = 100.0 * (a.medae_cm - b.medae_cm) / a.medae_cm if a.medae_cm else math.nan
            verb = "lowers" if b.medae_cm < a.medae_cm else "does not lower"
            out.append(
                f"On the fine-motion trajectory ({name}) phase {verb} the PF MedAE "
                f"({_f(a.medae_cm)} -> {_f(b.medae_cm)} cm, {_f(red, 0)} %; paper 2.3 -> "
                "1.3 cm, 43 %)"
                + (f" and gating gives {_f(c.medae_cm)} cm (paper 1.2)." if c else ".")
            )
    if results.high_speed is not None and results.has("ABCD"):
        hs = results.high_speed
        hi = max(results.limits_mps.values())
        s = results.region_stats(results.config_index("ABCD"), hs, hi)
        info = results.recordings[hs]
        if s.n:
            out.append(
                f"On the fastest trajectory ({info.name}, up to "
                f"{_f(info.max_speed_mps)} m/s) the full system reaches "
                f"{_f(s.medae_cm)} cm MedAE above {_f(hi)} m/s (paper: 1.68 cm)."
            )
        else:
            out.append(
                f"The fastest trajectory ({info.name}, up to {_f(info.max_speed_mps)} "
                f"m/s) never exceeds {_f(hi)} m/s: no phase-ambiguous region measured."
            )
    # drift
    ch = _drift_channels(drift)
    for c, d in sorted(ch.items()):
        paper = PAPER_DRIFT_RAD.get(c)
        med, raw = d.get("corrected_median_rad"), d.get("raw_median_rad")
        if med is None or raw is None:
            continue
        s = (
            f"Static drift, channel {c}: LOS referencing brings the median |dphi| from "
            f"{_f(raw, 3)} rad (uniform phase would give pi/2 = 1.571) to {_f(med, 3)} rad"
        )
        if paper:
            s += f" (paper {paper['corrected_median_rad']:.3f} rad)"
        out.append(s + ".")
    return out


# ---------------------------------------------------------------------------------------------
# report.md and metrics.json


def _recording_rows(results: ExperimentResults) -> list[list[str]]:
    return [
        [
            r.name,
            _f(r.duration_s, 1),
            str(r.n_captures),
            _f(r.range_m[0]),
            _f(r.range_m[1]),
            _f(r.max_speed_mps),
        ]
        for r in results.recordings
    ]


def _robustness_section(robustness: Mapping[str, Any] | None) -> list[str]:
    """The hard scenes and the start-anywhere crops (docs/robustness.md), if the run had them."""
    if not robustness:
        return []
    rows = [
        [
            r["scene"],
            str(r["n_samples"]),
            _f(r["medae_cm"]),
            _f(r["ae90_cm"]),
            _f(r["off_percent"]),
            "never" if r["reacquire_s"] is None else f"{r['reacquire_s']:.2f}",
        ]
        for r in robustness["rows"]
    ]
    cov = robustness.get("coverage_1645")
    return [
        "## Robustness",
        "",
        "The default configuration on the hard scenes of `uwbphase.simulator.hard` and with "
        "tracking started at evenly spread moments of every trajectory but fine motion "
        "(docs/robustness.md). Errors from one second after the start and outside each "
        "occlusion plus one second; a missing estimate counts as off; the re-acquisition time "
        "is the worst over the start and the occlusions' ends until the estimate stays within "
        "20 cm for a second.",
        "",
        _md_table(["scene", "samples", "MedAE", "AE90", "% > 20 cm", "(re)acquire (s)"], rows),
        "",
        (
            f"Uncertainty: {100 * cov:.1f} % of the estimates lie within +-1.645 std_m of "
            "the truth (90 % if std_m is honest), trajectories tracked from their start."
            if cov is not None
            else ""
        ),
        "",
    ]


def render_markdown(
    results: ExperimentResults,
    drift: Any = None,
    settings: Mapping[str, Any] | None = None,
    figures: Sequence[str] = (),
) -> str:
    settings = dict(settings or {})
    md: list[str] = ["# uwbphase evaluation report", ""]
    src = settings.get("source", "recordings")
    md.append(
        f"Data: {src}. Particle-filter configurations run {results.runs} time(s) with "
        f"seeds 0..{results.runs - 1}; deterministic ones (Giurea et al., CFAR) once. "
        f"Errors pooled over runs and trajectories; the first {results.exclude_s:g} s "
        "after motion onset, rows without truth and rows without an estimate are "
        "excluded. All errors in cm."
    )
    md += ["", STD_DEFINITION, ""]
    md += [
        "## Trajectories",
        "",
        _md_table(
            ["recording", "duration (s)", "captures", "min d (m)", "max d (m)", "max speed (m/s)"],
            _recording_rows(results),
        ),
        "",
    ]

    # main table
    rows = []
    for i, cfg in enumerate(results.configs):
        if cfg not in MAIN_CONFIGURATIONS:
            continue
        s = results.stats(i)
        p = PAPER_MAIN_TABLE.get(cfg.key, {})
        cov = results.coverage(i)
        rows.append(
            [
                cfg.label,
                *_stat_cells(s),
                str(s.n),
                "-" if math.isnan(cov) else f"{100 * cov:.1f}",
                *(_f(p.get(k)) for k in ("mae_cm", "medae_cm", "ae90_cm", "std_cm")),
            ]
        )
    if rows:
        md += [
            "## Main table (paper Table III)",
            "",
            _md_table(
                [
                    "configuration",
                    "MAE",
                    "MedAE",
                    "AE90",
                    "Std",
                    "n",
                    "within 1.645 std_m (%)",
                    "paper MAE",
                    "paper MedAE",
                    "paper AE90",
                    "paper Std",
                ],
                rows,
            ),
            "",
            '"within 1.645 std_m": the share of the errors within +-1.645 of the track\'s own '
            "std_m (90 % if std_m is honest; - where a configuration reports none).",
            "",
        ]

    # channels
    rows = []
    for i, cfg in enumerate(results.configs):
        if cfg not in CHANNEL_CONFIGURATIONS:
            continue
        s = results.stats(i)
        rows.append([cfg.label, *_stat_cells(s), str(s.n), _f(PAPER_CHANNEL_MEDAE_CM.get(cfg.key))])
    if rows:
        md += [
            "## Channel ablation (paper VI-D)",
            "",
            "Full system (A+B+C+D). The dual-channel row keeps the capture pairs i with "
            "(i // 2) % 2 == 0, halving each channel's rate so the total equals one "
            "channel's rate.",
            "",
        ]
        shown = list(results.decimation.items())[:3]
        if len(shown) < len(results.decimation):
            md.append(
                f"Per-channel rates of {len(shown)} of the {len(results.decimation)} "
                "trajectories (the table below pools all of them):"
            )
            md.append("")
        for name, d in shown:
            b, a = d["before_hz"], d["after_hz"]
            md.append(
                f"- {name}: per-channel rate before "
                + ", ".join(f"ch{c} {_f(v, 2)} Hz" for c, v in b.items())
                + "; after "
                + ", ".join(f"ch{c} {_f(v, 2)} Hz" for c, v in a.items())
            )
        md += [
            "",
            _md_table(["configuration", "MAE", "MedAE", "AE90", "Std", "n", "paper MedAE"], rows),
            "",
        ]

    # speed bins
    lim = ", ".join(f"ch{c}: {v:.3f} m/s" for c, v in sorted(results.limits_mps.items()))
    rows = []
    for i, cfg in enumerate(results.configs):
        sb = results.speed_stats(i)
        rows.append([cfg.label] + [f"{_f(v.medae_cm)} ({v.n})" for v in sb.values()])
    md += [
        "## Speed bins (paper VI-E)",
        "",
        f"Phase-ambiguity limits lambda / (4 dt) at the per-channel rate: {lim}. "
        f"MedAE in cm (samples); the paper reports MedAE below "
        f"{PAPER_SPEED_BIN_MEDAE_BOUND_CM} cm in every bin for the full system.",
        "",
        _md_table(["configuration"] + [b.label for b in results.bins], rows),
        "",
    ]

    if results.high_speed is not None:
        hs = results.high_speed
        info = results.recordings[hs]
        hi = max(results.limits_mps.values())
        lo = min(results.limits_mps.values())
        rows = []
        for i, cfg in enumerate(results.configs):
            s_all = results.region_stats(i, hs, hi)
            s_any = results.region_stats(i, hs, lo)
            rows.append(
                [
                    cfg.label,
                    _f(s_all.medae_cm),
                    _f(s_all.mae_cm),
                    _f(s_all.ae90_cm),
                    str(s_all.n),
                    _f(s_any.medae_cm),
                    str(s_any.n),
                ]
            )
        md += [
            f"### Fastest trajectory: {info.name} (max {_f(info.max_speed_mps)} m/s)",
            "",
            f"Rows with truth speed above {hi:.2f} m/s (both channels ambiguous) and above "
            f"{lo:.2f} m/s. Paper, full system above both limits: MedAE "
            f"{PAPER_HIGH_SPEED_CM['medae_cm']}, MAE {PAPER_HIGH_SPEED_CM['mae_cm']}, AE90 "
            f"{PAPER_HIGH_SPEED_CM['ae90_cm']} cm.",
            "",
            _md_table(
                [
                    "configuration",
                    f"MedAE >{hi:.2f}",
                    f"MAE >{hi:.2f}",
                    f"AE90 >{hi:.2f}",
                    "n",
                    f"MedAE >{lo:.2f}",
                    "n",
                ],
                rows,
            ),
            "",
        ]

    if results.fine_motion is not None:
        fm = results.fine_motion
        rows = []
        for i, cfg in enumerate(results.configs):
            if cfg not in MAIN_CONFIGURATIONS:
                continue
            s = results.stats(i, [fm])
            rows.append(
                [
                    cfg.label,
                    *_stat_cells(s),
                    str(s.n),
                    _f(PAPER_FINE_MOTION_MEDAE_CM.get(cfg.key), 1),
                ]
            )
        md += [
            f"## Fine motion (paper VI-C): {results.recordings[fm].name}",
            "",
            _md_table(["configuration", "MAE", "MedAE", "AE90", "Std", "n", "paper MedAE"], rows),
            "",
        ]

    ch = _drift_channels(drift)
    if ch:
        rows = []
        for c, d in sorted(ch.items()):
            p = PAPER_DRIFT_RAD.get(c, {})
            rows.append(
                [
                    f"ch{c}",
                    _f(d.get("raw_median_rad"), 3),
                    _f(d.get("raw_p90_rad"), 3),
                    _f(d.get("corrected_median_rad"), 3),
                    _f(d.get("corrected_p90_rad"), 3),
                    str(d.get("n", "-")),
                    _f(p.get("corrected_median_rad"), 3),
                    _f(p.get("corrected_p90_rad"), 3),
                ]
            )
        md += [
            "## Static phase drift (paper VI-A)",
            "",
            "|dphi| between consecutive captures of one channel at the target tap, raw "
            "and LOS-referenced (rad).",
            "",
            _md_table(
                [
                    "channel",
                    "raw median",
                    "raw p90",
                    "corrected median",
                    "corrected p90",
                    "n",
                    "paper corrected median",
                    "paper corrected p90",
                ],
                rows,
            ),
            "",
        ]

    md += ["## Reading", ""]
    md += [f"- {s}" for s in reading(results, drift)]
    if settings.get("simulated"):
        md.append(
            "- These numbers come from the built-in simulator, not from the paper's "
            "measurements; agreement or disagreement with the paper says how well the "
            "simulated scenes reproduce its conditions as much as it says anything about "
            "the algorithm."
        )
    md.append("")
    if figures:
        md += ["## Figures", ""]
        md += [f"![{Path(f).stem}]({Path(f).name})" for f in figures]
        md.append("")
    md += ["## Run settings", "", "```", json.dumps(_jsonable(settings), indent=2), "```", ""]
    md += _robustness_section(settings.get("robustness"))
    return "\n".join(md)


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if hasattr(x, "item") and callable(x.item):  # numpy scalar
        return _jsonable(x.item())
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return x


def package_version() -> str:
    try:
        from importlib.metadata import version

        return version("uwbphase")
    except Exception:  # not installed (source tree)
        try:
            from .. import __version__  # type: ignore[attr-defined]

            return str(__version__)
        except Exception:
            return "unknown"


def metrics_dict(
    results: ExperimentResults, drift: Any = None, settings: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Every number of the report as one JSON-friendly dict."""
    settings = dict(settings or {})
    settings.setdefault("package_version", package_version())
    settings.setdefault("runs", results.runs)
    settings.setdefault("exclude_first_moving_s", results.exclude_s)
    settings.setdefault("experiments_wall_time_s", results.wall_s)
    out = {
        "settings": settings,
        "std_definition": STD_DEFINITION,
        **results.summary(),
        "paper": {
            "main": PAPER_MAIN_TABLE,
            "channel_ablation_medae_cm": PAPER_CHANNEL_MEDAE_CM,
            "fine_motion_medae_cm": PAPER_FINE_MOTION_MEDAE_CM,
            "high_speed_cm": PAPER_HIGH_SPEED_CM,
            "speed_bin_medae_bound_cm": PAPER_SPEED_BIN_MEDAE_BOUND_CM,
            "drift_rad": {str(k): v for k, v in PAPER_DRIFT_RAD.items()},
        },
        "reading": reading(results, drift),
    }
    ch = _drift_channels(drift)
    if ch:
        out["drift"] = {"channels": {str(c): d for c, d in sorted(ch.items())}}
    return _jsonable(out)


def write_report(
    out_dir: str | os.PathLike[str],
    results: ExperimentResults,
    drift: Any = None,
    settings: Mapping[str, Any] | None = None,
    figures: Sequence[str] = (),
) -> tuple[Path, Path]:
    """Write ``out_dir/metrics.json`` then ``out_dir/report.md`` (atomically each)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = metrics_dict(results, drift, settings)
    mpath = atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    rpath = atomic_write_text(
        out / "report.md", render_markdown(results, drift, metrics["settings"], figures)
    )
    return rpath, mpath


__all__ = [
    "PAPER_DRIFT_RAD",
    "STD_DEFINITION",
    "atomic_write_text",
    "main_table_text",
    "metrics_dict",
    "reading",
    "render_markdown",
    "write_report",
]
