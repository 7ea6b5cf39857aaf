/* actuator-controller step (thesis 4.4): rocker correction, feed-forward (inertia + eq. 15
 * friction), PID (eq. 16) with anti-windup, current saturation, FSM 0..10 with safety checks.
 * Inputs may be NULL: that input is stale this cycle (hold last, count a miss; after
 * stale_limit_cycles ramp the force to zero and leave state 10). */
#ifndef EPSIL_SERVICE_ACTUATOR_CONTROLLER_H
#define EPSIL_SERVICE_ACTUATOR_CONTROLLER_H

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

#endif
