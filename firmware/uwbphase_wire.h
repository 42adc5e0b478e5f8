/*
 * uwbphase wire format v1: frame building, CRC-32C and COBS for the microcontroller that
 * reads the DW3000 (docs/wire-format.md). Portable C99, no allocation, no global state:
 * every function writes into a buffer the caller owns and returns the bytes written
 * (0 when the buffer is too small or an argument is out of range).
 *
 * Typical use, per capture:
 *
 *     uint8_t frame[UWBW_MAX_FRAME_LEN], wire[UWBW_MAX_ENCODED_LEN];
 *     size_t n = uwbw_capture_frame(frame, sizeof frame, seq++, &header, samples);
 *     size_t m = uwbw_cobs_encode(frame, n, wire, sizeof wire);   // ends with 0x00
 *     uart_write(wire, m);                       // or: udp_send(frame, n) unencoded
 */
#ifndef UWBPHASE_WIRE_H
#define UWBPHASE_WIRE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define UWBW_VERSION 1u
#define UWBW_MAX_FRAME_LEN 8192u
/* COBS adds one byte per 254 and one more; plus the 0x00 delimiter. */
#define UWBW_MAX_ENCODED_LEN (UWBW_MAX_FRAME_LEN + UWBW_MAX_FRAME_LEN / 254u + 2u)

enum uwbw_kind { UWBW_KIND_CAPTURE = 1, UWBW_KIND_HELLO = 2, UWBW_KIND_STATUS = 3 };

enum uwbw_sample_format {
    UWBW_INT16 = 1,   /* re, im: int16 little-endian, 4 bytes per sample */
    UWBW_INT24 = 2,   /* re, im: 24-bit two's complement little-endian, 6 bytes per sample */
    UWBW_FLOAT32 = 3  /* re, im: IEEE-754 float little-endian, 8 bytes per sample */
};

#define UWBW_FLAG_FP_VALID 0x01u /* first_path_index is valid */
#define UWBW_FLAG_STS 0x02u      /* samples from the STS accumulator (else Ipatov) */

/* The fixed fields of a capture frame (kind 1). */
typedef struct {
    uint8_t device_id;         /* which receiver; 0 for a single radar */
    uint8_t channel;           /* 5 or 9 */
    uint8_t sample_format;     /* enum uwbw_sample_format */
    uint8_t flags;             /* UWBW_FLAG_* */
    uint64_t rx_timestamp;     /* 40-bit device time, 1/(128 x 499.2 MHz) units */
    uint16_t first_path_index; /* accumulator index, 10.6 fixed point (1/64 sample) */
    uint16_t window_start;     /* accumulator index of the first sample sent */
    uint16_t n_samples;        /* complex samples sent */
    uint16_t preamble_symbols; /* accumulated preamble symbols */
} uwbw_capture_header;

/* Bytes per complex sample of a format (0 if unknown). */
size_t uwbw_bytes_per_sample(uint8_t sample_format);

/* CRC-32C (Castagnoli, reflected 0x82F63B78, init and final xor 0xFFFFFFFF). */
uint32_t uwbw_crc32c(const uint8_t *data, size_t len);

/* A capture frame: header fields, then n_samples samples already packed in the sample
 * format (see uwbw_put_int24 for int24). Returns the frame length, 0 on error. */
size_t uwbw_capture_frame(uint8_t *out, size_t cap, uint32_t seq, const uwbw_capture_header *h,
                          const uint8_t *samples);

/* A hello frame: device id, chip DEV_ID register, firmware name and version (at most 255
 * bytes of UTF-8, NUL-terminated). */
size_t uwbw_hello_frame(uint8_t *out, size_t cap, uint32_t seq, uint8_t device_id,
                        uint32_t chip_id, const char *firmware);

/* A status frame: captures read, dropped by the firmware (buffer overrun), receive errors. */
size_t uwbw_status_frame(uint8_t *out, size_t cap, uint32_t seq, uint8_t device_id,
                         uint32_t captures_read, uint32_t captures_dropped, uint32_t rx_errors);

/* COBS encoding of a frame, followed by the 0x00 delimiter (for byte streams). Returns the
 * bytes written, 0 if cap is too small. `in` and `out` must not overlap. */
size_t uwbw_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);

/* Writes v as 24-bit two's complement little-endian (3 bytes). */
void uwbw_put_int24(uint8_t *dst, int32_t v);

/* Sign-extends an 18-bit two's-complement value held in the low bits of `raw`. */
int32_t uwbw_sign_extend18(uint32_t raw);

#ifdef __cplusplus
}
#endif

#endif /* UWBPHASE_WIRE_H */
