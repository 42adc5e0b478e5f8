/* uwbphase wire format v1 encoder: see uwbphase_wire.h and docs/wire-format.md. */
#include "uwbphase_wire.h"

#include <string.h>

/* CRC-32C, four bits at a time: a 16-entry table (64 bytes of ROM) of the reflected
 * polynomial 0x82F63B78; crc = T[(crc ^ nibble) & 15] ^ (crc >> 4), low nibble first. */
static const uint32_t crc_nibble[16] = {
    0x00000000u, 0x105EC76Fu, 0x20BD8EDEu, 0x30E349B1u, 0x417B1DBCu, 0x5125DAD3u,
    0x61C69362u, 0x7198540Du, 0x82F63B78u, 0x92A8FC17u, 0xA24BB5A6u, 0xB21572C9u,
    0xC38D26C4u, 0xD3D3E1ABu, 0xE330A81Au, 0xF36E6F75u};

uint32_t uwbw_crc32c(const uint8_t *data, size_t len) {
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc ^= data[i];
        crc = crc_nibble[crc & 15u] ^ (crc >> 4);
        crc = crc_nibble[crc & 15u] ^ (crc >> 4);
    }
    return crc ^ 0xFFFFFFFFu;
}

size_t uwbw_bytes_per_sample(uint8_t sample_format) {
    switch (sample_format) {
    case UWBW_INT16: return 4;
    case UWBW_INT24: return 6;
    case UWBW_FLOAT32: return 8;
    default: return 0;
    }
}

static void put_u16(uint8_t *p, uint16_t v) {
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static void put_u64(uint8_t *p, uint64_t v) {
    for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i));
}

void uwbw_put_int24(uint8_t *dst, int32_t v) {
    uint32_t u = (uint32_t)v; /* two's complement: the low 24 bits are the int24 */
    dst[0] = (uint8_t)u;
    dst[1] = (uint8_t)(u >> 8);
    dst[2] = (uint8_t)(u >> 16);
}

int32_t uwbw_sign_extend18(uint32_t raw) {
    raw &= 0x3FFFFu;
    /* v = raw - 2^18 when bit 17 (the sign) is set */
    return (raw & 0x20000u) ? (int32_t)raw - 0x40000 : (int32_t)raw;
}

/* Magic, version, kind, sequence at out[0..8). */
static void header(uint8_t *out, uint8_t kind, uint32_t seq) {
    out[0] = 0x55;
    out[1] = 0x57;
    out[2] = UWBW_VERSION;
    out[3] = kind;
    put_u32(out + 4, seq);
}

/* The CRC of out[0..n) appended; returns the frame length n + 4. */
static size_t seal(uint8_t *out, size_t n) {
    put_u32(out + n, uwbw_crc32c(out, n));
    return n + 4;
}

size_t uwbw_capture_frame(uint8_t *out, size_t cap, uint32_t seq, const uwbw_capture_header *h,
                          const uint8_t *samples) {
    size_t bps = uwbw_bytes_per_sample(h->sample_format);
    size_t body = (size_t)h->n_samples * bps;
    size_t len = 28 + body + 4;
    if (bps == 0 || len > UWBW_MAX_FRAME_LEN || len > cap || (h->rx_timestamp >> 40) != 0 ||
        (body > 0 && samples == NULL))
        return 0;
    header(out, UWBW_KIND_CAPTURE, seq);
    out[8] = h->device_id;
    out[9] = h->channel;
    out[10] = h->sample_format;
    out[11] = h->flags;
    put_u64(out + 12, h->rx_timestamp);
    put_u16(out + 20, h->first_path_index);
    put_u16(out + 22, h->window_start);
    put_u16(out + 24, h->n_samples);
    put_u16(out + 26, h->preamble_symbols);
    if (body > 0) memcpy(out + 28, samples, body);
    return seal(out, 28 + body);
}

size_t uwbw_hello_frame(uint8_t *out, size_t cap, uint32_t seq, uint8_t device_id,
                        uint32_t chip_id, const char *firmware) {
    size_t name = firmware ? strlen(firmware) : 0;
    if (name > 255 || 14 + name + 4 > cap) return 0;
    header(out, UWBW_KIND_HELLO, seq);
    out[8] = device_id;
    put_u32(out + 9, chip_id);
    out[13] = (uint8_t)name;
    if (name > 0) memcpy(out + 14, firmware, name);
    return seal(out, 14 + name);
}

size_t uwbw_status_frame(uint8_t *out, size_t cap, uint32_t seq, uint8_t device_id,
                         uint32_t captures_read, uint32_t captures_dropped, uint32_t rx_errors) {
    if (cap < 25) return 0;
    header(out, UWBW_KIND_STATUS, seq);
    out[8] = device_id;
    put_u32(out + 9, captures_read);
    put_u32(out + 13, captures_dropped);
    put_u32(out + 17, rx_errors);
    return seal(out, 21);
}

/* COBS: each run of k < 255 non-zero bytes becomes the code k + 1 and the run (standing for
 * the run and one zero); a full run of 254 becomes 0xFF and the run (no zero). A full run at
 * the very end opens no further block (the canonical form the host also writes). */
size_t uwbw_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap) {
    if (cap < len + len / 254 + 2) return 0;
    size_t code_at = 0, o = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < len; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
            continue;
        }
        out[o++] = in[i];
        if (++code == 0xFF) {
            out[code_at] = code;
            if (i + 1 == len) {
                out[o++] = 0x00;
                return o;
            }
            code_at = o++;
            code = 1;
        }
    }
    out[code_at] = code;
    out[o++] = 0x00;
    return o;
}
