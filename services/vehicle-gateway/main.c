/* epsil-vehicle-gateway: RackState[k] -> TieRodTarget[k], VehicleState[k], DriverCommand[k+1].
 * The run is an epsil_gateway_session (vehicle-gateway.h): answers before the arm, the swap to
 * the manoeuvre the arm names (built here when the RunControl arm comes in, before any cycle
 * sees it: no cycle reads a file), and under --lockstep the pre-roll, paced by the controllers'
 * states of cycle k-1 (ActuatorCommand[k-1]). */
#include <string.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/service.h"
#include "epsil_rig.h"
#include "vehicle-gateway/vehicle-gateway.h"

#define TAG "vehicle-gateway"

typedef struct gw_svc {
    epsil_gateway_session *gws;
    epsil_input *in_acmd;         /* --lockstep: the controllers' states for the pre-roll */
    dds_entity_t w_tgt, w_veh, w_drv;
} gw_svc;

/* A RunControl arm: build the manoeuvre it names now, on the service's thread (dds/service.h). */
static void gw_run_control(epsil_svc *s, void *arg, const epsil_RunControl *rc)
{
    (void)s;
    gw_svc *g = arg;
    if (rc->command != EPSIL_RC_ARM)
        return;
    epsil_error err = { 0 };
    if (epsil_gateway_session_load(g->gws, rc->manoeuvre, rc->duration_s, &err) < 0)
        epsil_errorf(TAG, "manoeuvre '%s' from run control: %s; keeping %s", rc->manoeuvre, err.msg,
                     epsil_gateway_session_manoeuvre(g->gws));
}

static void log_events(const gw_svc *g, unsigned ev, uint64_t k)
{
    const char *man = epsil_gateway_session_manoeuvre(g->gws);
    if (ev & EPSIL_GWS_HOLD) {
        double h[2];
        epsil_gateway_session_hold(g->gws, h);
        epsil_info(TAG, "lockstep: pre-roll from cycle %llu holds %.1f / %.1f N", (unsigned long long)k, h[0], h[1]);
    }
    if ((ev & EPSIL_GWS_STARTED) && !g->in_acmd)
        epsil_info(TAG, "manoeuvre %s started", man);
    else if (ev & EPSIL_GWS_STARTED)
        epsil_info(TAG, "manoeuvre %s started (lockstep, cycle %llu)", man, (unsigned long long)k);
}

static int gw_cycle(epsil_svc *s, void *ctx, const void *trigger)
{
    gw_svc *g = ctx;
    const epsil_RackState *rack = trigger;
    uint64_t k = rack->seq;
    epsil_gateway_session_in in = { .rack = rack, .armed = s->armed, .manoeuvre = s->rc.manoeuvre,
                                    .duration_s = s->rc.duration_s, .fsm_state = { -1, -1 } };
    if (g->in_acmd && epsil_gateway_session_wants_states(g->gws))
        epsil_svc_controller_states(s, g->in_acmd, k, in.fsm_state);
    else if (g->in_acmd)
        epsil_input_poll(g->in_acmd, epsil_now_ns()); /* keep the row's counts live */
    epsil_TieRodTarget tgt;
    epsil_VehicleState veh;
    epsil_DriverCommand drv;
    unsigned ev = 0;
    int rc = epsil_gateway_session_step(g->gws, &in, &tgt, &veh, &drv, &ev);
    if (rc < 0) {
        epsil_errorf(TAG, "gateway step %llu failed: %d", (unsigned long long)k, rc);
        return rc;
    }
    log_events(g, ev, k);
    /* what the step used (epsil_rig.idl, INPUTS_*): the rack state, the arm; in the lockstep
     * pre-roll the controllers' states of k-1 (inputs 1, 2: their seq) */
    epsil_svc_used_begin(s, &tgt.inputs_used_mask, &tgt.arm_count, tgt.input_seq);
    epsil_svc_used_input(&tgt.inputs_used_mask, tgt.input_seq, 0, EPSIL_T_RACK_STATE, rack);
    for (int i = 0; i < 2; i++)
        if (in.fsm_state[i] >= 0) {
            tgt.inputs_used_mask |= 1u << (1 + i);
            tgt.input_seq[1 + i] = k - 1;
        }
    /* the shaper, when in this process, runs inside the first write and sends TieRodCommand on;
     * the gateway's own sends go after it: TieRodTarget (the path to a shaper elsewhere), then
     * DriverCommand, VehicleState */
    epsil_write_later(g->w_tgt, &tgt, sizeof tgt);
    epsil_write_later(g->w_drv, &drv, sizeof drv);
    epsil_write_later(g->w_veh, &veh, sizeof veh);
    epsil_flush(g->w_tgt);
    epsil_flush(g->w_drv);
    epsil_flush(g->w_veh);
    s->counters.state = epsil_gateway_session_running(g->gws) ? EPSIL_SVC_STATE_RUNNING : EPSIL_SVC_STATE_WAITING;
    return 0;
}

int EPSIL_SVC_MAIN(int argc, char **argv) /* dds/service.h */
{
    epsil_svc_args args;
    int prc = epsil_svc_parse(argc, argv, TAG, EPSIL_SVC_OPT_MANOEUVRE, &args);
    if (prc)
        return prc == 1 ? 0 : 2;

    epsil_error err = { 0 };
    epsil_svc s;
    epsil_gateway_session *gws = NULL;
    epsil_input in_rack, in_acmd;
    dds_entity_t w_tgt = 0, w_veh = 0, w_drv = 0;
    int rc = epsil_svc_init(&s, TAG, 0, &args, &err);
    if (rc == 0)
        rc = epsil_gateway_session_new(&s.params, args.manoeuvre, args.duration_s, s.lockstep, &gws, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_rack, EPSIL_T_RACK_STATE, -1, &err);
    if (rc == 0 && (w_tgt = epsil_svc_writer(&s, EPSIL_T_TIEROD_TARGET, &err)) < 0)
        rc = w_tgt;
    if (rc == 0 && (w_veh = epsil_svc_writer(&s, EPSIL_T_VEHICLE_STATE, &err)) < 0)
        rc = w_veh;
    if (rc == 0 && (w_drv = epsil_svc_writer(&s, EPSIL_T_DRIVER_COMMAND, &err)) < 0)
        rc = w_drv;
    if (rc < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_gateway_session_free(gws);
        epsil_svc_fini(&s);
        return 1;
    }
    gw_svc g = { .gws = gws, .w_tgt = w_tgt, .w_veh = w_veh, .w_drv = w_drv };
    s.on_run_control = gw_run_control;
    s.on_run_control_arg = &g;
    epsil_DriverCommand drv0;
    epsil_gateway_session_first_command(gws, &drv0);
    drv0.t_source_ns = epsil_now_ns();
    epsil_write(w_drv, &drv0, sizeof drv0);
    epsil_svc_ready(&s);
    epsil_info(TAG, "manoeuvre %s (%.1f s), waiting for arm", args.manoeuvre,
               epsil_gateway_duration(epsil_gateway_session_gateway(gws)));

    if (s.lockstep && epsil_svc_input(&s, &in_acmd, EPSIL_T_ACTUATOR_COMMAND, -1, &err) < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_svc_fini(&s);
        epsil_gateway_session_free(gws);
        return 1;
    }
    g.in_acmd = s.lockstep ? &in_acmd : NULL;
    epsil_cycle_spec spec = { .trigger = &in_rack, .key = 0, .n_comps = 0, .fn = gw_cycle, .ctx = &g, .wait_arm = 1 };
    int exit_code = epsil_svc_run(&s, &spec) < 0 ? 1 : 0;
    s.counters.state = EPSIL_SVC_STATE_STOPPING;
    epsil_svc_fini(&s);
    epsil_gateway_session_free(gws);
    return exit_code;
}
