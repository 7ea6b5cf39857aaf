/* epsil-actuator-controller --side left|right: triggered by this side's ActuatorFeedback[k]
 * (straight from rig-sim, the clock), waits for TieRodCommand[k] and RackState[k] up to most of the
 * period (epsil_svc_run: the step runs on the arrival of the last of them), steps the controller
 * (a missing input is NULL: hold, count; after stale_limit_cycles the step ramps the force to
 * zero and leaves state 10) and publishes ActuatorCommand[k].
 * RunControl arm/disarm drives the FSM; each new arm is presented as a rising edge on a fresh cycle. */
#include <string.h>

#include "actuator-controller/actuator-controller.h"
#include "core/clock.h"
#include "core/log.h"
#include "control/fsm.h"
#include "dds/service.h"

#define TAG "actuator-controller"
#define COMPANION_FRACTION 0.85
#define LATE_MAX_CYCLES 2 /* a companion up to this many cycles behind still counts as fresh */

/* A companion up to LATE_MAX_CYCLES behind still counts as fresh (not --lockstep): under load an
 * upstream service can run a cycle or two behind for a while; its 1-2 ms old target is data,
 * holding an older one and counting a miss every cycle tripped the stale limit on scheduling
 * bursts while the chain was alive. The monitor still counts the late arrival as a deadline
 * miss. (epsil_input_get_recent) */
static const void *companion(epsil_input *in, uint64_t k, int lockstep, epsil_recent *last)
{
    return epsil_input_get_recent(in, 0, k, lockstep ? 0 : LATE_MAX_CYCLES, last);
}

typedef struct ctl_svc {
    int side;
    epsil_actctl *ctl;
    epsil_input *in_tgt, *in_rack;
    dds_entity_t w_cmd;
    uint64_t arms_seen, trips_logged;
    epsil_recent used_tgt, used_rack;
    int edge, last_state;
} ctl_svc;

static int ctl_cycle(epsil_svc *s, void *ctx, const void *trigger)
{
    ctl_svc *c = ctx;
    const epsil_ActuatorFeedback *fb = trigger;
    uint64_t k = fb->seq;
    epsil_actctl_inputs in = {
        .target = companion(c->in_tgt, k, s->lockstep, &c->used_tgt),
        .rack = companion(c->in_rack, k, s->lockstep, &c->used_rack),
        .fb = fb,
        .arm = s->armed,
    };
    /* a new arm is presented as an edge: arm low for a cycle, then rising on the first cycle
     * whose inputs are all fresh (an edge on a stale cycle would be refused and lost) */
    if (s->lockstep) {
        /* as tools/lockstep.c: armed from cycle 0 on (rig-sim starts cycle 0 after the arm) */
        if (!s->armed)
            epsil_svc_wait_armed(s, EPSIL_LOCKSTEP_WAIT_NS);
        in.arm = s->armed;
        c->arms_seen = s->arm_count;
    } else if (s->arm_count != c->arms_seen) {
        c->arms_seen = s->arm_count;
        c->edge = 1;
    }
    if (s->lockstep) {
        /* no edge cycle */
    } else if (c->edge == 1) {
        in.arm = 0;
        c->edge = 2;
    } else if (c->edge == 2) {
        if (in.arm && !(in.target && in.rack))
            in.arm = 0;
        else
            c->edge = 0;
    }
    epsil_ActuatorCommand cmd;
    memset(&cmd, 0, sizeof cmd);
    int rc = epsil_actctl_step(c->ctl, &in, &cmd);
    if (rc < 0) {
        epsil_errorf(TAG, "side %s: controller step %llu failed: %d", c->side ? "right" : "left",
                     (unsigned long long)k, rc);
        return rc;
    }
    cmd.side = (uint8_t)c->side;
    cmd.seq = k;
    cmd.t_source_ns = fb->t_source_ns;
    epsil_write(c->w_cmd, &cmd, sizeof cmd);
    int st = epsil_actctl_state(c->ctl);
    s->counters.state = (uint8_t)st;
    if (st != c->last_state) {
        epsil_info(TAG, "side %s: state %d -> %d (cycle %llu)", c->side ? "right" : "left", c->last_state, st,
                   (unsigned long long)k);
        c->last_state = st;
        const epsil_actctl_trip *trip = epsil_actctl_last_trip(c->ctl);
        if (trip && trip->count != c->trips_logged) {
            char why[320];
            epsil_actctl_trip_format(trip, why, sizeof why);
            if (trip->fault == EPSIL_FSM_FAULT_DISARM)
                epsil_info(TAG, "side %s: %s, ramping to zero", c->side ? "right" : "left", why);
            else
                epsil_warn(TAG, "side %s: tripped to 0, ramping to zero: %s", c->side ? "right" : "left", why);
            c->trips_logged = trip->count;
        }
    }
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
    epsil_cycle_spec spec = { .trigger = &in_fb, .key = side, .comps = { &in_tgt, &in_rack }, .n_comps = 2,
                              .fraction = COMPANION_FRACTION, .fn = ctl_cycle, .ctx = &c };
    int exit_code = epsil_svc_run(&s, &spec) < 0 ? 1 : 0;
    epsil_svc_fini(&s);
    epsil_actctl_free(ctl);
    return exit_code;
}
