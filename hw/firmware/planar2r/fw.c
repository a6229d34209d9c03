/* Command handling: sessions, selective acknowledgements, the watchdog, homing, commands. */
#include "fw.h"

#include "board.h"
#include "protocol.h"
#include "stepgen.h"

#define DEFAULT_IDLE_MS 2000
#define HOME_START_DELAY 400 /* ticks between a homing segment's command and its first step */

p2r_stepgen g_stepgen;
static p2r_parser parser;
static uint8_t expected_seq;
static uint8_t session; /* set by IDENTIFY; 0 after a reset, so the host sees the reset */
static uint8_t tx_seq;
static uint8_t refused;      /* commands refused in this session */
static uint8_t configured;   /* bit per axis: its limits are set in this session */
static uint32_t idle_ms = DEFAULT_IDLE_MS;
static uint32_t now, idle_since; /* [ms] */
static uint8_t estop_handled;
static uint8_t ack_due, ack_got;

/* Frames that arrived ahead of a lost one, kept until the gap is filled (short ones only:
 * moves and the like; a longer one is resent by the host). */
#define EARLY_PAYLOAD 12
static struct {
    uint8_t len;
    uint8_t payload[EARLY_PAYLOAD];
} early[P2R_WINDOW];
static uint16_t early_mask; /* bit i: early[(expected + 1 + i) % WINDOW] holds seq expected+1+i */

enum { H_NONE, H_CLEAR, H_FAST, H_BACK, H_SLOW };
static struct {
    uint8_t phase, axis, toward;
    uint16_t fast, slow, backoff;
    uint32_t travel;
    int32_t home;
} homing;

static uint8_t copies = 1; /* each reply sent this often: the host asks for more on a bad line */

static void send(const uint8_t *payload, uint8_t len)
{
    uint8_t frame[P2R_MAX_FRAME];
    size_t n = p2r_frame(frame, tx_seq++, payload, len);
    board_uart_write(frame, n);
    /* Repeats only into free room: they must never hold up the loop. */
    for (uint8_t k = 1; k < copies && board_uart_room() >= n; k++)
        board_uart_write(frame, n);
}

static void send_ack(uint8_t got)
{
    uint8_t p[9] = {P2R_RSP_ACK,
                    session,
                    expected_seq,
                    got,
                    (uint8_t)early_mask,
                    (uint8_t)(early_mask >> 8),
                    stepgen_free(&g_stepgen, 0),
                    stepgen_free(&g_stepgen, 1),
                    refused};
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

static uint8_t state(void) { return homing.phase ? P2R_STATE_HOMING : g_stepgen.state; }

static uint8_t switch_reads_triggered(uint8_t axis)
{
    const p2r_axis *x = &g_stepgen.axis[axis];
    return ((*x->es_pin & x->es_mask) != 0) == x->es_level;
}

/* STATUS' endstop byte: bit a, axis a's switch reads triggered; bit 4 + a, it has one. */
static uint8_t endstop_levels(void)
{
    uint8_t v = 0;
    for (uint8_t a = 0; a < P2R_AXES; a++)
        if (g_stepgen.axis[a].es_pin)
            v |= (uint8_t)((0x10u | switch_reads_triggered(a)) << a);
    return v;
}

/* How the position is known (P2R_STATUS_HOMED0 | HOMED1 | SET), changed with the step
 * interrupt held off: its stops clear it. */
static void set_known(uint8_t value)
{
    uint8_t s = board_irq_save();
    g_stepgen.known = value;
    board_irq_restore(s);
}

/* Drivers off: an axis under load may slip to a detent, so the position is unknown. */
static void drivers_off(void)
{
    board_enable_drivers(0);
    set_known(0);
}

/* Anything queued or running: the position and the limits must not change under it. */
static uint8_t busy(void)
{
    return g_stepgen.state == P2R_STATE_RUNNING || homing.phase ||
           stepgen_depth(&g_stepgen, 0) || stepgen_depth(&g_stepgen, 1);
}

static void send_status(uint8_t seq)
{
    uint8_t p[16];
    uint8_t s = board_irq_save();
    int32_t pos0 = g_stepgen.axis[0].position, pos1 = g_stepgen.axis[1].position;
    uint8_t errors = g_stepgen.errors, known = g_stepgen.known;
    board_irq_restore(s);
    p[0] = P2R_RSP_STATUS;
    p[1] = session;
    p[2] = seq;
    p[3] = state();
    p[4] = errors;
    put32(p + 5, (uint32_t)pos0);
    put32(p + 9, (uint32_t)pos1);
    p[13] = (uint8_t)(stepgen_depth(&g_stepgen, 0) + stepgen_depth(&g_stepgen, 1));
    p[14] = (uint8_t)(known | (board_drivers_enabled() ? P2R_STATUS_ENABLED : 0) |
                      (board_estop_input() ? P2R_STATUS_ESTOP_IN : 0) |
                      (configured == 3 ? P2R_STATUS_CONFIGURED : 0));
    p[15] = endstop_levels();
    send(p, sizeof p);
}

/* A hash of the sources, set by hw/build.py so the host can refuse a stale firmware; 0 when
 * built without it (the Arduino IDE). */
#ifndef P2R_BUILD_ID
#define P2R_BUILD_ID 0UL
#endif

static void send_identify(void)
{
    uint8_t p[14] = {P2R_RSP_IDENTIFY, session,       P2R_PROTOCOL_VERSION, P2R_FIRMWARE_VERSION,
                     P2R_QUEUE_LEN - 1, P2R_WINDOW};
    put32(p + 6, P2R_TICK_HZ);
    put32(p + sizeof p - 4, P2R_BUILD_ID); /* always the last field of the reply */
    send(p, sizeof p);
}

/* Stop both axes at once, flush, drivers off; an abrupt stop may lose steps on a real arm,
 * so the position is unknown afterwards. */
static void halt(uint8_t error)
{
    board_stop_axes();
    uint8_t s = board_irq_save();
    stepgen_halt(&g_stepgen, error);
    board_irq_restore(s);
    drivers_off();
    homing.phase = H_NONE;
}

static uint8_t axis_known(uint8_t axis)
{
    uint8_t known = g_stepgen.known;
    return (known & P2R_STATUS_SET) || (known & (axis ? P2R_STATUS_HOMED1 : P2R_STATUS_HOMED0));
}

static uint8_t motion_allowed(void)
{
    if (g_estop)
        return P2R_NAK_ESTOP;
    if (configured != 3)
        return P2R_NAK_LIMIT;
    if (!axis_known(0) || !axis_known(1))
        return P2R_NAK_UNKNOWN;
    if (g_stepgen.state == P2R_STATE_ERROR || homing.phase)
        return P2R_NAK_STATE;
    return 0;
}

static void start_axes(uint16_t delay)
{
    uint8_t s = board_irq_save();
    if (g_estop || g_stepgen.state == P2R_STATE_ERROR) {
        /* An interrupt's stop came after the caller's checks: nothing starts. */
        board_irq_restore(s);
        return;
    }
    uint8_t mask = stepgen_start(&g_stepgen);
    if (mask) {
        board_enable_drivers(1);
        board_start_axes(mask, delay);
    }
    board_irq_restore(s);
}

/* One homing segment: `count` steps of the homing axis at `interval`, towards the switch
 * (ended by it) or away from it. */
static void home_segment(uint8_t toward, uint16_t interval, uint32_t count)
{
    uint8_t a = homing.axis;
    uint8_t flags = (uint8_t)(toward ? homing.toward : !homing.toward);
    uint8_t s = board_irq_save();
    g_stepgen.homing_mask = toward ? (uint8_t)(1u << a) : 0;
    while (count) {
        uint16_t n = count > 60000UL ? 60000U : (uint16_t)count;
        count -= n;
        p2r_move m = {interval, n, 0, (uint8_t)(flags | (count ? 0 : P2R_FLAG_LAST))};
        if (stepgen_push(&g_stepgen, a, &m, 0))
            break; /* the queue holds 39 * 60000 steps: more than any travel */
    }
    board_irq_restore(s);
    start_axes(HOME_START_DELAY);
}

static uint8_t switch_triggered(void) { return switch_reads_triggered(homing.axis); }

static void homing_failed(void) { halt(P2R_ERR_HOMING); }

/* The homing state machine, advanced whenever a segment has ended (idle). A stop by an
 * interrupt (the e-stop, the host watchdog) leaves the error state instead: homing waits, and
 * supervise() ends it. */
static void homing_poll(void)
{
    if (!homing.phase || g_stepgen.state != P2R_STATE_IDLE)
        return;
    uint8_t bit = (uint8_t)(1u << homing.axis);
    uint8_t hit = g_stepgen.hit_mask & bit;
    switch (homing.phase) {
    case H_CLEAR: /* started on the switch: one back-off must release it */
        if (switch_triggered())
            return homing_failed(); /* stuck, or a broken normally-closed wire: no blind
                                       back-offs */
        homing.phase = H_FAST;
        home_segment(1, homing.fast, homing.travel);
        break;
    case H_FAST:
        if (!hit)
            return homing_failed(); /* no switch within the travel */
        homing.phase = H_BACK;
        home_segment(0, homing.fast, homing.backoff);
        break;
    case H_BACK:
        if (switch_triggered())
            return homing_failed(); /* the back-off did not release it */
        homing.phase = H_SLOW;
        home_segment(1, homing.slow, 2UL * homing.backoff + 16);
        break;
    default: { /* H_SLOW */
        if (!hit)
            return homing_failed();
        uint8_t s = board_irq_save();
        stepgen_set_position(&g_stepgen, homing.axis, homing.home);
        g_stepgen.homing_mask = 0;
        g_stepgen.known = (uint8_t)((g_stepgen.known & ~P2R_STATUS_SET) |
                                    (homing.axis ? P2R_STATUS_HOMED1 : P2R_STATUS_HOMED0));
        board_irq_restore(s);
        /* The other axis keeps its position only if it was homed itself. */
        homing.phase = H_NONE;
        idle_since = now;
    }
    }
}

static uint8_t cmd_home(const uint8_t *p)
{
    uint8_t a = p[1];
    if (a >= P2R_AXES || !g_stepgen.axis[a].es_pin)
        return P2R_NAK_COMMAND;
    if (g_estop)
        return P2R_NAK_ESTOP;
    if (busy())
        return P2R_NAK_BUSY;
    homing.axis = a;
    homing.toward = g_stepgen.axis[a].es_toward;
    homing.fast = get16(p + 2);
    homing.slow = get16(p + 4);
    homing.backoff = get16(p + 6);
    homing.travel = get32(p + 8);
    homing.home = (int32_t)get32(p + 12);
    if (homing.fast < P2R_MIN_INTERVAL || homing.slow < P2R_MIN_INTERVAL || !homing.backoff ||
        !homing.travel)
        return P2R_NAK_COMMAND;
    uint8_t s = board_irq_save();
    stepgen_halt(&g_stepgen, 0);
    g_stepgen.errors = 0;
    uint8_t known = g_stepgen.known;
    if (known & P2R_STATUS_SET)
        known = 0; /* a host-set position is not kept for the other axis */
    g_stepgen.known = (uint8_t)(known & ~(a ? P2R_STATUS_HOMED1 : P2R_STATUS_HOMED0));
    board_irq_restore(s);
    homing.phase = switch_triggered() ? H_CLEAR : H_FAST;
    if (homing.phase == H_CLEAR)
        home_segment(0, homing.fast, homing.backoff);
    else
        home_segment(1, homing.fast, homing.travel);
    return 0;
}

static uint8_t cmd_configure(const uint8_t *p, uint8_t len)
{
    uint8_t a = p[1];
    if (a == P2R_AXES && len == 7) {
        uint16_t wd = get16(p + 2), idle = get16(p + 4);
        if (!wd || !p[6] || p[6] > 4)
            return P2R_NAK_COMMAND;
        board_set_host_timeout(wd);
        idle_ms = idle;
        copies = p[6];
        return 0;
    }
    if (busy())
        return P2R_NAK_BUSY;
    if (a >= P2R_AXES || len != 10)
        return P2R_NAK_COMMAND;
    int32_t lo = (int32_t)get32(p + 2), hi = (int32_t)get32(p + 6);
    if (lo > hi)
        return P2R_NAK_COMMAND;
    uint8_t s = board_irq_save();
    p2r_axis *x = &g_stepgen.axis[a];
    x->lower = lo;
    x->upper = hi;
    x->limited = 1;
    board_irq_restore(s);
    configured |= (uint8_t)(1u << a);
    return 0;
}

static uint8_t cmd_endstop(const uint8_t *p)
{
    uint8_t a = p[1];
    if (a >= P2R_AXES || p[3] > 1 || p[4] > 1)
        return P2R_NAK_COMMAND;
    if (busy())
        return P2R_NAK_BUSY;
    volatile uint8_t *reg = 0;
    uint8_t mask = 0;
    if (p[2] && !board_input(p[2], &reg, &mask))
        return P2R_NAK_COMMAND;
    uint8_t s = board_irq_save();
    p2r_axis *x = &g_stepgen.axis[a];
    x->es_pin = reg;
    x->es_mask = mask;
    x->es_level = p[3];
    x->es_toward = p[4];
    board_irq_restore(s);
    return 0;
}

#ifdef P2R_TEST_HOOKS
/* Test builds only: command 0x7F makes the faults the tests need. 1: hang the main loop
 * (interrupts stay on); 2, us u16: interrupts off for that long. */
static uint8_t test_hook(const uint8_t *p, uint8_t len)
{
    if (len == 2 && p[1] == 1)
        for (;;) {
        }
    if (len == 4 && p[1] == 2) {
        board_block_interrupts_us(get16(p + 2));
        return 0;
    }
    return P2R_NAK_COMMAND;
}
#endif

/* Execute a command; returns 0 or a refusal reason. */
static uint8_t execute(const uint8_t *p, uint8_t len)
{
    switch (p[0]) {
    case P2R_CMD_ENABLE:
        if (len != 2)
            return P2R_NAK_COMMAND;
        if (!p[1]) {
            if (g_stepgen.state == P2R_STATE_RUNNING || homing.phase)
                halt(P2R_ERR_STOPPED);
            drivers_off();
            return 0;
        }
        if (g_estop)
            return P2R_NAK_ESTOP;
        if (g_stepgen.state == P2R_STATE_ERROR)
            return P2R_NAK_STATE; /* CLEAR first: after a stop the drivers stay off */
        board_enable_drivers(1);
        idle_since = now;
        return 0;
    case P2R_CMD_SET_POSITION: {
        if (len != 9)
            return P2R_NAK_COMMAND;
        if (busy())
            return P2R_NAK_BUSY; /* moves queued from the old position would end elsewhere */
        int32_t pos[P2R_AXES] = {(int32_t)get32(p + 1), (int32_t)get32(p + 5)};
        if (configured != 3)
            return P2R_NAK_LIMIT;
        for (uint8_t a = 0; a < P2R_AXES; a++)
            if (pos[a] < g_stepgen.axis[a].lower || pos[a] > g_stepgen.axis[a].upper)
                return P2R_NAK_LIMIT;
        uint8_t s = board_irq_save();
        for (uint8_t a = 0; a < P2R_AXES; a++)
            stepgen_set_position(&g_stepgen, a, pos[a]);
        board_irq_restore(s);
        set_known(P2R_STATUS_SET);
        return 0;
    }
    case P2R_CMD_QUEUE_MOVE: {
        if (len != 9)
            return P2R_NAK_COMMAND;
        uint8_t why = motion_allowed();
        if (why)
            return why;
        p2r_move m = {get16(p + 2), get16(p + 4), (int16_t)get16(p + 6), p[8]};
        /* Interrupts stay on: the step ISR only rewrites queued_end when it stops the run in
         * an error, and CLEAR (stepgen_halt) sets it again before any more motion. */
        int r = stepgen_push(&g_stepgen, p[1], &m, 1);
        if (r == 0)
            return 0;
        /* A refused move leaves a hole in the run it belongs to: the run cannot go on, and
         * what was queued of it is flushed (refused before a single pulse of this move). */
        if (busy())
            halt(P2R_ERR_REFUSED);
        return r == -2 ? P2R_NAK_LIMIT : r == -3 ? P2R_NAK_COMMAND : P2R_NAK_STATE;
    }
    case P2R_CMD_START: {
        if (len != 3)
            return P2R_NAK_COMMAND;
        uint8_t why = motion_allowed();
        if (why)
            return why;
        if (g_stepgen.state != P2R_STATE_IDLE)
            return P2R_NAK_STATE;
        uint16_t delay = get16(p + 1);
        start_axes(delay < 100 ? 100 : delay);
        return 0;
    }
    case P2R_CMD_STATUS:
    case P2R_CMD_PING:
        return len == 1 ? 0 : P2R_NAK_COMMAND;
    case P2R_CMD_STOP:
        halt(P2R_ERR_STOPPED);
        return 0;
    case P2R_CMD_CLEAR: {
        if (len > 2 || (len == 2 && p[1] > 1))
            return P2R_NAK_COMMAND;
        if (g_stepgen.state == P2R_STATE_RUNNING || homing.phase)
            return P2R_NAK_STATE;
        if (g_estop && !(len == 2 && p[1]))
            return P2R_NAK_ESTOP; /* a latched e-stop needs the deliberate reset */
        if (board_estop_input())
            return P2R_NAK_STATE; /* the button is still pressed */
        uint8_t s = board_irq_save();
        stepgen_halt(&g_stepgen, 0);
        g_stepgen.errors = 0;
        g_estop = 0;
        board_irq_restore(s);
        estop_handled = 0;
        return 0;
    }
    case P2R_CMD_CONFIGURE:
        return len >= 2 ? cmd_configure(p, len) : P2R_NAK_COMMAND;
    case P2R_CMD_ENDSTOP:
        return len == 5 ? cmd_endstop(p) : P2R_NAK_COMMAND;
    case P2R_CMD_HOME:
        return len == 16 ? cmd_home(p) : P2R_NAK_COMMAND;
#ifdef P2R_TEST_HOOKS
    case 0x7F:
        return test_hook(p, len);
#endif
    default:
        return P2R_NAK_COMMAND;
    }
}

static void run_command(uint8_t seq, const uint8_t *payload, uint8_t len)
{
    uint8_t reason = execute(payload, len);
    if (reason) {
        refused++;
        uint8_t r[5] = {P2R_RSP_REFUSED, session, seq, payload[0], reason};
        send(r, sizeof r);
    } else if (payload[0] == P2R_CMD_STATUS) {
        send_status(seq);
    }
}

void fw_handle(uint8_t seq, const uint8_t *payload, uint8_t len)
{
    if (payload[0] == P2R_CMD_IDENTIFY && len == 2 && payload[1]) {
        /* IDENTIFY opens a session at whatever seq the host starts from; a repeat of the
         * current session's IDENTIFY (a resend) is only answered again. */
        if (payload[1] != session) {
            /* A new host: nothing of the old one's runs or queues goes on under it. */
            if (g_stepgen.state == P2R_STATE_RUNNING || homing.phase) {
                halt(P2R_ERR_STOPPED);
            } else if (busy()) {
                uint8_t s = board_irq_save();
                for (uint8_t a = 0; a < P2R_AXES; a++)
                    stepgen_flush_axis(&g_stepgen.axis[a]);
                board_irq_restore(s);
            }
            session = payload[1];
            expected_seq = (uint8_t)(seq + 1);
            early_mask = 0;
            refused = 0;
            configured = 0;
        }
        board_host_heard();
        ack_due = 0;
        send_ack(seq);
        send_identify();
        return;
    }
    if (!session) {
        uint8_t r[5] = {P2R_RSP_REFUSED, 0, seq, payload[0], P2R_NAK_SESSION};
        send(r, sizeof r);
        return;
    }
    board_host_heard();
    uint8_t ahead = (uint8_t)(seq - expected_seq);
    if (ahead == 0) {
        run_command(seq, payload, len);
        expected_seq++;
        /* Then whatever had arrived early, in order. */
        while (early_mask & 1) {
            uint8_t slot = expected_seq % P2R_WINDOW;
            early_mask >>= 1;
            run_command(expected_seq, early[slot].payload, early[slot].len);
            expected_seq++;
        }
        early_mask >>= 1;
    } else if (ahead < P2R_WINDOW && len <= EARLY_PAYLOAD) {
        uint16_t bit = (uint16_t)(1u << (ahead - 1));
        if (!(early_mask & bit)) {
            uint8_t slot = seq % P2R_WINDOW;
            early[slot].len = len;
            for (uint8_t i = 0; i < len; i++)
                early[slot].payload[i] = payload[i];
            early_mask |= bit;
        }
    }
    /* Behind (a resend of something done) or far ahead: acknowledged, not executed. The
     * acknowledgement goes out once the received bytes are all handled: one for a burst
     * of frames, so that a host repeating frames on a bad line cannot keep this loop busy
     * transmitting. */
    ack_due = 1;
    ack_got = seq;
}

void fw_init(void)
{
    stepgen_init(&g_stepgen);
    p2r_parser_init(&parser);
    board_init();
    now = idle_since = board_millis();
    uint8_t boot[3] = {P2R_RSP_BOOT, P2R_PROTOCOL_VERSION, board_reset_cause()};
    send(boot, sizeof boot);
}

/* After the interrupts' stops (e-stop, underrun, endstop, late timer, host watchdog: they
 * stopped the axes, switched the drivers off and cleared the position): end homing and make
 * the stop whole. Idle: drivers off after the idle time. */
static void supervise(void)
{
    if (board_estop_input())
        g_estop = 1; /* held since boot, or an edge the interrupt could not see */
    if (g_estop && !estop_handled) {
        halt(P2R_ERR_ESTOP);
        estop_handled = 1;
        return;
    }
    if (g_stepgen.state == P2R_STATE_ERROR && (homing.phase || board_drivers_enabled())) {
        board_stop_axes(); /* the interrupt's stop did this and recorded the error */
        drivers_off();
        homing.phase = H_NONE;
        return;
    }
    uint8_t moving = g_stepgen.state == P2R_STATE_RUNNING || homing.phase;
    if (moving)
        idle_since = now;
    else if (board_drivers_enabled() && now - idle_since > idle_ms)
        drivers_off();
}

void fw_poll(void)
{
    uint8_t b;
    board_kick_watchdog();
    board_uart_service();
    now = board_millis();
    while (board_uart_read(&b)) {
        if (p2r_parser_feed(&parser, b) == P2R_PARSE_FRAME)
            fw_handle(parser.seq, parser.payload, parser.len);
    }
    if (ack_due) {
        ack_due = 0;
        send_ack(ack_got);
    }
    supervise();
    homing_poll();
    board_idle();
}
