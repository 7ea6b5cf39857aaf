/* Arming state machine of the actuator controller (thesis 4.4.2): 0 idle ... 10 active.
 *   0 (idle) --arm rising edge, no fault--> 2 (freshness) -> 4 (+ sensor sanity)
 *     -> 6 (+ stroke within limits) -> 8 (+ target within force limit) -> 10 (active)
 * Each intermediate state is held step_cycles cycles (a global counter) and checks its own
 * condition and those of the states before it; 10 checks all of them and arm every cycle.
 * Any failed check (or arm = 0) in a state > 0 sends the machine back to 0 and raises
 * `ramp` (the caller ramps its output to zero). A fault latches: walking again needs arm to be
 * released (0) and given again (1), so the machine never re-arms by itself. A disarm (arm = 0
 * without a failed check) also returns to 0 with a ramp; arm = 1 then walks again.
 * Pure, public state struct. */
#ifndef EPSIL_CONTROL_FSM_H
#define EPSIL_CONTROL_FSM_H

#include <stdint.h>

enum {
    EPSIL_FSM_IDLE = 0,
    EPSIL_FSM_CHECK_FRESH = 2,
    EPSIL_FSM_CHECK_SANITY = 4,
    EPSIL_FSM_CHECK_STROKE = 6,
    EPSIL_FSM_CHECK_TARGET = 8,
    EPSIL_FSM_ACTIVE = 10,
};

/* Bits of a fault. */
enum {
    EPSIL_FSM_FAULT_STALE = 1u << 0,
    EPSIL_FSM_FAULT_SENSOR = 1u << 1,
    EPSIL_FSM_FAULT_STROKE = 1u << 2,
    EPSIL_FSM_FAULT_TARGET = 1u << 3,
    EPSIL_FSM_FAULT_DISARM = 1u << 4, /* arm dropped while walking or active (not latched) */
};

typedef struct epsil_fsm_checks {
    int fresh_ok;   /* inputs fresh enough (consecutive misses within the limit) */
    int sensor_ok;  /* sensors finite and in range, drive not faulted */
    int stroke_ok;  /* actuator stroke within its safety limit */
    int target_ok;  /* force target within its limit */
    int arm;        /* external activation */
} epsil_fsm_checks;

typedef struct epsil_fsm {
    int step_cycles;
    int state;
    int counter;        /* cycles spent in the present state */
    int latched;        /* a fault happened: wait for arm = 0 before walking again */
    int arm_prev;
    unsigned last_fault; /* bits of the last fault */
    uint64_t faults;    /* count of transitions to 0 on a failed check */
} epsil_fsm;

/* Returns 0 or -EINVAL (step_cycles < 1). */
int epsil_fsm_init(epsil_fsm *f, int step_cycles);
/* One cycle. Returns 1 when this cycle sent the machine back to 0 from a state > 0 (start the
 * ramp to zero), else 0. */
int epsil_fsm_step(epsil_fsm *f, const epsil_fsm_checks *c);

#endif
