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
