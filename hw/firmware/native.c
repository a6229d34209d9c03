/* Entry points of the native (host) build of the firmware's portable code, for the tests. */
#include <stddef.h>
#include <stdint.h>

#include "planar2r/protocol.h"

/* Feed `n` bytes to a fresh parser. Copies each accepted frame as LEN, SEQ, PAYLOAD into
 * `out` (capacity `cap` bytes) and returns the number of frames accepted; *corrupt counts
 * the rejected ones. */
int p2r_native_parse(const uint8_t *data, size_t n, uint8_t *out, size_t cap, int *corrupt)
{
    p2r_parser p;
    p2r_parser_init(&p);
    int frames = 0;
    size_t used = 0;
    *corrupt = 0;
    for (size_t i = 0; i < n; i++) {
        int r = p2r_parser_feed(&p, data[i]);
        if (r == P2R_PARSE_FRAME) {
            if (used + 2u + p.len <= cap) {
                out[used++] = p.len;
                out[used++] = p.seq;
                for (uint8_t k = 0; k < p.len; k++)
                    out[used++] = p.payload[k];
            }
            frames++;
        } else if (r == P2R_PARSE_CORRUPT) {
            (*corrupt)++;
        }
    }
    return frames;
}

size_t p2r_native_frame(uint8_t *out, uint8_t seq, const uint8_t *payload, uint8_t len)
{
    return p2r_frame(out, seq, payload, len);
}

/* The fuzz of the frame check: `frames` random frames (payload 1 to 24 bytes), each damaged
 * before it is parsed: 1 to 4 faults, each a flipped bit, a dropped, a duplicated or an
 * inserted random byte, anywhere after SYNC. A false accept is a frame accepted that is not
 * the one sent (an inserted SYNC before an intact frame only resynchronises: that frame is
 * rightly accepted). Returns the false accepts; *damaged counts the frames whose bytes the
 * faults changed. Deterministic for a seed. */
static uint64_t rng_state;

static uint32_t rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (uint32_t)(rng_state >> 16);
}

long p2r_native_fuzz(uint64_t seed, long frames, long *damaged)
{
    rng_state = seed * 2654435761u + 88172645463325252ull;
    long false_accepts = 0;
    *damaged = 0;
    uint8_t payload[P2R_MAX_PAYLOAD], wire[P2R_MAX_FRAME + 16], bad[P2R_MAX_FRAME + 32];
    for (long f = 0; f < frames; f++) {
        uint8_t len = (uint8_t)(1 + rng() % P2R_MAX_PAYLOAD), seq = (uint8_t)rng();
        for (uint8_t i = 0; i < len; i++)
            payload[i] = (uint8_t)rng();
        size_t n = p2r_frame(wire, seq, payload, len);
        size_t m = n;
        for (size_t i = 0; i < n; i++)
            bad[i] = wire[i];
        int faults = 1 + (int)(rng() % 4);
        for (int k = 0; k < faults; k++) {
            size_t at = 1 + rng() % (m - 1);
            switch (rng() % 4) {
            case 0:
                bad[at] ^= (uint8_t)(1u << (rng() % 8));
                break;
            case 1:
                if (m > 2) {
                    for (size_t i = at; i + 1 < m; i++)
                        bad[i] = bad[i + 1];
                    m--;
                }
                break;
            default: {
                uint8_t b = (rng() & 1) ? bad[at] : (uint8_t)rng();
                for (size_t i = m; i > at; i--)
                    bad[i] = bad[i - 1];
                bad[at] = b;
                m++;
            }
            }
            if (m > sizeof bad - 2)
                break;
        }
        int same = m == n;
        for (size_t i = 0; same && i < n; i++)
            same = bad[i] == wire[i];
        if (same)
            continue; /* the faults cancelled out: not a damaged frame */
        (*damaged)++;
        p2r_parser p;
        p2r_parser_init(&p);
        for (size_t i = 0; i < m; i++)
            if (p2r_parser_feed(&p, bad[i]) == P2R_PARSE_FRAME) {
                int intact = p.len == len && p.seq == seq;
                for (uint8_t k = 0; intact && k < len; k++)
                    intact = p.payload[k] == payload[k];
                false_accepts += !intact;
            }
    }
    return false_accepts;
}
