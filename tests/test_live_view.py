"""The live view (python/uwbphase/live/view.py) and its CIR datagram (live/cir_datagram.py).

The datagram puts CIR bins at the pipeline's own distances; the view's artists hold the
estimates and CIRs it was sent (Agg canvas, no window); garbage datagrams are counted and
ignored; ``live --plot`` runs the viewer in its own process and stops it at the end.
"""

from __future__ import annotations

import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import uwbphase
from uwbphase.cli import main
from uwbphase.constants import DW_CIR_SAMPLE_PERIOD_S
from uwbphase.emulate import FileTarget, inject_faults, run_emulator, scene_frames
from uwbphase.live import SinkSet
from uwbphase.live.cir_datagram import (
    HEADER_BYTES,
    MAGIC,
    STEP_DB,
    CirUdpSink,
    cir_geometry,
    decode_cir_datagram,
    encode_cir_datagram,
)
from uwbphase.pipeline import Ranger

TX = (0.186, 0.0, 0.181)
RX = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def scene():
    return uwbphase.simulate("traj1-approach", 0, duration_s=2.0)


def _estimates(scene, n):
    ranger = Ranger.for_recording(scene)
    for k in range(n):
        cir, ch, t = scene.cir[k], int(scene.channel[k]), float(scene.t_s[k])
        yield k, ranger.process(cir, float(scene.fp_index[k]), ch, t)


def test_cir_datagram_puts_bins_at_the_pipelines_distances(scene):
    geo = cir_geometry(scene.tx_position_m, scene.rx_position_m, scene.cir_sample_period_s)
    checked = 0
    for k, est in _estimates(scene, 200):
        if not (est.detected and math.isfinite(est.coarse_distance_m)):
            continue
        cir = scene.cir[k]
        data = encode_cir_datagram(
            cir, est.los_position_bins, est.channel, 3, est.t_s, geo, n_after=60
        )
        frame = decode_cir_datagram(data)
        assert (frame.channel, frame.device_id, frame.t_s) == (est.channel, 3, est.t_s)
        # where the phase target (target_position_bins) is the stage-A target, its CIR index
        # lands at the pipeline's coarse distance (to f32 rounding of the header)
        d = float(frame.distance_at(est.target_position_bins))
        if abs(d - est.coarse_distance_m) > 0.3:
            continue  # (another reflection: the phase target is the tracked one)
        assert d == pytest.approx(est.coarse_distance_m, abs=1e-4)
        # the magnitudes, quantised to STEP_DB below the window's peak
        mag_db = 20 * np.log10(np.abs(cir[frame.first_bin : frame.first_bin + frame.db.size]))
        kept = mag_db >= frame.peak_db - 255 * STEP_DB
        assert np.abs(frame.db - mag_db)[kept].max() <= STEP_DB / 2 + 1e-3
        assert len(data) == HEADER_BYTES + frame.db.size
        checked += 1
    assert checked > 50


def test_cir_datagram_skips_a_capture_without_los():
    geo = cir_geometry(TX, RX, DW_CIR_SAMPLE_PERIOD_S)
    cir = np.ones(64, np.complex64)
    assert encode_cir_datagram(cir, math.nan, 5, 0, 0.0, geo, n_after=10) is None
    assert encode_cir_datagram(cir, 80.0, 5, 0, 0.0, geo, n_after=10) is None  # beyond the CIR


@given(st.binary(max_size=120))
def test_decoder_refuses_garbage_with_value_error(data):
    try:
        frame = decode_cir_datagram(MAGIC + data)
    except ValueError:
        return
    assert frame.db.size == len(data) + 4 - HEADER_BYTES
    assert np.isfinite(frame.db).all()


def test_cir_sink_to_nobody_is_reported_once_and_keeps_going(scene):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nobody listens there
    warnings: list[str] = []
    sink = CirUdpSink("127.0.0.1", port, TX, RX, DW_CIR_SAMPLE_PERIOD_S)
    sinks = SinkSet([sink], warnings.append)
    for k, est in _estimates(scene, 20):
        cap = _Capture(scene.cir[k], est.channel, est.t_s, float(scene.fp_index[k]))
        sinks.write((cap, est))
    sinks.close()
    assert len(warnings) == 1 and "(CIR)" in warnings[0] and "keep trying" in warnings[0]
    assert sinks.failures[sink.name] >= 2


class _Capture:
    def __init__(self, cir, channel, t_s, fp_index, device_id=0):
        self.cir, self.channel, self.t_s, self.fp_index = cir, channel, t_s, fp_index
        self.device_id = device_id


# ------------------------------------------------------------------------------ the view


def _synthetic_stream(n=400, rate_hz=125.0, d0=2.0, v=0.2):
    """Estimates (JSON) and CIR datagrams of a plate moving away at ``v``: the track, the
    state (acquiring 0.4 s, then tracking, coasting 0.2 s at 2 s), a CIR peak at the plate."""
    geo = cir_geometry(TX, RX, DW_CIR_SAMPLE_PERIOD_S)
    out, truth = [], []
    for k in range(n):
        t = k / rate_hz
        d = d0 + v * t
        state = 0 if t < 0.4 else (2 if 2.0 <= t < 2.2 else 1)
        ch = 5 if k % 2 == 0 else 9
        est = {
            "t_s": t, "distance_m": None if state == 0 else d, "std_m": 0.01,
            "coarse_distance_m": d + 0.02, "channel": ch, "state": state, "device_id": 0,
        }  # fmt: skip
        out.append(json.dumps(est).encode())
        # a CIR: the LOS at bin 20, the plate's bin by the geometry, noise elsewhere
        los = 20.0
        path = float(uwbphase.bistatic_path_m(d, TX, RX))
        target = los + (path - geo.baseline_m) / (299_792_458 / 1.0003 * DW_CIR_SAMPLE_PERIOD_S)
        idx = np.arange(128)
        mag = 0.01 + np.exp(-0.5 * (idx - los) ** 2) + 0.3 * np.exp(-0.5 * (idx - target) ** 2)
        data = encode_cir_datagram(mag.astype(np.complex64), los, ch, 0, t, geo, n_after=80)
        out.append(data)
        truth.append((t, d, state))
    return out, np.array(truth)


def test_view_artists_hold_the_stream(tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from uwbphase.live.view import BAND_SIGMAS, LiveView, ViewData, save_png

    datagrams, truth = _synthetic_stream()
    data = ViewData(window_s=5.0)
    for dg in [b"garbage", b"{not json", b'{"t_s": "x"}', b"[1, 2]", *datagrams, MAGIC + b"x"]:
        data.ingest(dg)
    assert data.ignored == 5 and data.n_estimates == len(truth) and data.n_cirs == len(truth)
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    view = LiveView(fig)
    view.update(data, "test")

    t, d, state = truth.T
    x, y = view.line.get_data()
    np.testing.assert_allclose(x, t - t[-1])  # seconds before the latest estimate
    np.testing.assert_allclose(np.asarray(y)[state == 1], d[state == 1])
    assert np.isnan(np.asarray(y)[state != 1]).all()
    _, y_other = view.line_other.get_data()
    np.testing.assert_allclose(np.asarray(y_other)[state == 2], d[state == 2])
    # the band: one polygon per tracked stretch (acquiring has no distance), +-1.645 std
    polys = view.band.get_paths()
    assert len(polys) == 1
    verts = polys[0].vertices
    assert verts[:, 1].max() == pytest.approx(d.max() + BAND_SIGMAS * 0.01, abs=1e-9)
    # the heatmap's ridge (away from the LOS) at the plate's distance, in the last columns
    heat = view.heat_img.get_array()
    y0, y1 = view.heat_img.get_extent()[2:]
    grid = np.linspace(y0, y1, heat.shape[0])
    last = np.asarray(heat)[:, -3]
    far = grid > 1.0
    assert grid[far][np.nanargmax(last[far])] == pytest.approx(d[-1], abs=0.1)
    # the state strip's latest column is "tracking", and its extent ends at the latest time
    states = np.asarray(view.state_img.get_array())
    assert states[0, -1] == 1 and view.state_img.get_extent()[1] >= 0.0
    assert view.ax_track.get_xlim() == pytest.approx((-5.0, 0.0))
    # the track panel's range holds the band, and keeps still while the track stays inside
    lo, hi = view.ax_track.get_ylim()
    assert lo < d[state == 1].min() and d.max() + BAND_SIGMAS * 0.01 < hi
    assert not view.update(data, "again")
    png = save_png(fig, tmp_path / "view.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_columns_keep_the_latest_window_and_ignore_late_captures():
    from uwbphase.live.view import Columns

    cols = Columns(1, 4, 1.0, "max")
    for t, v in ((-2.5, 1.0), (0.2, 2.0), (0.7, 5.0), (3.1, 3.0), (-1.5, 9.0)):
        cols.put(t, v)  # (-2.5 s and -1.5 s: older than the last 4 columns, not shown)
    img, span = cols.window(3.5)
    np.testing.assert_array_equal(img[0], [5.0, np.nan, np.nan, 3.0])  # columns 0..3
    assert span == (0.0, 4.0)
    cols.put(7.0, 4.0)
    cols.put(3.2, 8.0)  # (a late datagram for column 3, whose slot column 7 holds now)
    img, _ = cols.window(7.5)
    np.testing.assert_array_equal(img[0], [np.nan, np.nan, np.nan, 4.0])  # columns 4..7


def test_view_restarts_when_device_time_goes_back():
    pytest.importorskip("matplotlib")
    from uwbphase.live.view import ViewData

    data = ViewData(window_s=5.0)
    for t in (10.0, 10.5, 0.1):
        data.ingest(json.dumps({"t_s": t, "distance_m": 1.0, "state": 1}).encode())
    assert data.restarts == 1 and len(data.estimates) == 1 and data.t_now_s == 0.1


def test_view_shows_one_device_and_refuses_absurd_numbers():
    from uwbphase.live.view import ViewData

    data = ViewData(window_s=5.0, device=2)
    for dev, t in ((1, 0.0), (2, 0.1), (1, 0.2), (2, 0.3)):
        row = {"t_s": t, "distance_m": 1.0, "state": 1, "device_id": dev}
        data.ingest(json.dumps(row).encode())
    for t in (b"1e300", b"1e400", b"9" * 400):
        data.ingest(b'{"device_id": 2, "t_s": ' + t + b"}")
    data.ingest(b'{"device_id": 2, "t_s": 0.4, "distance_m": 1e300, "std_m": ' + b"9" * 40 + b"}")
    assert data.other_devices == 2 and data.ignored == 3 and data.t_now_s == 0.4
    trk = data.track()
    np.testing.assert_array_equal(trk["t_s"], [0.1, 0.3, 0.4])
    assert np.isnan(trk["distance_m"][-1]) and np.isnan(trk["std_m"][-1])


@given(st.lists(st.binary(max_size=80), max_size=20))
def test_view_data_survives_any_datagram(datagrams):
    from uwbphase.live.view import ViewData

    data = ViewData()
    for dg in datagrams:
        data.ingest(dg)
        data.ingest(b"{" + dg)
        data.ingest(MAGIC + struct.pack("<B", 1) + dg)
    data.track()


_ANY_VALUE = st.one_of(
    st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=3),
    st.lists(st.integers(), max_size=2),
)  # fmt: skip
_FIELDS = ("t_s", "distance_m", "std_m", "coarse_distance_m", "channel", "state", "device_id")
_SMALL_VIEW: list = []


def _small_view():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from uwbphase.live.view import LiveView

    if not _SMALL_VIEW:
        fig = Figure(figsize=(11, 7.5), dpi=20, layout="constrained")
        FigureCanvasAgg(fig)
        _SMALL_VIEW.append((fig, LiveView(fig)))
    return _SMALL_VIEW[0]


@given(st.lists(st.dictionaries(st.sampled_from(_FIELDS), _ANY_VALUE), max_size=12))
def test_view_takes_any_estimate_objects(objects):
    """JSON objects with any values in the fields: ingested or ignored, put on the artists."""
    pytest.importorskip("matplotlib")
    from uwbphase.live.view import ViewData

    data = ViewData(window_s=2.0)
    for obj in objects:
        data.ingest(json.dumps(obj).encode())  # (json writes NaN and Infinity: they parse back)
    assert data.n_estimates + data.ignored + data.other_devices == len(objects)
    _small_view()[1].update(data, "fuzz")


def test_view_draws_edge_values():
    """One drawing (a draw costs ~0.3 s here) of the values at the edges of what is drawn."""
    pytest.importorskip("matplotlib")
    from uwbphase.live.view import ViewData

    fig, view = _small_view()
    for objects in (
        [],
        [{"t_s": 0.0, "distance_m": 1e9, "std_m": 1e9, "state": 1}],
        [{"t_s": 0.0, "distance_m": -3.0, "std_m": 0.0, "state": 7, "channel": 5}],
        [{"t_s": t, "distance_m": None, "coarse_distance_m": 2.0, "state": 0} for t in (0, 1)],
        [{"t_s": 0.0, "distance_m": 1.0, "std_m": float("nan"), "state": float("inf")}],
    ):
        data = ViewData(window_s=2.0)
        for obj in objects:
            data.ingest(json.dumps(obj).encode())
        view.update(data, "edges")
        fig.canvas.draw()


def test_view_process_snapshot_from_udp(tmp_path):
    """``run_view`` with --save: listens, survives garbage, writes the PNG after --after."""
    pytest.importorskip("matplotlib")
    from uwbphase.live.view import run_view

    lines: list[str] = []
    ready = threading.Event()

    def say(text):
        lines.append(text)
        ready.set()

    result = {}

    def body():
        result["data"] = run_view(
            "udp://127.0.0.1:0", window_s=5.0, save=tmp_path / "v.png", after_s=2.0, out=say
        )

    th = threading.Thread(target=body, daemon=True)
    th.start()
    assert ready.wait(30)
    port = int(lines[0].rsplit(":", 1)[1])
    datagrams, truth = _synthetic_stream(n=200)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for k, dg in enumerate([b"\x00garbage", *datagrams]):
            s.sendto(dg, ("127.0.0.1", port))
            if k % 20 == 19:
                time.sleep(0.005)  # (paced: a host's default receive buffer holds ~200)
    th.join(60)
    data = result["data"]
    assert (data.n_estimates, data.n_cirs, data.ignored) == (200, 200, 1)
    assert (tmp_path / "v.png").stat().st_size > 10_000
    assert lines[-1].endswith(f"wrote {tmp_path / 'v.png'}")


def test_live_plot_runs_the_view_in_its_own_process(tmp_path, scene, capsys):
    pytest.importorskip("matplotlib")
    target = FileTarget(tmp_path / "s.uwbcap", "test", scene)
    run_emulator(inject_faults(scene_frames(scene), 0.0, seed=0)[0], target)
    target.close()
    png = tmp_path / "live.png"
    rc = main(
        ["live", f"file:{tmp_path / 's.uwbcap'}", "--plot", "--plot-save", str(png),
         "--plot-window", "3"]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 0, err
    # the viewer's own summary, relayed: it heard estimates and CIRs, nothing else
    note = next(x for x in err.splitlines() if x.startswith("note: view:"))
    n_est, n_cir, ignored = (int(w) for w in note.split() if w.isdigit())
    assert n_est > 0 and n_cir > 0 and ignored == 0
    assert png.stat().st_size > 10_000


def test_view_needs_a_display_or_save(capsys):
    pytest.importorskip("matplotlib")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    r = subprocess.run(
        [sys.executable, "-m", "uwbphase", "view", "udp://127.0.0.1:0"],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    assert r.stderr.startswith("error: udp://127.0.0.1:0: no display") and r.stderr.count("\n") == 1


def test_udp_cir_needs_udp(capsys):
    assert main(["live", "file:nothing.uwbcap", "--udp-cir"]) == 2
    assert "--udp-cir" in capsys.readouterr().err


def test_blitted_frames_draw_the_animated_artists_only():
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from uwbphase.live.view import Blitter, LiveView, ViewData

    datagrams, _ = _synthetic_stream(n=300)
    data = ViewData(window_s=5.0)
    for dg in datagrams[:560]:
        data.ingest(dg)
    fig = Figure(figsize=(8, 6), layout="constrained")
    FigureCanvasAgg(fig)
    view = LiveView(fig)
    blitter = Blitter(fig, view.animated)
    blitter.frame(view.update(data))
    still = np.asarray(fig.canvas.buffer_rgba()).copy()
    assert blitter.background is not None
    for dg in datagrams[560:]:  # (0.16 s more: 3 cm, inside the track panel's range)
        data.ingest(dg)
    full = view.update(data)
    blitter.frame(full)
    moved = np.asarray(fig.canvas.buffer_rgba())
    assert not full and (moved != still).any()  # the new data drawn over the same background


def test_plot_draws_a_track_csv_with_its_recording(tmp_path, scene, capsys):
    pytest.importorskip("matplotlib")
    from uwbphase.io import read_track_csv, write_recording
    from uwbphase.live.track_figure import track_view

    rec_path, csv = tmp_path / "s.h5", tmp_path / "s.csv"
    write_recording(rec_path, scene)
    assert main(["track", str(rec_path), "-o", str(csv), "-q"]) == 0
    png = tmp_path / "s.png"
    assert main(["plot", str(csv), "--recording", str(rec_path), "-o", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    _, view, data = track_view(csv, recording=rec_path)
    trk = read_track_csv(csv)
    x, y = view.line.get_data()
    np.testing.assert_array_equal(x, trk["t_s"])  # absolute time: the whole track
    tracking = trk["state"] == 1
    np.testing.assert_array_equal(np.asarray(y)[tracking], trk["distance_m"][tracking])
    assert data.n_cirs == scene.n_captures and data.n_estimates == len(x)
    truth = [ln for ln in view.ax_track.get_lines() if ln.get_label() == "ground truth"]
    np.testing.assert_array_equal(truth[0].get_ydata(), scene.ground_truth.distance_m)
    # the heatmap's brightest row away from the LOS follows the truth (the plate)
    heat = np.asarray(view.heat_img.get_array())
    y0, y1 = view.heat_img.get_extent()[2:]
    grid = np.linspace(y0, y1, heat.shape[0])
    col = heat[:, heat.shape[1] // 2]
    far = grid > 1.0
    t_mid = np.mean(view.heat_img.get_extent()[:2])
    d_mid = np.interp(t_mid, scene.ground_truth.t_s, scene.ground_truth.distance_m)
    assert grid[far][np.nanargmax(col[far])] == pytest.approx(d_mid, abs=0.15)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\x89HDF\r\n", "not a track CSV (not UTF-8 text)"),
        (b"a,b\n1,2\n", "not a track CSV (no column 't_s')"),
        (b"t_s,distance_m,std_m,state\n", "no estimates in the track"),
        (b"t_s,distance_m,std_m,state\nnan,1,0.1,1\n", "no estimate has a time"),
    ],
)
def test_plot_refuses_what_is_not_a_track_in_one_line(tmp_path, capsys, content, message):
    pytest.importorskip("matplotlib")
    bad = tmp_path / "bad.csv"
    bad.write_bytes(content)
    assert main(["plot", str(bad), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {bad}: {message}") and err.count("\n") == 1
    assert not (tmp_path / "x.png").exists()


def test_plot_draws_a_live_track_csv_alone(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from uwbphase.live.track_figure import track_view

    csv = tmp_path / "live.csv"
    rows = ["t_s,distance_m,std_m,state,device_id"]
    rows += [f"{k / 100},{2 + k / 1000},0.01,1,4" for k in range(200)]
    csv.write_text("\n".join(rows) + "\n")
    _, view, data = track_view(csv)
    assert data.device == 4 and data.n_estimates == 200 and data.n_cirs == 0
    assert view.ax_track.get_xlim() == pytest.approx((0.0 - 0.01 * 1.99, 1.99), abs=1e-6)
