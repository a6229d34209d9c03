/* Command handling: sequence numbers, acknowledgements, and the commands themselves. */
#include "fw.h"

#include "board.h"
#include "protocol.h"
#include "stepgen.h"

#define DUPLICATE_WINDOW 16 /* seqs this far behind the expected one are re-acknowledged */

p2r_stepgen g_stepgen;
static p2r_parser parser;
static uint8_t expected_seq;
static uint8_t session; /* set by IDENTIFY; 0 after a reset, so the host sees the reset */
static uint8_t tx_seq;

static void send(const uint8_t *payload, uint8_t len)
{
    uint8_t frame[P2R_MAX_PAYLOAD + P2R_OVERHEAD];
    size_t n = p2r_frame(frame, tx_seq++, payload, len);
    board_uart_write(frame, n);
}

static void send_ack(void)
{
    uint8_t p[5] = {P2R_RSP_ACK, session, expected_seq, stepgen_free(&g_stepgen, 0),
                    stepgen_free(&g_stepgen, 1)};
    send(p, sizeof p);
}

static void send_nak(uint8_t reason)
{
    uint8_t p[4] = {P2R_RSP_NAK, session, expected_seq, reason};
    send(p, sizeof p);
}

static void put32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static uint32_t get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

static void send_status(void)
{
    uint8_t p[13];
    uint8_t s = board_irq_save();
    int32_t pos0 = g_stepgen.axis[0].position, pos1 = g_stepgen.axis[1].position;
    uint8_t state = g_stepgen.state, errors = g_stepgen.errors;
    board_irq_restore(s);
    p[0] = P2R_RSP_STATUS;
    p[1] = session;
    p[2] = state;
    p[3] = errors;
    put32(p + 4, (uint32_t)pos0);
    put32(p + 8, (uint32_t)pos1);
    p[12] = (uint8_t)(stepgen_depth(&g_stepgen, 0) + stepgen_depth(&g_stepgen, 1));
    send(p, sizeof p);
}

/* A hash of the sources, set by hw/build.py so the host can refuse a stale firmware; 0 when
 * built without it (the Arduino IDE). */
#ifndef P2R_BUILD_ID
#define P2R_BUILD_ID 0UL
#endif

static void send_identify(void)
{
    uint8_t p[13] = {P2R_RSP_IDENTIFY, session, P2R_PROTOCOL_VERSION, P2R_FIRMWARE_VERSION,
                     P2R_QUEUE_LEN - 1};
    put32(p + 5, P2R_TICK_HZ);
    put32(p + sizeof p - 4, P2R_BUILD_ID); /* always the last field of the reply */
    send(p, sizeof p);
}

/* Execute a command; returns 0 or a NAK reason. */
static uint8_t execute(const uint8_t *p, uint8_t len)
{
    switch (p[0]) {
    case P2R_CMD_ENABLE:
        if (len != 2)
            return P2R_NAK_COMMAND;
        if (!p[1] && g_stepgen.state == P2R_STATE_RUNNING) {
            board_stop_axes();
            stepgen_halt(&g_stepgen, P2R_ERR_STOPPED);
        }
        board_enable_drivers(p[1]);
        return 0;
    case P2R_CMD_SET_POSITION: {
        if (len != 9)
            return P2R_NAK_COMMAND;
        if (g_stepgen.state == P2R_STATE_RUNNING)
            return P2R_NAK_STATE;
        uint8_t s = board_irq_save();
        g_stepgen.axis[0].position = (int32_t)get32(p + 1);
        g_stepgen.axis[1].position = (int32_t)get32(p + 5);
        board_irq_restore(s);
        return 0;
    }
    case P2R_CMD_QUEUE_MOVE: {
        if (len != 9)
            return P2R_NAK_COMMAND;
        if (g_stepgen.state == P2R_STATE_ERROR)
            return P2R_NAK_STATE;
        p2r_move m = {get16(p + 2), get16(p + 4), (int16_t)get16(p + 6), p[8]};
        return stepgen_push(&g_stepgen, p[1], &m) == 0 ? 0 : P2R_NAK_STATE;
    }
    case P2R_CMD_START: {
        if (len != 3)
            return P2R_NAK_COMMAND;
        if (g_stepgen.state != P2R_STATE_IDLE)
            return P2R_NAK_STATE;
        uint16_t first[P2R_AXES] = {0, 0};
        uint8_t s = board_irq_save();
        uint8_t mask = stepgen_start(&g_stepgen, first);
        if (mask)
            board_start_axes(mask, get16(p + 1), first);
        board_irq_restore(s);
        return 0;
    }
    case P2R_CMD_STATUS:
        return len == 1 ? 0 : P2R_NAK_COMMAND;
    case P2R_CMD_STOP: {
        board_stop_axes();
        uint8_t s = board_irq_save();
        stepgen_halt(&g_stepgen, P2R_ERR_STOPPED);
        board_irq_restore(s);
        return 0;
    }
    case P2R_CMD_CLEAR: {
        if (g_stepgen.state == P2R_STATE_RUNNING)
            return P2R_NAK_STATE;
        uint8_t s = board_irq_save();
        stepgen_halt(&g_stepgen, 0);
        g_stepgen.errors = 0;
        board_irq_restore(s);
        return 0;
    }
    default:
        return P2R_NAK_COMMAND;
    }
}

void fw_handle(uint8_t seq, const uint8_t *payload, uint8_t len)
{
    if (payload[0] == P2R_CMD_IDENTIFY && len == 2) {
        /* IDENTIFY opens a session at whatever seq the host starts from. */
        session = payload[1];
        expected_seq = (uint8_t)(seq + 1);
        send_ack();
        send_identify();
        return;
    }
    if (seq != expected_seq) {
        uint8_t behind = (uint8_t)(expected_seq - seq);
        if (behind >= 1 && behind <= DUPLICATE_WINDOW)
            send_ack(); /* a resend of something already done: done once, acknowledged again */
        else
            send_nak(P2R_NAK_SEQUENCE);
        return;
    }
    uint8_t reason = execute(payload, len);
    if (reason) {
        send_nak(reason);
        return;
    }
    expected_seq++;
    send_ack();
    if (payload[0] == P2R_CMD_STATUS)
        send_status();
}

void fw_init(void)
{
    stepgen_init(&g_stepgen);
    p2r_parser_init(&parser);
    board_init();
    uint8_t boot[2] = {P2R_RSP_BOOT, P2R_PROTOCOL_VERSION};
    send(boot, sizeof boot);
}

void fw_poll(void)
{
    uint8_t b;
    while (board_uart_read(&b)) {
        int r = p2r_parser_feed(&parser, b);
        if (r == P2R_PARSE_FRAME)
            fw_handle(parser.seq, parser.payload, parser.len);
        else if (r == P2R_PARSE_CORRUPT)
            send_nak(P2R_NAK_CRC);
    }
}
