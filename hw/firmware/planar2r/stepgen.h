/* Step generator: per-axis queues of timed moves, executed from timer compare interrupts.
 * Portable C: the board calls stepgen_event() from its compare ISR and does the pins. */
#ifndef PLANAR2R_STEPGEN_H
#define PLANAR2R_STEPGEN_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define P2R_AXES 2
#define P2R_QUEUE_LEN 56 /* moves per axis; 7 bytes each */
#define P2R_MIN_INTERVAL 80 /* ticks (40 us at 2 MHz): the shortest interval the step ISR keeps */
#define P2R_ENDSTOP_SAMPLES 3 /* homing: the switch must read triggered at this many step
                                 events in a row (no step made meanwhile) to count as hit */

/* Keeps the compiler from moving memory accesses across it: a move is written into its
 * queue slot before the index that hands it to the step interrupt. */
#define P2R_BARRIER() __asm__ __volatile__("" ::: "memory")

/* A move: count events, the first `interval` ticks after the previous one, each next one
 * `add` ticks longer than the one before (Klipper's interval/count/add). */
typedef struct {
    uint16_t interval;
    uint16_t count;
    int16_t add;
    uint8_t flags;
} p2r_move;

typedef struct {
    p2r_move queue[P2R_QUEUE_LEN];
    volatile uint8_t head, tail; /* head: next to run (ISR side); tail: next free (main) */
    uint16_t interval;           /* current move, as it runs */
    uint16_t left;
    int16_t add;
    uint8_t flags;
    uint8_t starting;          /* the first event after START only times the first interval */
    volatile int32_t position; /* [steps] */
    volatile uint8_t active;
    int32_t queued_end;        /* position once every queued move ran [steps] */
    int32_t lower, upper;      /* step limits, checked when a move is queued */
    uint8_t limited;           /* the limits are set */
    /* Endstop: the input register and bit, the level that means "triggered", and the DIR
     * flag value of a step towards the switch; es_pin NULL: no switch. */
    volatile uint8_t *es_pin;
    uint8_t es_mask, es_level, es_toward;
    uint8_t es_count; /* homing: triggered samples in a row */
} p2r_axis;

typedef struct {
    p2r_axis axis[P2R_AXES];
    volatile uint8_t state;
    volatile uint8_t errors;
    volatile uint8_t homing_mask; /* axes for which the switch ends the move (no error) */
    volatile uint8_t hit_mask;    /* axes stopped by their switch while homing */
    /* P2R_STATUS_HOMED0 | HOMED1 | SET: how the position is known. Every stop that can lose
     * steps clears it, the ISR's own stops included. */
    volatile uint8_t known;
} p2r_stepgen;

/* Values shared with protocol.h (the ISR side avoids including it). */
#define P2R_SG_FLAG_DIR 0x01
#define P2R_SG_FLAG_DWELL 0x02
#define P2R_SG_FLAG_LAST 0x04
#define P2R_SG_ERR_UNDERRUN 0x01
#define P2R_SG_ERR_ENDSTOP 0x08
#define P2R_SG_ERR_WATCHDOG 0x04
#define P2R_SG_ERR_ESTOP 0x20
#define P2R_SG_ERR_LATE 0x80
#define P2R_SG_STATE_IDLE 0
#define P2R_SG_STATE_ERROR 2

/* What the ISR must do after stepgen_event(). */
typedef struct {
    uint8_t pulse;      /* emit a STEP pulse now */
    uint8_t dir;        /* DIR level for the next step (1 = negative) */
    uint8_t stop;       /* disable this axis' interrupt (done or error) */
    uint8_t stop_all;   /* underrun: stop both axes with stepgen_underrun() */
    uint16_t interval;  /* ticks until the next event */
} p2r_step_action;

void stepgen_init(p2r_stepgen *g);
uint8_t stepgen_free(const p2r_stepgen *g, uint8_t axis);
uint8_t stepgen_depth(const p2r_stepgen *g, uint8_t axis);
/* Main-loop side: 0 on success, -1 if the queue is full, -2 if it would end outside the
 * axis' limits (checked when `check_limits`), -3 if the move is invalid: no events, or an
 * interval (the first, or any later one, in 32-bit arithmetic) below P2R_MIN_INTERVAL or
 * beyond 16 bits. */
int stepgen_push(p2r_stepgen *g, uint8_t axis, const p2r_move *m, uint8_t check_limits);
/* Load the first move of each axis that has one; returns a bit mask of the started axes.
 * Each started axis' first event only times its first interval (no pulse), so the board
 * schedules it `delay` ticks after now and no 16-bit sum can wrap. */
uint8_t stepgen_start(p2r_stepgen *g);
/* Halt both axes, flush the queues and record `error` (0: a normal end). */
void stepgen_halt(p2r_stepgen *g, uint8_t error);
/* Set an axis' position [steps] (nothing queued). */
void stepgen_set_position(p2r_stepgen *g, uint8_t axis, int32_t position);

static inline __attribute__((always_inline)) void stepgen_flush_axis(p2r_axis *x)
{
    x->active = 0;
    x->head = x->tail;
    x->queued_end = x->position;
}

/* ISR side: stop both axes (an underrun, an endstop, the e-stop, a late timer, the host
 * watchdog), flush the queues; an abrupt stop may lose steps, so the position is unknown. */
static inline __attribute__((always_inline)) void stepgen_stop_all(p2r_stepgen *g, uint8_t error)
{
    for (uint8_t a = 0; a < P2R_AXES; a++)
        stepgen_flush_axis(&g->axis[a]);
    g->errors |= error;
    g->state = P2R_SG_STATE_ERROR;
    g->known = 0;
    g->homing_mask = 0;
}

static inline __attribute__((always_inline)) void stepgen_underrun(p2r_stepgen *g)
{
    stepgen_stop_all(g, P2R_SG_ERR_UNDERRUN);
}

/* ISR side: a step of this axis is due and goes towards its switch, which reads triggered. */
static inline __attribute__((always_inline)) uint8_t stepgen_blocked(const p2r_axis *x)
{
    return x->es_pin && (x->flags & P2R_SG_FLAG_DIR) == x->es_toward &&
           (((*x->es_pin & x->es_mask) != 0) == x->es_level);
}

/* ISR side: a blocked step (stepgen_blocked) counts as the switch met: outside homing at
 * once (a limit switch: stop now); while homing only after P2R_ENDSTOP_SAMPLES such samples
 * in a row, so that one noisy sample does not set the home. Returns 0 while unconfirmed: the
 * caller then waits one interval without a step and samples again. */
static inline __attribute__((always_inline)) uint8_t stepgen_switch_confirmed(p2r_stepgen *g,
                                                                               uint8_t axis)
{
    if (!(g->homing_mask & (uint8_t)(1u << axis)))
        return 1;
    return ++g->axis[axis].es_count >= P2R_ENDSTOP_SAMPLES;
}

/* ISR side: the axis met its switch. Homing: that axis stops, no error; returns 0. Outside
 * homing: both axes stop with the endstop error; returns 1 (the caller stops both timers). */
static inline __attribute__((always_inline)) uint8_t stepgen_endstop(p2r_stepgen *g, uint8_t axis)
{
    uint8_t bit = (uint8_t)(1u << axis);
    if (g->homing_mask & bit) {
        stepgen_flush_axis(&g->axis[axis]);
        g->hit_mask |= bit;
        if (!g->axis[0].active && !g->axis[1].active)
            g->state = P2R_SG_STATE_IDLE;
        return 0;
    }
    stepgen_stop_all(g, P2R_SG_ERR_ENDSTOP);
    return 1;
}

/* ISR side: the event of `axis` is due now. Inline and call-free, because it runs inside
 * the step interrupt, where every cycle delays the other axis' pulse. */
static inline __attribute__((always_inline)) p2r_step_action stepgen_event(p2r_stepgen *g,
                                                                           uint8_t axis)
{
    p2r_step_action act = {0, 0, 0, 0, 0};
    p2r_axis *x = &g->axis[axis];
    if (!x->active) {
        act.stop = 1;
        return act;
    }
    uint8_t flags = x->flags;
    if (x->starting) {
        x->starting = 0;
        act.dir = (uint8_t)(flags & P2R_SG_FLAG_DIR);
        act.interval = x->interval;
        return act;
    }
    if (!(flags & P2R_SG_FLAG_DWELL)) {
        act.pulse = 1;
        if (flags & P2R_SG_FLAG_DIR)
            x->position--;
        else
            x->position++;
    }
    if (--x->left) {
        x->interval = (uint16_t)(x->interval + x->add);
    } else if (x->head != x->tail) {
        const p2r_move *m = &x->queue[x->head];
        x->interval = m->interval;
        x->left = m->count;
        x->add = m->add;
        x->flags = flags = m->flags;
        x->head = (uint8_t)(x->head + 1 == P2R_QUEUE_LEN ? 0 : x->head + 1);
    } else {
        x->active = 0;
        act.stop = 1;
        if (!(flags & P2R_SG_FLAG_LAST)) {
            /* Underrun: the host did not keep up. The caller stops both axes together with
             * stepgen_underrun(), after the other axis' event of this same tick, if any. */
            act.stop_all = 1;
        } else if (!g->axis[0].active && !g->axis[1].active) {
            g->state = P2R_SG_STATE_IDLE;
        }
    }
    act.dir = (uint8_t)(flags & P2R_SG_FLAG_DIR);
    act.interval = x->interval;
    return act;
}

#ifdef __cplusplus
}
#endif
#endif
