/* epsil-actuator-controller --side left|right: triggered by this side's ActuatorFeedback[k]
 * (straight from rig-sim, the clock), waits for TieRodCommand[k] and RackState[k] up to most of the
 * period (epsil_svc_run: the step runs on the arrival of the last of them), steps the controller
 * (a missing input is NULL: hold, count; after stale_limit_cycles the step ramps the force to
 * zero and leaves state 10) and publishes ActuatorCommand[k].
 * RunControl arm/disarm drives the FSM; each new arm is presented as a rising edge on a fresh cycle
 * (actuator-controller.h, epsil_actctl_arm). */
#include <string.h>

#include "actuator-controller/actuator-controller.h"
#include "core/clock.h"
#include "core/log.h"
#include "control/fsm.h"
#include "dds/service.h"

#define TAG "actuator-controller"
#define COMPANION_FRACTION 0.85

typedef struct ctl_svc {
    int side;
    epsil_actctl *ctl;
    epsil_actctl_arm arm;
    epsil_input *in_tgt, *in_rack;
    dds_entity_t w_cmd;
    uint64_t trips_logged;
    epsil_recent used_tgt, used_rack;
    int last_state;
} ctl_svc;

/* A companion of cycle k, or a fresher late one (EPSIL_ACTCTL_LATE_MAX_CYCLES). */
static const void *companion(epsil_input *in, uint64_t k, int lockstep, epsil_recent *last)
{
    return epsil_input_get_recent(in, 0, k, lockstep ? 0 : EPSIL_ACTCTL_LATE_MAX_CYCLES, last);
}

static void log_state(ctl_svc *c, int st, uint64_t k)
{
    const char *side = c->side ? "right" : "left";
    epsil_info(TAG, "side %s: state %d -> %d (cycle %llu)", side, c->last_state, st, (unsigned long long)k);
    c->last_state = st;
    const epsil_actctl_trip *trip = epsil_actctl_last_trip(c->ctl);
    if (trip && trip->count != c->trips_logged) {
        char why[320];
        epsil_actctl_trip_format(trip, why, sizeof why);
        if (trip->fault == EPSIL_FSM_FAULT_DISARM)
            epsil_info(TAG, "side %s: %s, ramping to zero", side, why);
        else
            epsil_warn(TAG, "side %s: tripped to 0, ramping to zero: %s", side, why);
        c->trips_logged = trip->count;
    }
}

static int ctl_cycle(epsil_svc *s, void *ctx, const void *trigger)
{
    ctl_svc *c = ctx;
    const epsil_ActuatorFeedback *fb = trigger;
    uint64_t k = fb->seq;
    epsil_actctl_inputs in = {
        .target = companion(c->in_tgt, k, s->lockstep, &c->used_tgt),
        .rack = companion(c->in_rack, k, s->lockstep, &c->used_rack),
        .fb = fb,
    };
    in.arm = epsil_actctl_arm_step(&c->arm, s->armed, s->arm_count, &in);
    epsil_ActuatorCommand cmd;
    memset(&cmd, 0, sizeof cmd);
    int rc = epsil_actctl_step(c->ctl, &in, &cmd);
    if (rc < 0) {
        epsil_errorf(TAG, "side %s: controller step %llu failed: %d", c->side ? "right" : "left",
                     (unsigned long long)k, rc);
        return rc;
    }
    /* what the step used (epsil_rig.idl, INPUTS_*): the feedback, the target, the rack state (a
     * late companion: its own cycle) */
    epsil_svc_used_begin(s, &cmd.inputs_used_mask, &cmd.arm_count, cmd.input_seq);
    epsil_svc_used_input(&cmd.inputs_used_mask, cmd.input_seq, 0, EPSIL_T_ACTUATOR_FEEDBACK, fb);
    epsil_svc_used_input(&cmd.inputs_used_mask, cmd.input_seq, 1, EPSIL_T_TIEROD_COMMAND, in.target);
    epsil_svc_used_input(&cmd.inputs_used_mask, cmd.input_seq, 2, EPSIL_T_RACK_STATE, in.rack);
    cmd.side = (uint8_t)c->side;
    cmd.seq = k;
    cmd.t_source_ns = fb->t_source_ns;
    epsil_write(c->w_cmd, &cmd, sizeof cmd);
    int st = epsil_actctl_state(c->ctl);
    s->counters.state = (uint8_t)st;
    if (st != c->last_state)
        log_state(c, st, k);
    return 0;
}

int EPSIL_SVC_MAIN(int argc, char **argv) /* dds/service.h */
{
    epsil_svc_args args;
    int prc = epsil_svc_parse(argc, argv, TAG, EPSIL_SVC_OPT_SIDE, &args);
    if (prc)
        return prc == 1 ? 0 : 2;
    const int side = args.side;

    epsil_error err = { 0 };
    epsil_svc s;
    epsil_actctl *ctl = NULL;
    epsil_input in_fb, in_tgt, in_rack;
    dds_entity_t w_cmd = 0;
    int rc = epsil_svc_init(&s, TAG, side, &args, &err);
    if (rc == 0)
        rc = epsil_actctl_new(&s.params, side, &ctl, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_fb, EPSIL_T_ACTUATOR_FEEDBACK, side, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_tgt, EPSIL_T_TIEROD_COMMAND, -1, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_rack, EPSIL_T_RACK_STATE, -1, &err);
    if (rc == 0 && (w_cmd = epsil_svc_writer(&s, EPSIL_T_ACTUATOR_COMMAND, &err)) < 0)
        rc = w_cmd;
    if (rc < 0) {
        epsil_errorf(TAG, "side %s: %s", side ? "right" : "left", err.msg);
        epsil_actctl_free(ctl);
        epsil_svc_fini(&s);
        return 1;
    }
    epsil_svc_ready(&s);
    s.counters.state = (uint8_t)epsil_actctl_state(ctl);

    ctl_svc c = { .side = side, .ctl = ctl, .in_tgt = &in_tgt, .in_rack = &in_rack, .w_cmd = w_cmd, .last_state = -1 };
    epsil_actctl_arm_init(&c.arm, s.lockstep);
    epsil_cycle_spec spec = { .trigger = &in_fb, .key = side, .comps = { &in_tgt, &in_rack }, .n_comps = 2,
                              .fraction = COMPANION_FRACTION, .fn = ctl_cycle, .ctx = &c, .wait_arm = 1 };
    int exit_code = epsil_svc_run(&s, &spec) < 0 ? 1 : 0;
    epsil_svc_fini(&s);
    epsil_actctl_free(ctl);
    return exit_code;
}
