#include "sim/lockstep.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "actuator-controller/actuator-controller.h"
#include "rack-fusion/rack-fusion.h"
#include "rig-sim/rig-sim.h"
#include "shaper/shaper.h"
#include "vehicle-gateway/vehicle-gateway.h"

/* recorded columns, in order (DESIGN.md run format first, then the chain's internals) */
#define COLUMNS(X) \
    X(t_s) X(sw_angle_rad) X(sw_torque_Nm) X(rack_pos_m) X(tierod_force_left_N) \
    X(tierod_force_right_N) X(vehicle_speed_mps) X(tierod_perp_left_N) X(tierod_perp_right_N) \
    X(force_target_left_N) X(force_target_right_N) X(current_left_A) X(current_right_A) \
    X(act_pos_left_m) X(act_pos_right_m) X(lat_acc_mps2) \
    X(vehicle_force_left_N) X(vehicle_force_right_N) X(current_cmd_left_A) X(current_cmd_right_A) \
    X(force_ff_left_N) X(force_ff_right_N) X(fsm_left) X(fsm_right) X(rack_vel_mps) \
    X(rack_acc_mps2) X(driver_sw_angle_rad) X(model_sw_torque_Nm) X(true_rack_pos_m) \
    X(true_sw_torque_Nm) X(true_tierod_force_left_N) X(true_tierod_force_right_N)

enum {
#define X(name) COL_##name,
    COLUMNS(X)
#undef X
    NCOLS
};

static const char *const col_names[NCOLS] = {
#define X(name) #name,
    COLUMNS(X)
#undef X
};

void epsil_chain_free(epsil_chain *c)
{
    for (int s = 0; s < 2; s++)
        if (c->ctl[s])
            epsil_actctl_free(c->ctl[s]);
    if (c->shaper)
        epsil_shaper_free(c->shaper);
    if (c->gw)
        epsil_gateway_free(c->gw);
    if (c->fusion)
        epsil_fusion_free(c->fusion);
    if (c->rig)
        epsil_rigsim_free(c->rig);
    memset(c, 0, sizeof *c);
}

int epsil_chain_new(const epsil_params *p, const char *manoeuvre, double duration_s, epsil_chain *c,
                    epsil_error *err)
{
    memset(c, 0, sizeof *c);
    int rc;
    if ((rc = epsil_rigsim_new(p, &c->rig, err)) < 0 || (rc = epsil_fusion_new(p, &c->fusion, err)) < 0 ||
        (rc = epsil_gateway_new(p, manoeuvre, duration_s, &c->gw, err)) < 0 ||
        (rc = epsil_shaper_new(p, &c->shaper, err)) < 0 || (rc = epsil_actctl_new(p, 0, &c->ctl[0], err)) < 0 ||
        (rc = epsil_actctl_new(p, 1, &c->ctl[1], err)) < 0) {
        epsil_chain_free(c);
        return rc;
    }
    return 0;
}

static double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int epsil_lockstep_run(const epsil_params *p, const char *manoeuvre, double duration_s,
                       epsil_run_table *out, epsil_lockstep_result *res,
                       epsil_lockstep_progress_fn progress, void *user, epsil_error *err)
{
    epsil_chain c;
    int rc;
    memset(res, 0, sizeof *res);
    if ((rc = epsil_chain_new(p, manoeuvre, duration_s, &c, err)) < 0)
        return rc;
    const double dt = p->sim.dt_s;
    const double dur = epsil_gateway_duration(c.gw);
    const uint64_t total = (uint64_t)llround(dur / dt);
    int base_col = 0;
    if (out) {
        base_col = (int)out->ncols;
        for (int i = 0; i < NCOLS; i++)
            if ((rc = epsil_run_table_add_column(out, col_names[i], err)) < 0)
                goto done;
    }

    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_RackState rack;
    epsil_TieRodTarget target;
    epsil_TieRodCommand trc;
    epsil_VehicleState veh;
    epsil_DriverCommand drv, drv_next;
    epsil_ActuatorCommand cmd[2];
    epsil_rigsim_truth truth;
    memset(&target, 0, sizeof target);
    memset(&veh, 0, sizeof veh);
    epsil_rigsim_sample(c.rig, &sens, fb);
    epsil_gateway_first_command(c.gw, &drv);

    /* The vehicle's forces at the start (a throwaway gateway stepped once from the initial
     * rack state): the pre-roll holds them so the run starts with the bench already tracking
     * them instead of with a step from zero. The rack state comes from a throwaway fusion too, so
     * the chain's fusion steps once per cycle from cycle 0, as the distributed services do
     * (epsil-vehicle-gateway --lockstep computes the same hold from RackState[0]). */
    epsil_TieRodCommand hold;
    memset(&hold, 0, sizeof hold);
    {
        epsil_fusion *peek_fu = NULL;
        if ((rc = epsil_fusion_new(p, &peek_fu, err)) < 0)
            goto done;
        epsil_fusion_step(peek_fu, &sens, &fb[0], &fb[1], &rack);
        epsil_fusion_free(peek_fu);
        double h[2];
        if ((rc = epsil_gateway_preroll_hold(p, manoeuvre, duration_s, &rack, h, err)) < 0)
            goto done;
        hold.force_left_N = h[0];
        hold.force_right_N = h[1];
    }

    /* pre-roll: arm both controllers, the manoeuvre held at its start, until both FSMs reach
     * 10 (active; at most 5 s), then settle on the initial forces for settle_s */
    const double settle_s = 0.5;
    const uint64_t max_preroll = (uint64_t)llround(5.0 / dt);
    uint64_t k = 0, active_at = 0;
    for (; k < max_preroll; k++) {
        const int active = epsil_actctl_state(c.ctl[0]) == 10 && epsil_actctl_state(c.ctl[1]) == 10;
        if (active && !active_at)
            active_at = k;
        if (active && (double)(k - active_at) * dt >= settle_s)
            break;
        epsil_fusion_step(c.fusion, &sens, &fb[0], &fb[1], &rack);
        trc = hold;
        trc.seq = rack.seq;
        trc.t_source_ns = rack.t_source_ns;
        for (int s = 0; s < 2; s++) {
            epsil_actctl_inputs in = { .target = &trc, .rack = &rack, .fb = &fb[s], .arm = 1 };
            epsil_actctl_step(c.ctl[s], &in, &cmd[s]);
        }
        drv.seq = sens.seq + 1;
        if ((rc = epsil_rigsim_step(c.rig, &cmd[0], &cmd[1], &drv, &sens, fb, err)) < 0)
            goto done;
    }
    res->preroll_cycles = k;
    if (epsil_actctl_state(c.ctl[0]) != 10 || epsil_actctl_state(c.ctl[1]) != 10) {
        rc = epsil_fail(err, -ETIMEDOUT, "sim: the actuator controllers did not reach state 10 "
                        "within 5 s of arming (left %d, right %d)",
                        epsil_actctl_state(c.ctl[0]), epsil_actctl_state(c.ctl[1]));
        goto done;
    }

    double row[NCOLS];
    const uint64_t every = (uint64_t)llround(0.1 / dt);
    const double t0 = wall_now();
    for (uint64_t i = 0; i < total; i++) {
        epsil_fusion_step(c.fusion, &sens, &fb[0], &fb[1], &rack);
        if ((rc = epsil_gateway_step(c.gw, &rack, &target, &veh, &drv_next)) < 0) {
            epsil_fail(err, rc, "sim: vehicle-gateway step failed at cycle %llu", (unsigned long long)i);
            goto done;
        }
        if ((rc = epsil_shaper_step(c.shaper, &target, &rack, &trc)) < 0) {
            epsil_fail(err, rc, "sim: shaper step failed at cycle %llu", (unsigned long long)i);
            goto done;
        }
        for (int s = 0; s < 2; s++) {
            epsil_actctl_inputs in = { .target = &trc, .rack = &rack, .fb = &fb[s], .arm = 1 };
            epsil_actctl_step(c.ctl[s], &in, &cmd[s]);
        }
        epsil_rigsim_truth_get(c.rig, &truth);
        row[COL_t_s] = (double)i * dt;
        row[COL_sw_angle_rad] = sens.sw_angle_rad;
        row[COL_sw_torque_Nm] = sens.sw_torque_Nm;
        row[COL_rack_pos_m] = sens.rack_pos_laser_m;
        row[COL_tierod_force_left_N] = fb[0].loadcell_force_N;
        row[COL_tierod_force_right_N] = fb[1].loadcell_force_N;
        row[COL_vehicle_speed_mps] = target.vehicle_speed_mps;
        row[COL_tierod_perp_left_N] = fb[0].tierod_perp_N;
        row[COL_tierod_perp_right_N] = fb[1].tierod_perp_N;
        row[COL_force_target_left_N] = trc.force_left_N;
        row[COL_force_target_right_N] = trc.force_right_N;
        row[COL_current_left_A] = fb[0].current_A;
        row[COL_current_right_A] = fb[1].current_A;
        row[COL_act_pos_left_m] = fb[0].rod_pos_m;
        row[COL_act_pos_right_m] = fb[1].rod_pos_m;
        row[COL_lat_acc_mps2] = target.lat_acc_mps2;
        row[COL_vehicle_force_left_N] = target.force_left_N;
        row[COL_vehicle_force_right_N] = target.force_right_N;
        row[COL_current_cmd_left_A] = cmd[0].current_cmd_A;
        row[COL_current_cmd_right_A] = cmd[1].current_cmd_A;
        row[COL_force_ff_left_N] = cmd[0].force_ff_N;
        row[COL_force_ff_right_N] = cmd[1].force_ff_N;
        row[COL_fsm_left] = cmd[0].fsm_state;
        row[COL_fsm_right] = cmd[1].fsm_state;
        row[COL_rack_vel_mps] = rack.rack_vel_mps;
        row[COL_rack_acc_mps2] = rack.rack_acc_mps2;
        row[COL_driver_sw_angle_rad] = drv.sw_angle_rad;
        row[COL_model_sw_torque_Nm] = trc.model_sw_torque_Nm;
        row[COL_true_rack_pos_m] = truth.rack_pos_m;
        row[COL_true_sw_torque_Nm] = truth.sw_torque_Nm;
        row[COL_true_tierod_force_left_N] = truth.tierod_force_N[0];
        row[COL_true_tierod_force_right_N] = truth.tierod_force_N[1];
        if (out) {
            size_t r = out->nrows;
            if ((rc = epsil_run_table_resize(out, r + 1, err)) < 0)
                goto done;
            for (int j = 0; j < NCOLS; j++)
                out->cols[base_col + j][r] = row[j];
        }
        drv = drv_next;
        if ((rc = epsil_rigsim_step(c.rig, &cmd[0], &cmd[1], &drv, &sens, fb, err)) < 0) {
            epsil_error_prefix(err, "sim: rig-sim at cycle %llu: ", (unsigned long long)i);
            goto done;
        }
        res->cycles = i + 1;
        if (progress && (i + 1) % every == 0 && progress(user, i + 1, total, row, out)) {
            rc = epsil_fail(err, -ECANCELED, "sim: interrupted at cycle %llu", (unsigned long long)i);
            goto done;
        }
    }
    res->wall_s = wall_now() - t0;
    res->duration_s = (double)res->cycles * dt;
    res->realtime_factor = res->wall_s > 0 ? res->duration_s / res->wall_s : INFINITY;
    res->fsm_final[0] = epsil_actctl_state(c.ctl[0]);
    res->fsm_final[1] = epsil_actctl_state(c.ctl[1]);
    if (out) {
        char *ini = NULL;
        size_t len = 0;
        FILE *m = open_memstream(&ini, &len);
        if (m) {
            epsil_params_write(p, m);
            fclose(m);
        }
        epsil_run_table_set_meta(out, "manoeuvre", manoeuvre, err);
        epsil_run_table_set_metaf(out, err, "seed", "%d", p->sim.seed);
        epsil_run_table_set_meta(out, "build_rev", EPSIL_BUILD_REV, err);
        epsil_run_table_set_meta(out, "source", "epsil sim (lockstep)", err);
        epsil_run_table_set_metaf(out, err, "dt_s", "%.9g", dt);
        if (ini)
            epsil_run_table_set_meta(out, "params", ini, err);
        free(ini);
    }
    rc = 0;
done:
    epsil_chain_free(&c);
    return rc;
}
