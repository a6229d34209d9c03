/* Framing and CRC of the planar2r protocol (portable C: firmware and native tests). */
#include "protocol.h"

uint16_t p2r_crc16(const uint8_t *data, size_t n, uint16_t crc)
{
    for (size_t i = 0; i < n; i++) {
        crc ^= (uint16_t)data[i] << 8;
        for (uint8_t b = 0; b < 8; b++)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

enum { S_SYNC, S_LEN, S_SEQ, S_PAYLOAD, S_CRC_LO, S_CRC_HI };

void p2r_parser_init(p2r_parser *p)
{
    p->state = S_SYNC;
    p->len = p->seq = p->got = p->crc_lo = 0;
}

int p2r_parser_feed(p2r_parser *p, uint8_t byte)
{
    switch (p->state) {
    case S_SYNC:
        if (byte == P2R_SYNC)
            p->state = S_LEN;
        return P2R_PARSE_MORE;
    case S_LEN:
        if (byte == 0 || byte > P2R_MAX_PAYLOAD) {
            /* Not a frame: the byte may itself start the next one. */
            p->state = (byte == P2R_SYNC) ? S_LEN : S_SYNC;
            return P2R_PARSE_CORRUPT;
        }
        p->len = byte;
        p->got = 0;
        p->state = S_SEQ;
        return P2R_PARSE_MORE;
    case S_SEQ:
        p->seq = byte;
        p->state = S_PAYLOAD;
        return P2R_PARSE_MORE;
    case S_PAYLOAD:
        p->payload[p->got++] = byte;
        if (p->got == p->len)
            p->state = S_CRC_LO;
        return P2R_PARSE_MORE;
    case S_CRC_LO:
        p->crc_lo = byte;
        p->state = S_CRC_HI;
        return P2R_PARSE_MORE;
    default: {
        uint8_t head[2] = {p->len, p->seq};
        uint16_t crc = p2r_crc16(head, 2, 0xFFFF);
        crc = p2r_crc16(p->payload, p->len, crc);
        p->state = S_SYNC;
        if (crc == (uint16_t)(p->crc_lo | ((uint16_t)byte << 8)))
            return P2R_PARSE_FRAME;
        return P2R_PARSE_CORRUPT;
    }
    }
}

size_t p2r_frame(uint8_t *out, uint8_t seq, const uint8_t *payload, uint8_t len)
{
    out[0] = P2R_SYNC;
    out[1] = len;
    out[2] = seq;
    for (uint8_t i = 0; i < len; i++)
        out[3 + i] = payload[i];
    uint16_t crc = p2r_crc16(out + 1, (size_t)len + 2, 0xFFFF);
    out[3 + len] = (uint8_t)(crc & 0xFF);
    out[4 + len] = (uint8_t)(crc >> 8);
    return (size_t)len + P2R_OVERHEAD;
}
