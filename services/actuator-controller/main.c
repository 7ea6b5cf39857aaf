/* epsil-actuator-controller --side left|right: triggered by this side's ActuatorFeedback[k]
 * (straight from rig-sim, the clock), waits for TieRodCommand[k] and RackState[k] up to most of the
 * period, steps the controller (a missing input is NULL: hold, count; after stale_limit_cycles the
 * step ramps the force to zero and leaves state 10) and publishes ActuatorCommand[k].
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

/* The companion for cycle k: the sample of k, else (not --lockstep) the newest one if it is at most
 * LATE_MAX_CYCLES behind and was not used yet. Under load an upstream service can run a cycle or
 * two behind for a while; its 1-2 ms old target is data, holding an older one and counting a miss
 * every cycle tripped the stale limit on scheduling bursts while the chain was alive. The monitor
 * still counts the late arrival as a deadline miss. */
static const void *companion(epsil_input *in, uint64_t k, int lockstep, uint64_t *used, int *have_used)
{
    const void *x = epsil_input_get(in, 0, k);
    if (!x && !lockstep) {
        const void *l = epsil_input_latest(in, 0);
        if (l) {
            uint64_t q = epsil_sample_seq(in->topic, l);
            if (q <= k && q + LATE_MAX_CYCLES >= k && (!*have_used || q > *used))
                x = l;
        }
    }
    if (x) {
        *used = epsil_sample_seq(in->topic, x);
        *have_used = 1;
    }
    return x;
}

int main(int argc, char **argv)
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

    uint64_t arms_seen = 0, used_tgt = 0, used_rack = 0;
    int have_tgt = 0, have_rack = 0;
    int edge = 0;
    int last_state = -1;
    uint64_t trips_logged = 0;
    int exit_code = 0;
    for (;;) {
        const epsil_ActuatorFeedback *fb = epsil_svc_wait_trigger(&s, &in_fb, side);
        if (!fb)
            break;
        int64_t t0 = epsil_now_ns();
        uint64_t k = fb->seq;
        epsil_input *comp[2] = { &in_tgt, &in_rack };
        epsil_inputs_wait(comp, 2, k, epsil_svc_companion_deadline(&s, fb->t_source_ns, COMPANION_FRACTION));
        epsil_actctl_inputs in = {
            .target = companion(&in_tgt, k, s.lockstep, &used_tgt, &have_tgt),
            .rack = companion(&in_rack, k, s.lockstep, &used_rack, &have_rack),
            .fb = fb,
            .arm = s.armed,
        };
        /* a new arm is presented as an edge: arm low for a cycle, then rising on the first cycle
         * whose inputs are all fresh (an edge on a stale cycle would be refused and lost) */
        if (s.lockstep) {
            /* as tools/lockstep.c: armed from cycle 0 on (rig-sim starts cycle 0 after the arm) */
            if (!s.armed)
                epsil_svc_wait_armed(&s, EPSIL_LOCKSTEP_WAIT_NS);
            in.arm = s.armed;
            arms_seen = s.arm_count;
        } else if (s.arm_count != arms_seen) {
            arms_seen = s.arm_count;
            edge = 1;
        }
        if (s.lockstep) {
            /* no edge cycle */
        } else if (edge == 1) {
            in.arm = 0;
            edge = 2;
        } else if (edge == 2) {
            if (in.arm && !(in.target && in.rack))
                in.arm = 0;
            else
                edge = 0;
        }
        epsil_ActuatorCommand cmd;
        memset(&cmd, 0, sizeof cmd);
        rc = epsil_actctl_step(ctl, &in, &cmd);
        if (rc < 0) {
            epsil_errorf(TAG, "side %s: controller step %llu failed: %d", side ? "right" : "left",
                         (unsigned long long)k, rc);
            exit_code = 1;
            break;
        }
        cmd.side = (uint8_t)side;
        cmd.seq = k;
        cmd.t_source_ns = fb->t_source_ns;
        epsil_write(w_cmd, &cmd);
        s.counters.cycles++;
        int st = epsil_actctl_state(ctl);
        s.counters.state = (uint8_t)st;
        if (st != last_state) {
            epsil_info(TAG, "side %s: state %d -> %d (cycle %llu)", side ? "right" : "left", last_state, st,
                       (unsigned long long)k);
            last_state = st;
            const epsil_actctl_trip *trip = epsil_actctl_last_trip(ctl);
            if (trip && trip->count != trips_logged) {
                char why[320];
                epsil_actctl_trip_format(trip, why, sizeof why);
                if (trip->fault == EPSIL_FSM_FAULT_DISARM)
                    epsil_info(TAG, "side %s: %s, ramping to zero", side ? "right" : "left", why);
                else
                    epsil_warn(TAG, "side %s: tripped to 0, ramping to zero: %s", side ? "right" : "left", why);
                trips_logged = trip->count;
            }
        }
        if (epsil_now_ns() - t0 > s.period_ns)
            s.counters.overruns++;
    }
    epsil_svc_fini(&s);
    epsil_actctl_free(ctl);
    return exit_code;
}
