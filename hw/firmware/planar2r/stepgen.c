/* Step generator logic (portable C). */
#include "stepgen.h"
#include "protocol.h"

void stepgen_init(p2r_stepgen *g)
{
    for (uint8_t a = 0; a < P2R_AXES; a++) {
        p2r_axis *x = &g->axis[a];
        x->head = x->tail = 0;
        x->left = 0;
        x->active = 0;
        x->starting = 0;
        x->position = 0;
        x->queued_end = 0;
        x->flags = 0;
        x->limited = 0;
        x->lower = x->upper = 0;
        x->es_pin = 0;
        x->es_mask = x->es_level = x->es_toward = x->es_count = 0;
    }
    g->state = P2R_STATE_IDLE;
    g->errors = 0;
    g->homing_mask = g->hit_mask = 0;
    g->known = 0;
}

uint8_t stepgen_depth(const p2r_stepgen *g, uint8_t axis)
{
    const p2r_axis *x = &g->axis[axis];
    return (uint8_t)((x->tail + P2R_QUEUE_LEN - x->head) % P2R_QUEUE_LEN);
}

uint8_t stepgen_free(const p2r_stepgen *g, uint8_t axis)
{
    return (uint8_t)(P2R_QUEUE_LEN - 1 - stepgen_depth(g, axis));
}

int stepgen_push(p2r_stepgen *g, uint8_t axis, const p2r_move *m, uint8_t check_limits)
{
    if (axis >= P2R_AXES || m->count == 0 || m->interval < P2R_MIN_INTERVAL)
        return -3;
    /* The intervals change linearly, so the last one bounds them all; the ISR adds in 16
     * bits, which must neither wrap nor fall below the minimum. */
    int32_t last = (int32_t)m->interval + (int32_t)m->add * (int32_t)(m->count - 1);
    if (last < P2R_MIN_INTERVAL || last > 0xFFFF)
        return -3;
    p2r_axis *x = &g->axis[axis];
    uint8_t next = (uint8_t)(x->tail + 1 == P2R_QUEUE_LEN ? 0 : x->tail + 1);
    if (next == x->head)
        return -1;
    int32_t end = x->queued_end;
    if (!(m->flags & P2R_FLAG_DWELL))
        end += (m->flags & P2R_FLAG_DIR) ? -(int32_t)m->count : (int32_t)m->count;
    /* A move goes one way, so its end is its farthest point. */
    if (check_limits && (!x->limited || end < x->lower || end > x->upper))
        return -2;
    x->queue[x->tail] = *m;
    P2R_BARRIER();
    x->tail = next; /* published last: the ISR only reads slots before tail */
    x->queued_end = end;
    return 0;
}

static int load_next(p2r_axis *x)
{
    if (x->head == x->tail)
        return 0;
    const p2r_move *m = &x->queue[x->head];
    x->interval = m->interval;
    x->left = m->count;
    x->add = m->add;
    x->flags = m->flags;
    x->head = (uint8_t)((x->head + 1) % P2R_QUEUE_LEN);
    return 1;
}

uint8_t stepgen_start(p2r_stepgen *g)
{
    uint8_t mask = 0;
    g->errors = 0;
    g->hit_mask = 0;
    for (uint8_t a = 0; a < P2R_AXES; a++) {
        p2r_axis *x = &g->axis[a];
        x->active = (uint8_t)load_next(x);
        x->starting = x->active;
        x->es_count = 0;
        if (x->active)
            mask |= (uint8_t)(1u << a);
    }
    g->state = mask ? P2R_STATE_RUNNING : P2R_STATE_IDLE;
    return mask;
}

void stepgen_halt(p2r_stepgen *g, uint8_t error)
{
    for (uint8_t a = 0; a < P2R_AXES; a++) {
        p2r_axis *x = &g->axis[a];
        stepgen_flush_axis(x);
        x->left = 0;
        x->starting = 0;
    }
    g->homing_mask = 0;
    g->errors |= error;
    g->state = error ? P2R_STATE_ERROR : P2R_STATE_IDLE;
    if (error)
        g->known = 0;
}

void stepgen_set_position(p2r_stepgen *g, uint8_t axis, int32_t position)
{
    g->axis[axis].position = position;
    g->axis[axis].queued_end = position;
}
