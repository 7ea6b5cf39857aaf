/* epsil-vehicle-gateway: RackState[k] -> TieRodTarget[k], VehicleState[k], DriverCommand[k+1].
 * The manoeuvre starts at the first RunControl arm (its manoeuvre name, if given, replaces
 * --manoeuvre); before that the gateway answers every cycle with zero forces and the
 * manoeuvre's first steering-robot command, so the chain is live while the controllers arm.
 * --lockstep: the pre-roll of tools/lockstep.c instead: from cycle 0 (rig-sim starts it after the
 * arm) the targets hold the vehicle's initial forces (a throwaway gateway stepped once on
 * RackState[0]) with the manoeuvre at its start, until both controllers report state 10
 * (ActuatorCommand[k-1]) plus 0.5 s; the manoeuvre's first step is on that cycle. */
#include <stdio.h>
#include <string.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/service.h"
#include "epsil_rig.h"
#include "vehicle-gateway/vehicle-gateway.h"

#define TAG "vehicle-gateway"

typedef struct gw_svc {
    epsil_gateway *gw;
    char manoeuvre[64];
    double duration_s;
    epsil_input *in_acmd;         /* --lockstep: the controllers' states for the pre-roll */
    dds_entity_t w_tgt, w_veh, w_drv;
    epsil_DriverCommand drv0;     /* the manoeuvre's first command, answered until it runs */
    int running, switched, have_hold;
    double hold_N[2];
    epsil_preroll pr;
    epsil_error err;
} gw_svc;

static int gw_cycle(epsil_svc *s, void *ctx, const void *trigger)
{
    gw_svc *g = ctx;
    const epsil_RackState *rack = trigger;
    if (s->lockstep && !s->armed)
        epsil_svc_wait_armed(s, EPSIL_LOCKSTEP_WAIT_NS);
    if (!g->switched && s->armed) {
        g->switched = 1;
        if (s->rc.manoeuvre[0] && strcmp(s->rc.manoeuvre, g->manoeuvre) != 0) {
            epsil_gateway *g2 = NULL;
            double dur = s->rc.duration_s > 0 ? s->rc.duration_s : g->duration_s;
            if (epsil_gateway_new(&s->params, s->rc.manoeuvre, dur, &g2, &g->err) < 0) {
                epsil_errorf(TAG, "manoeuvre '%s' from run control: %s; keeping %s", s->rc.manoeuvre, g->err.msg,
                             g->manoeuvre);
                g->err.code = 0;
            } else {
                epsil_gateway_free(g->gw);
                g->gw = g2;
                snprintf(g->manoeuvre, sizeof g->manoeuvre, "%s", s->rc.manoeuvre);
                epsil_gateway_first_command(g->gw, &g->drv0);
                g->duration_s = dur;
            }
        }
        if (!s->lockstep) {
            g->running = 1;
            epsil_info(TAG, "manoeuvre %s started", g->manoeuvre);
        }
    }
    if (s->lockstep && !g->have_hold) {
        /* tools/lockstep.c: a throwaway gateway stepped once from the first rack state */
        epsil_gateway_preroll_hold(&s->params, g->manoeuvre, g->duration_s, rack, g->hold_N, &g->err);
        g->have_hold = 1;
        epsil_info(TAG, "lockstep: pre-roll from cycle %llu holds %.1f / %.1f N", (unsigned long long)rack->seq,
                   g->hold_N[0], g->hold_N[1]);
    }
    if (s->lockstep && g->running)
        epsil_input_poll(g->in_acmd, epsil_now_ns()); /* keep the row's counts live */
    if (s->lockstep && !g->running) {
        int st[2] = { -1, -1 };
        if (rack->seq > 0) {
            epsil_input *comp[1] = { g->in_acmd };
            epsil_inputs_wait(comp, 1, rack->seq - 1, epsil_now_ns() + EPSIL_LOCKSTEP_WAIT_NS);
            for (int i = 0; i < 2; i++) {
                const epsil_ActuatorCommand *c = epsil_input_get(g->in_acmd, i, rack->seq - 1);
                st[i] = c ? c->fsm_state : -1;
            }
        }
        if (epsil_preroll_step(&g->pr, rack->seq, st[0], st[1])) {
            g->running = 1;
            epsil_info(TAG, "manoeuvre %s started (lockstep, cycle %llu)", g->manoeuvre, (unsigned long long)rack->seq);
        }
    }
    uint64_t k = rack->seq;
    epsil_TieRodTarget tgt;
    epsil_VehicleState veh;
    epsil_DriverCommand drv;
    memset(&tgt, 0, sizeof tgt);
    memset(&veh, 0, sizeof veh);
    if (g->running) {
        memset(&drv, 0, sizeof drv);
        int rc = epsil_gateway_step(g->gw, rack, &tgt, &veh, &drv);
        if (rc < 0) {
            epsil_errorf(TAG, "gateway step %llu failed: %d", (unsigned long long)k, rc);
            return rc;
        }
    } else if (s->lockstep) {
        drv = g->drv0; /* the pre-roll: initial forces, nothing else (tools/lockstep.c's hold) */
        tgt.force_left_N = g->hold_N[0];
        tgt.force_right_N = g->hold_N[1];
    } else {
        drv = g->drv0;
        tgt.vehicle_speed_mps = g->drv0.vehicle_speed_mps;
        tgt.sw_angle_rad = g->drv0.sw_angle_rad;
        veh.speed_mps = g->drv0.vehicle_speed_mps;
    }
    tgt.seq = veh.seq = k;
    drv.seq = k + 1;
    tgt.t_source_ns = veh.t_source_ns = drv.t_source_ns = rack->t_source_ns;
    /* the shaper, when in this process, runs inside the first write and sends TieRodCommand on;
     * the gateway's own sends go after it: TieRodTarget (the path to a shaper elsewhere), then
     * DriverCommand, VehicleState */
    epsil_write_later(g->w_tgt, &tgt, sizeof tgt);
    epsil_write_later(g->w_drv, &drv, sizeof drv);
    epsil_write_later(g->w_veh, &veh, sizeof veh);
    epsil_flush(g->w_tgt);
    epsil_flush(g->w_drv);
    epsil_flush(g->w_veh);
    s->counters.state = g->running ? EPSIL_SVC_STATE_RUNNING : EPSIL_SVC_STATE_WAITING;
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
    epsil_gateway *gw = NULL;
    epsil_input in_rack;
    dds_entity_t w_tgt = 0, w_veh = 0, w_drv = 0;
    char manoeuvre[64];
    snprintf(manoeuvre, sizeof manoeuvre, "%s", args.manoeuvre);
    int rc = epsil_svc_init(&s, TAG, 0, &args, &err);
    if (rc == 0)
        rc = epsil_gateway_new(&s.params, manoeuvre, args.duration_s, &gw, &err);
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
        epsil_gateway_free(gw);
        epsil_svc_fini(&s);
        return 1;
    }
    gw_svc g = { .gw = gw, .duration_s = args.duration_s, .w_tgt = w_tgt, .w_veh = w_veh, .w_drv = w_drv };
    snprintf(g.manoeuvre, sizeof g.manoeuvre, "%s", manoeuvre);
    epsil_gateway_first_command(gw, &g.drv0);
    g.drv0.t_source_ns = epsil_now_ns();
    epsil_write(w_drv, &g.drv0, sizeof g.drv0);
    epsil_svc_ready(&s);
    epsil_info(TAG, "manoeuvre %s (%.1f s), waiting for arm", manoeuvre, epsil_gateway_duration(gw));

    epsil_input in_acmd;
    if (s.lockstep && epsil_svc_input(&s, &in_acmd, EPSIL_T_ACTUATOR_COMMAND, -1, &err) < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_svc_fini(&s);
        epsil_gateway_free(gw);
        return 1;
    }
    g.in_acmd = s.lockstep ? &in_acmd : NULL;
    epsil_preroll_init(&g.pr, s.params.sim.dt_s);
    epsil_cycle_spec spec = { .trigger = &in_rack, .key = 0, .n_comps = 0, .fn = gw_cycle, .ctx = &g };
    int exit_code = epsil_svc_run(&s, &spec) < 0 ? 1 : 0;
    s.counters.state = EPSIL_SVC_STATE_STOPPING;
    epsil_svc_fini(&s);
    epsil_gateway_free(g.gw);
    return exit_code;
}
