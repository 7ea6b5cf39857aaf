/* actuator-controller step (thesis 4.4): rocker correction, feed-forward (inertia + eq. 15
 * friction), PID (eq. 16) with anti-windup, current saturation, FSM 0..10 with safety checks.
 * Inputs may be NULL: that input is stale this cycle (hold last, count a miss; after
 * stale_limit_cycles ramp the force to zero and leave state 10). */
#ifndef EPSIL_SERVICE_ACTUATOR_CONTROLLER_H
#define EPSIL_SERVICE_ACTUATOR_CONTROLLER_H

#include <stddef.h>
#include <stdint.h>

#include "epsil_control.h"
#include "epsil_rig.h"
#include "core/params.h"

typedef struct epsil_actctl epsil_actctl;

typedef struct epsil_actctl_inputs {
    const epsil_TieRodCommand *target;   /* NULL: stale */
    const epsil_RackState *rack;         /* NULL: stale */
    const epsil_ActuatorFeedback *fb;    /* this side's feedback; NULL: stale */
    int arm;                             /* 1: walk the FSM towards 10, 0: disarm */
} epsil_actctl_inputs;

int epsil_actctl_new(const epsil_params *p, int side, epsil_actctl **ret, epsil_error *err);
void epsil_actctl_free(epsil_actctl *c);
int epsil_actctl_step(epsil_actctl *c, const epsil_actctl_inputs *in, epsil_ActuatorCommand *cmd);
int epsil_actctl_state(const epsil_actctl *c);

/* The arm the FSM is given each cycle (epsil_actctl_inputs.arm). control/fsm.h walks from 0 only
 * on a rising edge of arm and, after a fault, only once arm was released and given again; the
 * run's arm is a level (RunControl arm ... disarm) and a count of arm commands. Each new arm
 * command is therefore presented as an edge: arm low for one cycle, then high on the first cycle
 * whose target and rack state are both there (an edge on a stale cycle would be refused by the
 * FSM's freshness check and lost). --lockstep: the arm as it is from cycle 0 on, no edge cycle
 * (rig-sim starts cycle 0 once armed, as the sim does). */
typedef struct epsil_actctl_arm {
    int lockstep;
    uint64_t arms_seen;   /* arm commands already presented */
    int edge;             /* 1: the low cycle is next, 2: waiting for a fresh cycle, 0: none */
} epsil_actctl_arm;
void epsil_actctl_arm_init(epsil_actctl_arm *a, int lockstep);
/* The arm for this cycle: armed and arm_count as RunControl left them (the shell's armed and
 * arm_count), in: the cycle's inputs (only target and rack are looked at: present or NULL). */
int epsil_actctl_arm_step(epsil_actctl_arm *a, int armed, uint64_t arm_count, const epsil_actctl_inputs *in);

/* A companion (TieRodCommand, RackState) up to this many cycles behind its cycle still counts as
 * fresh (not --lockstep: there only the cycle's own): under load an upstream service can run a
 * cycle or two behind for a while; its 1-2 ms old target is data, holding an older one and
 * counting a miss every cycle tripped the stale limit on scheduling bursts while the chain was
 * alive. The monitor still counts the late arrival as a deadline miss (dds/endpoint.h,
 * epsil_input_get_recent). */
#define EPSIL_ACTCTL_LATE_MAX_CYCLES 2

/* Why the last trip to state 0 happened (the checks of control/fsm.h that failed, with the
 * numbers behind them), for the log and the status: a bench engineer must see at once whether
 * it was a late target, a stroke limit or a drive fault. */
enum { EPSIL_ACTCTL_MISS_NONE = 0, EPSIL_ACTCTL_MISS_ABSENT, EPSIL_ACTCTL_MISS_OLD_SEQ, EPSIL_ACTCTL_MISS_INVALID };
typedef struct epsil_actctl_trip {
    uint64_t count;           /* trips so far */
    uint64_t seq;             /* cycle of the last one */
    int from_state;
    unsigned fault;           /* EPSIL_FSM_FAULT_* bits */
    unsigned miss[3];         /* consecutive misses: target, rack, feedback */
    int why[3];               /* EPSIL_ACTCTL_MISS_* of each input's last miss */
    int have[3];              /* ever received */
    int stale_limit;
    int drive_fault;
    double rod_pos_m, stroke_limit_m, target_N, force_limit_N;
} epsil_actctl_trip;
/* NULL until the first trip. */
const epsil_actctl_trip *epsil_actctl_last_trip(const epsil_actctl *c);
/* One line, e.g. "state 10 at cycle 1305: stale input: TieRodCommand 6 consecutive misses >
 * limit 5 (last: not arrived)". Returns its length. */
int epsil_actctl_trip_format(const epsil_actctl_trip *t, char *buf, size_t n);

#endif
