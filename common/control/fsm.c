#include "control/fsm.h"

#include <errno.h>

int epsil_fsm_init(epsil_fsm *f, int step_cycles)
{
    if (!f || step_cycles < 1)
        return -EINVAL;
    f->step_cycles = step_cycles;
    f->state = EPSIL_FSM_IDLE;
    f->counter = 0;
    f->latched = 0;
    f->arm_prev = 0;
    f->last_fault = 0;
    f->faults = 0;
    return 0;
}

/* Failed checks among those a state verifies (cumulative along the walk). */
static unsigned failed(int state, const epsil_fsm_checks *c)
{
    unsigned b = 0;
    if (state >= EPSIL_FSM_CHECK_FRESH && !c->fresh_ok)
        b |= EPSIL_FSM_FAULT_STALE;
    if (state >= EPSIL_FSM_CHECK_SANITY && !c->sensor_ok)
        b |= EPSIL_FSM_FAULT_SENSOR;
    if (state >= EPSIL_FSM_CHECK_STROKE && !c->stroke_ok)
        b |= EPSIL_FSM_FAULT_STROKE;
    if (state >= EPSIL_FSM_CHECK_TARGET && !c->target_ok)
        b |= EPSIL_FSM_FAULT_TARGET;
    return b;
}

int epsil_fsm_step(epsil_fsm *f, const epsil_fsm_checks *c)
{
    int arm = c->arm != 0;
    int rising = arm && !f->arm_prev;
    f->arm_prev = arm;

    if (f->state == EPSIL_FSM_IDLE) {
        if (!arm)
            f->latched = 0;
        if (rising && !f->latched) {
            f->state = EPSIL_FSM_CHECK_FRESH;
            f->counter = 0;
        } else {
            return 0;
        }
    }

    unsigned b = failed(f->state, c);
    if (b || !arm) {
        f->last_fault = b ? b : EPSIL_FSM_FAULT_DISARM;
        if (b) {
            f->latched = 1;
            f->faults++;
        }
        f->state = EPSIL_FSM_IDLE;
        f->counter = 0;
        return 1;
    }
    if (f->state == EPSIL_FSM_ACTIVE)
        return 0;
    if (++f->counter >= f->step_cycles) {
        f->state += 2;
        f->counter = 0;
    }
    return 0;
}
