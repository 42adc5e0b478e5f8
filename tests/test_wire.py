"""Wire format v1 decoder: the compiled core against its numpy twin, and its properties.

Encode then decode is the identity; any byte string decodes without raising to exactly the
intact frames in it; the compiled decoder and the reference agree capture for capture, event
for event and counter for counter.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from uwbphase import _core, reference
from uwbphase.sources import FrameDecoder
from wire_helpers import capture_frame, integer_cir, stream_of


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.complex64).view(np.uint32)


def _compiled(stream: bytes, chunk: int = 97):
    dec = _core.WireDecoder()
    cols_all, events_all = [], []
    for k in range(0, len(stream), chunk):
        cols, ev = dec.feed(stream[k : k + chunk])
        cols_all.append(cols)
        events_all += ev
    cols, ev = dec.finish()
    cols_all.append(cols)
    events_all += ev
    caps = []
    for cols in cols_all:
        for i in range(cols["seq"].size):
            o, n = int(cols["offsets"][i]), int(cols["n_samples"][i])
            caps.append(
                {
                    "seq": int(cols["seq"][i]),
                    "channel": int(cols["channel"][i]),
                    "t_s": float(cols["t_s"][i]),
                    "fp_index": float(cols["fp_index"][i]),
                    "rx_timestamp": int(cols["rx_timestamp"][i]),
                    "cir": cols["samples"][o : o + n],
                }
            )
    return caps, events_all, dec.counters()


def _twin(stream: bytes, chunk: int = 97):
    ref = reference.WireDecoderReference()
    for k in range(0, len(stream), chunk):
        ref.feed(stream[k : k + chunk])
    ref.finish()
    return ref.captures, ref.events, ref.counters


def _same_captures(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for key in ("seq", "channel", "rx_timestamp"):
            assert x[key] == y[key], key
        assert x["t_s"] == y["t_s"]
        assert x["fp_index"] == y["fp_index"] or (
            math.isnan(x["fp_index"]) and math.isnan(y["fp_index"])
        )
        np.testing.assert_array_equal(_bits(x["cir"]), _bits(y["cir"]))


def test_crc_and_cobs_twins_match_the_core_and_the_standard():
    assert reference.wire_crc32c(b"123456789") == 0xE3069283
    rng = np.random.default_rng(0)
    for n in [0, 1, 253, 254, 255, 508, 509, 1000]:
        for zero_rate in (0.0, 0.3):
            data = rng.integers(1, 256, n).astype(np.uint8)
            data[rng.random(n) < zero_rate] = 0
            raw = data.tobytes()
            enc = _core.wire_cobs_encode(raw)
            assert enc == reference.wire_cobs_encode(raw), n
            assert enc.count(0) == 1 and enc[-1] == 0
            assert reference.wire_cobs_decode(enc[:-1]) == raw


@given(
    st.lists(
        st.tuples(
            st.sampled_from([1, 2, 3]),
            st.integers(0, 80),
            st.integers(0, 2**40 - 1),
            st.integers(0, 3),
        ),
        min_size=1,
        max_size=12,
    ),
    st.integers(1, 400),
)
def test_encode_then_decode_is_the_identity(specs, chunk):
    rng = np.random.default_rng(len(specs))
    frames, sent = [], []
    for seq, (fmt, m, ts, flags) in enumerate(specs):
        if fmt == 3:
            cir = rng.standard_normal(2 * m).astype(np.float32).view(np.complex64)
        else:
            cir = integer_cir(rng, m, 16 if fmt == 1 else 24)
        frames.append(capture_frame(seq, cir, fmt=fmt, ts=ts, flags=flags))
        sent.append((seq, cir, ts, flags))
    caps, _, counters = _compiled(stream_of(frames), chunk)
    assert [c["seq"] for c in caps] == [s[0] for s in sent]
    for c, (_, cir, ts, flags) in zip(caps, sent, strict=True):
        assert c["rx_timestamp"] == ts
        np.testing.assert_array_equal(_bits(c["cir"]), _bits(cir))
        assert math.isnan(c["fp_index"]) == (not flags & 1)
    assert sum(counters[k] for k in reference.WireDecoderReference.FAULTS) == 0


@given(
    st.lists(st.one_of(st.binary(max_size=300), st.integers(0, 40)), max_size=20),
    st.integers(1, 500),
)
def test_any_byte_string_decodes_to_exactly_the_intact_frames_in_it(parts, chunk):
    """Garbage (with or without zeros) and intact frames interleaved: the intact frames come
    out, nothing else, nothing raises, and the twin agrees on every counter."""
    rng = np.random.default_rng(7)
    stream, expected, seq = b"", [], 0
    for p in parts:
        if isinstance(p, bytes):
            stream += p + b"\x00"
        else:
            cir = integer_cir(rng, p)
            stream += _core.wire_cobs_encode(capture_frame(seq, cir, ts=seq * 10))
            expected.append((seq, cir))
            seq += 1
    caps, events, counters = _compiled(stream, chunk)
    assert [c["seq"] for c in caps] == [s for s, _ in expected]
    for c, (_, cir) in zip(caps, expected, strict=True):
        np.testing.assert_array_equal(_bits(c["cir"]), _bits(cir))
    t_caps, t_events, t_counters = _twin(stream, chunk)
    _same_captures(caps, t_caps)
    assert counters == t_counters


@given(st.binary(max_size=2000))
def test_noise_never_raises_and_twin_agrees(noise):
    caps, events, counters = _compiled(noise)
    t_caps, t_events, t_counters = _twin(noise)
    assert counters == t_counters
    _same_captures(caps, t_caps)
    dec = _core.WireDecoder()
    dec.feed_datagram(noise)


def test_faulty_frames_are_counted_by_kind_and_the_twin_agrees():
    rng = np.random.default_rng(3)
    good = [capture_frame(k, integer_cir(rng, 10), ts=k * 1000) for k in range(12)]
    raw = [bytearray(f) for f in good]
    raw[1][40] ^= 0x10  # corrupted sample: crc
    raw[2] = raw[2][:30]  # cut short: truncated
    bad_magic = bytearray(good[3])
    bad_magic[0] = 0x41
    raw[3] = bad_magic
    for k, patch in [(4, (2, 7)), (5, (3, 9)), (6, (24, 11))]:  # version, kind, length
        f = bytearray(good[k])
        f[patch[0]] = patch[1]
        f[-4:] = reference.wire_crc32c(bytes(f[:-4])).to_bytes(4, "little")
        raw[k] = f
    raw[3][-4:] = reference.wire_crc32c(bytes(raw[3][:-4])).to_bytes(4, "little")
    stream = stream_of([bytes(f) for f in raw])  # raw[11] is intact
    stream += stream_of([good[11]])  # sent twice
    caps, events, c = _compiled(stream)
    assert [x["seq"] for x in caps] == [0, 7, 8, 9, 10, 11]
    assert (c["crc"], c["truncated"], c["magic"], c["version"], c["kind"], c["length"]) == (
        1,
        1,
        1,
        1,
        1,
        1,
    )
    assert c["duplicates"] == 1 and c["frames_missing"] == 6 and c["seq_gaps"] == 1
    assert events == [{"kind": "version", "version": 7}]
    t_caps, t_events, t_counters = _twin(stream)
    assert t_counters == c and t_events == events
    _same_captures(caps, t_caps)


def test_datagrams_decode_like_stream_frames():
    rng = np.random.default_rng(4)
    cir = integer_cir(rng, 50)
    frame = capture_frame(0, cir, ts=5)
    dec = _core.WireDecoder()
    cols, _ = dec.feed_datagram(frame, 123.0)
    np.testing.assert_array_equal(_bits(cols["samples"]), _bits(cir))
    assert cols["arrival_s"][0] == 123.0
    dec.feed_datagram(frame[:-1])
    assert dec.counters()["truncated"] + dec.counters()["crc"] == 1


def test_device_time_unwraps_across_the_rollover_and_arrival_resolves_long_gaps():
    tick = 1.0 / (128 * 499.2e6)
    rollover_s = 2**40 * tick
    dec = FrameDecoder()
    t_dev = [17.0, 17.1, 17.3, 17.5]  # wraps between the 2nd and 3rd capture
    frames = [
        capture_frame(k, np.zeros(2, np.complex64), ts=round(t / tick) % 2**40)
        for k, t in enumerate(t_dev)
    ]
    caps = []
    for k, f in enumerate(frames):
        caps += dec.feed(_core.wire_cobs_encode(f), 1000.0 + t_dev[k] - t_dev[0])
    np.testing.assert_allclose([c.t_s for c in caps], np.subtract(t_dev, 17.0), atol=1e-9)
    # a 3.5-rollover silence, told by the arrival time
    gap = 3.5 * rollover_s
    f = capture_frame(4, np.zeros(2, np.complex64), ts=round((17.5 + gap) / tick) % 2**40)
    (late,) = dec.feed(_core.wire_cobs_encode(f), 1000.5 + gap + 0.4)
    assert abs(late.t_s - (0.5 + gap)) < 1e-9


def test_hello_status_and_version_reach_the_user():
    heard = []
    dec = FrameDecoder(name="serial:/dev/x", on_notice=heard.append)
    hello = _core.wire_encode_hello(0, 0, 0xDECA0302, "fw 2.1")
    status = _core.wire_encode_status(1, 0, 500, 3, 1)
    v2 = bytearray(_core.wire_encode_status(2, 0, 0, 0, 0))
    v2[2] = 2
    v2[-4:] = reference.wire_crc32c(bytes(v2[:-4])).to_bytes(4, "little")
    dec.feed(stream_of([hello, status, bytes(v2)]))
    d = dec.devices[0]
    assert (d.chip_id, d.firmware, d.captures_dropped, d.rx_errors) == (0xDECA0302, "fw 2.1", 3, 1)
    assert any("DW3000" in h and "fw 2.1" in h for h in heard)
    assert any("dropped 3 of 500" in h for h in heard)
    assert any("version 2" in h and "version 1" in h for h in heard)
    assert dec.counters()["version"] == 1
    other = FrameDecoder()
    other.feed(stream_of([_core.wire_encode_hello(0, 1, 0x12345678, "x")]))
    assert any("expected a DW3000" in n for n in other.notices)


def test_encoder_refuses_what_the_format_cannot_carry():
    import pytest

    with pytest.raises(ValueError, match="int24"):
        capture_frame(0, np.array([0.5 + 0j]), fmt=2)
    with pytest.raises(ValueError, match="sample_format"):
        capture_frame(0, np.zeros(1), fmt=4)
    with pytest.raises(ValueError, match="rx_timestamp"):
        capture_frame(0, np.zeros(1), ts=2**40)
    with pytest.raises(ValueError, match="8192"):
        capture_frame(0, np.zeros(2000), fmt=3)
    with pytest.raises(ValueError, match="255"):
        _core.wire_encode_log_header(0, "x" * 300)


def test_sequence_and_clock_are_followed_per_device():
    """Two receivers interleaved on one link: each has its own sequence and clock."""
    tick = 1.0 / (128 * 499.2e6)
    frames = []
    for k in range(6):
        for dev, t0 in ((0, 1.0), (1, 9.0)):
            ts = round((t0 + 0.008 * k) / tick)
            frames.append(capture_frame(k, np.zeros(3, np.complex64), ts=ts, device_id=dev))
    dec = FrameDecoder()
    caps = dec.feed(stream_of(frames))
    c = dec.counters()
    assert len(caps) == 12 and c["seq_gaps"] == 0 and c["duplicates"] == 0
    for dev in (0, 1):
        t = [x.t_s for x in caps if x.device_id == dev]
        np.testing.assert_allclose(t, 0.008 * np.arange(6), atol=1e-9)
