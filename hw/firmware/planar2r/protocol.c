/* Framing, byte stuffing and CRC-32 of the planar2r protocol (portable C: firmware and
 * native tests). */
#include "protocol.h"

uint32_t p2r_crc32(uint32_t crc, uint8_t byte)
{
    crc ^= byte;
    for (uint8_t b = 0; b < 8; b++)
        crc = (crc & 1) ? (crc >> 1) ^ 0xEDB88320UL : crc >> 1;
    return crc;
}

enum { S_SYNC, S_LEN, S_SEQ, S_PAYLOAD, S_CRC };

void p2r_parser_init(p2r_parser *p)
{
    p->state = S_SYNC;
    p->escaped = 0;
    p->len = p->seq = p->got = 0;
    p->crc = p->check = 0;
}

static int special(uint8_t b) { return b == P2R_SYNC || b == P2R_ESC || b == P2R_STOP_BYTE; }

int p2r_parser_feed(p2r_parser *p, uint8_t byte)
{
    if (byte == P2R_SYNC) {
        /* Always the start of a frame: whatever was in progress was cut short. */
        int cut = p->state != S_SYNC;
        p->state = S_LEN;
        p->escaped = 0;
        p->crc = 0xFFFFFFFFUL;
        return cut ? P2R_PARSE_CORRUPT : P2R_PARSE_MORE;
    }
    if (p->state == S_SYNC)
        return P2R_PARSE_MORE;
    if (byte == P2R_STOP_BYTE || (p->escaped && !special(byte ^ 0x20))) {
        p->state = S_SYNC; /* a byte that no sender writes inside a frame */
        return P2R_PARSE_CORRUPT;
    }
    if (byte == P2R_ESC && !p->escaped) {
        p->escaped = 1;
        return P2R_PARSE_MORE;
    }
    if (p->escaped) {
        byte ^= 0x20;
        p->escaped = 0;
    }
    switch (p->state) {
    case S_LEN:
        if (byte == 0 || byte > P2R_MAX_PAYLOAD) {
            p->state = S_SYNC;
            return P2R_PARSE_CORRUPT;
        }
        p->len = byte;
        p->got = 0;
        p->state = S_SEQ;
        break;
    case S_SEQ:
        p->seq = byte;
        p->state = S_PAYLOAD;
        break;
    case S_PAYLOAD:
        p->payload[p->got++] = byte;
        if (p->got == p->len) {
            p->state = S_CRC;
            p->got = 0;
            p->check = 0;
        }
        break;
    default: /* S_CRC */
        p->check |= (uint32_t)byte << (8 * p->got);
        if (++p->got < 4)
            return P2R_PARSE_MORE;
        p->state = S_SYNC;
        return p->check == ~p->crc ? P2R_PARSE_FRAME : P2R_PARSE_CORRUPT;
    }
    p->crc = p2r_crc32(p->crc, byte);
    return P2R_PARSE_MORE;
}

static size_t put(uint8_t *out, size_t n, uint8_t b)
{
    if (special(b)) {
        out[n++] = P2R_ESC;
        b ^= 0x20;
    }
    out[n++] = b;
    return n;
}

size_t p2r_frame(uint8_t *out, uint8_t seq, const uint8_t *payload, uint8_t len)
{
    size_t n = 0;
    uint32_t crc = 0xFFFFFFFFUL;
    out[n++] = P2R_SYNC;
    n = put(out, n, len);
    crc = p2r_crc32(crc, len);
    n = put(out, n, seq);
    crc = p2r_crc32(crc, seq);
    for (uint8_t i = 0; i < len; i++) {
        n = put(out, n, payload[i]);
        crc = p2r_crc32(crc, payload[i]);
    }
    crc = ~crc;
    for (uint8_t i = 0; i < 4; i++)
        n = put(out, n, (uint8_t)(crc >> (8 * i)));
    return n;
}
