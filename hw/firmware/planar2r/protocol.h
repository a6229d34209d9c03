/* planar2r wire protocol: framing, CRC-16 and the command set (portable C, no hardware). */
#ifndef PLANAR2R_PROTOCOL_H
#define PLANAR2R_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define P2R_PROTOCOL_VERSION 3
#define P2R_FIRMWARE_VERSION 3

/* Frame: SYNC, then LEN, SEQ, PAYLOAD[LEN], CRC32[4] (little-endian), byte-stuffed: inside a
 * frame each of SYNC, ESC and STOP_BYTE is sent as ESC, byte ^ 0x20, so SYNC always starts a
 * frame and STOP_BYTE never occurs in one. CRC-32 (IEEE 802.3, reflected, zlib's) over LEN,
 * SEQ and PAYLOAD. PAYLOAD[0] is the command (host to board) or reply (board to host) code. */
#define P2R_SYNC 0x7E
#define P2R_ESC 0x7D
#define P2R_STOP_BYTE 0xA5 /* out of band: P2R_STOP_RUN in a row stop both axes at once */
#define P2R_STOP_RUN 2
#define P2R_MAX_PAYLOAD 24
#define P2R_OVERHEAD 7  /* unstuffed: SYNC, LEN, SEQ, CRC32 */
#define P2R_MAX_FRAME (1 + 2 * (P2R_MAX_PAYLOAD + P2R_OVERHEAD - 1))
#define P2R_WINDOW 16   /* frames the host may have in flight; the board keeps early ones */

/* Host to board. Every command but IDENTIFY needs a session; motion needs CONFIGURE (the
 * step limits) and a known position (homed, or set by the host). */
enum {
    P2R_CMD_IDENTIFY = 0x01,     /* session u8 -> P2R_RSP_IDENTIFY; opens the session */
    P2R_CMD_ENABLE = 0x02,       /* on u8 */
    P2R_CMD_SET_POSITION = 0x03, /* shoulder i32, elbow i32 [steps]: the host vouches for it */
    P2R_CMD_QUEUE_MOVE = 0x04,   /* axis u8, interval u16, count u16, add i16, flags u8 */
    P2R_CMD_START = 0x05,        /* delay u16 [ticks]: both axes start together */
    P2R_CMD_STATUS = 0x06,       /* -> P2R_RSP_STATUS */
    P2R_CMD_STOP = 0x07,         /* emergency stop: halt both axes, flush, drivers off */
    P2R_CMD_CLEAR = 0x08,        /* clear the error state after a stop or an underrun; a
                                    latched e-stop only with the optional byte 1 (a
                                    deliberate reset, refused while the button is pressed) */
    P2R_CMD_CONFIGURE = 0x09,    /* axis u8, lower i32, upper i32 [steps]: its step limits;
                                    or axis 2, watchdog u16 [ms], idle u16 [ms], reply
                                    copies u8 (1 to 4: each reply sent that often) */
    P2R_CMD_ENDSTOP = 0x0A,      /* axis u8, pin u8 (Arduino number, 0: none), triggered level
                                    u8, DIR flag towards the switch u8 */
    P2R_CMD_HOME = 0x0B,         /* axis u8, fast u16, slow u16 [ticks per step], back-off u16,
                                    travel u32 [steps], position at the switch i32 [steps] */
    P2R_CMD_PING = 0x0C          /* heartbeat: only acknowledged */
};

/* Board to host. Every reply carries the session set by IDENTIFY (0 after a reset). */
enum {
    P2R_RSP_ACK = 0x80,      /* session, next expected seq, seq just received, received
                                early u16 (bit i: seq expected + 1 + i), free slots axis 0,
                                axis 1, refused commands in this session u8 */
    P2R_RSP_REFUSED = 0x81,  /* session, seq, command, reason (P2R_NAK_*) */
    P2R_RSP_IDENTIFY = 0x82, /* session, protocol version, firmware version, queue length,
                                window, tick rate [Hz] u32, build id u32 (0: none; always
                                the last 4 bytes, after any later field) */
    P2R_RSP_STATUS = 0x83,   /* session, seq of the request, state, errors, position 0 i32,
                                position 1 i32,
                                depth (both axes) u8, flags u8 (P2R_STATUS_*), endstops u8
                                (bit a: axis a's switch reads triggered; bit 4 + a: axis a
                                has a switch) */
    P2R_RSP_BOOT = 0x84      /* protocol version, reset cause u8 (P2R_RESET_*); sent once
                                after every reset */
};

enum {
    P2R_NAK_CRC = 1,
    P2R_NAK_SEQUENCE = 2,
    P2R_NAK_COMMAND = 3,
    P2R_NAK_STATE = 4,
    P2R_NAK_SESSION = 5, /* no session: IDENTIFY first */
    P2R_NAK_LIMIT = 6,   /* the move would cross the axis' step limits (or none are set) */
    P2R_NAK_UNKNOWN = 7, /* the position is unknown: home, or set it */
    P2R_NAK_ESTOP = 8,   /* an e-stop is latched: release it, then CLEAR with byte 1 */
    P2R_NAK_BUSY = 9     /* moves are queued or running: SET_POSITION and limits wait */
};

/* QUEUE_MOVE flags. */
#define P2R_FLAG_DIR 0x01   /* negative direction */
#define P2R_FLAG_DWELL 0x02 /* wait count * interval ticks without stepping */
#define P2R_FLAG_LAST 0x04  /* last move of this axis in the run: an empty queue after it
                               is the end, not an underrun */

/* Board states and error flags. */
enum {
    P2R_STATE_IDLE = 0,
    P2R_STATE_RUNNING = 1,
    P2R_STATE_ERROR = 2,
    P2R_STATE_HOMING = 3 /* reported while a HOME runs */
};
#define P2R_ERR_UNDERRUN 0x01
#define P2R_ERR_STOPPED 0x02
#define P2R_ERR_WATCHDOG 0x04 /* no frame from the host for the watchdog time */
#define P2R_ERR_ENDSTOP 0x08  /* an axis met its switch outside homing */
#define P2R_ERR_HOMING 0x10   /* homing did not find the switch, or could not leave it */
#define P2R_ERR_ESTOP 0x20    /* the e-stop input or the out-of-band stop bytes */
#define P2R_ERR_REFUSED 0x40  /* a move of the running run was refused: it cannot go on */
#define P2R_ERR_LATE 0x80     /* a step was due before its timer could be set (too close) */

/* BOOT's reset cause (the MCU's reset flags). */
#define P2R_RESET_POWER 0x01
#define P2R_RESET_EXTERNAL 0x02
#define P2R_RESET_BROWNOUT 0x04
#define P2R_RESET_WATCHDOG 0x08 /* the hardware watchdog: the firmware hung */

/* STATUS flags. */
#define P2R_STATUS_HOMED0 0x01     /* shoulder homed in this power cycle */
#define P2R_STATUS_HOMED1 0x02     /* elbow homed */
#define P2R_STATUS_SET 0x04        /* position set by the host (SET_POSITION) */
#define P2R_STATUS_ENABLED 0x08    /* drivers enabled */
#define P2R_STATUS_ESTOP_IN 0x10   /* the e-stop input reads pressed (or its wire is broken) */
#define P2R_STATUS_CONFIGURED 0x20 /* the step limits are set in this session */

uint32_t p2r_crc32(uint32_t crc, uint8_t byte); /* one byte; start at 0xFFFFFFFF, end ~ */

/* Incremental frame parser (bytes unstuffed as they come). */
typedef struct {
    uint8_t state;
    uint8_t escaped;
    uint8_t len;
    uint8_t seq;
    uint8_t got;
    uint32_t crc;
    uint32_t check;
    uint8_t payload[P2R_MAX_PAYLOAD];
} p2r_parser;

enum { P2R_PARSE_MORE = 0, P2R_PARSE_FRAME = 1, P2R_PARSE_CORRUPT = 2 };

void p2r_parser_init(p2r_parser *p);
/* Feed one byte. P2R_PARSE_FRAME: p->seq, p->len and p->payload hold a frame whose CRC
 * checked; P2R_PARSE_CORRUPT: a frame was cut short, mis-escaped, or failed its CRC. */
int p2r_parser_feed(p2r_parser *p, uint8_t byte);

/* Write a stuffed frame into out (at least P2R_MAX_FRAME bytes); returns its size. */
size_t p2r_frame(uint8_t *out, uint8_t seq, const uint8_t *payload, uint8_t len);

#ifdef __cplusplus
}
#endif
#endif
