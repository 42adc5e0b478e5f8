"""The ``uwbphase`` command line (docs/cli.md).

Every command prints ``--help``. Bad input ends with a one-line ``error: <file>: <what>`` and a
non-zero exit, never a traceback, and leaves no partial output file (writers are atomic).
Output targets are checked before the work starts; every recording is first opened in a child
process (uwbphase.io.probe), so a libhdf5 crash on a damaged file is reported, not fatal.
SIGTERM cleans up like Ctrl-C; a closed stdout (``| head``) ends the command quietly.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import stat
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .errors import UwbPhaseError

EXIT_BAD_INPUT = 2
#: exit status of a command stopped by SIGTERM / ended by a closed pipe (128 + signal number)
EXIT_TERMINATED = 128 + signal.SIGTERM
#: ``live`` with only compiled sinks: how long the core gathers estimates before Python sees
#: them (each has left its sinks already; python/uwbphase/live/compiled.py), s
LIVE_GATHER_S = 0.1
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE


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


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {value}")
    return value


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` (temporary files) runs."""


def _existing(path: str) -> Path:
    """An input file: it exists and is a regular file (a FIFO would block, a device not end)."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise CliError(f"{p}: file not found") from None
    except OSError as exc:
        raise CliError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise CliError(f"{p}: is a directory, expected a file")
    if not stat.S_ISREG(st.st_mode):
        raise CliError(f"{p}: is not a regular file (a FIFO or device?); inputs must be files")
    return p


def _recording(path: str) -> Path:
    """An input recording, opened once in a child process first (uwbphase.io.probe)."""
    from .io import probe_recording

    p = _existing(path)
    probe_recording(p)
    return p


def _output(path: str, *inputs: Path | str | None) -> Path:
    """Check an output target before the work (uwbphase.io.atomic.check_output_target)."""
    from .io import check_output_target

    check_output_target(path, [i for i in inputs if i])
    return Path(path)


def _warn(where: object, notes: Sequence[str]) -> None:
    for note in notes:
        print(f"warning: {where}: {note}", file=sys.stderr)


def _progress(label: str, quiet: bool):
    from .progress import ProgressBar

    return ProgressBar(label, enabled=not quiet)


# ------------------------------------------------------------------------------------ commands


def cmd_demo(args: argparse.Namespace) -> int:
    from .extras import require

    require("eval", "uwbphase demo")
    from .evaluate.demo import run_demo

    run_demo(out_dir=args.out, runs=args.runs, quick=args.quick, progress=not args.quiet)
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from .io import write_recording
    from .simulator import EXTRA_SCENES, SCENES, simulate

    scenes = {**SCENES, **EXTRA_SCENES}  # the benchmark scenes, then the extra ones
    if args.list:
        for spec in scenes.values():
            print(f"{spec.name:<20} {spec.duration_s:5.1f} s  {spec.description}")
        return 0
    if not args.scene or not args.output:
        raise CliError("simulate: give a SCENE and -o REC.h5 (or --list)")
    if args.scene not in scenes:
        raise CliError(f"{args.scene}: unknown scene (known: {', '.join(scenes)})")
    _output(args.output)
    rec = simulate(args.scene, args.seed, progress=_progress("simulate", args.quiet))
    write_recording(args.output, rec)
    print(f"wrote {args.output}: {rec.n_captures} captures, {rec.duration_s:.1f} s")
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    import numpy as np

    from .config import PipelineConfig, load_config
    from .io import open_recording, write_track_csv
    from .pipeline import track

    src = _recording(args.recording)
    cfg = load_config(_existing(args.config)) if args.config else PipelineConfig()
    _output(args.output, src, args.config)
    with open_recording(src) as reader:
        missing = sorted(set(args.channels or ()) - set(reader.channels))
        if missing:
            raise CliError(
                f"{src}: channels {missing} not in the recording (it has {sorted(reader.channels)})"
            )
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
        notes = reader.notes()
    write_track_csv(args.output, trk.columns())
    if len(trk) and not np.isfinite(trk.distance_m).any():
        notes.append(
            "no capture gave a distance (the track is all NaN): check the CIRs, the "
            "fp_index values and the time stamps"
        )
    _warn(src, notes)
    per_capture_us = 1e6 * elapsed / max(len(trk), 1)
    print(
        f"wrote {args.output}: {len(trk)} rows, stages {trk.stages}, seed {trk.seed} "
        f"({per_capture_us:.1f} us/capture)"
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from .extras import require

    require("eval", "uwbphase evaluate")
    from .config import load_config
    from .evaluate.evaluation import run_evaluate

    paths = [_recording(p) for p in args.recordings]
    cfg = load_config(_existing(args.config)) if args.config else None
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

    rec = read_recording(_recording(args.recording))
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
    _output(args.output, src)
    imported = read_decaranging(src, channel=args.channel)
    write_recording(args.output, imported.recording)
    skipped = ", ".join(f"{n} {why}" for why, n in imported.skipped.items()) or "none"
    print(
        f"wrote {args.output}: {imported.recording.n_captures} captures of "
        f"{imported.n_blocks} CIR blocks (skipped: {skipped})"
    )
    rec = imported.recording
    if (rec.tx_position_m == rec.rx_position_m).all():
        _warn(
            args.output,
            [
                "tx = rx = (0, 0, 0): a tag-based log has no radar geometry; set the antenna "
                "positions before tracking a reflector"
            ],
        )
    return 0


def cmd_convert_capture(args: argparse.Namespace) -> int:
    from .io import write_recording
    from .io.capture_log import capture_log_to_recording, read_capture_log
    from .sources.capture import CORRUPT_KINDS

    src = _existing(args.log)
    log = read_capture_log(src)
    for notice in log.notices:
        print(f"note: {notice}", file=sys.stderr)
    rec, skipped = capture_log_to_recording(log, device_id=args.device)
    write_recording(args.output, rec)
    c = log.counters
    faults = ", ".join(f"{c[k]} {k}" for k in CORRUPT_KINDS if c[k]) or "none"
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
    from .emulate import (
        check_target,
        inject_faults,
        open_target,
        run_emulator,
        scene_frames,
        write_sent_log,
    )

    check_target(args.to)
    if args.timestamps:
        _output(args.timestamps)
    sent_log: list = []  # (frame, host time its write began), for --timestamps
    on_sent = (lambda frame, unix_s: sent_log.append((frame, unix_s))) if args.timestamps else None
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
            on_sent=on_sent,
        )
    except BaseException:
        abort = getattr(target, "abort", target.close)
        abort()
        raise
    target.close()
    if args.timestamps:
        write_sent_log(args.timestamps, sent_log)
    print(
        f"emulate: sent {sent} frames ({rec.n_captures} captures, {rec.duration_s:.1f} s) "
        f"to {target.describe}; faults: {report.summary()}"
    )
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    import signal

    from .io.capture_log import CaptureLogWriter
    from .sources import open_source, parse_source
    from .sources.capture import CORRUPT_KINDS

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
    faults = sum(c[k] for k in CORRUPT_KINDS)
    print(
        f"wrote {out}: {n} captures, {faults} faulty frames, {c['frames_missing']} missing, "
        f"{c['reconnects']} reconnects"
    )
    return 0


def cmd_live(args: argparse.Namespace) -> int:
    import gc

    from .config import PipelineConfig, load_config
    from .live import CsvSink, JsonLinesSink, LiveSession, UdpSink
    from .live.cir_datagram import cir_sink_for
    from .live.sinks import parse_host_port

    cfg = load_config(_existing(args.config)) if args.config else PipelineConfig()
    udp = parse_host_port(args.udp) if args.udp else None
    if args.udp_cir and udp is None:
        raise CliError("--udp-cir: sends to --udp HOST:PORT, which is not given")
    if args.plot_save and not args.plot:
        raise CliError(f"{args.plot_save}: --plot-save goes with --plot")
    if args.record and Path(args.record).exists():
        raise CliError(f"{args.record}: already exists (a capture log is never overwritten)")
    stopping = False

    def stop(signum, frame):
        nonlocal stopping
        if not stopping:  # (a second signal during the shutdown is not an error)
            stopping = True
            raise KeyboardInterrupt

    def notice(text: str) -> None:
        print(f"note: {text}", file=sys.stderr, flush=True)

    viewer = _start_viewer(args) if args.plot else None
    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        session = LiveSession(
            args.source,
            cfg,
            record=args.record,
            realtime=args.realtime,
            reconnect_timeout_s=args.reconnect_timeout,
            queue_size=args.queue,
            seed=args.seed,
            on_notice=notice,
            # (the CLI reads no estimate itself: with only compiled sinks (-o, --udp) Python
            # wakes for the status and counters, not per frame)
            gather_s=LIVE_GATHER_S,
        )
        try:
            if args.output:
                session.sinks.sinks.append(CsvSink(args.output))
            if args.jsonl:
                session.sinks.sinks.append(JsonLinesSink())
            if udp is not None:
                session.sinks.sinks.append(UdpSink(*udp))
                if args.udp_cir:
                    session.capture_sinks.sinks.append(cir_sink_for(session, *udp))
            if viewer is not None:
                session.sinks.sinks.append(UdpSink("127.0.0.1", viewer.port))
                session.capture_sinks.sinks.append(cir_sink_for(session, "127.0.0.1", viewer.port))
            if args.mcap:
                from .live.mcap_sink import McapSink

                session.sinks.sinks.append(McapSink(args.mcap, cfg.max_distance_m))
            # what start-up made (modules, arrays) is never garbage: the collector's full
            # passes, rare but long, skip it from here on
            gc.freeze()
            _live_loop(session, args.duration, sys.stderr.isatty())
        finally:
            session.close()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if viewer is not None:
            last = viewer.stop()
            if last:
                print(f"note: {last}", file=sys.stderr, flush=True)
    print(session.stats.summary_line(), file=sys.stderr, flush=True)
    return 0


def _start_viewer(args: argparse.Namespace):
    """``live --plot``: the view in its own process, listening on a free loopback port."""
    from .extras import require
    from .live.view import ViewerProcess

    require("plot", "uwbphase live --plot")
    if args.plot_save:
        _output(args.plot_save)
    return ViewerProcess(args.plot_window, save=args.plot_save)


def cmd_plot(args: argparse.Namespace) -> int:
    from .config import PipelineConfig, load_config
    from .extras import require

    require("plot", "uwbphase plot")
    track = _existing(args.track)
    rec = _recording(args.recording) if args.recording else None
    cfg = load_config(_existing(args.config)) if args.config else PipelineConfig()
    out = _output(args.output, track, rec, args.config)
    from .live.track_figure import plot_track_file

    plot_track_file(track, out, recording=rec, config=cfg)
    print(f"wrote {out}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from .live.view import run_view

    if args.after is not None and args.save is None:
        raise CliError("--after: goes with --save PNG")
    run_view(
        args.listen,
        window_s=args.window,
        device=args.device,
        save=args.save,
        after_s=args.after,
        rate_hz=args.rate,
        out=(lambda text: None) if args.quiet else None,
    )
    return 0


def _live_loop(session, duration_s: float | None, status: bool) -> None:
    """Tracks until the source ends, ``duration_s`` passes or a signal stops it; a status
    line about once a second on a terminal."""
    start = last = time.monotonic()
    try:
        while not session.ended:
            now = time.monotonic()
            if duration_s is not None and now - start >= duration_s:
                break
            session.poll(0.1)
            if status and now - last >= 1.0:
                last = now
                print(f"\r{session.stats.status_line()}\x1b[K", end="", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        pass
    if status:
        print(file=sys.stderr)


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
    from .simulator import SCENES, simulate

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

    with open_recording(_recording(args.recording)) as r:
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
        if r.target_normal is not None:
            print(f"target normal   {np.round(r.target_normal, 4).tolist()} (radar frame)")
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
        _warn(r.path, r.notes())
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

    paths = [_recording(p) for p in args.recordings]
    _output(args.output, *paths)
    run_tune(
        paths,
        trials=args.trials,
        scheduler=args.scheduler,
        output=args.output,
        seed=args.seed,
        progress=not args.quiet,
    )
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .calibrate import STATIC_SPREAD_M, calibration_toml, channel_offsets
    from .config import PipelineConfig, load_config
    from .io import open_recording
    from .io.atomic import atomic_write_text

    src = _recording(args.recording)
    _output(args.output, src)
    cfg = load_config(args.config) if args.config else PipelineConfig()
    with open_recording(src) as reader:
        try:
            offsets = channel_offsets(reader, args.distance, cfg)
        except UwbPhaseError as e:
            raise CliError(f"{src}: {e}") from None
    for o in offsets:
        print(
            f"channel {o.channel}: offset {100 * o.offset_m:+.2f} cm "
            f"({o.n} detections, spread {100 * o.spread_m:.2f} cm)"
        )
        if o.spread_m > STATIC_SPREAD_M:
            print(
                f"warning: {src}: channel {o.channel}'s coarse ranges spread "
                f"{100 * o.spread_m:.1f} cm: was the target static?",
                file=sys.stderr,
            )
    atomic_write_text(args.output, calibration_toml(offsets, str(src), args.distance))
    print(f"wrote {args.output}")
    return 0


# ------------------------------------------------------------------------------------- parser


class _VersionAction(argparse.Action):
    """``--version``, looked up only when asked for (the metadata lookup costs ~0.1 s of
    every start-up otherwise)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from . import __version__

        print(f"uwbphase {__version__}")
        parser.exit(0)


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (``error: <what>``, exit 2), like every other bad input."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message} (see --help)\n")


def _source_argument(p: argparse.ArgumentParser) -> None:
    """The SOURCE of ``record`` and ``live`` (cli.md), and how long to wait for it."""
    p.add_argument(
        "source",
        metavar="SOURCE",
        help="serial:PATH[?baud=N], tcp://HOST:PORT, udp://[HOST]:PORT or file:LOG.uwbcap",
    )
    p.add_argument(
        "--reconnect-timeout",
        type=float,
        default=None,
        metavar="S",
        help="give up after S seconds without the device (default: keep trying)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="uwbphase",
        description="Phase-based tag-free ranging with a bistatic DW3000 UWB radar.",
    )
    parser.add_argument("--version", action=_VersionAction)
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
    p.add_argument(
        "--config",
        help="pipeline configuration (.toml); its [radar] target_normal = [nx, ny, nz], if set, "
        "overrides the recording's target plane normal (default: the recording's, else +x)",
    )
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
        "--timestamps",
        default=None,
        metavar="CSV",
        help="write each frame's send time (seq,kind,t_s,sent_unix_s) here at the end",
    )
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
    _source_argument(p)
    p.add_argument("-o", "--output", required=True, help="output capture log (.uwbcap)")
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    p.add_argument("--count", type=_positive_int, default=None, help="stop after N captures")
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

    p = add(
        "live",
        cmd_live,
        "Track in real time from a device (or a capture log) and publish every estimate.",
    )
    _source_argument(p)
    p.add_argument("-o", "--output", default=None, help="track CSV, one row flushed per estimate")
    p.add_argument("--record", default=None, metavar="LOG", help="record the raw frames (.uwbcap)")
    p.add_argument("--jsonl", action="store_true", help="JSON lines on stdout")
    p.add_argument("--udp", default=None, metavar="HOST:PORT", help="a JSON datagram per estimate")
    p.add_argument(
        "--mcap", default=None, metavar="F", help="a ROS 2 bag (.mcap; needs the [ros] extra)"
    )
    p.add_argument("--config", help="pipeline configuration (.toml); [radar] holds the geometry")
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    p.add_argument("--realtime", action="store_true", help="file: replay at the recorded pace")
    p.add_argument(
        "--queue", type=_positive_int, default=256, help="captures queued at most (default 256)"
    )
    p.add_argument("--seed", type=_seed, default=0, help="particle filter seed (default 0)")
    p.add_argument(
        "--udp-cir",
        action="store_true",
        help="also send each capture's |CIR| to --udp (the live view's heatmap; docs/live-view.md)",
    )
    p.add_argument(
        "--plot",
        action="store_true",
        help="show the live view (uwbphase view, its own process; needs the [plot] extra)",
    )
    p.add_argument(
        "--plot-window", type=_positive_float, default=10.0, metavar="S",
        help="--plot: seconds of track shown (default 10)",
    )  # fmt: skip
    p.add_argument(
        "--plot-save", default=None, metavar="PNG",
        help="--plot: no window; the view's last picture to PNG when live stops",
    )  # fmt: skip

    p = add(
        "view",
        cmd_view,
        "The live view: distance track and |CIR| range-time heatmap from live's UDP stream.",
    )
    p.add_argument("listen", metavar="udp://[HOST]:PORT", help="where to listen (no host: all)")
    p.add_argument(
        "--window", type=_positive_float, default=10.0, metavar="S",
        help="seconds of device time shown (default 10)",
    )  # fmt: skip
    p.add_argument(
        "--device", type=_int_at_least(0, "a device id >= 0"), default=None,
        help="the device to show (default: the first heard)",
    )  # fmt: skip
    p.add_argument(
        "--save", default=None, metavar="PNG",
        help="no window: write the picture to PNG after --after S, or when stopped",
    )  # fmt: skip
    p.add_argument(
        "--after", type=_positive_float, default=None, metavar="S",
        help="--save: write the snapshot after S seconds and exit (default: when stopped)",
    )  # fmt: skip
    p.add_argument(
        "--rate", type=_positive_float, default=10.0, metavar="HZ",
        help="window redraws per second (default 10)",
    )  # fmt: skip

    p = add(
        "plot",
        cmd_plot,
        "The live view's picture of a whole track CSV (and a recording's |CIR| and truth).",
    )
    p.add_argument("track", help="a track CSV (uwbphase track, or live -o)")
    p.add_argument("-o", "--output", required=True, help="output picture (.png)")
    p.add_argument(
        "--recording", default=None, metavar="REC.h5",
        help="the recording of the same captures: the |CIR| heatmap, and its ground truth",
    )  # fmt: skip
    p.add_argument("--config", help="pipeline configuration (.toml): calibration, target normal")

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

    p = add(
        "calibrate",
        cmd_calibrate,
        "Per-channel range offsets from a static recording at a known distance.",
    )
    p.add_argument("recording", help="a recording (.h5) of a static target at --distance")
    p.add_argument(
        "--distance", type=float, required=True, metavar="D", help="the known distance, m"
    )
    p.add_argument("-o", "--output", required=True, help="calibration config fragment (.toml)")
    p.add_argument("--config", help="pipeline configuration (.toml) for stage A's settings")

    p = add("bench", cmd_bench, "Per-capture cost of the compiled pipeline vs the numpy reference.")
    p.add_argument("--json", action="store_true", help="print JSON")
    return parser


def _on_sigterm(signum, frame) -> None:
    raise _Terminated


def _silence_stdout() -> None:
    """After EPIPE: point stdout at /dev/null so the interpreter's final flush stays quiet."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: Sequence[str] | None = None) -> int:
    previous = None
    with contextlib.suppress(ValueError):  # (only the main thread may set handlers)
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _run(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # the reader of our stdout went away (`| head`): stop quietly, as Unix tools do
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except (CliError, UwbPhaseError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
    except OSError as exc:
        where = exc.filename if exc.filename else "i/o"
        print(f"error: {where}: {_one_line(exc.strerror or exc)}", file=sys.stderr)
    except MemoryError:
        print("error: out of memory", file=sys.stderr)
    except ValueError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except _Terminated:
        print("error: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    return EXIT_BAD_INPUT


__all__ = ["main", "build_parser"]
