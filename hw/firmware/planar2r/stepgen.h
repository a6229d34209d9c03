/* Step generator: per-axis queues of timed moves, executed from timer compare interrupts.
 * Portable C: the board calls stepgen_event() from its compare ISR and does the pins. */
#ifndef PLANAR2R_STEPGEN_H
#define PLANAR2R_STEPGEN_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define P2R_AXES 2
#define P2R_QUEUE_LEN 48 /* moves per axis; 7 bytes each */
#define P2R_MIN_INTERVAL 80 /* ticks (40 us at 2 MHz): the shortest interval the step ISR keeps */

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
    volatile int32_t position; /* [steps] */
    volatile uint8_t active;
} p2r_axis;

typedef struct {
    p2r_axis axis[P2R_AXES];
    volatile uint8_t state;
    volatile uint8_t errors;
} p2r_stepgen;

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
/* Main-loop side: 0 on success, -1 if the queue is full or the move is invalid. */
int stepgen_push(p2r_stepgen *g, uint8_t axis, const p2r_move *m);
/* Load the first move of each axis that has one; returns a bit mask of the started axes,
 * and the first interval of each in first_interval. */
uint8_t stepgen_start(p2r_stepgen *g, uint16_t first_interval[P2R_AXES]);
/* Halt both axes, flush the queues and record `error` (0: a normal end). */
void stepgen_halt(p2r_stepgen *g, uint8_t error);

/* ISR side: stop both axes after an underrun, flush the queues, record the error. */
static inline __attribute__((always_inline)) void stepgen_underrun(p2r_stepgen *g)
{
    for (uint8_t a = 0; a < P2R_AXES; a++) {
        g->axis[a].active = 0;
        g->axis[a].head = g->axis[a].tail;
    }
    g->errors |= 0x01; /* P2R_ERR_UNDERRUN */
    g->state = 2;      /* P2R_STATE_ERROR */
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
    if (!(flags & 0x02 /* P2R_FLAG_DWELL */)) {
        act.pulse = 1;
        if (flags & 0x01 /* P2R_FLAG_DIR */)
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
        if (!(flags & 0x04 /* P2R_FLAG_LAST */)) {
            /* Underrun: the host did not keep up. The caller stops both axes together with
             * stepgen_underrun(), after the other axis' event of this same tick, if any. */
            act.stop_all = 1;
        } else if (!g->axis[0].active && !g->axis[1].active) {
            g->state = 0; /* P2R_STATE_IDLE */
        }
    }
    act.dir = (uint8_t)(flags & 0x01);
    act.interval = x->interval;
    return act;
}

#ifdef __cplusplus
}
#endif
#endif
