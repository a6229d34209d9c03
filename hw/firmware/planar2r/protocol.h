/* planar2r wire protocol: framing, CRC-16 and the command set (portable C, no hardware). */
#ifndef PLANAR2R_PROTOCOL_H
#define PLANAR2R_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define P2R_PROTOCOL_VERSION 1
#define P2R_FIRMWARE_VERSION 1

/* Frame: SYNC, LEN, SEQ, PAYLOAD[LEN], CRC_LO, CRC_HI.
 * CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over LEN, SEQ and PAYLOAD.
 * PAYLOAD[0] is the command (host to board) or reply (board to host) code. */
#define P2R_SYNC 0x7E
#define P2R_MAX_PAYLOAD 24
#define P2R_OVERHEAD 5

/* Host to board. */
enum {
    P2R_CMD_IDENTIFY = 0x01,     /* session u8 -> P2R_RSP_IDENTIFY */
    P2R_CMD_ENABLE = 0x02,       /* on u8 */
    P2R_CMD_SET_POSITION = 0x03, /* shoulder i32, elbow i32 [steps]; refused while running */
    P2R_CMD_QUEUE_MOVE = 0x04,   /* axis u8, interval u16, count u16, add i16, flags u8 */
    P2R_CMD_START = 0x05,        /* delay u16 [ticks]: both axes start together */
    P2R_CMD_STATUS = 0x06,       /* -> P2R_RSP_STATUS */
    P2R_CMD_STOP = 0x07,         /* emergency stop: halt both axes, flush the queues */
    P2R_CMD_CLEAR = 0x08         /* clear the error state after a stop or an underrun */
};

/* Board to host. Every reply carries the session set by IDENTIFY (0 after a reset). */
enum {
    P2R_RSP_ACK = 0x80,      /* session, next expected seq, free slots axis 0, axis 1 */
    P2R_RSP_NAK = 0x81,      /* session, next expected seq, reason */
    P2R_RSP_IDENTIFY = 0x82, /* session, protocol version, firmware version, queue length,
                                tick rate [Hz] u32 */
    P2R_RSP_STATUS = 0x83,   /* session, state, errors, position 0 i32, position 1 i32,
                                depth 0 u8, depth 1 u8 */
    P2R_RSP_BOOT = 0x84      /* sent once after every reset */
};

enum { P2R_NAK_CRC = 1, P2R_NAK_SEQUENCE = 2, P2R_NAK_COMMAND = 3, P2R_NAK_STATE = 4 };

/* QUEUE_MOVE flags. */
#define P2R_FLAG_DIR 0x01   /* negative direction */
#define P2R_FLAG_DWELL 0x02 /* wait count * interval ticks without stepping */
#define P2R_FLAG_LAST 0x04  /* last move of this axis in the run: an empty queue after it
                               is the end, not an underrun */

/* Board states and error flags. */
enum { P2R_STATE_IDLE = 0, P2R_STATE_RUNNING = 1, P2R_STATE_ERROR = 2 };
#define P2R_ERR_UNDERRUN 0x01
#define P2R_ERR_STOPPED 0x02

uint16_t p2r_crc16(const uint8_t *data, size_t n, uint16_t crc);

/* Incremental frame parser. */
typedef struct {
    uint8_t state;
    uint8_t len;
    uint8_t seq;
    uint8_t got;
    uint8_t crc_lo;
    uint8_t payload[P2R_MAX_PAYLOAD];
} p2r_parser;

enum { P2R_PARSE_MORE = 0, P2R_PARSE_FRAME = 1, P2R_PARSE_CORRUPT = 2 };

void p2r_parser_init(p2r_parser *p);
/* Feed one byte. P2R_PARSE_FRAME: p->seq, p->len and p->payload hold a frame whose CRC
 * checked; P2R_PARSE_CORRUPT: a frame failed its CRC or had an impossible length. */
int p2r_parser_feed(p2r_parser *p, uint8_t byte);

/* Write a frame into out (at least len + P2R_OVERHEAD bytes); returns its size. */
size_t p2r_frame(uint8_t *out, uint8_t seq, const uint8_t *payload, uint8_t len);

#ifdef __cplusplus
}
#endif
#endif
