/*
 * Example: how a DW3000 firmware fills and sends a uwbphase capture frame after a good
 * reception. Written from the DW3000 user manual's description of the accumulator (CIR
 * memory) and the CIA first-path diagnostics, and the Qorvo driver's function names; build it
 * into a firmware with -DUWBW_HAVE_DECADRIVER and the Qorvo driver. Without the driver the
 * file compiles on its own (the three driver calls are stubbed) so the host tests can check
 * it builds.
 *
 * What the chip provides, per reception:
 * - the 40-bit RX timestamp (RX_TIME register; dwt_readrxtimestamp gives its 5 bytes, least
 *   significant first), units of 1/(128 x 499.2 MHz) = 15.65 ps;
 * - the CIA diagnostics of the Ipatov (or STS) accumulator: the first-path index in 10.6
 *   fixed point (accumulator index, 1/64 sample) and the number of preamble symbols
 *   accumulated (diagnostic logging must be on: dwt_configciadiag);
 * - the accumulator itself, read from ACC_MEM through dwt_readaccdata: each complex sample is
 *   6 bytes, real then imaginary, 3 bytes each, least significant first, holding an 18-bit
 *   two's-complement value. The read returns one dummy byte before the first sample. The
 *   Ipatov accumulator is 1016 samples long at 64 MHz PRF (992 at 16 MHz); the STS
 *   accumulator follows at index 1024.
 *
 * A UART cannot carry the whole accumulator at 125 captures/s, so the firmware sends a window
 * of W samples starting a few samples before the first path.
 */
#include <stdint.h>
#include <string.h>

#include "uwbphase_wire.h"

#define WINDOW_SAMPLES 50
#define SAMPLES_BEFORE_FP 5
#define IPATOV_LEN 1016

#ifdef UWBW_HAVE_DECADRIVER
#include "deca_device_api.h"
static void read_acc(uint8_t *buf, uint16_t len, uint16_t index) { dwt_readaccdata(buf, len, index); }
static void read_rx_timestamp(uint8_t ts[5]) { dwt_readrxtimestamp(ts); }
static void read_fp(uint16_t *fp_index_q6, uint16_t *accum_count) {
    dwt_rxdiag_t d;
    dwt_readdiagnostics(&d);
    *fp_index_q6 = d.ipatovFpIndex; /* 10.6 fixed point */
    *accum_count = d.ipatovAccumCount;
}
#else
/* Stand-ins so the example builds without the driver (host test only). */
static void read_acc(uint8_t *buf, uint16_t len, uint16_t index) {
    for (uint16_t i = 0; i < len; i++) buf[i] = (uint8_t)(index + i);
}
static void read_rx_timestamp(uint8_t ts[5]) { memset(ts, 0, 5); }
static void read_fp(uint16_t *fp_index_q6, uint16_t *accum_count) {
    *fp_index_q6 = 745u * 64u;
    *accum_count = 64;
}
#endif

/* Provided by the board: write bytes to the UART / USB CDC. */
typedef void (*uwbw_write_fn)(const uint8_t *data, size_t len);

/* Reads one reception's window and sends it as a COBS-framed capture. Returns 0 on success. */
int uwbphase_send_capture(uwbw_write_fn write, uint32_t *seq, uint8_t channel) {
    static uint8_t acc[1 + 6 * WINDOW_SAMPLES];   /* dummy byte + samples */
    static uint8_t samples[6 * WINDOW_SAMPLES];
    static uint8_t frame[28 + 6 * WINDOW_SAMPLES + 4];
    static uint8_t wire[sizeof frame + sizeof frame / 254 + 2];

    uint16_t fp_q6, accum;
    read_fp(&fp_q6, &accum);
    uint16_t fp = (uint16_t)(fp_q6 >> 6);
    /* window start: a few samples before the first path, kept inside the accumulator */
    uint16_t start = fp > SAMPLES_BEFORE_FP ? (uint16_t)(fp - SAMPLES_BEFORE_FP) : 0;
    if (start > IPATOV_LEN - WINDOW_SAMPLES) start = IPATOV_LEN - WINDOW_SAMPLES;
    read_acc(acc, sizeof acc, start);

    /* 18-bit values to int24: sign-extend bit 17 (the upper six bits of the 3 bytes are not
     * guaranteed to be copies of the sign) */
    for (int k = 0; k < 2 * WINDOW_SAMPLES; k++) {
        const uint8_t *b = acc + 1 + 3 * k;
        uint32_t raw = (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16;
        uwbw_put_int24(samples + 3 * k, uwbw_sign_extend18(raw));
    }

    uint8_t ts[5];
    read_rx_timestamp(ts);
    uint64_t rx = 0;
    for (int i = 4; i >= 0; i--) rx = rx << 8 | ts[i];

    uwbw_capture_header h = {
        .device_id = 0,
        .channel = channel,
        .sample_format = UWBW_INT24,
        .flags = UWBW_FLAG_FP_VALID,
        .rx_timestamp = rx,
        .first_path_index = fp_q6,
        .window_start = start,
        .n_samples = WINDOW_SAMPLES,
        .preamble_symbols = accum,
    };
    size_t n = uwbw_capture_frame(frame, sizeof frame, (*seq)++, &h, samples);
    size_t m = n ? uwbw_cobs_encode(frame, n, wire, sizeof wire) : 0;
    if (m == 0) return -1;
    write(wire, m);
    return 0;
}
