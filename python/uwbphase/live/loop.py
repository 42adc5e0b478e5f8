"""The live loop: a source thread, a bounded queue, one tracker per device, the sinks.

The source thread reads captures and puts them in a bounded queue (:mod:`.handoff`: what one
read decoded goes over in one batch); the capture log, if one is recorded, is written by the
source itself as the bytes arrive, before anything is queued, so it holds every frame even when
the tracker falls behind. When the queue is full the oldest captures are dropped and counted
(``dropped_backpressure``): a late estimate is worth less than a fresh one. The consumer (the
caller's thread: an iterator or a callback loop) runs one :class:`~uwbphase.Ranger` per device
id, built at the device's first capture with the radar geometry, and hands every estimate to
the sinks.
"""

from __future__ import annotations

import contextlib
import functools
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..config import PipelineConfig
from ..constants import CHANNEL_CENTER_FREQUENCY_HZ, DW_CIR_SAMPLE_PERIOD_S
from ..errors import ConfigError, InputError, SourceError
from ..pipeline import Estimate, Ranger
from ..sources.capture import Capture
from . import compiled as compiled_reader
from .handoff import BatchQueue
from .sinks import CallbackSink, Sink, SinkSet
from .status import LiveStats

#: The DW3000's channels: every device's tracker knows both (captures interleave them).
DW3000_CHANNELS = (5, 9)
#: Captures the queue holds before the oldest is dropped (~2 s at 125 captures/s).
DEFAULT_QUEUE_SIZE = 256
#: The source thread copies the source's counters this often, s.
COUNTERS_INTERVAL_S = 0.25


#: Estimate's fields (one definition: pipeline.Estimate), then where the capture came from
_LiveFields = NamedTuple(
    "_LiveFields",
    [*Estimate.__annotations__.items(), ("device_id", int), ("arrival_s", float)],
)


class LiveEstimate(_LiveFields):
    """An :class:`~uwbphase.Estimate` and where it came from: ``device_id``, and
    ``arrival_s`` (host Unix time the capture's bytes arrived; NaN for a fast replay)."""

    __slots__ = ()

    @property
    def estimate(self) -> Estimate:
        return Estimate(*self[: len(Estimate._fields)])


#: ``LiveEstimate(*fields)`` without the keyword binding of a named tuple's ``__new__`` (20
#: fields per capture): what ``LiveEstimate._make`` does, minus its Python frame.
_new_live = functools.partial(tuple.__new__, LiveEstimate)


class _SafeRecorder:
    """The capture log as the source writes it: a failure (disk full) is reported once and the
    log stops; the source and the tracking go on."""

    def __init__(self, writer: Any, warn: Callable[[str], None]) -> None:
        self.writer, self.warn, self.failed = writer, warn, False

    def _guard(self, fn: Callable[..., None], *a: Any) -> None:
        if self.failed:
            return
        try:
            fn(*a)
        except OSError as exc:
            self.fail(exc)

    def fail(self, exc: OSError) -> None:
        """A write failed (here, or where the log is written: the compiled reader)."""
        if not self.failed:
            self.failed = True
            what = exc.strerror or exc
            self.warn(f"{self.writer.path}: {what}; recording stopped, tracking goes on")

    def write(self, data: bytes) -> None:
        self._guard(self.writer.write, data)

    def write_frame(self, frame: bytes) -> None:
        self._guard(self.writer.write_frame, frame)

    def mark(self) -> None:
        self._guard(self.writer.mark)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.writer.close()


def _warn_stderr(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr, flush=True)


def radar_geometry(src: Any, config: PipelineConfig) -> tuple[np.ndarray, np.ndarray]:
    """The antenna positions: the config's ``[radar]`` table, else the source's own (a capture
    log's header, a recording's attributes); SourceError naming the source otherwise."""
    radar = config.radar
    if radar.tx_position_m is not None and radar.rx_position_m is not None:
        return np.array(radar.tx_position_m), np.array(radar.rx_position_m)
    header = getattr(src, "header", None)
    recording = getattr(src, "recording", None)
    if recording is not None:
        return np.asarray(recording.tx_position_m), np.asarray(recording.rx_position_m)
    if isinstance(header, dict) and "tx_position_m" in header and "rx_position_m" in header:
        try:
            tx = np.asarray(header["tx_position_m"], dtype=np.float64)
            rx = np.asarray(header["rx_position_m"], dtype=np.float64)
        except (TypeError, ValueError):
            tx = rx = np.zeros(0)
        if tx.shape == (3,) and rx.shape == (3,) and np.isfinite([tx, rx]).all():
            return tx, rx
        raise SourceError(f"{src.name}: the log header's antenna positions are not 3 numbers")
    if radar.tx_position_m is not None or radar.rx_position_m is not None:
        raise ConfigError("[radar]: give both tx_position_m and rx_position_m")
    raise SourceError(
        f"{src.name}: no radar geometry (a device does not send it): set tx_position_m and "
        "rx_position_m in the config's [radar] table (--config)"
    )


class LiveSession(Iterator[LiveEstimate]):
    """One live run. Iterate it for estimates (it ends with the source, or :meth:`close`);
    use it as a context manager so that files are flushed and closed."""

    def __init__(
        self,
        source: Any,
        config: PipelineConfig | None = None,
        *,
        sinks: list[Sink] | None = None,
        capture_sinks: list[Sink] | None = None,
        record: str | Path | None = None,
        realtime: bool = False,
        reconnect_timeout_s: float | None = None,
        queue_size: int = DEFAULT_QUEUE_SIZE,
        lossless: bool | None = None,
        compiled: bool | None = None,
        gather_s: float = 0.0,
        seed: int | None = 0,
        warn: Callable[[str], None] = _warn_stderr,
        on_notice: Callable[[str], None] | None = None,
    ) -> None:
        from ..sources import Source, open_source

        self.config = config or PipelineConfig()
        self.warn = warn
        self.seed = seed
        self.stats = LiveStats()
        if isinstance(source, Source):
            self.source = source
        else:
            self.source = open_source(
                str(source),
                realtime=realtime,
                on_notice=on_notice,
                reconnect_timeout_s=reconnect_timeout_s,
            )
        # a file replayed as fast as possible waits for the tracker (nothing is lost by
        # waiting); a device (or a paced replay) does not wait: the oldest capture goes
        if lossless is None:
            lossless = getattr(self.source, "_pacer", False) is None
        self.lossless = bool(lossless)
        self.recorder: _SafeRecorder | None = None
        try:
            self.tx_m, self.rx_m = radar_geometry(self.source, self.config)
            # (built now: a geometry the tracker refuses is an error before the first capture)
            self._spare: Ranger | None = self._new_ranger()
            if record is not None:
                self._open_record(Path(record), str(getattr(self.source, "name", source)))
        except BaseException:
            self.source.close()
            raise
        self.sinks = SinkSet(sinks or [], warn)
        #: sinks of ``(capture, estimate)`` pairs (the CIR datagrams of the live view)
        self.capture_sinks = SinkSet(capture_sinks or [], warn)
        self.rangers: dict[int, Ranger] = {}
        self._queue = BatchQueue(queue_size)
        self._stop = threading.Event()
        self._source_done = threading.Event()
        self._error: BaseException | None = None
        self._ended = False
        self._closed = False
        self._counted_s = 0.0
        #: compiled reader, every sink compiled: how long a poll gathers estimates, s
        self.gather_s = max(0.0, float(gather_s))
        # a byte stream with a descriptor (serial, pty, TCP) is read, decoded and tracked in
        # Rust (.compiled): Python wakes once per batch; anything else (files, UDP, a lossless
        # run) by the Python source thread below
        if compiled is None:
            compiled = not self.lossless and compiled_reader.available(self.source)
        elif compiled and not compiled_reader.available(self.source):
            self.source.close()
            raise InputError(
                f"{self.source.name}: the compiled reader reads a serial or TCP link (POSIX)"
            )
        self._reader: compiled_reader.CompiledReader | None = None
        self._thread: threading.Thread | None = None
        try:
            if compiled:
                self._reader = compiled_reader.CompiledReader(
                    self.source, self._spare, queue_size, self.recorder
                )
                self._spare = None
            else:
                self._thread = threading.Thread(target=self._produce, name="uwbphase-live-source")
                self._thread.daemon = True
                self._thread.start()
        except BaseException:
            self.source.close()
            if self.recorder is not None:
                self.recorder.close()
            raise

    @property
    def compiled(self) -> bool:
        """Whether the compiled reader reads and tracks this run (:mod:`.compiled`)."""
        return self._reader is not None

    @property
    def devices(self) -> list[int]:
        """Device ids that have a tracker (one per device id on the link)."""
        if self._reader is not None:
            return list(self._reader.core.devices)
        return sorted(self.rangers)

    def _open_record(self, path: Path, name: str) -> None:
        from ..io.capture_log import CaptureLogWriter
        from ..sources.replay import CaptureLogReplay, RecordingReplay

        if isinstance(self.source, (CaptureLogReplay, RecordingReplay)):
            raise InputError(f"{name}: record takes a live source (serial, tcp, udp), not a file")
        if path.exists():
            raise InputError(f"{path}: already exists (a capture log is never overwritten)")
        writer = CaptureLogWriter(
            path, source=name, tx_position_m=self.tx_m, rx_position_m=self.rx_m
        )
        self.recorder = _SafeRecorder(writer, self.warn)
        self.source.record = self.recorder

    # ------------------------------------------------------------------------- source thread

    def _produce(self) -> None:
        src = self.source
        counted_s = 0.0
        try:
            while not self._stop.is_set() and not src.ended:
                captures = src.read(0.05)
                queued_s = time.time()
                # the counters are read here, by the thread that feeds the decoder; four times
                # a second is enough for a status line (reading them costs ~2 % of a core at
                # two reads per capture)
                if queued_s - counted_s >= COUNTERS_INTERVAL_S:
                    self.stats.source, counted_s = src.counters, queued_s
                # what one read decoded goes over in one hand-off; a full queue loses its
                # oldest captures (counted), never the new, unless the run is lossless
                if captures:
                    self.stats.dropped_backpressure += self._queue.put_many(
                        [(c, queued_s) for c in captures], self.lossless, self._stop.is_set
                    )
        except BaseException as exc:  # reported by the consumer, after what came before
            self._error = exc
        finally:
            with contextlib.suppress(Exception):
                self.stats.source = src.counters
            self._source_done.set()
            self._queue.wake()

    # ------------------------------------------------------------------------------ consumer

    def _new_ranger(self) -> Ranger:
        channels = {c: CHANNEL_CENTER_FREQUENCY_HZ[c] for c in DW3000_CHANNELS}
        return Ranger(
            channels, self.tx_m, self.rx_m, DW_CIR_SAMPLE_PERIOD_S, self.config, seed=self.seed
        )

    def _ranger(self, device_id: int) -> Ranger:
        ranger = self.rangers.get(device_id)
        if ranger is None:
            # the first device takes the tracker built (and so checked) at the start
            ranger, self._spare = self._spare or self._new_ranger(), None
            self.rangers[device_id] = ranger
        return ranger

    def _track(self, capture: Any, queued_s: float) -> LiveEstimate | None:
        ranger = self._ranger(capture.device_id)
        try:
            est = ranger.process(capture.cir, capture.fp_index, capture.channel, capture.t_s)
        except InputError:
            self.stats.rejected += 1  # a channel the DW3000 has not, non-finite samples
            return None
        live = _new_live((*est, capture.device_id, capture.arrival_s))
        self.sinks.write(live)
        start = capture.arrival_s if math.isfinite(capture.arrival_s) else queued_s
        self.stats.record(live, time.time() - start)
        if self.capture_sinks.sinks:  # (after the estimate's latency: it has left already)
            self.capture_sinks.write((capture, live))
        return live

    def poll(self, timeout_s: float = 0.1) -> list[LiveEstimate]:
        """The estimates of every capture queued now (waiting up to ``timeout_s`` for one);
        empty and :attr:`ended` once the source ended and the queue is drained."""
        out: list[LiveEstimate] = []
        if self._ended:
            return out
        if self._reader is not None:
            return self._poll_compiled(timeout_s)
        # (the source is done before its last capture is taken: then the queue is final)
        done = self._source_done.is_set()
        items = self._queue.take_all(0.0 if done else timeout_s)
        for item in items:
            est = self._track(*item)
            if est is not None:
                out.append(est)
        self.sinks.end_batch()
        self.stats.queue_depth = len(self._queue)
        if done and not items:
            self._ended = True
            if self._error is not None:
                err, self._error = self._error, None
                raise err
        return out

    def _poll_compiled(self, timeout_s: float) -> list[LiveEstimate]:
        reader = self._reader
        assert reader is not None
        done = reader.done  # (before the take: a take after the end holds the last captures)
        want_cir = bool(self.capture_sinks.sinks)
        if want_cir != reader.core.keep_cir:
            reader.core.keep_cir = want_cir
        stats, sinks = self.stats, self.sinks
        reader.bind(sinks)  # (sinks may be added after the start: the CLI does)
        in_python, at_once = sinks.in_python, sinks.realtime_in_python
        # (estimates gathered only when no sink is left for Python to write at once: the
        # batched ones, a bag, take a poll's estimates together)
        gather_s = 0.0 if at_once or done else self.gather_s
        estimates, captures, sent = reader.take(0.0 if done else timeout_s, gather_s)
        out = list(map(_new_live, estimates))
        for k, live in enumerate(out):
            if in_python:
                sinks.write(live)
            if at_once or sent is None:
                left_s = time.time()
            else:
                left_s = sent[k]  # (the compiled sinks' time: a batched log is no consumer)
            stats.record(live, left_s - live.arrival_s)
            if captures is not None:  # (after the estimate's latency: it has left already)
                self.capture_sinks.write((Capture(*captures[k]), live))
        sinks.end_batch()
        for k, exc in reader.sink_failures():
            sinks.failed(k, exc)
        core = reader.core
        stats.dropped_backpressure, stats.rejected = core.dropped, core.rejected
        stats.queue_depth = core.queue_len
        now = time.monotonic()
        if done or now - self._counted_s >= COUNTERS_INTERVAL_S:
            stats.source, self._counted_s = reader.counters(), now
        if done and not out:
            self._ended = True
        return out

    @property
    def ended(self) -> bool:
        return self._ended

    def __iter__(self) -> LiveSession:
        return self

    def __next__(self) -> LiveEstimate:
        while True:
            pending = getattr(self, "_pending", None)
            if pending:
                return pending.pop(0)
            if self._ended:
                raise StopIteration
            self._pending = self.poll(0.1)

    def close(self) -> None:
        """Stops the source, tracks what is still queued, flushes and closes every file."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._reader is not None:
            self._reader.stop()
            self.gather_s = 0.0
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        try:
            while not self._ended:
                self.poll(0.0)
                if self._thread is not None and not self._source_done.is_set():
                    if not len(self._queue):
                        break  # (a source stuck in a read: what it queued is tracked)
        finally:
            if self._reader is not None:
                self._reader.release()
            self.source.close()
            if self.recorder is not None:
                self.recorder.close()
            self.sinks.close()
            self.capture_sinks.close()

    def __enter__(self) -> LiveSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open(source: Any, config: PipelineConfig | None = None, **options: Any) -> LiveSession:  # noqa: A001
    """A live run on ``source`` (a SOURCE string of the command line, or an open
    :class:`~uwbphase.sources.Source`): an iterator of :class:`LiveEstimate`, one per capture.

    ``options``: ``sinks`` (a list of :mod:`uwbphase.live.sinks` objects), ``capture_sinks``
    (sinks of ``(capture, estimate)`` pairs: :class:`~.cir_datagram.CirUdpSink`), ``record`` (a
    capture log path), ``realtime``, ``reconnect_timeout_s``, ``queue_size``, ``seed``,
    ``warn``, ``on_notice``, ``compiled`` (None: the compiled reader of :mod:`.compiled` for a
    serial or TCP link, the Python source thread otherwise; False: always the Python one),
    ``gather_s`` (compiled, with every sink compiled: a poll returns up to that long after
    its first estimate, each estimate having left its sinks when it was made; default 0).
    """
    return LiveSession(source, config, **options)


def run(
    source: Any,
    on_estimate: Callable[[LiveEstimate], Any],
    config: PipelineConfig | None = None,
    duration_s: float | None = None,
    **options: Any,
) -> LiveStats:
    """Calls ``on_estimate(estimate)`` for every capture until the source ends, ``duration_s``
    passed or ``on_estimate`` returns False; returns the run's counters."""
    stop = threading.Event()

    def call(est: LiveEstimate) -> None:
        # (after a False the callback hears nothing more; the other sinks get the rest)
        if not stop.is_set() and on_estimate(est) is False:
            stop.set()

    sinks = [*options.pop("sinks", []), CallbackSink(call)]
    deadline = None if duration_s is None else time.monotonic() + float(duration_s)
    with LiveSession(source, config, sinks=sinks, **options) as session:
        while not session.ended and not stop.is_set():
            if deadline is not None and time.monotonic() >= deadline:
                break
            session.poll(0.05)
    return session.stats
