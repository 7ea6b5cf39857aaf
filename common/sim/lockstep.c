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
    epsil_gateway_session_free(c->gws); /* (gw is the session's) */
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
        (rc = epsil_gateway_session_new(p, manoeuvre, duration_s, 1, &c->gws, err)) < 0 ||
        (rc = epsil_shaper_new(p, &c->shaper, err)) < 0 || (rc = epsil_actctl_new(p, 0, &c->ctl[0], err)) < 0 ||
        (rc = epsil_actctl_new(p, 1, &c->ctl[1], err)) < 0) {
        epsil_chain_free(c);
        return rc;
    }
    c->gw = epsil_gateway_session_gateway(c->gws);
    return 0;
}

static double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The samples of one cycle k as the services pass them on. */
typedef struct cycle_io {
    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_RackState rack;
    epsil_TieRodTarget target;
    epsil_TieRodCommand trc;
    epsil_VehicleState veh;
    epsil_DriverCommand drv;      /* DriverCommand[k] (the gateway's of cycle k-1) */
    epsil_DriverCommand drv_next; /* DriverCommand[k+1], rig-sim's for k -> k+1 */
    epsil_ActuatorCommand cmd[2];
} cycle_io;

typedef struct chain_run {
    epsil_chain c;
    epsil_rigsim_intake intake;
    epsil_actctl_arm arm[2];
    cycle_io io;
} chain_run;

/* Cycle k from RigSensors[k] + ActuatorFeedback[k] up to the controllers' commands, as the
 * services run it under --lockstep: rack-fusion; the gateway's session (the pre-roll from
 * cycle 0, paced by the controllers' states after step k-1, then the manoeuvre); the shaper
 * (passes the pre-roll through); the controllers, armed from cycle 0. *ev: the session's
 * EPSIL_GWS_* events. */
static int chain_front(chain_run *r, uint64_t k, unsigned *ev, epsil_error *err)
{
    epsil_chain *c = &r->c;
    cycle_io *io = &r->io;
    epsil_fusion_step(c->fusion, &io->sens, &io->fb[0], &io->fb[1], &io->rack);
    epsil_gateway_session_in in = { .rack = &io->rack, .armed = 1, .fsm_state = { -1, -1 } };
    for (int s = 0; k > 0 && s < 2; s++)
        in.fsm_state[s] = io->cmd[s].fsm_state;
    int rc = epsil_gateway_session_step(c->gws, &in, &io->target, &io->veh, &io->drv_next, ev);
    if (*ev & EPSIL_GWS_HOLD_FAILED)
        return epsil_fail(err, -EINVAL, "sim: the pre-roll's hold from a non-finite rack position at cycle %llu",
                          (unsigned long long)k);
    const int running = epsil_gateway_session_running(c->gws);
    if (rc < 0)
        return epsil_fail(err, rc, "sim: vehicle-gateway step failed at cycle %llu",
                          (unsigned long long)(k - epsil_gateway_session_preroll(c->gws)->start_cycle));
    if ((*ev & EPSIL_GWS_STARTED) && (epsil_actctl_state(c->ctl[0]) != 10 || epsil_actctl_state(c->ctl[1]) != 10))
        return epsil_fail(err, -ETIMEDOUT, "sim: the actuator controllers did not reach state 10 "
                          "within 5 s of arming (left %d, right %d)",
                          epsil_actctl_state(c->ctl[0]), epsil_actctl_state(c->ctl[1]));
    if (running) {
        if ((rc = epsil_shaper_step(c->shaper, &io->target, &io->rack, &io->trc)) < 0)
            return epsil_fail(err, rc, "sim: shaper step failed at cycle %llu",
                              (unsigned long long)(k - epsil_gateway_session_preroll(c->gws)->start_cycle));
    } else {
        epsil_shaper_preroll(&io->target, &io->trc);
    }
    for (int s = 0; s < 2; s++) {
        epsil_actctl_inputs ain = { .target = &io->trc, .rack = &io->rack, .fb = &io->fb[s] };
        ain.arm = epsil_actctl_arm_step(&r->arm[s], 1, 1, &ain);
        epsil_actctl_step(c->ctl[s], &ain, &io->cmd[s]);
    }
    return 0;
}

/* rig-sim's tick k -> k+1 with this cycle's commands (its intake: under --lockstep the cycle's
 * own). */
static int chain_plant(chain_run *r, uint64_t k, epsil_error *err)
{
    cycle_io *io = &r->io;
    io->drv = io->drv_next;
    epsil_rigsim_arrivals a = { .cmd_k = { &io->cmd[0], &io->cmd[1] }, .cmd_newest = { &io->cmd[0], &io->cmd[1] },
                                .drv_next = &io->drv, .drv_newest = &io->drv };
    epsil_rigsim_choice ch;
    epsil_rigsim_intake_pick(&r->intake, k, &a, &ch);
    return epsil_rigsim_step(r->c.rig, ch.cmd[0], ch.cmd[1], ch.drv, &io->sens, io->fb, err);
}

static void fill_row(chain_run *r, uint64_t i, double dt, double row[NCOLS])
{
    const cycle_io *io = &r->io;
    epsil_rigsim_truth truth;
    epsil_rigsim_truth_get(r->c.rig, &truth);
    row[COL_t_s] = (double)i * dt;
    row[COL_sw_angle_rad] = io->sens.sw_angle_rad;
    row[COL_sw_torque_Nm] = io->sens.sw_torque_Nm;
    row[COL_rack_pos_m] = io->sens.rack_pos_laser_m;
    row[COL_tierod_force_left_N] = io->fb[0].loadcell_force_N;
    row[COL_tierod_force_right_N] = io->fb[1].loadcell_force_N;
    row[COL_vehicle_speed_mps] = io->target.vehicle_speed_mps;
    row[COL_tierod_perp_left_N] = io->fb[0].tierod_perp_N;
    row[COL_tierod_perp_right_N] = io->fb[1].tierod_perp_N;
    row[COL_force_target_left_N] = io->trc.force_left_N;
    row[COL_force_target_right_N] = io->trc.force_right_N;
    row[COL_current_left_A] = io->fb[0].current_A;
    row[COL_current_right_A] = io->fb[1].current_A;
    row[COL_act_pos_left_m] = io->fb[0].rod_pos_m;
    row[COL_act_pos_right_m] = io->fb[1].rod_pos_m;
    row[COL_lat_acc_mps2] = io->target.lat_acc_mps2;
    row[COL_vehicle_force_left_N] = io->target.force_left_N;
    row[COL_vehicle_force_right_N] = io->target.force_right_N;
    row[COL_current_cmd_left_A] = io->cmd[0].current_cmd_A;
    row[COL_current_cmd_right_A] = io->cmd[1].current_cmd_A;
    row[COL_force_ff_left_N] = io->cmd[0].force_ff_N;
    row[COL_force_ff_right_N] = io->cmd[1].force_ff_N;
    row[COL_fsm_left] = io->cmd[0].fsm_state;
    row[COL_fsm_right] = io->cmd[1].fsm_state;
    row[COL_rack_vel_mps] = io->rack.rack_vel_mps;
    row[COL_rack_acc_mps2] = io->rack.rack_acc_mps2;
    row[COL_driver_sw_angle_rad] = io->drv.sw_angle_rad;
    row[COL_model_sw_torque_Nm] = io->trc.model_sw_torque_Nm;
    row[COL_true_rack_pos_m] = truth.rack_pos_m;
    row[COL_true_sw_torque_Nm] = truth.sw_torque_Nm;
    row[COL_true_tierod_force_left_N] = truth.tierod_force_N[0];
    row[COL_true_tierod_force_right_N] = truth.tierod_force_N[1];
}

static int add_row(epsil_run_table *out, int base_col, const double row[NCOLS], epsil_error *err)
{
    size_t r = out->nrows;
    int rc = epsil_run_table_resize(out, r + 1, err);
    if (rc < 0)
        return rc;
    for (int j = 0; j < NCOLS; j++)
        out->cols[base_col + j][r] = row[j];
    return 0;
}

static void set_meta(epsil_run_table *out, const epsil_params *p, const char *manoeuvre, epsil_error *err)
{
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
    epsil_run_table_set_metaf(out, err, "dt_s", "%.9g", p->sim.dt_s);
    if (ini)
        epsil_run_table_set_meta(out, "params", ini, err);
    free(ini);
}

/* The pre-roll (the controllers arm on the vehicle's initial forces, the manoeuvre held at its
 * start: at most 5 s), then `total` recorded cycles of the manoeuvre. */
static int run_cycles(chain_run *r, double dt, uint64_t total, epsil_run_table *out, int base_col,
                      epsil_lockstep_result *res, epsil_lockstep_progress_fn progress, void *user, epsil_error *err)
{
    const uint64_t every = (uint64_t)llround(0.1 / dt);
    double row[NCOLS];
    double t0 = wall_now();
    uint64_t start = 0;
    int rc;
    for (uint64_t k = 0; !epsil_gateway_session_running(r->c.gws) || k - start < total; k++) {
        unsigned ev = 0;
        if ((rc = chain_front(r, k, &ev, err)) < 0)
            return rc;
        const int running = epsil_gateway_session_running(r->c.gws);
        if (ev & EPSIL_GWS_STARTED) {
            start = k;
            res->preroll_cycles = k;
            t0 = wall_now();
        }
        const uint64_t i = k - start;
        if (running && i >= total) /* (a run shorter than a cycle) */
            break;
        if (running) {
            fill_row(r, i, dt, row);
            if (out && (rc = add_row(out, base_col, row, err)) < 0)
                return rc;
        }
        if ((rc = chain_plant(r, k, err)) < 0) {
            if (running)
                epsil_error_prefix(err, "sim: rig-sim at cycle %llu: ", (unsigned long long)i);
            return rc;
        }
        if (!running)
            continue;
        res->cycles = i + 1;
        if (progress && (i + 1) % every == 0 && progress(user, i + 1, total, row, out))
            return epsil_fail(err, -ECANCELED, "sim: interrupted at cycle %llu", (unsigned long long)i);
    }
    res->wall_s = wall_now() - t0;
    return 0;
}

int epsil_lockstep_run(const epsil_params *p, const char *manoeuvre, double duration_s,
                       epsil_run_table *out, epsil_lockstep_result *res,
                       epsil_lockstep_progress_fn progress, void *user, epsil_error *err)
{
    chain_run *r = calloc(1, sizeof *r);
    int rc;
    memset(res, 0, sizeof *res);
    if (!r)
        return epsil_fail(err, -ENOMEM, "sim: out of memory");
    if ((rc = epsil_chain_new(p, manoeuvre, duration_s, &r->c, err)) < 0) {
        free(r);
        return rc;
    }
    const double dt = p->sim.dt_s;
    const uint64_t total = (uint64_t)llround(epsil_gateway_duration(r->c.gw) / dt);
    int base_col = 0;
    if (out) {
        base_col = (int)out->ncols;
        for (int i = 0; i < NCOLS; i++)
            if ((rc = epsil_run_table_add_column(out, col_names[i], err)) < 0)
                goto done;
    }
    epsil_rigsim_intake_init(&r->intake, 1);
    for (int s = 0; s < 2; s++)
        epsil_actctl_arm_init(&r->arm[s], 1);
    epsil_gateway_session_preroll(r->c.gws)->max_cycles = (uint64_t)llround(5.0 / dt);
    epsil_rigsim_sample(r->c.rig, &r->io.sens, r->io.fb);
    epsil_gateway_session_first_command(r->c.gws, &r->io.drv_next);
    if ((rc = run_cycles(r, dt, total, out, base_col, res, progress, user, err)) < 0)
        goto done;
    res->duration_s = (double)res->cycles * dt;
    res->realtime_factor = res->wall_s > 0 ? res->duration_s / res->wall_s : INFINITY;
    res->fsm_final[0] = epsil_actctl_state(r->c.ctl[0]);
    res->fsm_final[1] = epsil_actctl_state(r->c.ctl[1]);
    if (out)
        set_meta(out, p, manoeuvre, err);
    rc = 0;
done:
    epsil_chain_free(&r->c);
    free(r);
    return rc;
}
