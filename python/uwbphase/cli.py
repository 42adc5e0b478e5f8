"""The ``uwbphase`` command line (shared/spec/cli.md).

Every command prints ``--help``. Bad input ends with a one-line ``error: <file>: <what>`` and a
non-zero exit, never a traceback, and leaves no partial output file (writers are atomic).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .errors import UwbPhaseError

EXIT_BAD_INPUT = 2


class CliError(Exception):
    """A one-line user-facing error."""


def _channels_arg(text: str) -> list[int]:
    try:
        chans = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected channel numbers like 5,9, got {text!r}"
        ) from None
    if not chans:
        raise argparse.ArgumentTypeError("expected at least one channel")
    return chans


def _int_at_least(minimum: int, what: str):
    """argparse type: an integer >= minimum, with a one-line message naming what it is."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value

    return parse


_positive_int = _int_at_least(1, "a positive integer")


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a rate in [0, 1], got {value}")
    return value


_seed = _int_at_least(0, "an integer seed >= 0")


def _existing(path: str) -> Path:
    p = Path(path)
    if not p.exists():
        raise CliError(f"{p}: no such file")
    if p.is_dir():
        raise CliError(f"{p}: is a directory, expected a file")
    return p


def _progress(label: str, quiet: bool):
    from .progress import ProgressBar

    return ProgressBar(label, enabled=not quiet)


# ------------------------------------------------------------------------------------ commands


def cmd_demo(args: argparse.Namespace) -> int:
    from .evaluate.demo import run_demo

    run_demo(out_dir=args.out, runs=args.runs, quick=args.quick, progress=not args.quiet)
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from .io import write_recording
    from .simulate import SCENES, simulate

    if args.list:
        for spec in SCENES.values():
            print(f"{spec.name:<20} {spec.duration_s:5.1f} s  {spec.description}")
        return 0
    if not args.scene or not args.output:
        raise CliError("simulate: give a SCENE and -o REC.h5 (or --list)")
    if args.scene not in SCENES:
        raise CliError(f"{args.scene}: unknown scene (known: {', '.join(SCENES)})")
    rec = simulate(args.scene, args.seed, progress=_progress("simulate", args.quiet))
    write_recording(args.output, rec)
    print(f"wrote {args.output}: {rec.n_captures} captures, {rec.duration_s:.1f} s")
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    from .config import PipelineConfig, load_config
    from .io import open_recording, write_track_csv
    from .pipeline import track

    src = _existing(args.recording)
    cfg = load_config(args.config) if args.config else PipelineConfig()
    with open_recording(src) as reader:
        start = time.perf_counter()
        trk = track(
            reader,
            cfg,
            stages=args.stages,
            channels=args.channels,
            seed=args.seed,
            progress=_progress("track", args.quiet),
        )
        elapsed = time.perf_counter() - start
    write_track_csv(args.output, trk.columns())
    per_capture_us = 1e6 * elapsed / max(len(trk), 1)
    print(
        f"wrote {args.output}: {len(trk)} rows, stages {trk.stages}, seed {trk.seed} "
        f"({per_capture_us:.1f} us/capture)"
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from .config import load_config
    from .evaluate.demo import run_evaluate

    paths = [_existing(p) for p in args.recordings]
    cfg = load_config(args.config) if args.config else None
    run_evaluate(
        paths,
        runs=args.runs,
        out_dir=args.out,
        progress=not args.quiet,
        scheduler=args.scheduler,
        pipeline_config=cfg,
    )
    return 0


def cmd_drift(args: argparse.Namespace) -> int:
    from .drift import analyze_drift
    from .io import read_recording

    rec = read_recording(_existing(args.recording))
    result = analyze_drift(rec, args.target_offset)
    if not result.channels:
        raise CliError(
            f"{args.recording}: no channel with two captures and a reflection to analyse"
        )
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
        return 0
    print(
        f"{'channel':>7} {'n':>6} {'tap':>6}  {'raw med':>8} {'raw p90':>8}  "
        f"{'corr med':>8} {'corr p90':>8}  (|dphi|, rad)"
    )
    for ch, d in sorted(result.channels.items()):
        print(
            f"{ch:>7} {d.n:>6} {d.target_offset_bins:>6.2f}  {d.raw_median_rad:>8.3f} "
            f"{d.raw_p90_rad:>8.3f}  {d.corrected_median_rad:>8.3f} {d.corrected_p90_rad:>8.3f}"
        )
    return 0


def cmd_convert(args: argparse.Namespace) -> int:
    if args.kind == "capture":
        return cmd_convert_capture(args)
    from .io import read_decaranging, write_recording

    src = _existing(args.log)
    imported = read_decaranging(src, channel=args.channel)
    write_recording(args.output, imported.recording)
    skipped = ", ".join(f"{n} {why}" for why, n in imported.skipped.items()) or "none"
    print(
        f"wrote {args.output}: {imported.recording.n_captures} captures of "
        f"{imported.n_blocks} CIR blocks (skipped: {skipped})"
    )
    return 0


def cmd_convert_capture(args: argparse.Namespace) -> int:
    from .io import write_recording
    from .io.capture_log import capture_log_to_recording, read_capture_log

    src = _existing(args.log)
    log = read_capture_log(src)
    for notice in log.notices:
        print(f"note: {notice}", file=sys.stderr)
    rec, skipped = capture_log_to_recording(log, device_id=args.device)
    write_recording(args.output, rec)
    c = log.counters
    fault_keys = ("crc", "magic", "version", "kind", "length", "field", "truncated")
    faults = ", ".join(f"{c[k]} {k}" for k in fault_keys if c[k]) or "none"
    seq = ", ".join(
        f"{c[k]} {k}" for k in ("frames_missing", "duplicates", "reordered", "restarts") if c[k]
    )
    left_out = ", ".join(f"{n} {why}" for why, n in skipped.items()) or "none"
    print(
        f"wrote {args.output}: {rec.n_captures} captures of {c['captures']} intact "
        f"(faulty frames: {faults}; sequence: {seq or 'no gaps'}; left out: {left_out})"
    )
    return 0


def cmd_emulate(args: argparse.Namespace) -> int:
    from .emulate import check_target, inject_faults, open_target, run_emulator, scene_frames

    check_target(args.to)
    rec, source = _emulated_recording(args)
    frames = scene_frames(rec, sample_format=args.format)
    target = open_target(args.to, rec, source, link=args.link, wait_s=args.wait)
    kinds = ["bitflip", "drop", "truncate", "duplicate"] + (["reorder"] if target.datagram else [])
    payloads, report = inject_faults(
        frames, args.faults, kinds=kinds, datagram=target.datagram, seed=args.seed or 0
    )
    print(f"emulate: {source} -> {target.describe}", flush=True)
    try:
        sent = run_emulator(
            payloads,
            target,
            realtime=args.realtime,
            disconnect_at_s=args.disconnect_at,
            report=report,
        )
    except BaseException:
        abort = getattr(target, "abort", target.close)
        abort()
        raise
    target.close()
    print(
        f"emulate: sent {sent} frames ({rec.n_captures} captures, {rec.duration_s:.1f} s) "
        f"to {target.describe}; faults: {report.summary()}"
    )
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    import signal

    from .io.capture_log import CaptureLogWriter
    from .sources import open_source, parse_source

    out = Path(args.output)
    if out.exists():
        raise CliError(f"{out}: already exists (a capture log is never overwritten)")
    if parse_source(args.source).scheme == "file":
        raise CliError(f"{args.source}: record takes a live source (serial, tcp, udp)")

    def notice(text: str) -> None:
        print(f"note: {text}", file=sys.stderr, flush=True)

    def stop(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    src = open_source(args.source, on_notice=notice, reconnect_timeout_s=args.reconnect_timeout)
    n = 0
    try:
        with (
            src,
            CaptureLogWriter(
                out, source=args.source, tx_position_m=args.tx, rx_position_m=args.rx
            ) as writer,
        ):
            src.record = writer
            start = time.monotonic()
            try:
                while not src.ended:
                    n += len(src.read(0.1))
                    if args.duration is not None and time.monotonic() - start >= args.duration:
                        break
                    if args.count is not None and n >= args.count:
                        break
            except KeyboardInterrupt:
                pass
    finally:
        signal.signal(signal.SIGTERM, previous)
    c = src.counters
    faults = sum(c[k] for k in ("crc", "magic", "version", "kind", "length", "field", "truncated"))
    print(
        f"wrote {out}: {n} captures, {faults} faulty frames, {c['frames_missing']} missing, "
        f"{c['reconnects']} reconnects"
    )
    return 0


def _position(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z in metres, got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected three finite numbers X,Y,Z, got {text!r}")
    return values


def _emulated_recording(args: argparse.Namespace):
    """The scene (or a recording file) to stream, cropped to --duration."""
    from .io import read_recording
    from .simulate import SCENES, simulate

    if args.scene.endswith(".h5"):
        rec = read_recording(_existing(args.scene))
        if args.duration is not None:
            rec = rec.select(rec.t_s - rec.t_s[0] <= args.duration)
        return rec, f"emulate {Path(args.scene).name}"
    if args.scene not in SCENES:
        raise CliError(f"{args.scene}: unknown scene (known: {', '.join(SCENES)})")
    rec = simulate(args.scene, args.seed, duration_s=args.duration)
    return rec, f"emulate {args.scene} seed {args.seed if args.seed is not None else 'default'}"


def cmd_info(args: argparse.Namespace) -> int:
    import numpy as np

    from .io import open_recording

    with open_recording(_existing(args.recording)) as r:
        n = r.n_captures
        duration = float(r.t_s[-1] - r.t_s[0]) if n else 0.0
        print(f"file            {r.path}")
        print(f"format version  {r.version}")
        if r.source:
            print(f"source          {r.source}")
        print(
            f"captures        {n} over {duration:.3f} s"
            + (f" ({(n - 1) / duration:.1f} /s)" if duration > 0 else "")
        )
        print(f"CIR length      {r.cir_length} samples, {r.cir_sample_period_s * 1e9:.4f} ns each")
        print(
            f"tx / rx (m)     {np.round(r.tx_position_m, 4).tolist()} / "
            f"{np.round(r.rx_position_m, 4).tolist()}"
        )
        for ch, fc in sorted(r.channels.items()):
            t = r.t_s[r.channel == ch]
            rate = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 and t[-1] > t[0] else math.nan
            fp = r.fp_index[r.channel == ch]
            fp_txt = (
                f"fp_index {np.nanmedian(fp):.2f} (median)"
                if np.isfinite(fp).any()
                else "fp_index unknown"
            )
            print(f"channel {ch:<7} {t.size} captures, {rate:.2f} /s, {fc / 1e6:.1f} MHz, {fp_txt}")
        gt = r.ground_truth
        if gt is None:
            print("ground truth    none")
        else:
            ok = np.isfinite(gt.distance_m)
            rng = (
                f"{np.nanmin(gt.distance_m):.3f}-{np.nanmax(gt.distance_m):.3f} m"
                if ok.any()
                else "all NaN"
            )
            print(
                f"ground truth    {gt.t_s.size} samples, distance {rng}, "
                f"{np.count_nonzero(~ok)} lost"
            )
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    result = run_bench()
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        print(result.table())
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from .tune import run_tune

    paths = [_existing(p) for p in args.recordings]
    run_tune(
        paths,
        trials=args.trials,
        scheduler=args.scheduler,
        output=args.output,
        seed=args.seed,
        progress=not args.quiet,
    )
    return 0


# ------------------------------------------------------------------------------------- parser


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (``error: <what>``, exit 2), like every other bad input."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="uwbphase",
        description="Phase-based tag-free ranging with a bistatic DW3000 UWB radar.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"uwbphase {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    def add(name: str, func, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
        p.set_defaults(func=func)
        return p

    p = add(
        "demo",
        cmd_demo,
        "Simulate the benchmark scenes, run every pipeline configuration, write a report.",
    )
    p.add_argument(
        "--out", default="uwbphase-report", help="output directory (default: uwbphase-report)"
    )
    p.add_argument(
        "--runs",
        type=_positive_int,
        default=None,
        help="filter runs per configuration (default 20; 2 with --quick)",
    )
    p.add_argument(
        "--quick", action="store_true", help="short scenes and few runs (well under a minute)"
    )

    p = add("simulate", cmd_simulate, "Write one simulated recording.")
    p.add_argument("scene", nargs="?", help="scene name (see --list)")
    p.add_argument("-o", "--output", help="output recording (.h5)")
    p.add_argument("--seed", type=_seed, default=None, help="noise seed (default: the scene's)")
    p.add_argument("--list", action="store_true", help="list the built-in scenes")

    p = add(
        "track", cmd_track, "Run the ranging pipeline over a recording and write the track CSV."
    )
    p.add_argument("recording", help="input recording (.h5)")
    p.add_argument("-o", "--output", required=True, help="output track (.csv)")
    p.add_argument("--config", help="pipeline configuration (.toml)")
    p.add_argument(
        "--stages",
        choices=["A", "AD", "ABD", "ABCD"],
        default=None,
        help="pipeline stages (default: the configuration's, ABCD)",
    )
    p.add_argument(
        "--channels",
        type=_channels_arg,
        default=None,
        help="channels to use, e.g. 5,9 (default: all)",
    )
    p.add_argument("--seed", type=_seed, default=0, help="filter seed (default 0)")

    p = add(
        "evaluate", cmd_evaluate, "Error tables per configuration for recordings with ground truth."
    )
    p.add_argument("recordings", nargs="+", help="recordings (.h5) with /ground_truth")
    p.add_argument(
        "--runs", type=_positive_int, default=20, help="filter runs per configuration (default 20)"
    )
    p.add_argument(
        "--out",
        default="uwbphase-evaluation",
        help="output directory (default: uwbphase-evaluation)",
    )
    p.add_argument(
        "--config",
        help="pipeline configuration (.toml) for every configuration's shared parameters",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address tcp://host:port (default: local processes)",
    )

    p = add("drift", cmd_drift, "Static phase-drift analysis, raw vs LOS-referenced, per channel.")
    p.add_argument("recording", help="input recording (.h5) of a static scene")
    p.add_argument(
        "--target-offset",
        type=float,
        default=None,
        metavar="SAMPLES",
        help="target tap in samples after the LOS peak (default: the strongest reflection)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")

    p = add("convert", cmd_convert, "Convert a vendor log into a recording.")
    p.add_argument("kind", choices=["decaranging", "capture"], help="log kind")
    p.add_argument("log", help="input log (capture: a .uwbcap capture log)")
    p.add_argument("-o", "--output", required=True, help="output recording (.h5)")
    p.add_argument(
        "--channel", type=int, default=None, help="channel number (default: from the log header)"
    )
    p.add_argument(
        "--device",
        type=_int_at_least(0, "a device id >= 0"),
        default=None,
        help="capture: the device to keep (default: the device of the first capture)",
    )

    p = add(
        "emulate",
        cmd_emulate,
        "A virtual device: stream a simulated scene as wire-format frames (pty, TCP, UDP, file).",
    )
    p.add_argument("scene", help="scene name (see simulate --list) or a recording (.h5)")
    p.add_argument(
        "--to",
        required=True,
        metavar="TARGET",
        help="pty, tcp://HOST:PORT (listen), udp://HOST:PORT (send) or a .uwbcap file",
    )
    p.add_argument("--seed", type=_seed, default=None, help="scene and fault seed")
    p.add_argument("--realtime", action="store_true", help="send at the scene's pace")
    p.add_argument(
        "--faults",
        type=_fraction,
        default=0.0,
        metavar="RATE",
        help="fraction of frames hit by a fault (bit flip, dropped byte, truncation, duplicate; "
        "on UDP also reordering)",
    )
    p.add_argument(
        "--disconnect-at",
        type=float,
        default=None,
        metavar="S",
        help="drop the link once at S seconds of device time and offer it again",
    )
    p.add_argument(
        "--format",
        choices=["int16", "int24", "float32"],
        default="int24",
        help="sample format (default int24, as the DW3000 accumulator)",
    )
    p.add_argument("--duration", type=float, default=None, help="crop the scene to S seconds")
    p.add_argument("--link", default=None, help="pty: keep a symlink at this path to the device")
    p.add_argument(
        "--wait",
        type=float,
        default=30.0,
        help="tcp: seconds to wait for a client (default 30)",
    )

    p = add(
        "record",
        cmd_record,
        "Record a live source's raw frames to a capture log (.uwbcap), without tracking.",
    )
    p.add_argument(
        "source",
        metavar="SOURCE",
        help="serial:PATH[?baud=N], tcp://HOST:PORT, udp://[HOST]:PORT or file:LOG.uwbcap",
    )
    p.add_argument("-o", "--output", required=True, help="output capture log (.uwbcap)")
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    p.add_argument("--count", type=_positive_int, default=None, help="stop after N captures")
    p.add_argument(
        "--reconnect-timeout",
        type=float,
        default=None,
        metavar="S",
        help="give up after S seconds without the device (default: keep trying)",
    )
    p.add_argument(
        "--tx",
        type=_position,
        default=[0.186, 0.0, 0.181],
        help="transmitter antenna X,Y,Z in the radar frame, m (default: the paper's rover)",
    )
    p.add_argument(
        "--rx",
        type=_position,
        default=[0.0, 0.0, 0.0],
        help="receiver antenna X,Y,Z in the radar frame, m (default 0,0,0)",
    )

    p = add("info", cmd_info, "What a recording holds.")
    p.add_argument("recording", help="input recording (.h5)")

    p = add(
        "tune",
        cmd_tune,
        "Random search over the filter's parameters on recordings with ground truth.",
    )
    p.add_argument("recordings", nargs="+", help="recordings (.h5) with /ground_truth")
    p.add_argument(
        "--trials", type=_positive_int, default=32, help="parameter sets to try (default 32)"
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address tcp://host:port (default: local processes)",
    )
    p.add_argument("-o", "--output", required=True, help="best configuration (.toml)")
    p.add_argument("--seed", type=_seed, default=0, help="search seed (default 0)")

    p = add("bench", cmd_bench, "Per-capture cost of the compiled pipeline vs the numpy reference.")
    p.add_argument("--json", action="store_true", help="print JSON")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, UwbPhaseError) as exc:
        print(f"error: {exc}", file=sys.stderr)
    except OSError as exc:
        where = exc.filename if exc.filename else "i/o"
        print(f"error: {where}: {exc.strerror or exc}", file=sys.stderr)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    return EXIT_BAD_INPUT


__all__ = ["main", "build_parser"]
