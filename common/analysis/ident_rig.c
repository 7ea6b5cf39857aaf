/* The identification rig: rig-sim's pure step driven period by period, logged as a run table;
 * and recorded runs read back for the same analysis. See ident_rig.h. */
#include "analysis/ident_rig.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static inline double sgn(double x) { return (x > 0.0) - (x < 0.0); }

enum { C_T, C_SWA, C_SWT, C_RACK, C_FL, C_FR, C_V, C_IL, C_IR, C_SL, C_SR, C_SEG, C_RAMP, NCOL };
static const char *const col_names[NCOL] = {
    "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m", "tierod_force_left_N", "tierod_force_right_N",
    "vehicle_speed_mps", "current_left_A", "current_right_A", "act_pos_left_m", "act_pos_right_m",
    "ident_segment", "ident_ramp"};

static void bar_fixture(epsil_params *q)
{
    /* the thesis' rigid bar instead of the steering system: a 2 kg bar between the tie-rod
     * ends (true mass, after the [truth] inertia scale), no friction, no assist, soft column */
    q->steering.rp_m_per_rad = 0.1;
    q->steering.I2_kgm2 = 2.0 * 0.01 / q->truth.eps_inertia_scale;
    q->steering.k1_Nm_per_rad = 1.0;
    q->steering.c0_Nms_per_rad = q->steering.c1_Nms_per_rad = q->steering.c2_Nms_per_rad = 0.0;
    q->steering.x_stop_m = 0.5;
    q->friction_rack.Fc_N = q->friction_rack.Fs_N = 0.0;
    q->friction_rack.sigma1_Ns_per_m = q->friction_rack.sigma2_Ns_per_m = 0.0;
    q->friction_rack.omega = 0.0;
    q->friction_column.Tc_Nm = 0.0;
    q->assist.Tmax_Nm = 0.0;
    q->assist.k_Nm_per_rad = 0.0;
    q->effects.ripple_amplitude_N = 0.0;
    q->effects.asymmetry_offset_N = 0.0;
    q->effects.backlash_width_rad = 0.0;
    q->rig.robot_bw_hz = 0.0;
}

void epsil_ident_rig_free(epsil_ident_rig *b)
{
    epsil_rigsim_free(b->rs);
    b->rs = NULL;
    epsil_run_table_free(b->log);
    b->log = NULL;
}

int epsil_ident_rig_new(epsil_ident_rig *b, const epsil_params *p, int bar, int drive, int use_cvode,
                        const char *proc, epsil_error *err)
{
    memset(b, 0, sizeof *b);
    b->plant = *p;
    if (bar)
        bar_fixture(&b->plant);
    snprintf(b->plant.sim.integrator, sizeof b->plant.sim.integrator, "%s", use_cvode ? "cvode" : "fixed");
    int rc = epsil_rig_geom_from_params(&b->geom, &p->rig, err);
    if (rc < 0)
        return rc;
    rc = epsil_rigsim_new(&b->plant, &b->rs, err);
    if (rc < 0)
        return rc;
    b->dt = p->sim.dt_s;
    b->k_nom = p->actuator.k_act_N_per_A;
    b->i_lim = fmin(p->actuator.i_max_A, p->controller.i_limit_A > 0 ? p->controller.i_limit_A : p->actuator.i_max_A);
    b->drive = drive;
    b->bar = bar;
    /* both actuators and the bar, nominal: what the driving side has to move */
    b->M_nom = 2.0 * p->controller.mass_eq_kg + 2.0;
    double wn = 2.0 * M_PI * 12.0;
    b->Kp = b->M_nom * wn * wn;
    b->Kd = 2.0 * 0.9 * wn * b->M_nom;
    b->Ki = b->Kp * 10.0;
    epsil_ff_friction_init(&b->ff, p->controller.ff_sigma1, p->controller.ff_sigma2, p->controller.ff_sigma3,
                           p->controller.ff_sigma4, p->controller.ff_sigma5);
    epsil_rigsim_sample(b->rs, &b->sens, b->fb);
    b->log = epsil_run_table_new();
    if (!b->log) {
        epsil_rigsim_free(b->rs);
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    }
    for (int c = 0; c < NCOL; c++)
        if ((rc = epsil_run_table_add_column(b->log, col_names[c], err)) < 0) {
            epsil_ident_rig_free(b);
            return rc;
        }
    epsil_run_table_set_meta(b->log, "ident_procedure", proc, NULL);
    epsil_run_table_set_metaf(b->log, NULL, "ident_drive_side", "%d", drive);
    epsil_run_table_set_metaf(b->log, NULL, "ident_measure_side", "%d", 1 - drive);
    epsil_run_table_set_meta(b->log, "ident_fixture", bar ? "bar" : "eps", NULL);
    epsil_run_table_set_meta(b->log, "source", "epsil ident on rig-sim", NULL);
    return 0;
}

/* one period with currents i[side]; the robot follows the bar (fixture) or b->drv */
int epsil_ident_rig_step(epsil_ident_rig *b, double i_drive, double i_other, epsil_error *err)
{
    double ic[2];
    ic[b->drive] = i_drive;
    ic[1 - b->drive] = i_other;
    epsil_ActuatorCommand c[2];
    memset(c, 0, sizeof c);
    for (int s = 0; s < 2; s++) {
        c[s].side = (uint8_t)s;
        c[s].seq = b->seq;
        c[s].current_cmd_A = fmax(-b->i_lim, fmin(b->i_lim, ic[s]));
        c[s].fsm_state = 10;
    }
    if (b->bar) {
        /* the robot turns the (soft) column with the bar so it never loads it */
        double s0 = b->fb[b->drive].rod_pos_m, v0 = b->fb[b->drive].rod_vel_mps;
        double eta = epsil_rig_eta_of_rod(&b->geom, s0);
        b->drv.sw_angle_rad = -epsil_rig_rod_to_tierod(&b->geom, s0) / b->plant.steering.rp_m_per_rad;
        b->drv.sw_rate_rad_per_s = -v0 / eta / b->plant.steering.rp_m_per_rad;
        b->drv.sw_acc_rad_per_s2 = 0.0;
    }
    b->drv.seq = b->seq + 1;
    int rc = epsil_rigsim_step(b->rs, &c[0], &c[1], &b->drv, &b->sens, b->fb, err);
    if (rc < 0)
        return rc;
    b->seq++;
    b->last_i = c[b->drive].current_cmd_A;
    double row[NCOL] = {
        [C_T] = (double)b->seq * b->dt,
        [C_SWA] = b->sens.sw_angle_rad,
        [C_SWT] = b->sens.sw_torque_Nm,
        [C_RACK] = b->sens.rack_pos_laser_m,
        [C_FL] = b->fb[0].loadcell_force_N,
        [C_FR] = b->fb[1].loadcell_force_N,
        [C_V] = b->drv.vehicle_speed_mps,
        [C_IL] = b->fb[0].current_A,
        [C_IR] = b->fb[1].current_A,
        [C_SL] = b->fb[0].rod_pos_m,
        [C_SR] = b->fb[1].rod_pos_m,
        [C_SEG] = b->seg,
        [C_RAMP] = b->ramp,
    };
    return epsil_run_table_append_row(b->log, row, err);
}

/* position control of the driving rod on its encoder: feed-forward + PID */
int epsil_ident_rig_pos(epsil_ident_rig *b, double s_ref, double v_ref, double a_ref, epsil_error *err)
{
    const epsil_ActuatorFeedback *f = &b->fb[b->drive];
    double e = s_ref - f->rod_pos_m;
    b->integ += e * b->dt;
    double F = b->M_nom * a_ref + 2.0 * epsil_ff_friction_steady(&b->ff, v_ref) + b->Kp * e
               + b->Kd * (v_ref - f->rod_vel_mps) + b->Ki * b->integ;
    return epsil_ident_rig_step(b, F / b->k_nom, 0.0, err);
}

/* trapezoidal move (triangle when short) from the present reference to s_to */
int epsil_ident_rig_move(epsil_ident_rig *b, double *s_ref, double s_to, double v_max, double acc, double seg,
                         epsil_error *err)
{
    double D = fabs(s_to - *s_ref), dir = sgn(s_to - *s_ref), s0 = *s_ref;
    if (D == 0.0)
        return 0;
    double vp = v_max, ta = vp / acc;
    if (D < vp * ta) {
        vp = sqrt(D * acc);
        ta = vp / acc;
    }
    double tf = (D - vp * ta) / vp, T = 2.0 * ta + tf;
    long n = (long)ceil(T / b->dt);
    b->seg = seg;
    for (long k = 1; k <= n; k++) {
        double t = fmin((double)k * b->dt, T), s, v, a;
        if (t < ta) {
            a = acc;
            v = acc * t;
            s = 0.5 * acc * t * t;
        } else if (t < ta + tf) {
            a = 0.0;
            v = vp;
            s = 0.5 * vp * ta + vp * (t - ta);
        } else {
            double tr = T - t;
            a = -acc;
            v = acc * tr;
            s = D - 0.5 * acc * tr * tr;
        }
        int rc = epsil_ident_rig_pos(b, s0 + dir * s, dir * v, dir * a, err);
        if (rc < 0)
            return rc;
    }
    b->seg = 0;
    *s_ref = s_to;
    return 0;
}

int epsil_ident_rig_hold(epsil_ident_rig *b, double s_ref, double T, epsil_error *err)
{
    long n = (long)ceil(T / b->dt);
    for (long k = 0; k < n; k++) {
        int rc = epsil_ident_rig_pos(b, s_ref, 0.0, 0.0, err);
        if (rc < 0)
            return rc;
    }
    return 0;
}

int epsil_ident_rig_move_hold(epsil_ident_rig *b, double *s_ref, double s_to, double v_max, double acc, double seg,
                              double T, epsil_error *err)
{
    int rc = epsil_ident_rig_move(b, s_ref, s_to, v_max, acc, seg, err);
    return rc < 0 ? rc : epsil_ident_rig_hold(b, *s_ref, T, err);
}

int epsil_ident_recordings(const char *const *paths, size_t n, const epsil_params *p, const epsil_ident_options *o,
                           epsil_ident_result *res, epsil_error *err)
{
    memset(res, 0, sizeof *res);
    if (n > EPSIL_IDENT_MAX_RECORDINGS)
        return epsil_fail(err, -EINVAL, "ident: at most %d recorded runs", EPSIL_IDENT_MAX_RECORDINGS);
    /* inertia first so the friction record fit can use the identified mass */
    static const int order[] = {EPSIL_IDENT_INERTIA, EPSIL_IDENT_FRICTION, EPSIL_IDENT_BREAKAWAY, EPSIL_IDENT_ASSIST};
    epsil_run_table *tabs[EPSIL_IDENT_MAX_RECORDINGS] = {0};
    int pr[EPSIL_IDENT_MAX_RECORDINGS];
    int rc = 0;
    for (size_t k = 0; k < n && rc == 0; k++) {
        rc = epsil_run_read(paths[k], &tabs[k], err);
        if (rc == 0) {
            pr[k] = epsil_ident_procedure_of(tabs[k], o, err);
            if (pr[k] < 0)
                rc = pr[k];
        }
    }
    for (int oi = 0; oi < 4 && rc >= 0; oi++)
        for (size_t k = 0; k < n && rc >= 0; k++)
            if (pr[k] == order[oi])
                rc = epsil_ident_analyze_run(tabs[k], p, o, res, err);
    for (size_t k = 0; k < n; k++)
        epsil_run_table_free(tabs[k]);
    if (rc == 0)
        epsil_ident_finish(res);
    return rc;
}
