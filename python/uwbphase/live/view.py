"""The live view (``uwbphase view udp://[HOST]:PORT``, ``uwbphase live ... --plot``).

A separate process listens to the live UDP stream (JSON estimates, and the CIR datagrams of
cir_datagram.py) and draws, over a rolling window of device time:

- the distance track with its 90 % band (``+-1.645 std_m``) and each channel's stage-A range;
- the track state as a coloured strip (acquiring, tracking, coasting, lost);
- a range-time heatmap of ``|CIR|`` (dB below each capture's peak) on the same distance axis,
  with the track drawn over it.

A thread reads the socket into a queue, so a slow redraw never stops the reading; the window
redraws at ``rate_hz``: ``set_data`` on the artists, blitted over a saved background (a full
redraw only when an axis range changes). Datagrams that are neither an estimate
nor a CIR are counted and ignored. ``save``: no window; the snapshot goes to a PNG after
``after_s`` seconds or when stopped (SIGTERM, Ctrl-C). matplotlib is the ``[plot]`` extra and
is imported only here.
"""

from __future__ import annotations

import collections
import contextlib
import json
import math
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, SourceError
from .cir_datagram import MAGIC, CirFrame, decode_cir_datagram

DEFAULT_WINDOW_S = 10.0
DEFAULT_RATE_HZ = 10.0
#: columns of the heatmap and of the state strip over the window; rows of the heatmap
N_COLUMNS = 300
N_ROWS = 128
#: the heatmap's colour scale, dB below each capture's peak
HEATMAP_FLOOR_DB = -40.0
#: a device time this far behind the latest starts a new picture (a new run, a replay)
RESTART_BACKSTEP_S = 1.0
#: a CIR datagram reaching beyond this is garbage (the sender stops at 512 bins, ~77 m)
MAX_VIEW_DISTANCE_M = 1000.0
#: the band drawn around the track: 1.645 std_m holds 90 % of a normal error
BAND_SIGMAS = 1.645

STATE_NAMES = ("acquiring", "tracking", "coasting", "lost")
STATE_COLORS = ("#edc948", "#59a14f", "#f28e2b", "#e15759")
CHANNEL_COLORS = {5: "#4e79a7", 9: "#b07aa1"}


def parse_listen(text: str) -> tuple[str, int]:
    """``udp://[HOST]:PORT`` (no host: every interface; port 0: any free port)."""
    m = re.fullmatch(r"udp://\[?([^\[\]]*?)\]?:(\d{1,5})", text)
    if not m or int(m.group(2)) > 65535:
        raise InputError(f"{text}: expected udp://[HOST]:PORT (port 0..65535)")
    return m.group(1), int(m.group(2))


class Receiver:
    """A bound UDP socket read by a thread into a queue (:meth:`drain` takes what came)."""

    def __init__(self, host: str, port: int) -> None:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        with contextlib.suppress(OSError):  # room for a few seconds of a fast replay
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            self._sock.bind((host or ("::" if family == socket.AF_INET6 else "0.0.0.0"), port))
        except OSError as exc:
            self._sock.close()
            raise SourceError(f"udp://{host}:{port}: {exc.strerror or exc}") from None
        self._sock.settimeout(0.1)
        self.host, self.port = host or "", self._sock.getsockname()[1]
        self._queue: collections.deque[bytes] = collections.deque()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="uwbphase-view-udp", daemon=True)
        self._thread.start()

    @property
    def address(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"udp://{host}:{self.port}"

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                self._queue.append(self._sock.recv(65536))
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                time.sleep(0.01)  # (a port-unreachable report from our own past sends)

    def drain(self) -> list[bytes]:
        out = []
        with contextlib.suppress(IndexError):
            while True:
                out.append(self._queue.popleft())
        return out

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._sock.close()


_NO_COLUMN = np.iinfo(np.int64).min  # (a ring slot no capture has filled)


class Columns:
    """A ring of image columns over time: column ``c`` holds the captures with
    ``floor(t / dt) == c``; only the last ``n`` columns are kept."""

    def __init__(self, n_rows: int, n_cols: int, dt_s: float, combine: str = "max") -> None:
        self.dt_s, self.combine = dt_s, combine
        self.img = np.full((n_rows, n_cols), np.nan, dtype=np.float32)
        self.col = np.full(n_cols, _NO_COLUMN, dtype=np.int64)

    def clear(self) -> None:
        self.img[:] = np.nan
        self.col[:] = _NO_COLUMN

    def put(self, t_s: float, values: Any) -> None:
        c = math.floor(t_s / self.dt_s)
        k = c % self.col.size
        if self.col[k] > c:
            return  # (a late datagram: its column has already scrolled out)
        if self.col[k] != c:
            self.col[k] = c
            self.img[:, k] = values
        elif self.combine == "max":
            self.img[:, k] = np.fmax(self.img[:, k], values)
        else:
            self.img[:, k] = values

    def window(self, t_now_s: float) -> tuple[np.ndarray, tuple[float, float]]:
        """The columns up to ``t_now_s``, oldest first (NaN where nothing came), and the
        time span they cover."""
        n = self.col.size
        c_now = math.floor(t_now_s / self.dt_s)
        wanted = np.arange(c_now - n + 1, c_now + 1)
        k = wanted % n
        out = self.img[:, k]
        out[:, self.col[k] != wanted] = np.nan
        return out, ((c_now - n + 1) * self.dt_s, (c_now + 1) * self.dt_s)


#: numbers beyond this size in a datagram are garbage (no distance, time or state is so large)
_LARGEST = 1e9


def _number(value: Any) -> float:
    """A JSON number as a float; anything else (null, text, true, 1e400, 10**400) NaN."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return math.nan
    try:
        x = float(value)
    except OverflowError:
        return math.nan
    return x if abs(x) <= _LARGEST else math.nan


class ViewData:
    """What the view has heard: the estimates of the window, the heatmap and state columns,
    counters. ``device``: the device to show (None: the first heard)."""

    FIELDS = ("t_s", "distance_m", "std_m", "coarse_distance_m", "channel", "state")

    def __init__(
        self, window_s: float = DEFAULT_WINDOW_S, device: int | None = None, restart: bool = True
    ) -> None:
        self.window_s = float(window_s)
        #: a step back in time starts a new picture (live); off for a whole track at once
        self.restart_on_backstep = restart
        self.device = device
        dt = self.window_s / N_COLUMNS
        self.heat = Columns(N_ROWS, N_COLUMNS, dt, "max")
        self.states = Columns(1, N_COLUMNS, dt, "last")
        self.grid_m: np.ndarray | None = None
        self.estimates: collections.deque[tuple[float, ...]] = collections.deque()
        self.t_now_s = math.nan
        self.n_estimates = self.n_cirs = self.ignored = self.other_devices = 0
        self.restarts = 0

    def ingest(self, data: bytes) -> None:
        try:
            if data[:1] == b"{":
                self.add_estimate(json.loads(data))
            elif data[:4] == MAGIC:
                self.add_cir(decode_cir_datagram(data))
            else:
                self.ignored += 1
        except (ValueError, TypeError, KeyError, AttributeError, RecursionError):
            self.ignored += 1  # (json's and the decoder's errors are ValueErrors)

    def _mine(self, device: int) -> bool:
        if self.device is None:
            self.device = device
        if device != self.device:
            self.other_devices += 1
            return False
        return True

    def _advance(self, t_s: float) -> None:
        """Moves "now" to ``t_s``; a step back of more than a second starts a new picture."""
        if not abs(t_s) <= _LARGEST:
            raise ValueError("t_s is not a time")
        back = math.isfinite(self.t_now_s) and t_s < self.t_now_s - RESTART_BACKSTEP_S
        if back and self.restart_on_backstep:
            self.estimates.clear()
            self.heat.clear()
            self.states.clear()
            self.grid_m = None
            self.restarts += 1
            self.t_now_s = t_s
        elif not t_s <= self.t_now_s:
            self.t_now_s = t_s

    def add_estimate(self, obj: dict[str, Any]) -> None:
        """One estimate (the JSON datagram's object); ValueError/TypeError if it has no time."""
        if not isinstance(obj, dict):
            raise TypeError("not an object")
        device = obj.get("device_id", 0)
        if not isinstance(device, int) or isinstance(device, bool):
            raise TypeError("device_id is not an integer")
        if not self._mine(device):
            return
        row = tuple(_number(obj.get(name)) for name in self.FIELDS)
        if row[5] not in (0.0, 1.0, 2.0, 3.0):  # (a state this host does not know: none)
            row = (*row[:5], math.nan)
        self._advance(row[0])
        self.estimates.append(row)
        self.n_estimates += 1
        if math.isfinite(row[5]):
            self.states.put(row[0], row[5])
        # (the window's estimates only: a long run keeps a bounded memory)
        while self.estimates and self.estimates[0][0] < self.t_now_s - self.window_s:
            self.estimates.popleft()

    def add_cir(self, frame: CirFrame) -> None:
        """One capture's CIR into the heatmap (ValueError for distances no radar sees)."""
        if not self._mine(frame.device_id):
            return
        self._advance(frame.t_s)
        d = frame.distance_m()
        ok = np.isfinite(d)
        if ok.sum() < 2:
            return
        if not (0.0 <= d[ok][0] and d[ok][-1] <= MAX_VIEW_DISTANCE_M):
            raise ValueError("CIR datagram with distances no radar sees")
        if self.grid_m is None:
            # (up to a few bins short of the window's end: the next captures' LOS moves by a
            # fraction of a bin, and the top rows would be empty in some columns)
            far = d[ok][-4] if ok.sum() > 8 else d[ok][-1]
            self.grid_m = np.linspace(d[ok][0], far, N_ROWS)
        rel_db = frame.db[ok] - frame.peak_db
        self.heat.put(frame.t_s, np.interp(self.grid_m, d[ok], rel_db, left=np.nan, right=np.nan))
        self.n_cirs += 1

    def track(self) -> dict[str, np.ndarray]:
        """The window's estimates as columns (FIELDS)."""
        rows = np.array(self.estimates, dtype=np.float64).reshape(-1, len(self.FIELDS))
        return {name: rows[:, k] for k, name in enumerate(self.FIELDS)}


def _segments(t: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The band's polygons: one per run of finite values (a gap where the track is lost)."""
    ok = np.isfinite(lo) & np.isfinite(hi)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    out = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= 2:
            s = slice(start, stop)
            out.append(np.column_stack([np.r_[t[s], t[s][::-1]], np.r_[lo[s], hi[s][::-1]]]))
    return out


class LiveView:
    """The figure and its artists; :meth:`update` puts a :class:`ViewData` on them."""

    def __init__(
        self, fig: Any, title: str = "uwbphase live view", relative_time: bool = True
    ) -> None:
        self.fig, self.title, self.relative_time = fig, title, relative_time
        gs = fig.add_gridspec(3, 2, height_ratios=[3.0, 0.22, 3.0], width_ratios=[60, 1])
        self.ax_track = fig.add_subplot(gs[0, 0])
        self.ax_state = fig.add_subplot(gs[1, 0], sharex=self.ax_track)
        self.ax_heat = fig.add_subplot(gs[2, 0], sharex=self.ax_track)
        for ax in (fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, 1])):
            ax.set_axis_off()
        self.status = fig.suptitle(title, x=0.01, ha="left", fontsize=10)
        self._track_panel()
        self._state_panel()
        self._heat_panel(fig.add_subplot(gs[2, 1]))

    def _track_panel(self) -> None:
        from matplotlib.collections import PolyCollection

        ax = self.ax_track
        self.band = PolyCollection([], facecolor="#4e79a7", alpha=0.3, edgecolor="#4e79a7")
        self.band.set_linewidth(0.4)
        self.band.set_label(f"±{BAND_SIGMAS} std (90 %)")
        ax.add_collection(self.band)
        self.coarse = {
            ch: ax.plot([], [], ".", ms=2.5, color=c, alpha=0.6, label=f"stage A, ch {ch}")[0]
            for ch, c in CHANNEL_COLORS.items()
        }
        (self.line,) = ax.plot([], [], "-", lw=1.6, color="#1f3b73", label="track (tracking)")
        (self.line_other,) = ax.plot(
            [], [], "-", lw=1.6, color=STATE_COLORS[2], label="track (acquiring/coasting)"
        )
        ax.set_ylabel("distance, m")
        ax.grid(True, alpha=0.3)
        self._track_legend()
        ax.tick_params(labelbottom=False)
        ax.set_xlim(-1.0, 0.0)
        self.waiting = ax.text(
            0.5, 0.5, "waiting for estimates", transform=ax.transAxes, ha="center",
            va="center", color="0.4", fontsize=12,
        )  # fmt: skip

    def _state_panel(self) -> None:
        from matplotlib.colors import ListedColormap
        from matplotlib.patches import Patch

        ax = self.ax_state
        cmap = ListedColormap(STATE_COLORS).with_extremes(bad="#ffffff")
        self.state_img = ax.imshow(
            np.full((1, 2), np.nan), aspect="auto", cmap=cmap, vmin=-0.5, vmax=3.5,
            extent=(0, 1, 0, 1), interpolation="nearest",
        )  # fmt: skip
        ax.set_yticks([])
        ax.set_ylabel("state", rotation=0, ha="right", va="center", fontsize=9)
        ax.tick_params(labelbottom=False)
        patches = [Patch(color=c, label=n) for n, c in zip(STATE_NAMES, STATE_COLORS, strict=True)]
        ax.legend(
            handles=patches, loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=7,
            frameon=False, ncol=4, handlelength=1.0, borderaxespad=0.1,
        )  # fmt: skip

    def _heat_panel(self, cax: Any) -> None:
        ax = self.ax_heat
        self.heat_img = ax.imshow(
            np.full((2, 2), np.nan), aspect="auto", origin="lower", cmap="magma",
            vmin=HEATMAP_FLOOR_DB, vmax=0.0, extent=(0, 1, 0, 1), interpolation="nearest",
        )  # fmt: skip
        self.fig.colorbar(self.heat_img, cax=cax, label="|CIR|, dB below the capture's peak")
        (self.heat_track,) = ax.plot([], [], "-", lw=1.2, color="#7fdbff", label="track")
        ax.set_xlabel(
            "time before the latest estimate, s (device clock)" if self.relative_time else "time, s"
        )
        ax.set_ylabel("distance, m (CIR bins via the geometry)")
        ax.legend(loc="upper right", fontsize=8, framealpha=0.8)

    def _track_legend(self) -> None:
        # (above the panel: the data may be anywhere in it)
        self.ax_track.legend(
            loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=8, ncol=6, frameon=False,
            borderaxespad=0.2, handlelength=1.5, markerscale=3.0,
        )  # fmt: skip

    def add_truth(self, t_s: Any, distance_m: Any) -> None:
        """The ground truth (a simulated recording's) on both panels, dashed black."""
        kw = {"lw": 1.0, "ls": (0, (4, 2)), "color": "k"}
        self.ax_track.plot(t_s, distance_m, label="ground truth", zorder=1, **kw)
        self.ax_heat.plot(t_s, distance_m, label="ground truth", **{**kw, "color": "w"})
        self._track_legend()
        self.ax_heat.legend(loc="upper right", fontsize=8, framealpha=0.8)

    @property
    def animated(self) -> list[Any]:
        """The artists that change every frame (blitted over a still background)."""
        return [
            self.band, *self.coarse.values(), self.line, self.line_other, self.state_img,
            self.heat_img, self.heat_track, self.status, self.waiting,
        ]  # fmt: skip

    def update(self, data: ViewData, status: str = "") -> bool:
        """Puts ``data`` on the artists; True when the background changed too (an axis range:
        the whole figure must be drawn, not only the animated artists)."""
        t_now = data.t_now_s if math.isfinite(data.t_now_s) else 0.0
        trk = data.track()
        # time axis: seconds before the latest estimate (still limits: the background stays),
        # or the device time itself (a whole track at once)
        t0 = t_now if self.relative_time else 0.0
        t, d, std, state = trk["t_s"] - t0, trk["distance_m"], trk["std_m"], trk["state"]
        tracking = state == 1
        self.line.set_data(t, np.where(tracking, d, np.nan))
        self.line_other.set_data(t, np.where(tracking, np.nan, d))
        half = BAND_SIGMAS * std
        self.band.set_verts(_segments(t, d - half, d + half))
        for ch, artist in self.coarse.items():
            mine = trk["channel"] == ch
            artist.set_data(t[mine], trk["coarse_distance_m"][mine])
        self.heat_track.set_data(t, d)
        span_x = (t_now - t0 - data.window_s, t_now - t0)
        changed = self._set_limits(self.ax_track, "x", span_x, exact=True)
        wanted = _track_limits(d, half, trk["coarse_distance_m"])
        changed |= self._set_limits(self.ax_track, "y", wanted, exact=False)

        states, span = data.states.window(t_now)
        self.state_img.set_data(states)
        self.state_img.set_extent((span[0] - t0, span[1] - t0, 0.0, 1.0))
        heat, span = data.heat.window(t_now)
        self.heat_img.set_data(heat)
        if data.grid_m is not None:
            y0, y1 = float(data.grid_m[0]), float(data.grid_m[-1])
            self.heat_img.set_extent((span[0] - t0, span[1] - t0, y0, y1))
            changed |= self._set_limits(self.ax_heat, "y", (y0, y1), exact=True)
        self.status.set_text(status or self.title)
        self.waiting.set_visible(not data.estimates)
        return changed

    @staticmethod
    def _set_limits(ax: Any, which: str, wanted: tuple[float, float], exact: bool) -> bool:
        """Sets an axis range when it must change: ``exact``, to ``wanted``; else only when the
        data left the range or fill less than a third of it (a still background between)."""
        get, put = (ax.get_xlim, ax.set_xlim) if which == "x" else (ax.get_ylim, ax.set_ylim)
        lo, hi = get()
        if exact:
            if (lo, hi) == tuple(wanted):
                return False
        elif lo <= wanted[0] and wanted[1] <= hi and (wanted[1] - wanted[0]) > (hi - lo) / 3:
            return False
        else:  # (room to move on both sides: the next frames keep this range)
            room = 0.25 * (wanted[1] - wanted[0])
            wanted = (wanted[0] - room, wanted[1] + room)
        put(*wanted)
        return True


def _track_limits(d: np.ndarray, half: np.ndarray, coarse: np.ndarray) -> tuple[float, float]:
    """The track panel's range: the band, else the stage-A ranges; at least 10 cm."""
    lo, hi = d - half, d + half
    ok = np.isfinite(lo) & np.isfinite(hi)
    if ok.any():
        a, b = float(lo[ok].min()), float(hi[ok].max())
    elif np.isfinite(coarse).any():
        a, b = np.nanpercentile(coarse, [5, 95]).tolist()
    else:
        return 0.0, 1.0
    pad = max(0.05, 0.1 * (b - a))
    return a - pad, b + pad


def status_line(data: ViewData, address: str, rates: tuple[float, float]) -> str:
    """The title: where, what rate, the latest estimate, what was ignored."""
    parts = [f"uwbphase view {address}"]
    if data.device is not None:
        parts.append(f"device {data.device}")
    if math.isfinite(data.t_now_s):
        parts.append(f"t = {data.t_now_s:.2f} s")
    parts.append(f"{rates[0]:.0f} estimates/s, {rates[1]:.0f} CIRs/s")
    if data.estimates:
        last = data.estimates[-1]
        state = int(last[5]) if math.isfinite(last[5]) and 0 <= last[5] < 4 else None
        parts.append(STATE_NAMES[state] if state is not None else "state ?")
        if math.isfinite(last[1]):
            parts.append(f"d = {last[1]:.3f} m ± {100 * BAND_SIGMAS * last[2]:.1f} cm (90 %)")
    if data.ignored:
        parts.append(f"{data.ignored} datagrams ignored")
    if data.other_devices:
        parts.append(f"{data.other_devices} from other devices (--device)")
    return " · ".join(parts)


class _Rates:
    """Estimates and CIRs per second over the last second of wall time."""

    def __init__(self) -> None:
        self.mark = (time.monotonic(), 0, 0)
        self.value = (0.0, 0.0)

    def update(self, data: ViewData) -> tuple[float, float]:
        now = time.monotonic()
        t0, n0, c0 = self.mark
        if now - t0 >= 1.0:
            self.value = ((data.n_estimates - n0) / (now - t0), (data.n_cirs - c0) / (now - t0))
            self.mark = (now, data.n_estimates, data.n_cirs)
        return self.value


class _StopFlag:
    """Set by SIGTERM / SIGINT while the view runs (the handlers are restored after)."""

    def __init__(self) -> None:
        self.set = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopFlag:
        def handler(signum: int, frame: Any) -> None:
            self.set = True

        with contextlib.suppress(ValueError):  # (not the main thread: no handlers)
            for s in (signal.SIGTERM, signal.SIGINT):
                self._previous[s] = signal.signal(s, handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)


def _figure(interactive: bool) -> Any:
    size = (11.0, 7.5)
    if interactive:
        import matplotlib.pyplot as plt

        return plt.figure(figsize=size, layout="constrained", num="uwbphase view")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _has_display() -> bool:
    import matplotlib

    backend = str(matplotlib.get_backend()).lower()
    files_only = {"agg", "pdf", "ps", "svg", "cairo", "template", "pgf"}
    return not (backend in files_only or "inline" in backend)


def save_png(fig: Any, path: str | Path) -> Path:
    from ..io.atomic import atomic_path

    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return path


def run_view(
    listen: str,
    *,
    window_s: float = DEFAULT_WINDOW_S,
    device: int | None = None,
    save: str | Path | None = None,
    after_s: float | None = None,
    rate_hz: float = DEFAULT_RATE_HZ,
    out: Any = None,
) -> ViewData:
    """Listens on ``listen`` and draws until the window is closed, SIGTERM/Ctrl-C, or (with
    ``save``) ``after_s`` seconds; returns what it heard. ``out(text)`` hears the listening
    address first (``uwbphase live --plot`` reads it) and a summary at the end."""
    from ..extras import require

    require("plot", "uwbphase view")
    address = parse_listen(listen)
    say = out or (lambda text: print(text, flush=True))
    if save is not None:
        from ..io.atomic import check_output_target

        check_output_target(save)
    elif not _has_display():
        import matplotlib

        raise InputError(
            f"{listen}: no display for a window (matplotlib backend {matplotlib.get_backend()}): "
            "use --save PNG for a snapshot"
        )
    data = ViewData(window_s, device)
    with _StopFlag() as stop:
        receiver = Receiver(*address)
        say(f"view: listening on {receiver.address}")
        try:
            fig = _figure(interactive=save is None)
            view = LiveView(fig)
            rates = _Rates()

            def refresh() -> bool:
                for datagram in receiver.drain():
                    data.ingest(datagram)
                return view.update(data, status_line(data, receiver.address, rates.update(data)))

            if save is None:
                _interactive(fig, view.animated, refresh, stop, rate_hz)
            else:
                _wait(receiver, data, stop, after_s, rate_hz)
                refresh()
                save_png(fig, save)
        finally:
            receiver.close()
    wrote = f"; wrote {save}" if save is not None else ""
    say(
        f"view: {data.n_estimates} estimates, {data.n_cirs} CIRs, "
        f"{data.ignored} datagrams ignored{wrote}"
    )
    return data


class Blitter:
    """Redraws only the animated artists over a saved background (matplotlib's blitting);
    the whole figure when the background changed (an axis range, a resized window)."""

    def __init__(self, fig: Any, artists: list[Any]) -> None:
        self.fig, self.artists = fig, artists
        self.background: Any = None
        for a in artists:
            a.set_animated(True)
        fig.canvas.mpl_connect("draw_event", self._on_draw)

    def _on_draw(self, event: Any) -> None:
        canvas = self.fig.canvas
        self.background = canvas.copy_from_bbox(self.fig.bbox)
        for a in self.artists:
            self.fig.draw_artist(a)

    def frame(self, full: bool) -> None:
        canvas = self.fig.canvas
        if full or self.background is None:
            canvas.draw()  # (its draw_event saves the new background)
        else:
            canvas.restore_region(self.background)
            for a in self.artists:
                self.fig.draw_artist(a)
            canvas.blit(self.fig.bbox)
        canvas.flush_events()


def _wait(receiver: Receiver, data: ViewData, stop: _StopFlag, after_s: Any, rate_hz: float):
    """No window: takes what comes for ``after_s`` seconds (None: until stopped)."""
    deadline = math.inf if after_s is None else time.monotonic() + after_s
    while not stop.set and time.monotonic() < deadline:
        time.sleep(min(1.0 / rate_hz, max(deadline - time.monotonic(), 0.0)))
        for datagram in receiver.drain():
            data.ingest(datagram)


def _interactive(
    fig: Any, animated: list[Any], refresh: Any, stop: _StopFlag, rate_hz: float
) -> None:
    """A window redrawn ``rate_hz`` times a second (blitted) until closed or stopped."""
    import matplotlib.pyplot as plt

    blitter: list[Blitter] = []

    def tick() -> None:
        if stop.set:
            plt.close(fig)
            return
        full = refresh()
        if not blitter:
            blitter.append(Blitter(fig, animated))
            full = True
        blitter[0].frame(full)

    timer = fig.canvas.new_timer(interval=max(int(1000.0 / rate_hz), 10))
    timer.add_callback(tick)
    timer.start()
    plt.show()
    timer.stop()


class ViewerProcess:
    """``uwbphase view`` in its own process (``live --plot``): it listens on a free port of
    127.0.0.1, which :attr:`port` holds once it said so."""

    def __init__(
        self,
        window_s: float = DEFAULT_WINDOW_S,
        save: str | Path | None = None,
        wait_s: float = 60.0,
    ) -> None:
        cmd = [sys.executable, "-m", "uwbphase", "view", "udp://127.0.0.1:0"]
        cmd += ["--window", repr(float(window_s))]
        if save is not None:
            cmd += ["--save", str(save)]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True
        )
        try:
            self.port = self._listening(wait_s)
        except BaseException:  # (Ctrl-C while it starts: no viewer left behind)
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            raise

    def _listening(self, wait_s: float) -> int:
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], wait_s)
        line = self.proc.stdout.readline() if ready else ""
        m = re.search(r"listening on udp://127\.0\.0\.1:(\d+)", line)
        if m:
            return int(m.group(1))
        self.stop()
        why = f"exited with status {self.proc.returncode}" if line == "" else f"said {line!r}"
        raise SourceError(f"uwbphase view: {why} before it listened (see its message above)")

    def stop(self, timeout_s: float = 30.0) -> str:
        """Stops the viewer (SIGTERM: it saves its snapshot, if asked); its last line."""
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            rest, _ = self.proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rest, _ = self.proc.communicate()
        lines = [x for x in (rest or "").splitlines() if x.strip()]
        return lines[-1] if lines else ""
