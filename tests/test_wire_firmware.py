"""The firmware's C encoder (firmware/uwbphase_wire.c), compiled with ``cc``: the host decodes
its output bit for bit, and its bytes equal the host encoder's."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from uwbphase import _core, reference

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"

HARNESS = r"""
#include <stdio.h>
#include <string.h>
#include "uwbphase_wire.h"

static uint8_t frame[UWBW_MAX_FRAME_LEN], wire[UWBW_MAX_ENCODED_LEN];

static void emit(size_t n) {
    size_t m = uwbw_cobs_encode(frame, n, wire, sizeof wire);
    if (n == 0 || m == 0) { fprintf(stderr, "encode failed\n"); _exit_code = 1; return; }
    fwrite(wire, 1, m, stdout);
}

int main(void) {
    static uint8_t samples[8 * 1000];
    uint32_t seq = 0;
    emit(uwbw_hello_frame(frame, sizeof frame, seq++, 0, 0xDECA0302u, "fw-test 1.0"));
    emit(uwbw_status_frame(frame, sizeof frame, seq++, 0, 1000u, 7u, 3u));
    const uint8_t formats[3] = {UWBW_INT16, UWBW_INT24, UWBW_FLOAT32};
    const uint16_t lengths[5] = {0, 1, 50, 254, 1000};
    for (int f = 0; f < 3; f++) {
        for (int l = 0; l < 5; l++) {
            uint16_t m = lengths[l];
            if (formats[f] == UWBW_FLOAT32 && m == 1000) continue; /* above 8192 bytes */
            for (int k = 0; k < 2 * m; k++) {
                int32_t v = ((k * 7919 + l * 104729 + f * 13) % 200001) - 100000;
                if (formats[f] == UWBW_INT16) {
                    int16_t s = (int16_t)(v / 4);
                    memcpy(samples + 2 * k, &s, 2);
                } else if (formats[f] == UWBW_INT24) {
                    uwbw_put_int24(samples + 3 * k, uwbw_sign_extend18((uint32_t)v & 0x3FFFF));
                } else {
                    float x = (float)v * 0.25f;
                    memcpy(samples + 4 * k, &x, 4);
                }
            }
            uwbw_capture_header h = {0, (uint8_t)(l % 2 ? 9 : 5), formats[f],
                                     (uint8_t)(l % 2), 0xFFFFFFF000ull + 977u * l,
                                     (uint16_t)(745 * 64 + l), 740, m, 64};
            emit(uwbw_capture_frame(frame, sizeof frame, seq++, &h, samples));
        }
    }
    /* refusals: a timestamp above 40 bits, a frame above 8192 bytes, a short buffer */
    uwbw_capture_header bad = {0, 5, UWBW_INT24, 0, 1ull << 40, 0, 0, 1, 0};
    if (uwbw_capture_frame(frame, sizeof frame, 0, &bad, samples) != 0) return 2;
    bad.rx_timestamp = 0; bad.n_samples = 2000;
    if (uwbw_capture_frame(frame, sizeof frame, 0, &bad, samples) != 0) return 3;
    if (uwbw_status_frame(frame, 10, 0, 0, 0, 0, 0) != 0) return 4;
    if (uwbw_crc32c((const uint8_t *)"123456789", 9) != 0xE3069283u) return 5;
    return _exit_code;
}
"""


def _cc(*args: str) -> None:
    run = subprocess.run(list(args), capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


@pytest.fixture(scope="module")
def c_stream(tmp_path_factory):
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    d = tmp_path_factory.mktemp("fw")
    (d / "main.c").write_text("static int _exit_code = 0;\n" + HARNESS)
    exe = d / "encode"
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-I", str(FIRMWARE)]
    _cc(cc, *flags, str(d / "main.c"), str(FIRMWARE / "uwbphase_wire.c"), "-o", str(exe))
    # the DW3000 example compiles too (driver calls stubbed without the Qorvo driver)
    _cc(cc, *flags, "-c", str(FIRMWARE / "example_dw3000.c"), "-o", str(d / "example.o"))
    run = subprocess.run([str(exe)], capture_output=True, timeout=10)
    assert run.returncode == 0, run.stderr
    return run.stdout


def _host_samples(fmt: int, m: int, f: int, li: int) -> np.ndarray:
    k = np.arange(2 * m, dtype=np.int64)
    v = ((k * 7919 + li * 104729 + f * 13) % 200001) - 100000
    if fmt == 1:
        x = np.trunc(v / 4).astype(np.float32)
    elif fmt == 2:
        u = v & 0x3FFFF
        x = np.where(u & 0x20000, u - 0x40000, u).astype(np.float32)
    else:
        x = (v.astype(np.float32) * np.float32(0.25)).astype(np.float32)
    return x.view(np.complex64) if m else np.zeros(0, np.complex64)


def test_c_encoder_output_equals_the_host_encoder_bit_for_bit(c_stream):
    host = [
        _core.wire_encode_hello(0, 0, 0xDECA0302, "fw-test 1.0"),
        _core.wire_encode_status(1, 0, 1000, 7, 3),
    ]
    seq = 2
    for f, fmt in enumerate((1, 2, 3)):
        for li, m in enumerate((0, 1, 50, 254, 1000)):
            if fmt == 3 and m == 1000:
                continue
            host.append(
                _core.wire_encode_capture(
                    seq,
                    _host_samples(fmt, m, f, li),
                    device_id=0,
                    channel=9 if li % 2 else 5,
                    sample_format=fmt,
                    flags=li % 2,
                    rx_timestamp=0xFFFFFFF000 + 977 * li,
                    first_path_index=745 * 64 + li,
                    window_start=740,
                    preamble_symbols=64,
                )
            )
            seq += 1
    expected = b"".join(_core.wire_cobs_encode(h) for h in host)
    assert c_stream == expected
    assert b"".join(reference.wire_cobs_encode(h) for h in host) == expected


def test_host_decodes_the_c_stream_bit_for_bit(c_stream):
    dec = _core.WireDecoder()
    cols, events = dec.feed(c_stream)
    c = dec.counters()
    assert c["captures"] == 14 and c["hellos"] == 1 and c["statuses"] == 1
    assert sum(c[k] for k in ("crc", "length", "truncated", "field")) == 0
    assert events[0]["chip_id"] == 0xDECA0302 and events[1]["captures_dropped"] == 7
    k = 0
    for f, fmt in enumerate((1, 2, 3)):
        for li, m in enumerate((0, 1, 50, 254, 1000)):
            if fmt == 3 and m == 1000:
                continue
            o = int(cols["offsets"][k])
            got = cols["samples"][o : o + int(cols["n_samples"][k])]
            np.testing.assert_array_equal(
                got.view(np.uint32), _host_samples(fmt, m, f, li).view(np.uint32)
            )
            assert cols["rx_timestamp"][k] == 0xFFFFFFF000 + 977 * li
            assert np.isnan(cols["fp_index"][k]) == (li % 2 == 0)
            k += 1
