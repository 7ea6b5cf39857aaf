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

int main(int argc, char **argv)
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
    epsil_DriverCommand drv0;
    memset(&drv0, 0, sizeof drv0);
    epsil_gateway_first_command(gw, &drv0);
    drv0.t_source_ns = epsil_now_ns();
    epsil_write(w_drv, &drv0);
    epsil_svc_ready(&s);
    epsil_info(TAG, "manoeuvre %s (%.1f s), waiting for arm", manoeuvre, epsil_gateway_duration(gw));

    int running = 0, switched = 0;
    int exit_code = 0;
    epsil_input in_acmd;
    if (s.lockstep && epsil_svc_input(&s, &in_acmd, EPSIL_T_ACTUATOR_COMMAND, -1, &err) < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_svc_fini(&s);
        epsil_gateway_free(gw);
        return 1;
    }
    epsil_preroll pr;
    epsil_preroll_init(&pr, s.params.sim.dt_s);
    int have_hold = 0;
    double hold_N[2] = { 0.0, 0.0 };
    for (;;) {
        const epsil_RackState *rack = epsil_svc_wait_trigger(&s, &in_rack, 0);
        if (!rack)
            break;
        if (s.lockstep && !s.armed)
            epsil_svc_wait_armed(&s, EPSIL_LOCKSTEP_WAIT_NS);
        if (!switched && s.armed) {
            switched = 1;
            if (s.rc.manoeuvre[0] && strcmp(s.rc.manoeuvre, manoeuvre) != 0) {
                epsil_gateway *g2 = NULL;
                double dur = s.rc.duration_s > 0 ? s.rc.duration_s : args.duration_s;
                if (epsil_gateway_new(&s.params, s.rc.manoeuvre, dur, &g2, &err) < 0) {
                    epsil_errorf(TAG, "manoeuvre '%s' from run control: %s; keeping %s", s.rc.manoeuvre, err.msg,
                                 manoeuvre);
                    err.code = 0;
                } else {
                    epsil_gateway_free(gw);
                    gw = g2;
                    snprintf(manoeuvre, sizeof manoeuvre, "%s", s.rc.manoeuvre);
                    epsil_gateway_first_command(gw, &drv0);
                    args.duration_s = dur;
                }
            }
            if (!s.lockstep) {
                running = 1;
                epsil_info(TAG, "manoeuvre %s started", manoeuvre);
            }
        }
        if (s.lockstep && !have_hold) {
            /* tools/lockstep.c: a throwaway gateway stepped once from the first rack state */
            epsil_gateway_preroll_hold(&s.params, manoeuvre, args.duration_s, rack, hold_N, &err);
            have_hold = 1;
            epsil_info(TAG, "lockstep: pre-roll from cycle %llu holds %.1f / %.1f N", (unsigned long long)rack->seq,
                       hold_N[0], hold_N[1]);
        }
        if (s.lockstep && running)
            epsil_input_poll(&in_acmd, epsil_now_ns()); /* keep the row's counts live */
        if (s.lockstep && !running) {
            int st[2] = { -1, -1 };
            if (rack->seq > 0) {
                epsil_input *comp[1] = { &in_acmd };
                epsil_inputs_wait(comp, 1, rack->seq - 1, epsil_now_ns() + EPSIL_LOCKSTEP_WAIT_NS);
                for (int i = 0; i < 2; i++) {
                    const epsil_ActuatorCommand *c = epsil_input_get(&in_acmd, i, rack->seq - 1);
                    st[i] = c ? c->fsm_state : -1;
                }
            }
            if (epsil_preroll_step(&pr, rack->seq, st[0], st[1])) {
                running = 1;
                epsil_info(TAG, "manoeuvre %s started (lockstep, cycle %llu)", manoeuvre, (unsigned long long)rack->seq);
            }
        }
        int64_t t0 = epsil_now_ns();
        uint64_t k = rack->seq;
        epsil_TieRodTarget tgt;
        epsil_VehicleState veh;
        epsil_DriverCommand drv;
        memset(&tgt, 0, sizeof tgt);
        memset(&veh, 0, sizeof veh);
        if (running) {
            memset(&drv, 0, sizeof drv);
            rc = epsil_gateway_step(gw, rack, &tgt, &veh, &drv);
            if (rc < 0) {
                epsil_errorf(TAG, "gateway step %llu failed: %d", (unsigned long long)k, rc);
                exit_code = 1;
                break;
            }
        } else if (s.lockstep) {
            drv = drv0; /* the pre-roll: initial forces, nothing else (tools/lockstep.c's hold) */
            tgt.force_left_N = hold_N[0];
            tgt.force_right_N = hold_N[1];
        } else {
            drv = drv0;
            tgt.vehicle_speed_mps = drv0.vehicle_speed_mps;
            tgt.sw_angle_rad = drv0.sw_angle_rad;
            veh.speed_mps = drv0.vehicle_speed_mps;
        }
        tgt.seq = veh.seq = k;
        drv.seq = k + 1;
        tgt.t_source_ns = veh.t_source_ns = drv.t_source_ns = rack->t_source_ns;
        epsil_write(w_tgt, &tgt);
        epsil_write(w_drv, &drv);
        epsil_write(w_veh, &veh);
        s.counters.cycles++;
        s.counters.state = running ? EPSIL_SVC_STATE_RUNNING : EPSIL_SVC_STATE_WAITING;
        if (epsil_now_ns() - t0 > s.period_ns)
            s.counters.overruns++;
    }
    s.counters.state = EPSIL_SVC_STATE_STOPPING;
    epsil_svc_fini(&s);
    epsil_gateway_free(gw);
    return exit_code;
}
