/* epsil diagnose, steering level: the steering model driven by a run's inputs (th1, tie-rod
 * forces, speed -> T_sw, x) over the engine of diagnose.c. This half: the catalogue, the run
 * and its inputs, the simulation, the effects' parameters and the level's interface; the fits
 * are in diagnose_steering_fit.c.
 *
 * Method, per round (greedy, up to opt->max_findings rounds):
 *  1. residual r = measured - simulated on the fit part (first fit_fraction of the run);
 *  2. ranking: for every catalogue effect a finite-difference sensitivity S of the outputs to
 *     its (primary) parameter; the Gauss-Newton share <r,S>^2 / (<S,S> J) says how much of the
 *     noise-weighted cost J the effect can explain to first order. Position ripple uses the
 *     rack-force sensitivity times sin/cos(2 pi x / P) over a grid of periods; delay uses the
 *     output's time derivative;
 *  3. the best candidates are fitted on the fit part: golden section in one parameter (bracket
 *     from the Gauss-Newton step), damped Gauss-Newton for stiction and ripple;
 *  4. each fitted model is simulated over the whole run (so the held-out part continues from the
 *     fit part's state) and scored on the held-out rest; the best significant one is kept;
 *  5. later rounds first polish the earlier one-parameter findings (refit from where they stand),
 *     and refit the two best promising candidates jointly with them (an earlier finding may
 *     have bent to stand in for a later one: a friction 5 % off pulls a fitted assist lag by
 *     a third); each refitted earlier parameter counts as an extra parameter.
 * Cost: J = sum over channels of mean(r^2) / sigma^2, sigma the channel's noise floor from
 * [sensors]; a pure-noise residual gives J ~ 2. The floor test (min_excess) reads the held-out
 * residual with the input sensors' noise through the model taken out (errors in variables:
 * input_noise_floor below). */
#include "analysis/diagnose_steering.h"

#include <stdlib.h>
#include <string.h>

#include "model/steering.h"
#include "signal/stats.h"

const char *const epsil_diag_channel_names[EPSIL_DIAG_NCH] = { "sw_torque_Nm", "rack_pos_m" };
const char *const epsil_diag_var_names[EPSIL_DIAG_NVAR] = {
    "rack_position", "rack_speed", "rack_acceleration", "rack_force", "direction_of_motion",
    "torque_rate"
};

/* ---------- the catalogue ---------- */

/* Each parameter: reported name, plausible range of the value (log-spaced fit where logsp),
 * sensitivity step in the fit space. Relative to the model (epsil_dxs_vars): rack_inertia's
 * range is of the total I2 in multiples of the model's; column_inertia's lower bound is a
 * multiple of the model's I1, its step grows by a tenth of it; coulomb_friction's step by a
 * fifth of Fc; stiction's Fs lies above Fc, its step grows by 0.3 (Fs - Fc). */
const epsil_dx_effect epsil_dxs_effects[EPSIL_FX_COUNT] = {
    [EPSIL_FX_ASSIST_LAG] = { "assist_lag", 1, { { "tau_a_s", 2e-4, 0.5, 0.5, 1 } } },
    [EPSIL_FX_ASSIST_GAIN] = { "assist_gain", 1, { { "scale", 0.1, 5.0, 0.1, 0 } } },
    [EPSIL_FX_RACK_INERTIA] = { "rack_inertia", 1, { { "delta_I2_kgm2", 0.1, 50.0, 0.7, 1 } } },
    [EPSIL_FX_COLUMN_INERTIA] = { "column_inertia", 1, { { "delta_I1_kgm2", -0.9, 1.0, 0.01, 0 } } },
    [EPSIL_FX_COULOMB_FRICTION] = { "coulomb_friction", 1, { { "Fc_N", 0.0, 1e4, 20.0, 0 } } },
    [EPSIL_FX_STICTION] = { "stiction", 2, { { "Fs_N", 0.0, 2e4, 30.0, 0 },
                                             { "vs_m_per_s", 2e-4, 0.05, 0.4, 1 } } },
    [EPSIL_FX_LOAD_FRICTION] = { "load_friction", 1, { { "omega", 0.0, 1.0, 0.05, 0 } } },
    [EPSIL_FX_POSITION_RIPPLE] = { "position_ripple", 3, { { "amplitude_N", 0.0, 1e4, 10.0, 0 },
                                                           { "period_m", 2e-4, 0.5, 0.01, 1 },
                                                           { "phase_rad", -10.0, 10.0, 0.1, 0 } } },
    [EPSIL_FX_TORSION_STIFFNESS] = { "torsion_stiffness", 1, { { "k1_Nm_per_rad", 1.0, 1e5, 0.2, 1 } } },
    [EPSIL_FX_BACKLASH] = { "backlash", 1, { { "width_rad", 0.0, 0.2, 0.005, 0 } } },
    [EPSIL_FX_DELAY] = { "delay", 1, { { "delay_s", 0.0, 0.5, 0.005, 0 } } },
    [EPSIL_FX_PRESLIDING] = { "presliding", 1, { { "sigma0_N_per_m", 10.0, 1e9, 1.0, 1 } } },
    [EPSIL_FX_DIRECTION_ASYMMETRY] = { "direction_asymmetry", 1, { { "offset_N", -5e3, 5e3, 20.0, 0 } } },
    [EPSIL_FX_FRICTION_SCALE] = { "friction_scale", 1, { { "scale", 0.5, 2.0, 0.05, 0 } } },
    [EPSIL_FX_INERTIA_SCALE] = { "inertia_scale", 1, { { "scale", 0.5, 2.0, 0.1, 0 } } },
    [EPSIL_FX_ACTIVE_DAMPING] = { "active_damping", 1, { { "damping_Nms_per_rad", 0.0, 10.0, 0.1, 0 } } },
    [EPSIL_FX_ACTIVE_RETURN] = { "active_return", 1, { { "return_Nm_per_rad", 0.0, 50.0, 0.5, 0 } } },
    /* the extra rack damping's lower bound is minus the model's sigma2 (epsil_dxs_vars) */
    [EPSIL_FX_RACK_VISCOUS_DAMPING] = { "rack_viscous_damping", 1, { { "c_Ns_per_m", 0.0, 2e4, 100.0, 0 } } },
    [EPSIL_FX_TORQUE_SENSOR_GAIN] = { "torque_sensor_gain", 1, { { "gain", 0.5, 2.0, 0.02, 0 } } },
};

static const epsil_dx_catalogue catalogue = { EPSIL_FX_COUNT, epsil_dxs_effects,
                                              epsil_diag_channel_names, epsil_diag_var_names,
                                              NULL, 1 };

/* Selection (method, steps 3-5): each extra parameter must cut the held-out mean square by 2 %
 * more (Occam), a finding that needs earlier ones refitted must cut 2 points more per refitted
 * one; candidates predicted to explain less than 3 % are not fitted; each round ranks anew. */
static const epsil_dx_selection selection = { .occam = 0.02, .refit_gain_pct = 2.0,
                                              .min_explained = 0.03 };

const char *epsil_diag_effect_name(int e)
{
    return e >= 0 && e < EPSIL_FX_COUNT ? epsil_dxs_effects[e].name : "none";
}

int epsil_diag_equivalent(const epsil_params *model, int a, double va, int b, double *vb)
{
    const double rp2 = model->steering.rp_m_per_rad * model->steering.rp_m_per_rad;
    const double d0 = model->assist.damping_Nms_per_rad;
    *vb = va;
    if (a == b)
        return 1;
    if (a == EPSIL_FX_ACTIVE_DAMPING && b == EPSIL_FX_RACK_VISCOUS_DAMPING) {
        *vb = (va - d0) / rp2;
        return 1;
    }
    if (a == EPSIL_FX_RACK_VISCOUS_DAMPING && b == EPSIL_FX_ACTIVE_DAMPING) {
        *vb = d0 + va * rp2;
        return 1;
    }
    return 0;
}

int epsil_diag_effect_from_name(const char *name)
{
    for (int e = 0; e < EPSIL_FX_COUNT; e++)
        if (strcmp(epsil_dxs_effects[e].name, name) == 0)
            return e;
    return -1;
}

static epsil_diag_options defaults(void)
{
    return (epsil_diag_options){ .fit_fraction = 0.6, .min_gain_pct = 10.0, .min_excess = 1.15,
                                 .max_findings = 3, .max_candidates = 6, .nsub = 10,
                                 .fit_decimation = 2, .min_duration_s = 5.0 };
}

void epsil_diag_options_default(epsil_diag_options *o)
{
    *o = defaults();
}

/* ---------- the run ---------- */

static const char *const col_names[9] = { "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m",
    "tierod_force_left_N", "tierod_force_right_N", "vehicle_speed_mps", "tierod_perp_left_N",
    "tierod_perp_right_N" };

static const double *col_ptr(const epsil_diag_run *r, int k)
{
    const double *p[] = { r->t_s, r->sw_angle_rad, r->sw_torque_Nm, r->rack_pos_m,
        r->tierod_force_left_N, r->tierod_force_right_N, r->vehicle_speed_mps,
        r->tierod_perp_left_N, r->tierod_perp_right_N };
    return p[k];
}

int epsil_diag_run_from_table(const epsil_run_table *t, epsil_diag_run *r, epsil_error *err)
{
    for (int k = 0; k < 7; k++)
        if (epsil_run_table_find(t, col_names[k]) < 0)
            return epsil_dx_missing_column(t, col_names[k], "", "", err);
    /* only the columns diagnose reads are checked: a NaN elsewhere does not refuse the run */
    const char *used[10];
    int nu = 0;
    for (int k = 0; k < 9; k++)
        if (epsil_run_table_find(t, col_names[k]) >= 0)
            used[nu++] = col_names[k];
    used[nu] = NULL;
    int rc = epsil_run_validate(t, used, err);
    if (rc < 0)
        return rc;
    memset(r, 0, sizeof *r);
    r->n = t->nrows;
    r->t_s = epsil_run_table_column(t, "t_s");
    r->sw_angle_rad = epsil_run_table_column(t, "sw_angle_rad");
    r->sw_torque_Nm = epsil_run_table_column(t, "sw_torque_Nm");
    r->rack_pos_m = epsil_run_table_column(t, "rack_pos_m");
    r->tierod_force_left_N = epsil_run_table_column(t, "tierod_force_left_N");
    r->tierod_force_right_N = epsil_run_table_column(t, "tierod_force_right_N");
    r->vehicle_speed_mps = epsil_run_table_column(t, "vehicle_speed_mps");
    r->tierod_perp_left_N = epsil_run_table_column(t, "tierod_perp_left_N");
    r->tierod_perp_right_N = epsil_run_table_column(t, "tierod_perp_right_N");
    r->row_line = t->row_line;
    return 0;
}

static void place(const void *run, const char *name, size_t i, char *buf, size_t len)
{
    const epsil_diag_run *r = run;
    if (r->row_line)
        snprintf(buf, len, "column '%s', line %zu", name, r->row_line[i]);
    else
        snprintf(buf, len, "column '%s', sample %zu", name, i);
}

int epsil_diag_run_check(const epsil_diag_run *run, double min_duration_s, epsil_error *err)
{
    for (int k = 0; k < 7; k++)
        if (!col_ptr(run, k))
            return epsil_fail(err, -EINVAL, "missing column '%s'", col_names[k]);
    if ((run->tierod_perp_left_N == NULL) != (run->tierod_perp_right_N == NULL))
        return epsil_fail(err, -EINVAL, "column '%s' without '%s'",
                          run->tierod_perp_left_N ? "tierod_perp_left_N" : "tierod_perp_right_N",
                          run->tierod_perp_left_N ? "tierod_perp_right_N" : "tierod_perp_left_N");
    if (run->n < 3)
        return epsil_fail(err, -EINVAL, "run has %zu samples, too short", run->n);
    /* unit plausibility: the sensors of appendix D cannot read beyond these */
    static const struct { double lim; const char *hint; } lim[9] = {
        [1] = { 25.0, "degrees in a radian column?" },     /* wheel range +-1250 deg = 21.8 rad */
        [2] = { 500.0, "N.mm or N.cm in a N.m column?" },
        [3] = { 0.5, "millimetres in a metre column?" },
        [4] = { 1e5, "kN/N mix-up or load-cell counts?" },
        [5] = { 1e5, "kN/N mix-up or load-cell counts?" },
        [6] = { 120.0, "km/h in a m/s column?" },
    };
    epsil_dx_column cols[9];
    for (int k = 0; k < 9; k++)
        cols[k] = (epsil_dx_column){ col_names[k], col_ptr(run, k), lim[k].lim, lim[k].hint, k };
    epsil_dx_runcheck c = { run->n, cols, 9, place, run, ": value is not finite",
                            ": value is not finite", min_duration_s, 0.01, "diagnose needs",
                            "at most 0.01 s" };
    return epsil_dx_check_run(&c, run->t_s, err);
}

/* ---------- prepared run and simulation ---------- */

/* Simulate samples 0 .. n_end-1 with a step of `stride` samples (outputs at multiples of
 * stride). Fails with -ERANGE when the simulation diverges. */
int epsil_dxs_simulate(epsil_dxs_prep *pp, const epsil_params *p, size_t n_end, int stride,
                       epsil_dxs_sim *o, epsil_error *err)
{
    epsil_steering_model m;
    epsil_steering_model_from_params(&m, p);
    epsil_steering_state s;
    epsil_steering_state_init(&s);
    s.th1_rad = pp->th1[0];
    s.w1_rad_per_s = pp->w1[0];
    s.th2_rad = pp->th1[0];
    s.w2_rad_per_s = pp->w1[0];
    epsil_steering_input in = { 0 };
    in.th1_rad = pp->th1[0];
    in.w1_rad_per_s = pp->w1[0];
    in.a1_rad_per_s2 = pp->a1[0];
    in.F_rack_N = pp->F[0];
    in.F_perp_N = pp->Fp[0];
    in.speed_mps = pp->spd[0];
    epsil_steering_output out;
    epsil_steering_deriv(&m, EPSIL_DRIVE_ANGLE, &s, &in, NULL, &out);
    const double tg = p->effects.torque_sensor_gain; /* what the torque sensor records */
    o->y[0][0] = tg * out.T_sw_Nm;
    o->y[1][0] = out.x_m;
    if (o->v) {
        o->v[0] = out.v_mps;
        o->a[0] = out.a_mps2;
    }
    o->stride = stride;
    double h = pp->dt * stride;
    size_t i = 0;
    for (; i + (size_t)stride < n_end; i += (size_t)stride) {
        in.th1_rad = pp->th1[i];
        in.w1_rad_per_s = pp->w1[i];
        in.a1_rad_per_s2 = pp->a1[i];
        in.F_rack_N = pp->F[i];
        in.F_perp_N = pp->Fp[i];
        in.speed_mps = pp->spd[i];
        epsil_steering_step(&m, EPSIL_DRIVE_ANGLE, &s, &in, h, pp->nsub, &out);
        size_t k = i + (size_t)stride;
        if (!isfinite(out.T_sw_Nm) || !isfinite(out.x_m) || fabs(out.x_m) > 1.0 ||
            fabs(out.T_sw_Nm) > 1e4) {
            pp->nsims++;
            return epsil_fail(err, -ERANGE,
                              "simulation diverges at t = %.4g s (T_sw = %.3g N.m, x = %.3g m): "
                              "check [steering] I1_kgm2, I2_kgm2, k1_Nm_per_rad and "
                              "[friction_rack] sigma0_N_per_m, sigma1_Ns_per_m",
                              (double)k * pp->dt, out.T_sw_Nm, out.x_m);
        }
        o->y[0][k] = tg * out.T_sw_Nm;
        o->y[1][k] = out.x_m;
        if (o->v) {
            o->v[k] = out.v_mps;
            o->a[k] = out.a_mps2;
        }
        if (stride > 1) /* fill between for interpolated uses (delay) */
            for (int c = 0; c < EPSIL_DIAG_NCH; c++)
                for (int j = 1; j < stride; j++)
                    o->y[c][i + j] = o->y[c][i] + (o->y[c][k] - o->y[c][i]) * j / stride;
    }
    o->n = i + 1;
    pp->nsims++;
    return 0;
}

/* ---------- the run prepared ---------- */

static void prep_free(epsil_dxs_prep *pp)
{
    free(pp->th1);
    free(pp->w1);
    free(pp->a1);
    free(pp->F);
    free(pp->Fp);
    free(pp->spd);
}

/* the floor per channel: the output sensor's noise and the input sensors' through the model */
static void set_floor(epsil_dxs_prep *pp)
{
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        pp->sigma_eiv[c] = fmax(hypot(pp->sigma_sensor[c], pp->sigma_prop[c]), c == 0 ? 1e-4 : 1e-6);
        pp->sigma[c] = fmax(hypot(pp->sigma_sensor[c], pp->sigma_guess[c]), c == 0 ? 1e-4 : 1e-6);
        pp->wgt[c] = 1.0 / (pp->sigma[c] * pp->sigma[c]);
    }
}

static int prep_run(epsil_dxs_prep *pp, const epsil_params *model, const epsil_diag_run *run,
                    const epsil_diag_options *opt)
{
    memset(pp, 0, sizeof *pp);
    size_t n = run->n;
    pp->n = n;
    pp->dt = (run->t_s[n - 1] - run->t_s[0]) / (double)(n - 1);
    pp->th1 = malloc(n * sizeof(double));
    pp->w1 = malloc(n * sizeof(double));
    pp->a1 = malloc(n * sizeof(double));
    pp->F = malloc(n * sizeof(double));
    pp->Fp = malloc(n * sizeof(double));
    pp->spd = malloc(n * sizeof(double));
    if (!pp->th1 || !pp->w1 || !pp->a1 || !pp->F || !pp->Fp || !pp->spd)
        return -ENOMEM;
    /* th1 through a zero-phase low-pass, its rate and acceleration by central differences */
    double fc = fmin(opt->angle_cutoff_hz > 0.0 ? opt->angle_cutoff_hz : 10.0, 0.2 / pp->dt);
    pp->angle_cutoff_hz = fc;
    epsil_lowpass4_zero_phase(run->sw_angle_rad, pp->th1, n, fc, pp->dt);
    epsil_derivative(pp->th1, pp->w1, n, pp->dt);
    epsil_derivative(pp->w1, pp->a1, n, pp->dt);
    for (size_t i = 0; i < n; i++) {
        pp->F[i] = run->tierod_force_left_N[i] + run->tierod_force_right_N[i];
        pp->Fp[i] = run->tierod_perp_left_N ? run->tierod_perp_left_N[i] + run->tierod_perp_right_N[i] : 0.0;
        pp->spd[i] = run->vehicle_speed_mps[i];
    }
    pp->have_perp = run->tierod_perp_left_N != NULL;
    /* The forces through a zero-phase low-pass too, at the top of the band where the record
     * stands above the load cells' noise (epsil_band_corner_hz): load-cell noise driven into the model
     * dithers the rack friction the real rack never felt it through (errors in the variables),
     * while the force loop's and the rack's own dynamics that the load cells did record (the
     * ringing of the assist loop, a presliding mode near 50 Hz, 35-50 Hz on the bench) must
     * drive the model as they drove the rack. Measured on generated runs of every effect, family
     * and design (seeds apart from the benchmark's): with the forces at a fixed 60 Hz a clean
     * holds run left the model 9 x the noise floor and a torque sensor gain on holds was named
     * right once in six (six at the angle's 10 Hz); a fixed 10 or 20 Hz lost the thesis' slow
     * assist on the lockstep bench, whose force loop puts real content up to 50 Hz. */
    double fcF = opt->force_cutoff_hz > 0.0
                     ? opt->force_cutoff_hz
                     : epsil_band_corner_hz(pp->F, n, pp->dt, M_SQRT2 * model->sensors.loadcell_noise_N,
                                            fc, 60.0); /* the sum of two load cells */
    fcF = fmin(fcF, 0.2 / pp->dt);
    pp->force_cutoff_hz = fcF;
    epsil_lowpass4_zero_phase(pp->F, pp->F, n, fcF, pp->dt);
    epsil_lowpass4_zero_phase(pp->Fp, pp->Fp, n, fcF, pp->dt);
    epsil_lowpass4_zero_phase(pp->spd, pp->spd, n, fc, pp->dt);
    pp->y[0] = run->sw_torque_Nm;
    pp->y[1] = run->rack_pos_m;
    const epsil_sensors_params *se = &model->sensors;
    double sth2 = se->sw_angle_noise_rad * se->sw_angle_noise_rad + se->sw_angle_res_rad * se->sw_angle_res_rad / 12.0;
    /* the filtered angle keeps about a tenth of the angle noise power in the torque */
    double k1 = model->steering.k1_Nm_per_rad;
    pp->sigma_sensor[0] = se->sw_torque_noise_Nm;
    pp->sigma_sensor[1] = sqrt(se->laser_noise_m * se->laser_noise_m + se->laser_res_m * se->laser_res_m / 12.0);
    pp->sigma_prop[0] = pp->sigma_guess[0] = sqrt(0.1 * k1 * k1 * sth2);
    pp->sigma_prop[1] = pp->sigma_guess[1] = 0.0;
    set_floor(pp);
    pp->nsub = opt->nsub > 0 ? opt->nsub : 10;
    pp->decim = opt->fit_decimation > 0 ? opt->fit_decimation : 1;
    pp->orig = model;
    return 0;
}

static int check_model(const epsil_params *p, epsil_error *err)
{
    /* every numeric parameter finite and within its declared range (params.def) */
    size_t cnt;
    const epsil_param_desc *tab = epsil_params_table(&cnt);
    for (size_t i = 0; i < cnt; i++) {
        if (tab[i].type != EPSIL_PARAM_DOUBLE)
            continue;
        double v = *(const double *)((const char *)p + tab[i].offset);
        if (!isfinite(v) || v < tab[i].lo || v > tab[i].hi)
            return epsil_fail(err, -EINVAL, "parameter [%s] %s = %g outside [%g, %g]",
                              tab[i].section, tab[i].key, v, tab[i].lo, tab[i].hi);
    }
    return 0;
}


/* ---------- the level's interface to the engine ---------- */

typedef struct steer {
    epsil_dxs_prep pp;
    epsil_dxs_fit c;
    epsil_dxs_sim cur, trial;      /* the current model and a candidate over the whole run */
    epsil_dxs_eiv eiv;             /* the input sensors' noise realisations */
    epsil_params tgt;              /* the model eiv.y (the floor test's targets) belong to */
    int tgt_valid;
    double *rb[EPSIL_DIAG_NCH];    /* residuals of the structure analysis */
    double *dir, *trate;           /* its direction of motion and torque rate */
    const epsil_params *model;
    const epsil_diag_run *run;
} steer;

static int retarget(steer *S, const epsil_params *P, double *rnd, double *bias);

static int st_rank(void *lv, const void *m, const int *excluded, epsil_dx_cand *c, int *nc,
                   epsil_error *err)
{
    steer *S = lv;
    (void)err; /* set by the simulation */
    if (epsil_dxs_set_base(&S->c, m) < 0)
        return -ERANGE;
    epsil_dxs_rank(&S->c, m, excluded, S->cur.y[1], c, nc);
    return 0;
}

static int st_fit(void *lv, const epsil_dx_cand *k, const void *m, void *out, double *J)
{
    steer *S = lv;
    epsil_dxs_fit_candidate(&S->c, k, m, out, J);
    return *J < S->c.J0 ? 0 : -1;
}

static int st_heldout(void *lv, const void *m, int current, double *rmse)
{
    steer *S = lv;
    epsil_dxs_prep *pp = &S->pp;
    if (current) {
        epsil_dxs_cost(pp, m, &S->cur, pp->n_fit, pp->n, 1, rmse);
        return 0;
    }
    epsil_error e2 = { 0 };
    if (epsil_dxs_simulate(pp, m, pp->n, 1, &S->trial, &e2) < 0)
        return -1;
    epsil_dxs_cost(pp, m, &S->trial, pp->n_fit, pp->n, 1, rmse);
    return 0;
}

/* Joint refit of a later round's candidate: the earlier findings were fitted before the
 * candidate was in the model and may have bent to stand in for it (a friction a few per cent
 * off pulls a fitted assist lag). Refit the parameter of each earlier one-parameter finding
 * with the candidate in, then the candidate's own (one-parameter effects); each step is kept
 * when it lowers the fit-part cost. refitted[j] says which findings moved. c's base is left at
 * P, as the other candidates' fits expect. */
static void st_refit(void *lv, const void *P, const epsil_diag_result *res, int ecand, void *m,
                     double *Jq, int *refitted)
{
    steer *S = lv;
    epsil_dxs_fit *c = &S->c;
    epsil_params *Q = m;
    for (int j = 0; j < res->nfindings; j++)
        refitted[j] = 0;
    for (int jj = 0; jj <= 2 * res->nfindings + 1; jj++) {
        int j = jj % (res->nfindings + 1);
        int ej = j < res->nfindings ? res->findings[j].effect : ecand;
        if (!epsil_dxs_refittable(ej))
            continue;
        if (epsil_dxs_set_base(c, Q) < 0)
            break;
        epsil_params Q2;
        double J2;
        epsil_dxs_fit_1d(c, ej, Q, 0.0, &Q2, &J2);
        if (J2 < c->J0) {
            *Q = Q2;
            *Jq = J2;
            if (j < res->nfindings)
                refitted[j] = 1;
        }
    }
    epsil_dxs_set_base(c, P);
}

/* Before a later round: each one-parameter finding refitted from where it stands with the
 * others held (its first fit had a wide bracket, and the later findings were not in yet).
 * A refit is kept when it lowers the fit-part cost and does not raise the held-out error; the
 * last finding's held-out figures are then those of the polished model, the next round's
 * start. The next candidates are so credited only with what they explain themselves. */
static void st_polish(void *lv, void *m, epsil_diag_result *res)
{
    steer *S = lv;
    epsil_dxs_prep *pp = &S->pp;
    epsil_params *P = m;
    const size_t n = pp->n, nfit = pp->n_fit;
    epsil_diag_finding *fl = &res->findings[res->nfindings - 1];
    for (int j = 0; j < res->nfindings; j++) {
        int ej = res->findings[j].effect;
        if (!epsil_dxs_refittable(ej))
            continue;
        if (epsil_dxs_set_base(&S->c, P) < 0)
            return;
        epsil_params Q;
        double Jq;
        epsil_dxs_fit_1d(&S->c, ej, P, 0.0, &Q, &Jq);
        if (!(Jq < S->c.J0))
            continue;
        epsil_error e2 = { 0 };
        if (epsil_dxs_simulate(pp, &Q, n, 1, &S->trial, &e2) < 0)
            continue;
        double before[EPSIL_DIAG_NCH], after[EPSIL_DIAG_NCH];
        epsil_dxs_cost(pp, P, &S->cur, nfit, n, 1, before);
        epsil_dxs_cost(pp, &Q, &S->trial, nfit, n, 1, after);
        if (epsil_dx_wrmse(after, pp->wgt) > epsil_dx_wrmse(before, pp->wgt))
            continue;
        *P = Q;
        epsil_dxs_sim t = S->cur;
        S->cur = S->trial;
        S->trial = t;
        epsil_dxs_report(ej, P, S->model, res->findings[j].params);
        memcpy(fl->rmse_heldout_after, after, sizeof after);
        fl->gain_pct = 100.0 * (1.0 - epsil_dx_wrmse(after, pp->wgt) /
                                          epsil_dx_wrmse(fl->rmse_heldout_before, pp->wgt));
    }
}

static void st_report(void *lv, const void *m, epsil_diag_finding *f)
{
    steer *S = lv;
    const epsil_params *P = m;
    epsil_dxs_report(f->effect, P, S->model, f->params);
    if (f->effect == EPSIL_FX_DELAY)
        snprintf(f->channel, sizeof f->channel, "%s", P->effects.delay_channel);
}

static int st_accept(void *lv, int e, const void *m, epsil_error *err)
{
    steer *S = lv;
    (void)e;
    return epsil_dxs_simulate(&S->pp, m, S->pp.n, 1, &S->cur, err);
}

/* The structure analysis: the lag within 0.2 s (every other one at a 1 kHz step), each on its
 * overlap; the spectrum of 5 ms block means (about 200 Hz: the residual's band of interest) at
 * 2048 frequencies. The torque residual is plotted against the rack's position, speed,
 * acceleration and force (catalogue). */
static const epsil_dx_analysis analysis = { .lag_max_s = 0.2, .lag_coarse_dt = 0.002,
                                            .spectrum_block_s = 0.005, .spectrum_nf = 2048 };

static int st_signals(void *lv, const void *m, epsil_dx_signals *s)
{
    steer *S = lv;
    const epsil_dxs_prep *pp = &S->pp;
    const epsil_dxs_sim *o = &S->cur;
    const epsil_params *P = m;
    size_t n = o->n;
    for (size_t i = 0; i < n; i++)
        S->dir[i] = o->v[i] > 1e-4 ? 1.0 : (o->v[i] < -1e-4 ? -1.0 : 0.0);
    epsil_derivative(o->y[0], S->trate, n, pp->dt);
    int dch = epsil_dxs_delay_channel(P);
    double dsamp = dch >= 0 ? P->effects.delay_s / pp->dt : 0.0;
    s->n = n;
    s->a = 0;
    s->b = n;
    s->dt = pp->dt;
    s->t_s = S->run->t_s;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        for (size_t i = 0; i < n; i++)
            S->rb[c][i] = pp->y[c][i] - epsil_dxs_pred_at(o, c, i, dch, dsamp);
        s->res[c] = S->rb[c];
        s->lag_y[c] = pp->y[c]; /* the simulated output, the model's delay aside */
        s->lag_m[c] = o->y[c];
        s->var[c][EPSIL_DIAG_VAR_POS] = S->run->rack_pos_m;
        s->var[c][EPSIL_DIAG_VAR_SPEED] = o->v;
        s->var[c][EPSIL_DIAG_VAR_ACC] = o->a;
        s->var[c][EPSIL_DIAG_VAR_FORCE] = pp->F;
        s->var[c][EPSIL_DIAG_VAR_DIRECTION] = S->dir;
        s->var[c][EPSIL_DIAG_VAR_TORQUE_RATE] = S->trate;
    }
    return 0;
}

static void st_finish(void *lv, const void *m, epsil_diag_result *res)
{
    steer *S = lv;
    res->extended = *(const epsil_params *)m;
    res->nsims = S->pp.nsims;
    res->n_fit = S->pp.n_fit;
    res->angle_cutoff_hz = S->pp.angle_cutoff_hz;
    res->force_cutoff_hz = S->pp.force_cutoff_hz;
}

static void st_describe(void *lv, const epsil_dx_cand *k, const void *m, double J, char *buf,
                        size_t len)
{
    steer *S = lv;
    (void)m;
    snprintf(buf, len, "fit %s: J fit %.4g -> %.4g", epsil_dxs_effects[k->effect].name, S->c.J0, J);
}

static int st_plausible(void *lv, const epsil_diag_finding *f, epsil_diag_rejected *why)
{
    const steer *S = lv;
    return epsil_dxs_plausible(S->model, f, why);
}

/* the held-out rmse of the current model m against the measured outputs with its own input
 * noise bias added (retarget) */
static int st_excess(void *lv, const void *m, double *rmse)
{
    steer *S = lv;
    if (!S->eiv.y[0] || retarget(S, m, NULL, NULL) < 0)
        return -1;
    epsil_dxs_cost_on(&S->pp, (const double *const *)S->eiv.y, m, &S->cur, S->pp.n_fit, S->pp.n,
                      1, rmse);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) /* in units of the input-noise-aware floor */
        rmse[c] *= S->pp.sigma[c] / S->pp.sigma_eiv[c];
    return 0;
}

/* the residual of m driven by realisation k of the input sensors' noise (S->trial: scratch) */
static int st_perturbed(void *lv, const void *m, int k, double *const *res)
{
    steer *S = lv;
    epsil_dxs_prep *pp = &S->pp;
    if (k < 0 || k >= EPSIL_DXS_NEIV || !S->eiv.in[k].th1)
        return -1;
    int cached = S->tgt_valid && memcmp(&S->tgt, m, sizeof S->tgt) == 0;
    return epsil_dxs_eiv_residual(&S->eiv, pp, m, k, cached, &S->trial, res);
}

/* the input-noise bias of m's prediction: the targets (measured + B) less the measured */
static int st_bias(void *lv, const void *m, double *const *out)
{
    steer *S = lv;
    if (!S->eiv.y[0] || retarget(S, m, NULL, NULL) < 0)
        return -1;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        for (size_t i = 0; i < S->pp.n; i++)
            out[c][i] = S->eiv.y[c][i] - S->pp.y[c][i];
    return 0;
}

/* m's prediction into out[c] (scale 1) or less it (scale -1), simulated into S->trial */
static int add_pred(steer *S, const epsil_params *P, double scale, double *const *out)
{
    epsil_error e2 = { 0 };
    if (epsil_dxs_simulate(&S->pp, P, S->pp.n, 1, &S->trial, &e2) < 0)
        return -1;
    int dch = epsil_dxs_delay_channel(P);
    double dsamp = dch >= 0 ? P->effects.delay_s / S->pp.dt : 0.0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        for (size_t i = 0; i < S->pp.n; i++)
            out[c][i] += scale * epsil_dxs_pred_at(&S->trial, c, i, dch, dsamp);
    return 0;
}

/* The hidden-force regressors at m: the response to a unit constant rack force, m with 20 N
 * more of a constant force (direction_asymmetry's offset, as the ranking's slot 3) less m, per
 * newton; and m's prediction less the model's as given (none without findings). Two
 * simulations over the whole run (S->trial: scratch). */
static int st_hidden_force(void *lv, const void *m, double *const *sens, double *const *taken)
{
    steer *S = lv;
    const epsil_params *P = m;
    epsil_params q;
    double ua = P->effects.asymmetry_offset_N + 20.0;
    epsil_dxs_set(EPSIL_FX_DIRECTION_ASYMMETRY, P, S->pp.orig, &ua, &q);
    int dch = epsil_dxs_delay_channel(P);
    double dsamp = dch >= 0 ? P->effects.delay_s / S->pp.dt : 0.0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        for (size_t i = 0; i < S->pp.n; i++) {
            taken[c][i] = epsil_dxs_pred_at(&S->cur, c, i, dch, dsamp);
            sens[c][i] = -taken[c][i];
        }
    if (add_pred(S, &q, 1.0, sens) < 0)
        return -1;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        for (size_t i = 0; i < S->pp.n; i++)
            sens[c][i] /= 20.0;
    if (memcmp(P, S->model, sizeof *P) == 0) {
        for (int c = 0; c < EPSIL_DIAG_NCH; c++)
            memset(taken[c], 0, S->pp.n * sizeof(double));
        return 0;
    }
    return add_pred(S, S->model, -1.0, taken);
}

static const epsil_dx_eiv eiv_hooks = { st_excess, st_perturbed, st_bias };
static const epsil_dx_solver solver = { sizeof(epsil_params), st_rank, st_fit, st_heldout,
    st_refit, st_polish, st_report, st_accept, st_signals, NULL, st_finish, st_describe,
    st_plausible, st_hidden_force };
const epsil_dx_level epsil_dx_steering = { "steering", "diagnose", &catalogue, &analysis,
                                           &selection, &solver, &epsil_dx_report_steering };

const epsil_dx_eiv *epsil_dx_eiv_of(const epsil_dx_level *L)
{
    return L == &epsil_dx_steering ? &eiv_hooks : NULL;
}

/* ---------- the diagnosis ---------- */

static void steer_free(steer *S)
{
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        free(S->rb[ch]);
    free(S->dir);
    free(S->trate);
    epsil_dxs_sim_free(&S->cur);
    epsil_dxs_sim_free(&S->trial);
    epsil_dxs_fit_free(&S->c);
    epsil_dxs_eiv_free(&S->eiv);
    prep_free(&S->pp);
}

static int steer_alloc(steer *S, size_t n)
{
    if (epsil_dxs_fit_alloc(&S->c, n) < 0 || epsil_dxs_sim_alloc(&S->cur, n, 1) < 0 ||
        epsil_dxs_sim_alloc(&S->trial, n, 1) < 0)
        return -ENOMEM;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        if (!(S->rb[ch] = malloc(n * sizeof(double))))
            return -ENOMEM;
    if (!(S->dir = malloc(n * sizeof(double))) || !(S->trate = malloc(n * sizeof(double))))
        return -ENOMEM;
    return 0;
}

/* Errors in variables: the input sensors' noise through the model, from its outputs over
 * EPSIL_DXS_NEIV realisations of that noise added to the recorded inputs (diagnose_steering_
 * fit.c). Where the rack sticks (holds, pre-sliding) the model feels the load cells' noise the
 * real rack never felt and its rack is dithered loose: a bias many times the sensors' noise,
 * which a fitted effect (a heavier rack, more damping) can absorb. The floor test (min_excess,
 * st_excess) therefore reads the held-out residual of the current model against the measured
 * outputs plus that model's own bias, extrapolated to no input noise and low-passed (it follows
 * the holds, seconds long; the low-pass drops most of the realisations' scatter), in units of the
 * floor sqrt(sensor^2 + R^2 + (B / 3)^2): R the random part of the propagated noise, a third of
 * the bias's rms B for the error of the extrapolation (clean generated holds runs: 0.15-0.35 of
 * the bias is left). The fits, the held-out gains and the weights keep the measured outputs and
 * the sensors' floor (pp->sigma: the catalogue's channel balance). */
#define EIV_BIAS_CUTOFF_HZ 2.0
#define EIV_BIAS_KEPT (1.0 / 3.0)
/* the floor test's targets at P (S->cur: P's simulation); rnd, bias: the floor's figures */
static int retarget(steer *S, const epsil_params *P, double *rnd, double *bias)
{
    if (!S->eiv.in[0].th1)
        return -1;
    if (S->tgt_valid && !rnd && memcmp(&S->tgt, P, sizeof *P) == 0)
        return 0; /* the targets are P's already */
    S->tgt_valid = 0;
    int rc = epsil_dxs_eiv_targets(&S->eiv, &S->pp, P, &S->cur, &S->trial, EIV_BIAS_CUTOFF_HZ,
                                   rnd, bias);
    if (rc == 0) {
        S->tgt = *P;
        S->tgt_valid = 1;
    }
    return rc;
}

static int input_noise_floor(steer *S, const epsil_params *P)
{
    epsil_dxs_prep *pp = &S->pp;
    int rc = epsil_dxs_eiv_prepare(&S->eiv, pp, S->run, &S->model->sensors);
    if (rc < 0)
        return rc;
    double rnd[EPSIL_DIAG_NCH], bias[EPSIL_DIAG_NCH];
    if ((rc = retarget(S, P, rnd, bias)) < 0)
        return rc == -ENOMEM ? rc : 0; /* a realisation diverges: the fixed guess stands */
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        pp->sigma_prop[c] = hypot(rnd[c], EIV_BIAS_KEPT * bias[c]);
    set_floor(pp);
    return 0;
}

/* A ringing run: the effect whose spectrum matches the ring (epsil_dxs_ring_match, from the
 * model as given) becomes the first finding and enters the extended model; the time-domain
 * ones, fitted to a residual the ring dominates, follow it (one of the same effect is replaced).
 * The verdict keeps what the signatures flag, the ring now a catalogue effect's. */
static int ring_cause(steer *S, const epsil_params *model, int keep, epsil_diag_result *res)
{
    epsil_diag_unexplained *un = &res->unexplained;
    epsil_diag_finding f;
    double u[EPSIL_DIAG_MAX_PARAMS] = { 0 }, *spec[4] = { 0 };
    size_t nspec = 0;
    for (int k = 0; keep && k < 4; k++)
        if (!(spec[k] = malloc(EPSIL_DXS_RING_NBINS * sizeof(double))))
            keep = 0;
    int rc = epsil_dxs_ring_match(&S->pp, &S->trial, model, un->ring_channel, un->ring_hz, &f, u,
                                  keep ? spec : NULL, &nspec);
    if (rc == 1 && nspec > 0) { /* the spectra for the report's plot */
        res->ring_f_hz = spec[0];
        for (int k = 0; k < 3; k++)
            res->ring_psd_db[k] = spec[k + 1];
        res->ring_nf = nspec;
    } else {
        for (int k = 0; k < 4; k++)
            free(spec[k]);
    }
    if (rc != 1 && rc != 2)
        return rc;
    /* a ring the model makes (in a phase of its own) or a catalogue effect's: what the
     * signatures alone flag is the verdict */
    un->significant = un->flagged_signature;
    const char *ch = epsil_dx_steering.cat->channels[un->ring_channel];
    if (rc == 2) {
        un->ring_in_model = 1;
        snprintf(un->hint, sizeof un->hint, "%s: an oscillation at %.1f Hz (%.3g rms) that the model "
                 "makes too (its own limit cycle, in a phase of its own: the residual holds both); %s",
                 ch, un->ring_hz, un->ring_rms,
                 un->significant ? "the signatures, read with the rings in the residual, flag more"
                                 : "nothing else significant");
        return 0;
    }
    epsil_params ext;
    epsil_dxs_set(f.effect, &res->extended, model, u, &ext);
    res->extended = ext;
    res->nsims = S->pp.nsims;
    int n = 0;
    epsil_diag_finding kept[EPSIL_DIAG_MAX_FINDINGS];
    kept[n++] = f;
    for (int j = 0; j < res->nfindings && n < EPSIL_DIAG_MAX_FINDINGS; j++)
        if (res->findings[j].effect != f.effect)
            kept[n++] = res->findings[j];
    memcpy(res->findings, kept, sizeof kept);
    res->nfindings = n;
    un->ring_effect = f.effect;
    snprintf(un->hint, sizeof un->hint, "%s: the oscillation at %.1f Hz (%.3g rms) is the model's own "
             "limit cycle with %s %.3g (the spectra compared: it rings at %.1f Hz); %s", ch, un->ring_hz,
             un->ring_rms, epsil_dxs_effects[f.effect].name, f.params[0], f.ring_hz,
             un->significant ? "the signatures, read with the ring in the residual, flag more"
                             : "nothing else significant");
    return 0;
}

int epsil_diagnose_steering(const epsil_params *model, const epsil_diag_run *run,
                            const epsil_diag_options *opt_in, epsil_diag_result *res,
                            epsil_error *err)
{
    epsil_dx_begin(res, EPSIL_DIAG_STEERING);
    const epsil_diag_options opt = opt_in ? *opt_in : defaults();
    int rc = epsil_diag_run_check(run, opt.min_duration_s, err);
    if (rc < 0)
        return rc;
    if ((rc = check_model(model, err)) < 0)
        return rc;
    steer S;
    memset(&S, 0, sizeof S);
    S.model = model;
    S.run = run;
    epsil_params P = *model;
    if ((rc = prep_run(&S.pp, model, run, &opt)) < 0)
        goto out;
    size_t n = S.pp.n, nfit = (size_t)(opt.fit_fraction * (double)n);
    if (nfit < 10 || n - nfit < 10) {
        rc = epsil_fail(err, -EINVAL, "fit fraction %.3g leaves no held-out part", opt.fit_fraction);
        goto out;
    }
    S.pp.n_fit = nfit;
    S.c.pp = &S.pp;
    S.c.nfit = nfit;
    S.c.stride = S.pp.decim;
    S.c.err = err;
    if ((rc = steer_alloc(&S, n)) < 0)
        goto out;
    if ((rc = epsil_dxs_simulate(&S.pp, &P, n, 1, &S.cur, err)) < 0)
        goto out;
    if ((rc = input_noise_floor(&S, &P)) < 0)
        goto out;
    epsil_dxs_cost(&S.pp, &P, &S.cur, 0, n, 1, res->baseline_rmse);
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        res->noise[ch] = S.pp.sigma[ch];
    epsil_dx_policy pol = { opt.min_gain_pct, opt.min_excess, opt.max_findings,
                            opt.max_candidates, opt.keep_series, opt.verbose };
    rc = epsil_dx_run(&epsil_dx_steering, &S, &pol, &P, res, err);
    if (rc == 0 && res->unexplained.ring_channel >= 0)
        rc = ring_cause(&S, model, opt.keep_series, res);
out:
    if (rc == -ENOMEM)
        rc = epsil_fail(err, -ENOMEM, "out of memory");
    steer_free(&S);
    if (rc < 0) {
        epsil_diag_result_free(res);
        res->nfindings = 0;
    }
    return rc;
}
