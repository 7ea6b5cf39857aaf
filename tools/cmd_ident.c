/* epsil ident: the thesis' identification procedures (4.2 inertia, friction, breakaway; 3.2.2
 * assist curves; 4.4.1 eq. 15) run on the bench (rig-sim) or analysed on recorded runs.
 * See ident.h for the procedures and the estimators. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "control/feedforward.h"
#include "io/plot.h"
#include "io/runfile.h"
#include "signal/stats.h"
#include "model/rig.h"
#include "rig-sim/rig-sim.h"
#include "tools/epsil.h"
#include "analysis/ident.h"

static inline double sgn(double x) { return (x > 0.0) - (x < 0.0); }

void epsil_ident_options_default(epsil_ident_options *o)
{
    memset(o, 0, sizeof *o);
    o->procedures = EPSIL_IDENT_ALL;
    o->fit_vmin_mps = 0.02;
    o->brk_threshold_m = 0.002;
    o->brk_vth_mps = 0.002;
}

void epsil_ident_truth_of(const epsil_params *p, epsil_ident_truth *t)
{
    memset(t, 0, sizeof *t);
    const epsil_truth_params *tr = &p->truth;
    epsil_rig_geom g;
    double eta0 = 1.0;
    if (epsil_rig_geom_from_params(&g, &p->rig, NULL) == 0)
        eta0 = epsil_rig_eta_of_rod(&g, 0.0);
    t->mass_eq_kg = p->actuator.mass_kg * tr->act_mass_scale + p->rig.side_mass_kg / (eta0 * eta0);
    t->Fc_N = p->actuator.Fc_N * tr->act_friction_scale;
    t->Fs_N = p->actuator.Fs_N * tr->act_friction_scale;
    t->visc_Ns_per_m = p->actuator.visc_Ns_per_m * tr->act_friction_scale;
    t->quad_Ns2_per_m2 = p->actuator.quad_Ns2_per_m2 * tr->act_friction_scale;
    t->s5_per_m = t->Fc_N > 0.0 ? p->actuator.sigma0_N_per_m / t->Fc_N : 0.0;
    t->k_act_N_per_A = p->actuator.k_act_N_per_A * tr->k_act_scale;
    t->Tmax_Nm = p->assist.Tmax_Nm * p->effects.assist_gain_scale;
    t->theta_sat_rad = p->assist.theta_sat_rad;
    t->n = p->assist.n;
    t->k_Nm_per_rad = p->assist.k_Nm_per_rad * p->effects.assist_gain_scale;
    t->v_ref_mps = p->assist.v_ref_mps;
}

/* ============================================================ the bench driver */

enum { C_T, C_SWA, C_SWT, C_RACK, C_FL, C_FR, C_V, C_IL, C_IR, C_SL, C_SR, C_SEG, C_RAMP, NCOL };
static const char *const col_names[NCOL] = {
    "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m", "tierod_force_left_N", "tierod_force_right_N",
    "vehicle_speed_mps", "current_left_A", "current_right_A", "act_pos_left_m", "act_pos_right_m",
    "ident_segment", "ident_ramp"};

typedef struct bench {
    epsil_rigsim *rs;
    epsil_params plant;          /* what rig-sim was built from */
    epsil_rig_geom geom;
    double dt, k_nom, i_lim;
    int drive, bar;
    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_run_table *log;
    double seg, ramp;
    epsil_DriverCommand drv;
    /* position controller of the driving side */
    double M_nom, Kp, Kd, Ki, integ, last_i;
    epsil_ff_friction ff;
    uint64_t seq;
} bench;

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

static int bench_new(bench *b, const epsil_params *p, int bar, int drive, int use_cvode, const char *proc,
                     epsil_error *err)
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
        if ((rc = epsil_run_table_add_column(b->log, col_names[c], err)) < 0)
            return rc;
    epsil_run_table_set_meta(b->log, "ident_procedure", proc, NULL);
    epsil_run_table_set_metaf(b->log, NULL, "ident_drive_side", "%d", drive);
    epsil_run_table_set_metaf(b->log, NULL, "ident_measure_side", "%d", 1 - drive);
    epsil_run_table_set_meta(b->log, "ident_fixture", bar ? "bar" : "eps", NULL);
    epsil_run_table_set_meta(b->log, "source", "epsil ident on rig-sim", NULL);
    return 0;
}

static void bench_free(bench *b)
{
    epsil_rigsim_free(b->rs);
    b->rs = NULL;
    epsil_run_table_free(b->log);
    b->log = NULL;
}

/* one period with currents i[side]; the robot follows the bar (fixture) or b->drv */
static int bench_step(bench *b, double i_drive, double i_other, epsil_error *err)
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
static int bench_pos(bench *b, double s_ref, double v_ref, double a_ref, epsil_error *err)
{
    const epsil_ActuatorFeedback *f = &b->fb[b->drive];
    double e = s_ref - f->rod_pos_m;
    b->integ += e * b->dt;
    double F = b->M_nom * a_ref + 2.0 * epsil_ff_friction_steady(&b->ff, v_ref) + b->Kp * e
               + b->Kd * (v_ref - f->rod_vel_mps) + b->Ki * b->integ;
    return bench_step(b, F / b->k_nom, 0.0, err);
}

/* trapezoidal move (triangle when short) from the present reference to s_to */
static int bench_move(bench *b, double *s_ref, double s_to, double v_max, double acc, double seg, epsil_error *err)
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
        int rc = bench_pos(b, s0 + dir * s, dir * v, dir * a, err);
        if (rc < 0)
            return rc;
    }
    b->seg = 0;
    *s_ref = s_to;
    return 0;
}

static int bench_hold(bench *b, double s_ref, double T, epsil_error *err)
{
    long n = (long)ceil(T / b->dt);
    for (long k = 0; k < n; k++) {
        int rc = bench_pos(b, s_ref, 0.0, 0.0, err);
        if (rc < 0)
            return rc;
    }
    return 0;
}

static int proc_inertia(bench *b, int quick, epsil_error *err)
{
    static const double acc_full[] = {1.0, 2.0, 4.0}, acc_quick[] = {1.5, 3.0};
    const double *acc = quick ? acc_quick : acc_full;
    int nacc = quick ? 2 : 3, reps = quick ? 1 : 2, seg = 1, rc;
    double s = 0.0, L = 0.04;
    if ((rc = bench_move(b, &s, -L, 0.05, 0.5, 0, err)) < 0 || (rc = bench_hold(b, s, 0.3, err)) < 0)
        return rc;
    for (int i = 0; i < nacc; i++)
        for (int r = 0; r < reps; r++) {
            /* triangle: v_max never reached (v_max = infinity) */
            if ((rc = bench_move(b, &s, L, 1e3, acc[i], seg++, err)) < 0 || (rc = bench_hold(b, s, 0.3, err)) < 0 ||
                (rc = bench_move(b, &s, -L, 1e3, acc[i], seg++, err)) < 0 || (rc = bench_hold(b, s, 0.3, err)) < 0)
                return rc;
        }
    return bench_move(b, &s, 0.0, 0.05, 0.5, 0, err);
}

static int proc_friction(bench *b, int quick, epsil_error *err)
{
    static const double v_full[] = {0.002, 0.004, 0.006, 0.01, 0.015, 0.02, 0.03, 0.04, 0.06, 0.08,
                                    0.1, 0.13, 0.16, 0.2, 0.25, 0.3};
    static const double v_quick[] = {0.003, 0.01, 0.025, 0.05, 0.08, 0.12, 0.18, 0.25};
    const double *vs = quick ? v_quick : v_full;
    int nv = quick ? 8 : 16, seg = 1, rc;
    double s = 0.0, L = 0.045, Tpl = quick ? 0.5 : 0.8;
    if ((rc = bench_move(b, &s, -L, 0.05, 0.5, 0, err)) < 0 || (rc = bench_hold(b, s, 0.2, err)) < 0)
        return rc;
    for (int i = 0; i < nv; i++) {
        /* the presliding (bristle) travel must be crossed before the force is steady: at least
         * 6 mm per move; fast sweeps repeated (short plateaus) */
        double v = vs[i], tr = 0.1, acc = fmin(4.0, v / tr);
        double D = fmin(2.0 * L, fmax(0.006 + v * Tpl, v * (Tpl + 0.35) + v * tr));
        int reps = !quick && v >= 0.05 ? 3 : 1;
        double s0 = s;
        for (int r = 0; r < reps; r++)
            if ((rc = bench_move(b, &s, s0 + D, v, acc, seg++, err)) < 0 || (rc = bench_hold(b, s, 0.1, err)) < 0 ||
                (rc = bench_move(b, &s, s0, v, acc, seg++, err)) < 0 || (rc = bench_hold(b, s, 0.1, err)) < 0)
                return rc;
    }
    return bench_move(b, &s, 0.0, 0.05, 0.5, 0, err);
}

static int proc_breakaway(bench *b, int quick, const epsil_ident_options *o, epsil_error *err)
{
    static const double pos_full[] = {-0.03, 0.0, 0.03}, pos_quick[] = {0.0};
    const double *pos = quick ? pos_quick : pos_full;
    int np = quick ? 1 : 3, seg = 1, rc;
    double s = 0.0, rate_A_per_s = 0.1;
    int other = 1 - b->drive;
    for (int ip = 0; ip < np; ip++)
        for (int dir = 1; dir >= -1; dir -= 2) {
            /* approach from the opposite side, settle, hold */
            if ((rc = bench_move(b, &s, pos[ip] - dir * 0.005, 0.02, 0.2, 0, err)) < 0 ||
                (rc = bench_move(b, &s, pos[ip], 0.01, 0.2, 0, err)) < 0 || (rc = bench_hold(b, s, 0.4, err)) < 0)
                return rc;
            /* release: no current for 0.3 s, the bristles relax (the chain comes to rest) */
            for (int k = 0; k < (int)(0.3 / b->dt); k++)
                if ((rc = bench_step(b, 0.0, 0.0, err)) < 0)
                    return rc;
            double p0 = b->fb[other].rod_pos_m;
            b->seg = seg++;
            b->ramp = dir;
            long nmax = (long)(6.0 / b->dt);
            for (long k = 1; k <= nmax; k++) {
                if ((rc = bench_step(b, dir * rate_A_per_s * (double)k * b->dt, 0.0, err)) < 0)
                    return rc;
                if (fabs(b->fb[other].rod_pos_m - p0) > o->brk_threshold_m + 0.002)
                    break;
            }
            b->ramp = 0.0;
            b->seg = 0;
            /* back under position control where it is */
            s = b->fb[b->drive].rod_pos_m;
            b->integ = 0.0;
            if ((rc = bench_hold(b, s, 0.3, err)) < 0)
                return rc;
        }
    return bench_move(b, &s, 0.0, 0.02, 0.2, 0, err);
}

/* assist curves: complete EPS, actuator `drive` loads its tie rod with a spring force, the robot
 * turns the wheel sinusoidally, one speed after the other */
static int proc_assist(bench *b, const epsil_params *p, int quick, epsil_error *err)
{
    static const double v_full[] = {0.0, 15.0, 30.0, 50.0}, v_quick[] = {0.0, 30.0};
    const double *vs = quick ? v_quick : v_full;
    int nv = quick ? 2 : 4, rc;
    double A = 2.0, f = quick ? 0.25 : 0.1, periods = 2.5, w = 2.0 * M_PI * f;
    double rp = p->steering.rp_m_per_rad, k1 = p->steering.k1_Nm_per_rad;
    for (int iv = 0; iv < nv; iv++) {
        double v = vs[iv];
        /* experiment designed from the nominal map: the peak load drives the torsion bar to
         * twice the nominal saturation angle (within the torque sensor's and the drive's range) */
        double s_nom = 1.0 / (1.0 + v / p->assist.v_ref_mps);
        double th_pk = fmin(2.0 * p->assist.theta_sat_rad, 0.6 * p->sensors.sw_torque_range_Nm / k1);
        double F_pk = fmin((p->assist.Tmax_Nm * s_nom + k1 * th_pk) / rp, 0.8 * b->i_lim * b->k_nom);
        double x_pk = rp * (A - th_pk);
        double K = F_pk / x_pk;
        b->drv.vehicle_speed_mps = v;
        long n = (long)ceil(periods / f / b->dt);
        for (long k = 1; k <= n; k++) {
            double t = (double)k * b->dt;
            b->seg = t > 0.5 / f ? iv + 1 : 0;
            b->drv.sw_angle_rad = A * sin(w * t);
            b->drv.sw_rate_rad_per_s = A * w * cos(w * t);
            b->drv.sw_acc_rad_per_s2 = -A * w * w * sin(w * t);
            /* spring load resisting the rack displacement: F = K x (positive resists +x) */
            double x = b->sens.rack_pos_laser_m;
            double eta = epsil_rig_eta_of_rod(&b->geom, b->fb[b->drive].rod_pos_m);
            if ((rc = bench_step(b, K * x / (eta * b->k_nom), 0.0, err)) < 0)
                return rc;
        }
    }
    b->seg = 0;
    return 0;
}

/* ============================================================ analysis of run tables */

static const double *col_req(const epsil_run_table *t, const char *name, epsil_error *err)
{
    const double *c = epsil_run_table_column(t, name);
    if (!c)
        epsil_fail(err, -EINVAL, "%s: missing column '%s'", t->source ? t->source : "run", name);
    return c;
}

/* centred difference over +-hw samples (one-sided at the ends) */
static void cdiff(const double *x, double *d, size_t n, size_t hw, double dt)
{
    for (size_t i = 0; i < n; i++) {
        size_t a = i >= hw ? i - hw : 0, b = i + hw < n ? i + hw : n - 1;
        d[i] = b > a ? (x[b] - x[a]) / ((double)(b - a) * dt) : 0.0;
    }
}

typedef struct side_sig {
    size_t n;
    double dt;
    double *s, *v, *a, *F;
    const double *seg, *ramp;
} side_sig;

static void side_sig_free(side_sig *g)
{
    free(g->s);
    free(g->v);
    free(g->a);
    free(g->F);
    memset(g, 0, sizeof *g);
}

/* the actuator's own drive force at the rod: k_act i - F_loadcell / eta(s) */
static int side_signals(const epsil_run_table *t, const epsil_params *p, int side, side_sig *g, epsil_error *err)
{
    memset(g, 0, sizeof *g);
    static const char *const pos_c[2] = {"act_pos_left_m", "act_pos_right_m"};
    static const char *const cur_c[2] = {"current_left_A", "current_right_A"};
    static const char *const lc_c[2] = {"tierod_force_left_N", "tierod_force_right_N"};
    const double *pos = col_req(t, pos_c[side], err), *cur = col_req(t, cur_c[side], err),
                 *lc = col_req(t, lc_c[side], err);
    if (!pos || !cur || !lc)
        return -EINVAL;
    int rc = epsil_run_check(t, err);
    if (rc < 0)
        return rc;
    double dt = epsil_run_table_dt(t);
    if (!(dt > 0.0))
        return epsil_fail(err, -EINVAL, "%s: no t_s column or no time step", t->source ? t->source : "run");
    epsil_rig_geom geom;
    if ((rc = epsil_rig_geom_from_params(&geom, &p->rig, err)) < 0)
        return rc;
    size_t n = t->nrows;
    g->n = n;
    g->dt = dt;
    g->s = malloc(n * sizeof(double));
    g->v = malloc(n * sizeof(double));
    g->a = malloc(n * sizeof(double));
    g->F = malloc(n * sizeof(double));
    if (!g->s || !g->v || !g->a || !g->F) {
        side_sig_free(g);
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    }
    memcpy(g->s, pos, n * sizeof(double));
    size_t hw = (size_t)fmax(1.0, nearbyint(0.01 / dt));
    cdiff(g->s, g->v, n, hw, dt);
    cdiff(g->v, g->a, n, hw, dt);
    for (size_t i = 0; i < n; i++) {
        double eta = epsil_rig_eta_of_rod(&geom, pos[i]);
        g->F[i] = p->actuator.k_act_N_per_A * cur[i] - lc[i] / eta;
    }
    g->seg = epsil_run_table_column(t, "ident_segment");
    g->ramp = epsil_run_table_column(t, "ident_ramp");
    return 0;
}

/* segments [a, b) of consecutive rows with seg == id > 0 (or, without the column, excursions of
 * |v| above thr with one sign) */
typedef struct span { size_t a, b; } span;

static size_t find_spans(const side_sig *g, const double *mark, double v_thr, span *out, size_t cap)
{
    size_t m = 0, i = 0, n = g->n;
    while (i < n && m < cap) {
        if (mark) {
            if (mark[i] == 0.0) {
                i++;
                continue;
            }
            size_t j = i;
            while (j < n && mark[j] == mark[i])
                j++;
            out[m++] = (span){i, j};
            i = j;
        } else {
            if (fabs(g->v[i]) <= v_thr) {
                i++;
                continue;
            }
            size_t j = i;
            double sg = sgn(g->v[i]);
            while (j < n && sgn(g->v[j]) == sg && fabs(g->v[j]) > 0.2 * v_thr)
                j++;
            /* widen to where the speed crosses its small threshold on both sides */
            size_t a = i;
            while (a > 0 && sgn(g->v[a - 1]) == sg && fabs(g->v[a - 1]) > 0.2 * v_thr)
                a--;
            /* an excursion worth a triangle: at least 0.1 s and 1 mm */
            if ((double)(j - a) * g->dt >= 0.1 && fabs(g->s[j - 1] - g->s[a]) >= 1e-3)
                out[m++] = (span){a, j};
            i = j;
        }
    }
    return m;
}

static int analyze_inertia(const side_sig *g, epsil_ident_side *sd, epsil_error *err)
{
    span sp[EPSIL_IDENT_MAX_TRI];
    double vmax = 0.0;
    for (size_t i = 0; i < g->n; i++)
        vmax = fmax(vmax, fabs(g->v[i]));
    size_t ns = find_spans(g, g->seg, 0.05 * vmax, sp, EPSIL_IDENT_MAX_TRI);
    double t0 = 0.0;
    double *tt = malloc(g->n * sizeof *tt);
    if (!tt)
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    for (size_t i = 0; i < g->n; i++)
        tt[i] = t0 + (double)i * g->dt;
    for (size_t k = 0; k < ns && sd->ntri < EPSIL_IDENT_MAX_TRI; k++) {
        /* extend a marked span by the filter half window so the rise starts from rest */
        size_t a = sp[k].a, b = sp[k].b;
        epsil_ident_triangle tr;
        epsil_error e2 = {0};
        if (epsil_ident_triangle_fit(tt + a, g->v + a, g->F + a, b - a, 0.15, 0.85, &tr, &e2) == 0)
            sd->tri[sd->ntri++] = tr;
    }
    free(tt);
    if (sd->ntri == 0)
        return epsil_fail(err, -EINVAL, "inertia: no triangular speed profile found in the run");
    double s = 0.0, s2 = 0.0;
    for (size_t k = 0; k < sd->ntri; k++) {
        s += sd->tri[k].mass_kg;
        s2 += sd->tri[k].mass_kg * sd->tri[k].mass_kg;
    }
    sd->mass_kg = s / (double)sd->ntri;
    double var = s2 / (double)sd->ntri - sd->mass_kg * sd->mass_kg;
    sd->mass_std_kg = var > 0 ? sqrt(var) : 0.0;
    sd->have_mass = 1;
    return 0;
}

static int analyze_friction(const side_sig *g, const epsil_params *p, const epsil_ident_options *o,
                            epsil_ident_side *sd, epsil_error *err)
{
    /* plateaus found on the speed over 50 ms windows (slow sweeps creep unevenly), averaged on
     * the 20 ms speed */
    double *vs = malloc(g->n * sizeof *vs);
    if (!vs)
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    cdiff(g->s, vs, g->n, (size_t)fmax(1.0, nearbyint(0.025 / g->dt)), g->dt);
    long np = epsil_ident_plateaus(vs, g->F, g->s, g->n, 0.08, 3e-4, 5e-4, (size_t)(0.1 / g->dt), 0.2, sd->pts,
                                   EPSIL_IDENT_MAX_POINTS, err);
    free(vs);
    if (np < 0)
        return (int)np;
    sd->npts = (size_t)np;
    if (epsil_ident_polyfit(sd->pts, sd->npts, 1, o->fit_vmin_mps, 2, sd->quad_fwd, &sd->quad_fwd_rms) < 0 ||
        epsil_ident_polyfit(sd->pts, sd->npts, -1, o->fit_vmin_mps, 2, sd->quad_bwd, &sd->quad_bwd_rms) < 0)
        return epsil_fail(err, -EINVAL,
                          "friction: too few constant-speed plateaus above %g m/s in each direction (%ld found)",
                          o->fit_vmin_mps, np);
    /* the cubic term only when it earns its place: it must cut the residual by 10 % (else s1 = 0:
     * with speeds up to a few tenths of m/s u^3 and u^2 are nearly collinear) */
    double s_c[4], rms_c = INFINITY;
    if (epsil_ident_eq15_steady(sd->pts, sd->npts, o->fit_vmin_mps, 1, sd->s, &sd->eq15_rms_steady) < 0)
        return epsil_fail(err, -EINVAL, "friction: eq. 15 fit singular");
    if (epsil_ident_eq15_steady(sd->pts, sd->npts, o->fit_vmin_mps, 0, s_c, &rms_c) >= 0 &&
        rms_c < 0.9 * sd->eq15_rms_steady) {
        memcpy(sd->s, s_c, sizeof s_c);
        sd->eq15_rms_steady = rms_c;
    }
    /* s5 on the whole record: friction = drive force - mass * acceleration */
    double M = sd->have_mass ? sd->mass_kg : p->controller.mass_eq_kg;
    double *Ff = malloc(g->n * sizeof *Ff);
    if (!Ff)
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    for (size_t i = 0; i < g->n; i++)
        Ff[i] = g->F[i] - M * g->a[i];
    double s14[4] = {sd->s[0], sd->s[1], sd->s[2], sd->s[3]};
    int rc = epsil_ident_eq15_s5(g->v, Ff, g->n, g->dt, s14, 1.0, 1e6, &sd->s[4], &sd->eq15_rms_record);
    free(Ff);
    if (rc < 0)
        return epsil_fail(err, rc, "friction: eq. 15 s5 search failed");
    sd->have_friction = 1;
    return 0;
}

/* the driving side of a friction sweep: plateaus of current and of load-cell force at the rod */
static int drive_plateaus(const epsil_run_table *t, const epsil_params *p, int side, epsil_ident_side *sd,
                          epsil_error *err)
{
    static const char *const cur_c[2] = {"current_left_A", "current_right_A"};
    side_sig g;
    int rc = side_signals(t, p, side, &g, err);
    if (rc < 0)
        return rc;
    const double *cur = epsil_run_table_column(t, cur_c[side]);
    double *L = malloc(g.n * sizeof *L), *vs = malloc(g.n * sizeof *vs);
    epsil_ident_point *pi = malloc(EPSIL_IDENT_MAX_POINTS * sizeof *pi),
                      *pl = malloc(EPSIL_IDENT_MAX_POINTS * sizeof *pl);
    if (!L || !vs || !pi || !pl) {
        rc = epsil_fail(err, -ENOMEM, "ident: out of memory");
        goto out;
    }
    for (size_t i = 0; i < g.n; i++)
        L[i] = p->actuator.k_act_N_per_A * cur[i] - g.F[i]; /* = F_loadcell / eta */
    cdiff(g.s, vs, g.n, (size_t)fmax(1.0, nearbyint(0.025 / g.dt)), g.dt);
    long n1 = epsil_ident_plateaus(vs, cur, NULL, g.n, 0.08, 3e-4, 5e-4, (size_t)(0.1 / g.dt), 0.2, pi,
                                   EPSIL_IDENT_MAX_POINTS, err);
    long n2 = epsil_ident_plateaus(vs, L, NULL, g.n, 0.08, 3e-4, 5e-4, (size_t)(0.1 / g.dt), 0.2, pl,
                                   EPSIL_IDENT_MAX_POINTS, err);
    if (n1 < 0 || n2 < 0 || n1 != n2) {
        rc = n1 < 0 ? (int)n1 : (n2 < 0 ? (int)n2 : 0);
        goto out;
    }
    sd->ndrv = 0;
    for (long k = 0; k < n1; k++) {
        sd->drv_v[sd->ndrv] = pi[k].v_mps;
        sd->drv_i[sd->ndrv] = pi[k].F_N;
        sd->drv_L[sd->ndrv++] = pl[k].F_N;
    }
out:
    free(L);
    free(vs);
    free(pi);
    free(pl);
    side_sig_free(&g);
    return rc;
}

static int analyze_breakaway(const side_sig *g, const epsil_ident_options *o, epsil_ident_side *sd,
                             epsil_error *err)
{
    if (!g->ramp)
        return epsil_fail(err, -EINVAL, "breakaway: the run has no ident_ramp column (ramps are not marked)");
    span sp[EPSIL_IDENT_MAX_BRK];
    size_t ns = find_spans(g, g->ramp, 0.0, sp, EPSIL_IDENT_MAX_BRK);
    /* force averaged over 20 ms (drive current and load cell noise) */
    size_t hw = (size_t)fmax(1.0, nearbyint(0.01 / g->dt));
    double *Fm = malloc(g->n * sizeof *Fm);
    if (!Fm)
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    for (size_t i = 0; i < g->n; i++) {
        size_t a = i >= hw ? i - hw : 0, b = i + hw < g->n ? i + hw : g->n - 1;
        double sum = 0.0;
        for (size_t k = a; k <= b; k++)
            sum += g->F[k];
        Fm[i] = sum / (double)(b - a + 1);
    }
    for (size_t k = 0; k < ns && sd->nbrk < EPSIL_IDENT_MAX_BRK; k++) {
        size_t a = sp[k].a, b = sp[k].b;
        epsil_ident_breakaway br;
        int rc = epsil_ident_breakaway_detect(g->s + a, Fm + a, b - a, g->dt, o->brk_threshold_m, o->brk_vth_mps,
                                              (size_t)fmax(1.0, nearbyint(0.005 / g->dt)), &br, err);
        if (rc < 0) {
            free(Fm);
            return rc;
        }
        if (!br.detected)
            continue;
        /* first motion above the encoder resolution (presliding) for comparison */
        double fm = NAN;
        for (size_t i = a; i < b; i++)
            if (fabs(g->s[i] - g->s[a]) > 2e-6) {
                fm = Fm[i];
                break;
            }
        sd->brk_pos_m[sd->nbrk] = g->s[a];
        sd->brk_first_motion_N[sd->nbrk] = fm;
        sd->brk[sd->nbrk++] = br;
    }
    free(Fm);
    if (sd->nbrk == 0)
        return epsil_fail(err, -EINVAL, "breakaway: no ramp produced motion beyond %g m", o->brk_threshold_m);
    double sf = 0, sb = 0;
    int nf = 0, nb = 0;
    for (size_t k = 0; k < sd->nbrk; k++) {
        if (sd->brk[k].dir > 0) {
            sf += sd->brk[k].F_max_N;
            nf++;
        } else {
            sb += sd->brk[k].F_max_N;
            nb++;
        }
    }
    sd->brk_fwd_N = nf ? sf / nf : NAN;
    sd->brk_bwd_N = nb ? sb / nb : NAN;
    return 0;
}

static int analyze_assist(const epsil_run_table *t, const epsil_params *p, epsil_ident_result *res, epsil_error *err)
{
    const double *swa = col_req(t, "sw_angle_rad", err), *swt = col_req(t, "sw_torque_Nm", err),
                 *fl = col_req(t, "tierod_force_left_N", err), *fr = col_req(t, "tierod_force_right_N", err),
                 *spd = col_req(t, "vehicle_speed_mps", err);
    if (!swa || !swt || !fl || !fr || !spd)
        return -EINVAL;
    int rc = epsil_run_check(t, err);
    if (rc < 0)
        return rc;
    const double *seg = epsil_run_table_column(t, "ident_segment");
    size_t n = t->nrows;
    double dt = epsil_run_table_dt(t), rp = p->steering.rp_m_per_rad, k1 = p->steering.k1_Nm_per_rad;
    if (!(dt > 0.0))
        return epsil_fail(err, -EINVAL, "assist: the run has no t_s column");
    double *rate = malloc(n * sizeof *rate), *th = malloc(n * sizeof *th), *as = malloc(n * sizeof *as),
           *dir = malloc(n * sizeof *dir);
    if (!rate || !th || !as || !dir) {
        free(rate);
        free(th);
        free(as);
        free(dir);
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    }
    cdiff(swa, rate, n, (size_t)fmax(1.0, nearbyint(0.02 / dt)), dt);
    /* column between the torque sensor and the torsion bar with its nominal parameters:
     * T_tb = T_sw - I1 th1'' - c0 th1' - Tc tanh(th1' / w_smooth) */
    double *acc1 = malloc(n * sizeof *acc1);
    if (!acc1) {
        free(rate);
        free(th);
        free(as);
        free(dir);
        return epsil_fail(err, -ENOMEM, "ident: out of memory");
    }
    cdiff(rate, acc1, n, (size_t)fmax(1.0, nearbyint(0.02 / dt)), dt);
    double I1 = p->steering.I1_kgm2, c0 = p->steering.c0_Nms_per_rad, Tc = p->friction_column.Tc_Nm,
           ws = p->friction_column.w_smooth_rad_per_s;
    /* torque and rack force low-passed (zero phase, 2 Hz: the wheel turns at a few tenths of a
     * hertz; stick-slip or assist limit cycles of the unit are averaged out) */
    double *Tf = malloc(n * sizeof *Tf), *Ff = malloc(n * sizeof *Ff);
    if (!Tf || !Ff || epsil_lowpass_zero_phase(swt, Tf, n, fmin(2.0, 0.2 / dt), 1.0 / dt) < 0) {
        free(Tf);
        free(Ff);
        free(acc1);
        free(rate);
        free(th);
        free(as);
        free(dir);
        return epsil_fail(err, -ENOMEM, "assist: low-pass failed (out of memory or too short)");
    }
    for (size_t i = 0; i < n; i++)
        Ff[i] = fl[i] + fr[i];
    epsil_lowpass_zero_phase(Ff, Ff, n, fmin(2.0, 0.2 / dt), 1.0 / dt);
    double rmax = 0.0;
    for (size_t i = 0; i < n; i++)
        rmax = fmax(rmax, fabs(rate[i]));
    /* speeds present */
    double speeds[16];
    int nsp = 0;
    for (size_t i = 0; i < n; i++) {
        if (seg && seg[i] == 0.0)
            continue;
        double v = nearbyint(spd[i] * 10.0) / 10.0;
        int found = 0;
        for (int k = 0; k < nsp; k++)
            found |= speeds[k] == v;
        if (!found && nsp < 16)
            speeds[nsp++] = v;
    }
    size_t m0 = res->ncurve;
    for (int k = 0; k < nsp; k++) {
        double thmax = 0.0;
        size_t cnt = 0;
        for (size_t i = 0; i < n; i++) {
            int use = (!seg || seg[i] != 0.0) && nearbyint(spd[i] * 10.0) / 10.0 == speeds[k];
            /* torsion-bar angle from the torsionmeter torque; assist = rack force at the pinion
             * minus the torsion-bar torque (quasi-static pinion balance, friction odd in speed) */
            double ttb = Tf[i] - I1 * acc1[i] - c0 * rate[i] - Tc * tanh(rate[i] / ws);
            th[i] = use ? ttb / k1 : NAN;
            as[i] = rp * Ff[i] - ttb;
            dir[i] = fabs(rate[i]) > 0.2 * rmax ? sgn(rate[i]) : 0.0;
            if (use) {
                thmax = fmax(thmax, fabs(th[i]));
                cnt++;
            }
        }
        if (cnt < 100)
            continue;
        size_t cap = EPSIL_IDENT_MAX_CURVE - res->ncurve;
        long m = epsil_ident_direction_average(th, as, dir, n, thmax * 0.98, 60, 3, res->curve_th + res->ncurve,
                                               res->curve_a + res->ncurve, cap);
        for (long j = 0; j < m; j++)
            res->curve_v[res->ncurve + (size_t)j] = speeds[k];
        if (m > 0)
            res->ncurve += (size_t)m;
    }
    free(rate);
    free(acc1);
    free(Tf);
    free(Ff);
    free(th);
    free(as);
    free(dir);
    if (res->ncurve - m0 < 10)
        return epsil_fail(err, -EINVAL, "assist: too few direction-averaged points (is the wheel moving both ways?)");
    return 0;
}

/* data-driven start of the eq. 10 fit */
static void assist_guess(const epsil_ident_result *r, epsil_ident_assist *g)
{
    memset(g, 0, sizeof *g);
    double vlo = INFINITY, vhi = -INFINITY;
    for (size_t i = 0; i < r->ncurve; i++) {
        vlo = fmin(vlo, r->curve_v[i]);
        vhi = fmax(vhi, r->curve_v[i]);
    }
    double amax_lo = 0.0, amax_hi = 0.0, th_at = 0.05, slope = 0.0;
    for (size_t i = 0; i < r->ncurve; i++) {
        double a = sgn(r->curve_th[i]) * r->curve_a[i];
        if (r->curve_v[i] == vlo && a > amax_lo)
            amax_lo = a;
        if (r->curve_v[i] == vhi && a > amax_hi)
            amax_hi = a;
    }
    double thmin = INFINITY;
    for (size_t i = 0; i < r->ncurve; i++) {
        double a = sgn(r->curve_th[i]) * r->curve_a[i], th = fabs(r->curve_th[i]);
        if (r->curve_v[i] != vlo)
            continue;
        if (a > 0.9 * amax_lo && th < thmin)
            thmin = th;
    }
    if (isfinite(thmin))
        th_at = thmin;
    for (size_t i = 0; i < r->ncurve; i++) {
        double th = fabs(r->curve_th[i]);
        if (r->curve_v[i] == vlo && th > 0.05 * th_at && th < 0.25 * th_at) {
            double sl = sgn(r->curve_th[i]) * r->curve_a[i] / th;
            if (sl > slope)
                slope = sl;
        }
    }
    g->v_ref_mps = 30.0;
    if (vhi > vlo && amax_hi > 0.0 && amax_lo > amax_hi) {
        /* s(lo)/s(hi) = (1 + vhi/vr) / (1 + vlo/vr) = ratio */
        double ratio = amax_lo / amax_hi;
        double vr = (vhi - ratio * vlo) / (ratio - 1.0);
        if (vr > 0.1)
            g->v_ref_mps = vr;
    }
    g->Tmax_Nm = amax_lo * (1.0 + vlo / g->v_ref_mps);
    g->theta_sat_rad = th_at;
    g->n = 2.0;
    g->k_Nm_per_rad = slope;
}

static int procedure_of(const epsil_run_table *t, const epsil_ident_options *o, epsil_error *err)
{
    const char *m = epsil_run_table_meta(t, "ident_procedure");
    if (m) {
        if (!strcmp(m, "inertia"))
            return EPSIL_IDENT_INERTIA;
        if (!strcmp(m, "friction"))
            return EPSIL_IDENT_FRICTION;
        if (!strcmp(m, "breakaway"))
            return EPSIL_IDENT_BREAKAWAY;
        if (!strcmp(m, "assist"))
            return EPSIL_IDENT_ASSIST;
        return epsil_fail(err, -EINVAL, "%s: unknown ident_procedure '%s'", t->source ? t->source : "run", m);
    }
    int pr = o->procedures;
    if (pr != EPSIL_IDENT_INERTIA && pr != EPSIL_IDENT_FRICTION && pr != EPSIL_IDENT_BREAKAWAY &&
        pr != EPSIL_IDENT_ASSIST)
        return epsil_fail(err, -EINVAL,
                          "%s: the run does not say which procedure it holds (no ident_procedure metadata): "
                          "name one with --procedure inertia|friction|breakaway|assist",
                          t->source ? t->source : "run");
    return pr;
}

int epsil_ident_analyze_run(const epsil_run_table *t, const epsil_params *p, const epsil_ident_options *o,
                            epsil_ident_result *res, epsil_error *err)
{
    int pr = procedure_of(t, o, err);
    if (pr < 0)
        return pr;
    if (pr == EPSIL_IDENT_ASSIST) {
        int rc = analyze_assist(t, p, res, err);
        if (rc == 0)
            res->procedures |= pr;
        return rc;
    }
    const char *ms = epsil_run_table_meta(t, "ident_measure_side");
    int s_lo = 0, s_hi = 1;
    if (ms && (ms[0] == '0' || ms[0] == '1') && !ms[1])
        s_lo = s_hi = ms[0] - '0';
    if (pr == EPSIL_IDENT_FRICTION && s_lo == s_hi) {
        int rc = drive_plateaus(t, p, 1 - s_lo, &res->side[1 - s_lo], err);
        if (rc < 0)
            return rc;
    }
    for (int side = s_lo; side <= s_hi; side++) {
        side_sig g;
        int rc = side_signals(t, p, side, &g, err);
        if (rc < 0)
            return rc;
        epsil_ident_side *sd = &res->side[side];
        if (pr == EPSIL_IDENT_INERTIA) {
            sd->ntri = 0;
            rc = analyze_inertia(&g, sd, err);
        } else if (pr == EPSIL_IDENT_FRICTION) {
            rc = analyze_friction(&g, p, o, sd, err);
        } else {
            sd->nbrk = 0;
            rc = analyze_breakaway(&g, o, sd, err);
        }
        side_sig_free(&g);
        if (rc < 0) {
            epsil_error_prefix(err, "%s side: ", side ? "right" : "left");
            return rc;
        }
        res->side_valid[side] = 1;
    }
    res->procedures |= pr;
    return 0;
}

void epsil_ident_finish(epsil_ident_result *res)
{
    int nm = 0, nf = 0, nb = 0;
    double m = 0, s[5] = {0}, fs = 0;
    for (int side = 0; side < 2; side++) {
        if (!res->side_valid[side])
            continue;
        const epsil_ident_side *sd = &res->side[side];
        if (sd->have_mass) {
            m += sd->mass_kg;
            nm++;
        }
        if (sd->have_friction) {
            for (int j = 0; j < 5; j++)
                s[j] += sd->s[j];
            nf++;
        }
        if (sd->nbrk) {
            double a = 0.0;
            int c = 0;
            if (isfinite(sd->brk_fwd_N)) {
                a += fabs(sd->brk_fwd_N);
                c++;
            }
            if (isfinite(sd->brk_bwd_N)) {
                a += fabs(sd->brk_bwd_N);
                c++;
            }
            if (c) {
                fs += a / c;
                nb++;
            }
        }
    }
    res->mass_eq_kg = nm ? m / nm : NAN;
    for (int j = 0; j < 5; j++)
        res->ff_sigma[j] = nf ? s[j] / nf : NAN;
    res->Fs_N = nb ? fs / nb : NAN;
    /* force constant: k i = F_own(v) + F_loadcell / eta on the driving side's plateaus, F_own
     * from eq. 15 steady as identified on the same side while passive (|v| >= 0.02 m/s) */
    double sxy = 0.0, sxx = 0.0;
    for (int side = 0; side < 2; side++) {
        const epsil_ident_side *sd = &res->side[side];
        if (!sd->have_friction)
            continue;
        epsil_ff_friction f;
        if (epsil_ff_friction_init(&f, sd->s[0], sd->s[1], sd->s[2], sd->s[3], sd->s[4] > 0 ? sd->s[4] : 1.0) < 0)
            continue;
        for (size_t k = 0; k < sd->ndrv; k++) {
            if (fabs(sd->drv_v[k]) < 0.02)
                continue;
            double y = epsil_ff_friction_steady(&f, sd->drv_v[k]) + sd->drv_L[k];
            sxy += sd->drv_i[k] * y;
            sxx += sd->drv_i[k] * sd->drv_i[k];
        }
    }
    res->k_act_N_per_A = sxx > 0.0 ? sxy / sxx : NAN;
    if (res->ncurve >= 10) {
        epsil_ident_assist g;
        assist_guess(res, &g);
        if (epsil_ident_assist_fit(res->curve_th, res->curve_v, res->curve_a, res->ncurve, &g, &res->assist, NULL) == 0)
            res->have_assist = 1;
    }
}

int epsil_ident_bench(const epsil_params *p, const epsil_ident_options *o, epsil_ident_result *res,
                      epsil_run_table **runs, size_t *nruns, epsil_error *err)
{
    memset(res, 0, sizeof *res);
    if (nruns)
        *nruns = 0;
    static const struct { int bit; const char *name; } procs[] = {
        {EPSIL_IDENT_INERTIA, "inertia"}, {EPSIL_IDENT_FRICTION, "friction"},
        {EPSIL_IDENT_BREAKAWAY, "breakaway"}, {EPSIL_IDENT_ASSIST, "assist"}};
    for (size_t k = 0; k < 4; k++) {
        if (!(o->procedures & procs[k].bit))
            continue;
        int nd = procs[k].bit == EPSIL_IDENT_ASSIST ? 1 : 2;
        for (int drive = 0; drive < nd; drive++) {
            bench b;
            int bar = procs[k].bit != EPSIL_IDENT_ASSIST;
            int rc = bench_new(&b, p, bar, drive, o->use_cvode, procs[k].name, err);
            if (rc < 0)
                return rc;
            switch (procs[k].bit) {
            case EPSIL_IDENT_INERTIA: rc = proc_inertia(&b, o->quick, err); break;
            case EPSIL_IDENT_FRICTION: rc = proc_friction(&b, o->quick, err); break;
            case EPSIL_IDENT_BREAKAWAY: rc = proc_breakaway(&b, o->quick, o, err); break;
            default: rc = proc_assist(&b, p, o->quick, err); break;
            }
            if (rc == 0)
                rc = epsil_ident_analyze_run(b.log, p, o, res, err);
            if (rc < 0) {
                epsil_error_prefix(err, "%s procedure (drive side %d): ", procs[k].name, drive);
                bench_free(&b);
                return rc;
            }
            if (runs && nruns && *nruns < 8) {
                runs[(*nruns)++] = b.log;
                b.log = NULL;
            }
            bench_free(&b);
        }
    }
    epsil_ident_finish(res);
    return 0;
}

/* ============================================================ output */

static double rel_pct(double est, double tru) { return tru != 0.0 ? 100.0 * (est - tru) / fabs(tru) : NAN; }

typedef struct row { const char *name, *unit; double id, tr; } row;

static size_t table_rows(const epsil_ident_result *r, const epsil_ident_truth *t, int have_truth, row *rows)
{
    size_t m = 0;
    double nan = NAN;
#define ROW(nm, un, a, b) rows[m++] = (row){nm, un, a, have_truth ? (b) : nan}
    if (r->procedures & EPSIL_IDENT_INERTIA)
        ROW("mass_eq (actuator + side, at the rod)", "kg", r->mass_eq_kg, t->mass_eq_kg);
    if (r->procedures & EPSIL_IDENT_FRICTION) {
        const epsil_ident_side *sd = r->side_valid[0] && r->side[0].have_friction ? &r->side[0] : &r->side[1];
        ROW("quad fit fwd c0 (Coulomb)", "N", sd->quad_fwd[0], t->Fc_N);
        ROW("quad fit fwd c1 (viscous)", "N s/m", sd->quad_fwd[1], t->visc_Ns_per_m);
        ROW("quad fit fwd c2", "N s^2/m^2", sd->quad_fwd[2], -t->quad_Ns2_per_m2);
        ROW("quad fit bwd c0", "N", sd->quad_bwd[0], -t->Fc_N);
        ROW("quad fit bwd c1", "N s/m", sd->quad_bwd[1], t->visc_Ns_per_m);
        ROW("quad fit bwd c2", "N s^2/m^2", sd->quad_bwd[2], t->quad_Ns2_per_m2);
        ROW("eq.15 s1", "N s^3/m^3", r->ff_sigma[0], 0.0);
        ROW("eq.15 s2", "N s^2/m^2", r->ff_sigma[1], t->quad_Ns2_per_m2);
        ROW("eq.15 s3", "N s/m", r->ff_sigma[2], t->visc_Ns_per_m);
        ROW("eq.15 s4 (Coulomb)", "N", r->ff_sigma[3], t->Fc_N);
        ROW("eq.15 s5 (~sigma0/Fc)", "1/m", r->ff_sigma[4], t->s5_per_m);
    }
    if ((r->procedures & EPSIL_IDENT_FRICTION) && isfinite(r->k_act_N_per_A))
        ROW("k_act (current vs friction + load cell)", "N/A", r->k_act_N_per_A, t->k_act_N_per_A);
    if (r->procedures & EPSIL_IDENT_BREAKAWAY)
        ROW("breakaway |F| (mean)", "N", r->Fs_N, t->Fs_N);
    if (r->have_assist) {
        ROW("assist Tmax", "N m", r->assist.Tmax_Nm, t->Tmax_Nm);
        ROW("assist theta_sat", "rad", r->assist.theta_sat_rad, t->theta_sat_rad);
        ROW("assist n", "-", r->assist.n, t->n);
        ROW("assist k", "N m/rad", r->assist.k_Nm_per_rad, t->k_Nm_per_rad);
        ROW("assist v_ref", "m/s", r->assist.v_ref_mps, t->v_ref_mps);
    }
#undef ROW
    return m;
}

static void print_table(FILE *f, const epsil_ident_result *r, const epsil_ident_truth *t, int have_truth)
{
    row rows[32];
    size_t m = table_rows(r, t, have_truth, rows);
    fprintf(f, "%-40s %-10s %12s %12s %8s\n", "parameter", "unit", "identified", have_truth ? "true" : "-",
            have_truth ? "err %" : "");
    for (size_t i = 0; i < m; i++) {
        fprintf(f, "%-40s %-10s %12.5g", rows[i].name, rows[i].unit, rows[i].id);
        if (have_truth && rows[i].tr != 0.0)
            fprintf(f, " %12.5g %+8.2f\n", rows[i].tr, rel_pct(rows[i].id, rows[i].tr));
        else if (have_truth)
            fprintf(f, " %12.5g %8s\n", rows[i].tr, "-");
        else
            fprintf(f, "\n");
    }
    for (int s = 0; s < 2; s++) {
        if (!r->side_valid[s])
            continue;
        const epsil_ident_side *sd = &r->side[s];
        fprintf(f, "%s actuator:", s ? "right" : "left");
        const char *sep = " ";
        if (sd->have_mass) {
            fprintf(f, "%smass %.3f kg (sd %.3f, %zu triangles)", sep, sd->mass_kg, sd->mass_std_kg, sd->ntri);
            sep = "; ";
        }
        if (sd->have_friction) {
            fprintf(f, "%s%zu sweep points, eq.15 rms %.2f N steady / %.2f N record", sep, sd->npts,
                    sd->eq15_rms_steady, sd->eq15_rms_record);
            sep = "; ";
        }
        if (sd->nbrk)
            fprintf(f, "%sbreakaway fwd %.1f N bwd %.1f N (%zu ramps)", sep, sd->brk_fwd_N, sd->brk_bwd_N, sd->nbrk);
        fprintf(f, "\n");
    }
}

static cJSON *num(double v) { return isfinite(v) ? cJSON_CreateNumber(v) : cJSON_CreateNull(); }

static cJSON *result_json(const epsil_ident_result *r, const epsil_ident_truth *t, int have_truth)
{
    cJSON *root = cJSON_CreateObject();
    cJSON *defs = cJSON_AddObjectToObject(root, "definitions");
    cJSON_AddStringToObject(defs, "drive_force",
                            "k_act*current - load_cell/eta(rod): the actuator's own force at the rod, +rod stroke");
    cJSON_AddStringToObject(defs, "mass_eq_kg", "eq. 14 (C1-C2)/(a1-a2) on triangular speed profiles: actuator "
                                                "moving mass + side mass up to the load cell, at the rod");
    cJSON_AddStringToObject(defs, "quad", "per direction F = c0 + c1 v + c2 v^2 on plateau points |v| >= fit_vmin");
    cJSON_AddStringToObject(defs, "eq15", "F = s1 u^3 - s2 u^2 sign u + s3 u + s4 z, dz = s5 (u - |u| z)");
    cJSON_AddStringToObject(defs, "breakaway", "largest force (20 ms mean) from the start of the current ramp "
                                               "until the displacement exceeds brk_threshold (gross sliding); "
                                               "F_onset: at the last sample slower than brk_vth; F_first_motion: "
                                               "at the first displacement above 2 um (presliding)");
    cJSON *id = cJSON_AddObjectToObject(root, "identified");
    cJSON_AddItemToObject(id, "mass_eq_kg", num(r->mass_eq_kg));
    cJSON *sg = cJSON_AddArrayToObject(id, "ff_sigma");
    for (int j = 0; j < 5; j++)
        cJSON_AddItemToArray(sg, num(r->ff_sigma[j]));
    cJSON_AddItemToObject(id, "breakaway_N", num(r->Fs_N));
    cJSON_AddItemToObject(id, "k_act_N_per_A", num(r->k_act_N_per_A));
    if (r->have_assist) {
        cJSON *a = cJSON_AddObjectToObject(id, "assist");
        cJSON_AddNumberToObject(a, "Tmax_Nm", r->assist.Tmax_Nm);
        cJSON_AddNumberToObject(a, "theta_sat_rad", r->assist.theta_sat_rad);
        cJSON_AddNumberToObject(a, "n", r->assist.n);
        cJSON_AddNumberToObject(a, "k_Nm_per_rad", r->assist.k_Nm_per_rad);
        cJSON_AddNumberToObject(a, "v_ref_mps", r->assist.v_ref_mps);
        cJSON_AddBoolToObject(a, "v_ref_fitted", r->assist.v_ref_fitted);
        cJSON_AddNumberToObject(a, "rms_Nm", r->assist.rms_Nm);
        cJSON_AddNumberToObject(a, "points", (double)r->ncurve);
    }
    cJSON *sides = cJSON_AddArrayToObject(root, "sides");
    for (int s = 0; s < 2; s++) {
        if (!r->side_valid[s])
            continue;
        const epsil_ident_side *sd = &r->side[s];
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "side", s ? "right" : "left");
        if (sd->have_mass) {
            cJSON_AddNumberToObject(o, "mass_kg", sd->mass_kg);
            cJSON_AddNumberToObject(o, "mass_std_kg", sd->mass_std_kg);
            cJSON *tr = cJSON_AddArrayToObject(o, "triangles");
            for (size_t k = 0; k < sd->ntri; k++) {
                cJSON *x = cJSON_CreateObject();
                cJSON_AddNumberToObject(x, "mass_kg", sd->tri[k].mass_kg);
                cJSON_AddNumberToObject(x, "acc1_mps2", sd->tri[k].acc1_mps2);
                cJSON_AddNumberToObject(x, "acc2_mps2", sd->tri[k].acc2_mps2);
                cJSON_AddNumberToObject(x, "v_peak_mps", sd->tri[k].v_peak_mps);
                cJSON_AddItemToArray(tr, x);
            }
        }
        if (sd->have_friction) {
            cJSON *pts = cJSON_AddArrayToObject(o, "sweep_points");
            for (size_t k = 0; k < sd->npts; k++) {
                cJSON *x = cJSON_CreateObject();
                cJSON_AddNumberToObject(x, "v_mps", sd->pts[k].v_mps);
                cJSON_AddNumberToObject(x, "F_N", sd->pts[k].F_N);
                cJSON_AddNumberToObject(x, "F_std_N", sd->pts[k].F_std_N);
                cJSON_AddItemToArray(pts, x);
            }
            cJSON *qf = cJSON_AddArrayToObject(o, "quad_fwd"), *qb = cJSON_AddArrayToObject(o, "quad_bwd");
            cJSON *s5 = cJSON_AddArrayToObject(o, "eq15");
            for (int j = 0; j < 3; j++) {
                cJSON_AddItemToArray(qf, num(sd->quad_fwd[j]));
                cJSON_AddItemToArray(qb, num(sd->quad_bwd[j]));
            }
            for (int j = 0; j < 5; j++)
                cJSON_AddItemToArray(s5, num(sd->s[j]));
            cJSON_AddNumberToObject(o, "eq15_rms_steady_N", sd->eq15_rms_steady);
            cJSON_AddNumberToObject(o, "eq15_rms_record_N", sd->eq15_rms_record);
        }
        if (sd->nbrk) {
            cJSON *br = cJSON_AddArrayToObject(o, "breakaway");
            for (size_t k = 0; k < sd->nbrk; k++) {
                cJSON *x = cJSON_CreateObject();
                cJSON_AddNumberToObject(x, "pos_m", sd->brk_pos_m[k]);
                cJSON_AddNumberToObject(x, "dir", sd->brk[k].dir);
                cJSON_AddNumberToObject(x, "F_onset_N", sd->brk[k].F_N);
                cJSON_AddNumberToObject(x, "F_max_N", sd->brk[k].F_max_N);
                cJSON_AddItemToObject(x, "F_first_motion_N", num(sd->brk_first_motion_N[k]));
                cJSON_AddItemToArray(br, x);
            }
        }
        cJSON_AddItemToArray(sides, o);
    }
    if (have_truth) {
        row rows[32];
        size_t m = table_rows(r, t, 1, rows);
        cJSON *cmp = cJSON_AddArrayToObject(root, "comparison");
        for (size_t i = 0; i < m; i++) {
            cJSON *x = cJSON_CreateObject();
            cJSON_AddStringToObject(x, "parameter", rows[i].name);
            cJSON_AddStringToObject(x, "unit", rows[i].unit);
            cJSON_AddItemToObject(x, "identified", num(rows[i].id));
            cJSON_AddItemToObject(x, "true", num(rows[i].tr));
            cJSON_AddItemToObject(x, "error_pct", num(rel_pct(rows[i].id, rows[i].tr)));
            cJSON_AddItemToArray(cmp, x);
        }
    }
    return root;
}

static int write_text(const char *path, const char *text, epsil_error *err)
{
    if (strcmp(path, "-") == 0) {
        fputs(text, stdout);
        fputc('\n', stdout);
        return 0;
    }
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
    int ok = fputs(text, f) >= 0 && fputc('\n', f) != EOF;
    ok = (fclose(f) == 0) && ok;
    if (!ok || rename(tmp, path) != 0) {
        unlink(tmp);
        return epsil_fail(err, -EIO, "%s: write failed", path);
    }
    return 0;
}

static int write_params(const epsil_params *in, const epsil_ident_result *r, const char *path, epsil_error *err)
{
    epsil_params q = *in;
    if (isfinite(r->mass_eq_kg))
        q.controller.mass_eq_kg = r->mass_eq_kg;
    if (isfinite(r->ff_sigma[0])) {
        q.controller.ff_sigma1 = r->ff_sigma[0];
        q.controller.ff_sigma2 = r->ff_sigma[1];
        q.controller.ff_sigma3 = r->ff_sigma[2];
        q.controller.ff_sigma4 = r->ff_sigma[3];
        q.controller.ff_sigma5 = r->ff_sigma[4];
    }
    if (r->have_assist) {
        q.assist.Tmax_Nm = r->assist.Tmax_Nm;
        q.assist.theta_sat_rad = r->assist.theta_sat_rad;
        q.assist.n = fmin(10.0, fmax(1.0, r->assist.n));
        q.assist.k_Nm_per_rad = r->assist.k_Nm_per_rad;
        q.assist.v_ref_mps = r->assist.v_ref_mps;
    }
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
    fprintf(f, "; written by epsil ident: [controller] mass_eq_kg, ff_sigma1..5 and [assist] identified\n");
    if (isfinite(r->Fs_N))
        fprintf(f, "; breakaway friction (mean largest |F| before gross sliding): %.6g N per actuator "
                   "([actuator] Fs_N left unchanged: it describes the plant)\n", r->Fs_N);
    if (isfinite(r->k_act_N_per_A))
        fprintf(f, "; force constant identified: %.6g N/A ([actuator] k_act_N_per_A left unchanged)\n",
                r->k_act_N_per_A);
    for (int s = 0; s < 2; s++)
        if (r->side_valid[s] && r->side[s].nbrk)
            fprintf(f, "; breakaway %s: forward %.6g N, backward %.6g N\n", s ? "right" : "left", r->side[s].brk_fwd_N,
                    r->side[s].brk_bwd_N);
    int rc = epsil_params_write(&q, f);
    int ok = fclose(f) == 0 && rc == 0;
    if (!ok || rename(tmp, path) != 0) {
        unlink(tmp);
        return epsil_fail(err, -EIO, "%s: write failed", path);
    }
    return 0;
}

static int write_plots(const epsil_ident_result *r, const char *dir, epsil_error *err)
{
    if (mkdir(dir, 0777) != 0 && errno != EEXIST)
        return epsil_fail(err, -errno, "%s: cannot create: %s", dir, strerror(errno));
    char path[4096];
    int rc = 0;
    for (int s = 0; s < 2 && rc == 0; s++) {
        const epsil_ident_side *sd = &r->side[s];
        if (!r->side_valid[s] || !sd->have_friction || sd->npts == 0)
            continue;
        double v[EPSIL_IDENT_MAX_POINTS], F[EPSIL_IDENT_MAX_POINTS], vf[200], ff[200], vb[200], fb[200], fe[200],
            ve[200];
        double vmax = 0.0;
        for (size_t k = 0; k < sd->npts; k++) {
            v[k] = sd->pts[k].v_mps;
            F[k] = sd->pts[k].F_N;
            vmax = fmax(vmax, fabs(v[k]));
        }
        epsil_ff_friction e;
        epsil_ff_friction_init(&e, sd->s[0], sd->s[1], sd->s[2], sd->s[3], sd->s[4] > 0 ? sd->s[4] : 1.0);
        for (int k = 0; k < 200; k++) {
            vf[k] = vmax * (k + 1) / 200.0;
            ff[k] = sd->quad_fwd[0] + sd->quad_fwd[1] * vf[k] + sd->quad_fwd[2] * vf[k] * vf[k];
            vb[k] = -vf[k];
            fb[k] = sd->quad_bwd[0] + sd->quad_bwd[1] * vb[k] + sd->quad_bwd[2] * vb[k] * vb[k];
            ve[k] = -vmax + 2.0 * vmax * k / 199.0;
            fe[k] = epsil_ff_friction_steady(&e, ve[k]);
        }
        epsil_plot *pl = epsil_plot_new(900, 600);
        char title[128];
        snprintf(title, sizeof title, "Friction sweep, %s actuator (fig. 56)", s ? "right" : "left");
        epsil_plot_title(pl, title);
        epsil_plot_labels(pl, "rod speed [m/s]", "drive force [N]");
        epsil_plot_scatter(pl, v, F, sd->npts, "plateau means");
        epsil_plot_line(pl, vf, ff, 200, "quadratic fit forward");
        epsil_plot_line(pl, vb, fb, 200, "quadratic fit backward");
        int si = epsil_plot_line(pl, ve, fe, 200, "eq. 15 steady");
        if (si >= 0)
            epsil_plot_style(pl, si, -1, 1, 1.5);
        snprintf(path, sizeof path, "%s/friction_%s.png", dir, s ? "right" : "left");
        rc = epsil_plot_write(pl, path, err);
        epsil_plot_free(pl);
    }
    if (rc == 0 && r->ncurve > 0) {
        epsil_plot *pl = epsil_plot_new(900, 600);
        epsil_plot_title(pl, "Assist curves, direction-averaged, with the eq. 10 fit");
        epsil_plot_labels(pl, "torsion bar angle [rad]", "assist torque at the pinion [N m]");
        double vs[16];
        int nv = 0;
        for (size_t i = 0; i < r->ncurve; i++) {
            int f = 0;
            for (int k = 0; k < nv; k++)
                f |= vs[k] == r->curve_v[i];
            if (!f && nv < 16)
                vs[nv++] = r->curve_v[i];
        }
        for (int k = 0; k < nv; k++) {
            double th[EPSIL_IDENT_MAX_CURVE], a[EPSIL_IDENT_MAX_CURVE], thf[200], af[200], thmax = 0;
            size_t m = 0;
            for (size_t i = 0; i < r->ncurve; i++)
                if (r->curve_v[i] == vs[k]) {
                    th[m] = r->curve_th[i];
                    a[m++] = r->curve_a[i];
                    thmax = fmax(thmax, fabs(r->curve_th[i]));
                }
            char lab[64];
            snprintf(lab, sizeof lab, "%.0f m/s", vs[k]);
            epsil_plot_scatter(pl, th, a, m, lab);
            if (r->have_assist) {
                for (int j = 0; j < 200; j++) {
                    thf[j] = -thmax + 2.0 * thmax * j / 199.0;
                    af[j] = epsil_ident_assist_eval(&r->assist, thf[j], vs[k]);
                }
                epsil_plot_line(pl, thf, af, 200, NULL);
            }
        }
        snprintf(path, sizeof path, "%s/assist.png", dir);
        rc = epsil_plot_write(pl, path, err);
        epsil_plot_free(pl);
    }
    if (rc == 0) {
        for (int s = 0; s < 2 && rc == 0; s++) {
            const epsil_ident_side *sd = &r->side[s];
            if (!r->side_valid[s] || !sd->have_mass)
                continue;
            double acc[EPSIL_IDENT_MAX_TRI], m[EPSIL_IDENT_MAX_TRI];
            for (size_t k = 0; k < sd->ntri; k++) {
                acc[k] = 0.5 * fabs(sd->tri[k].acc1_mps2 - sd->tri[k].acc2_mps2);
                m[k] = sd->tri[k].mass_kg;
            }
            epsil_plot *pl = epsil_plot_new(900, 600);
            epsil_plot_title(pl, s ? "eq. 14 mass per triangle, right actuator" : "eq. 14 mass per triangle, left actuator");
            epsil_plot_labels(pl, "acceleration level [m/s^2]", "equivalent mass [kg]");
            epsil_plot_scatter(pl, acc, m, sd->ntri, "triangles");
            epsil_plot_fit_line(pl, 0.0, sd->mass_kg, "mean");
            snprintf(path, sizeof path, "%s/inertia_%s.png", dir, s ? "right" : "left");
            rc = epsil_plot_write(pl, path, err);
            epsil_plot_free(pl);
        }
    }
    return rc;
}

/* ============================================================ command */

static void usage(FILE *f)
{
    fprintf(f,
        "usage: epsil ident [--params FILE] [--out PARAMS.ini] [--json FILE] [--plots DIR]\n"
        "                   [--procedure all|inertia|friction|breakaway|assist] [--recording RUN]...\n"
        "                   [--save-runs DIR] [--quick] [--cvode] [--fit-vmin MPS]\n"
        "                   [--breakaway-threshold M] [--breakaway-vth MPS]\n"
        "\n"
        "Identification procedures of the thesis (4.2, 3.2.2, 4.4.1) run on the bench (rig-sim, whose\n"
        "parameters are --params scaled by [truth]) or analysed on recorded runs:\n"
        "  inertia    triangular speed profiles with equal slopes at several accelerations,\n"
        "             eq. 14: M = (C1 - C2) / (a1 - a2) from the force on both branches at equal speeds\n"
        "  friction   trapezoidal constant-speed sweeps (denser near zero), steady part averaged,\n"
        "             quadratic regression per direction (fig. 56), eq. 15 s1..s4 by least squares on\n"
        "             the points (s1, the cubic, kept only when it cuts the residual by 10 %%),\n"
        "             s5 by a 1-D search on the record; the force constant k_act from the\n"
        "             driving side's current against its own friction + load cell (report only)\n"
        "  breakaway  from rest, the drive current is ramped until the measured actuator moves, both\n"
        "             directions, several positions; the largest force before gross sliding is\n"
        "             the breakaway force (the force at first motion above 2 um is presliding)\n"
        "  assist     complete EPS, one tie rod loaded by a spring force, the steering robot turns\n"
        "             the wheel sinusoidally at several speeds; assist = rp (F_left + F_right)\n"
        "             - T_tb against the torsion-bar angle T_tb / k1 (T_tb: T_sw minus the column's\n"
        "             nominal inertia, damping and friction; both low-passed at 2 Hz),\n"
        "             direction-averaged (hysteresis out),\n"
        "             eq. 10 (Tmax, theta_sat, n, k, v_ref) by Levenberg-Marquardt\n"
        "Inertia, friction and breakaway use the thesis' fixture: the steering replaced by a light bar;\n"
        "one actuator drives under position control, the other is dragged with zero current and its\n"
        "drive force k_act i - F_loadcell / eta is analysed (roles swapped for the other side). The\n"
        "identified mass is the actuator's moving mass plus the side mass up to the load cell (at the\n"
        "rod): the controller's [controller] mass_eq_kg; friction is eq. 15 in rod speed.\n"
        "\n"
        "  --params FILE       parameter set (default: built-in defaults)\n"
        "  --out FILE          write the parameter set with the identified [controller] mass_eq_kg,\n"
        "                      ff_sigma1..5 and [assist] values (breakaway as a comment)\n"
        "  --json FILE         numbers as JSON ('-' stdout)\n"
        "  --plots DIR         PNG plots (friction sweep, eq. 14 per triangle, assist curves)\n"
        "  --procedure P       one procedure or all (default all)\n"
        "  --recording RUN     analyse a recorded run (CSV/HDF5; repeatable) instead of running the\n"
        "                      bench. The procedure comes from its ident_procedure metadata or from\n"
        "                      --procedure. Columns: act_pos_*_m, current_*_A, tierod_force_*_N (drive\n"
        "                      force = k_act current - load cell / eta), t_s; breakaway needs the\n"
        "                      ident_ramp column; assist needs sw_angle_rad, sw_torque_Nm, speed.\n"
        "  --save-runs DIR     write the procedures' runs (CSV) into DIR\n"
        "  --quick             fewer levels and speeds (for tests)\n"
        "  --cvode             integrate the plant with CVODE (default: fixed 0.1 ms sub-steps)\n"
        "  --fit-vmin MPS      sweep points below this speed stay out of the fits (default 0.02)\n"
        "  --breakaway-threshold M  displacement that counts as motion (default 0.002 m: above the\n"
        "                      presliding displacement of the ball screw, which is far above the\n"
        "                      encoder resolution; the force at first motion above 2 um is also given)\n"
        "  --breakaway-vth MPS speed below which the actuator is still presliding (default 0.002)\n"
        "\n"
        "Exit status: 0 ok, 1 failure, 2 usage.\n");
}

static int parse_pos(const char *opt, const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end || errno || !(v > 0) || !isfinite(v)) {
        fprintf(stderr, "epsil ident: %s needs a positive number, got '%s'\n", opt, s);
        return -1;
    }
    *out = v;
    return 0;
}

int epsil_cmd_ident(int argc, char **argv)
{
    const char *params_path = NULL, *out = NULL, *json = NULL, *plots = NULL, *save = NULL;
    const char *recs[16];
    int nrec = 0;
    epsil_ident_options o;
    epsil_ident_options_default(&o);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int hv = i + 1 < argc;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--params") && hv) {
            params_path = argv[++i];
        } else if (!strcmp(a, "--out") && hv) {
            out = argv[++i];
        } else if (!strcmp(a, "--json") && hv) {
            json = argv[++i];
        } else if (!strcmp(a, "--plots") && hv) {
            plots = argv[++i];
        } else if (!strcmp(a, "--save-runs") && hv) {
            save = argv[++i];
        } else if (!strcmp(a, "--recording") && hv) {
            if (nrec >= 16) {
                fprintf(stderr, "epsil ident: at most 16 --recording runs\n");
                return 2;
            }
            recs[nrec++] = argv[++i];
        } else if (!strcmp(a, "--procedure") && hv) {
            const char *p = argv[++i];
            if (!strcmp(p, "all"))
                o.procedures = EPSIL_IDENT_ALL;
            else if (!strcmp(p, "inertia"))
                o.procedures = EPSIL_IDENT_INERTIA;
            else if (!strcmp(p, "friction"))
                o.procedures = EPSIL_IDENT_FRICTION;
            else if (!strcmp(p, "breakaway"))
                o.procedures = EPSIL_IDENT_BREAKAWAY;
            else if (!strcmp(p, "assist"))
                o.procedures = EPSIL_IDENT_ASSIST;
            else {
                fprintf(stderr, "epsil ident: --procedure must be all, inertia, friction, breakaway or assist, "
                                "got '%s'\n", p);
                return 2;
            }
        } else if (!strcmp(a, "--quick")) {
            o.quick = 1;
        } else if (!strcmp(a, "--cvode")) {
            o.use_cvode = 1;
        } else if (!strcmp(a, "--fit-vmin") && hv) {
            if (parse_pos(a, argv[++i], &o.fit_vmin_mps) < 0)
                return 2;
        } else if (!strcmp(a, "--breakaway-threshold") && hv) {
            if (parse_pos(a, argv[++i], &o.brk_threshold_m) < 0)
                return 2;
        } else if (!strcmp(a, "--breakaway-vth") && hv) {
            if (parse_pos(a, argv[++i], &o.brk_vth_mps) < 0)
                return 2;
        } else {
            fprintf(stderr, "epsil ident: unknown option or missing value: '%s' (epsil ident --help)\n", a);
            return 2;
        }
    }
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_error err = {0};
    if (params_path && epsil_params_load(&p, params_path, &err) < 0) {
        fprintf(stderr, "epsil ident: %s\n", err.msg);
        return 1;
    }
    epsil_ident_result *res = calloc(1, sizeof *res);
    if (!res) {
        fprintf(stderr, "epsil ident: out of memory\n");
        return 1;
    }
    int rc = 0, have_truth = 0;
    epsil_run_table *runs[8] = {0};
    size_t nruns = 0;
    if (nrec > 0) {
        /* inertia first so the friction record fit can use the identified mass */
        static const int order[] = {EPSIL_IDENT_INERTIA, EPSIL_IDENT_FRICTION, EPSIL_IDENT_BREAKAWAY,
                                    EPSIL_IDENT_ASSIST};
        epsil_run_table *tabs[16] = {0};
        int pr[16];
        for (int k = 0; k < nrec && rc == 0; k++) {
            rc = epsil_run_read(recs[k], &tabs[k], &err);
            if (rc == 0) {
                pr[k] = procedure_of(tabs[k], &o, &err);
                if (pr[k] < 0)
                    rc = pr[k];
            }
        }
        for (int oi = 0; oi < 4 && rc >= 0; oi++)
            for (int k = 0; k < nrec && rc >= 0; k++)
                if (pr[k] == order[oi])
                    rc = epsil_ident_analyze_run(tabs[k], &p, &o, res, &err);
        for (int k = 0; k < nrec; k++)
            epsil_run_table_free(tabs[k]);
        if (rc == 0)
            epsil_ident_finish(res);
    } else {
        rc = epsil_ident_bench(&p, &o, res, runs, &nruns, &err);
        have_truth = 1;
    }
    if (rc < 0) {
        fprintf(stderr, "epsil ident: %s\n", err.msg);
        for (size_t k = 0; k < nruns; k++)
            epsil_run_table_free(runs[k]);
        free(res);
        return 1;
    }
    epsil_ident_truth truth;
    epsil_ident_truth_of(&p, &truth);
    int status = 0;
    if (save) {
        if (mkdir(save, 0777) != 0 && errno != EEXIST) {
            fprintf(stderr, "epsil ident: %s: cannot create: %s\n", save, strerror(errno));
            status = 1;
        }
        for (size_t k = 0; k < nruns && !status; k++) {
            char path[4096];
            snprintf(path, sizeof path, "%s/ident_%s_drive%s.csv", save, epsil_run_table_meta(runs[k], "ident_procedure"),
                     epsil_run_table_meta(runs[k], "ident_drive_side"));
            if (epsil_run_write(runs[k], path, &err) < 0) {
                fprintf(stderr, "epsil ident: %s\n", err.msg);
                status = 1;
            }
        }
    }
    for (size_t k = 0; k < nruns; k++)
        epsil_run_table_free(runs[k]);
    cJSON *root = result_json(res, &truth, have_truth);
    if (!json || strcmp(json, "-") != 0)
        print_table(stdout, res, &truth, have_truth);
    if (json) {
        char *txt = cJSON_Print(root);
        if (!txt || write_text(json, txt, &err) < 0) {
            fprintf(stderr, "epsil ident: %s\n", txt ? err.msg : "JSON out of memory");
            status = 1;
        }
        free(txt);
    }
    cJSON_Delete(root);
    if (out && write_params(&p, res, out, &err) < 0) {
        fprintf(stderr, "epsil ident: %s\n", err.msg);
        status = 1;
    }
    if (plots && write_plots(res, plots, &err) < 0) {
        fprintf(stderr, "epsil ident: %s\n", err.msg);
        status = 1;
    }
    free(res);
    return status;
}
