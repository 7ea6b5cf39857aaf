/* epsil diagnose, actuator level: the actuator model driven by a run's recorded drive currents
 * and rod positions predicts what each load cell measures, over the engine of diagnose.c.
 *
 * Model, per side (thesis eq. 17, model/bench.h, all along the rod stroke s):
 *   M s'' = k_act i + A sin(2 pi s / P) - F_fric(s', z) - F_chain / eta - F_stop
 *   m_side q'' = F_chain - F_lc         (q: tie-rod end, p(s): rocker output)
 * solved for the load-cell force:
 *   F_lc = eta(s) (k_act i + A sin(2 pi s / P) - F_fric(s', z) - F_stop(s, s') - M s'') - m_side q''
 *   q'' = p(s)'' - F_lc'' / k_chain       (the chain deflection, F_chain ~ F_lc)
 * with eta, p of the rocker (eq. 1, model/rig.h), the LuGre-type actuator friction of
 * model/actuator.h integrated along the measured rod speed (its unknown initial state fitted
 * per side), the current averaged like the acceleration estimate over the drive's held command
 * ([actuator] current_tau_s), M = [actuator] mass_kg, k_act = [actuator] k_act_N_per_A, A, P =
 * [effects] actuator_ripple_*. The terms are formed at a wide band (speeds and accelerations
 * from the encoder position low-passed at >= 150 Hz), then each passes one zero-phase low-pass
 * at band_hz, like the measured load-cell force: the residual is compared in the band
 * 0..band_hz (noise floor from [sensors]: load cell, current, encoder resolution through those
 * filters). Findings map to the extended model as: actuator_mass -> [actuator] mass_kg +=
 * delta_mass_kg (the rod's translating mass, both sides; the controller's [controller]
 * mass_eq_kg is left as it is and compared in the result), force_constant -> [actuator]
 * k_act_N_per_A, actuator_ripple -> [effects] actuator_ripple_amplitude_N/_period_m (phase 0,
 * as rig-sim applies it), actuator_friction (scale) -> [actuator] Fc_N, Fs_N, visc_Ns_per_m,
 * quad_Ns2_per_m2 each multiplied by scale (vs_m_per_s, sigma0, sigma1 kept), the way rig-sim
 * applies [truth] act_friction_scale (model/bench.c).
 *
 * Method:
 *  1. every recorded signal passes one zero-phase low-pass (4th-order Butterworth forward and
 *     backward, band_hz); rod speed and acceleration are central differences of the filtered
 *     encoder position; the load-cell force is predicted from the filtered current and rod
 *     motion. The prediction is linear in k_act, M and the ripple amplitude A: F = k Ak + M Am +
 *     A eta sin(2 pi s / P) + rest, so fits are weighted linear least squares (both load cells,
 *     weights 1 / noise floor^2), the ripple period P by a scan of sin/cos projections over a
 *     grid of periods fine enough to keep the phase over the rod span, then a golden-section
 *     refinement of the phase-0 model ([effects] has no phase); the friction scale c enters the
 *     bristle law nonlinearly (z' = v - sigma0 |v| z / (c g)): Gauss-Newton, the friction
 *     re-integrated along the rod speed at c and c + h, the difference one more regressor of the
 *     linear fit, to convergence;
 *  2. ranking: the share of the fit-part cost each effect alone removes (once, rank_once);
 *  3. greedy rounds (the engine's): every effect not yet found is fitted jointly with those
 *     found on the first fit_fraction of the run and scored on the held-out rest; the best is
 *     kept when its held-out cut is at least min_gain_pct and the held-out error before it
 *     exceeds the noise floor by min_excess. The findings report the final joint fit.
 * Alignment details that matter at the noise floor (each ~1 N on the generator's plant): the
 * drive current is averaged with the kernel of the central second difference (current_tri),
 * the tie-rod end's acceleration includes the chain deflection (q'' = p'' - F''/k_chain), and
 * the unknown initial bristle state of each side is a linear nuisance parameter of every fit.
 * A short guard at both ends (filter edges) is not scored. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/diagnose_actuator.h"

/* ---------- the catalogue ---------- */

/* Each parameter: reported name and the plausible range of the model value the finding sets
 * (mass: the total mass_kg; friction: the scale of the model's friction). */
const epsil_dx_effect epsil_dxa_effects[EPSIL_AFX_COUNT] = {
    [EPSIL_AFX_ACTUATOR_MASS] = { "actuator_mass", 1, { { "delta_mass_kg", 0.01, 1e4, 0, 0 } } },
    [EPSIL_AFX_FORCE_CONSTANT] = { "force_constant", 1, { { "k_act_N_per_A", 1.0, 1e5, 0, 0 } } },
    [EPSIL_AFX_ACTUATOR_RIPPLE] = { "actuator_ripple", 2, { { "amplitude_N", 0.0, 1e4, 0, 0 },
                                                            { "period_m", 1e-5, 1.0, 0, 0 } } },
    [EPSIL_AFX_ACTUATOR_FRICTION] = { "actuator_friction", 1, { { "scale", 0.05, 20.0, 0, 0 } } },
};

const char *const epsil_dact_channel_names[EPSIL_DIAG_NCH] = { "tierod_force_left_N",
                                                               "tierod_force_right_N" };
const char *const epsil_dact_var_names[EPSIL_DIAG_NVAR] = {
    "rod_position", "rod_speed", "rod_acceleration", "current", "direction_of_motion",
    "position_periodic"
};
/* what a residual correlating most with each variable suggests; then what a lag does */
static const char *const why[EPSIL_DIAG_NVAR + 1] = {
    "a position-dependent force (rocker geometry, ripple, end stops)",
    "friction of the actuator (its level: actuator_friction; else its law)",
    "inertia or chain dynamics",
    "the force constant or the drive (current sensor gain/offset)",
    "direction-dependent friction of the actuator (Coulomb level)",
    "a force periodic in the rod position (ripple)",
    "; the load cells and the model are shifted in time",
};
const char *const epsil_dact_required_columns[] = {
    "t_s", "current_left_A", "current_right_A", "act_pos_left_m", "act_pos_right_m",
    "tierod_force_left_N", "tierod_force_right_N", NULL
};

static const epsil_dx_catalogue catalogue = { EPSIL_AFX_COUNT, epsil_dxa_effects,
                                              epsil_dact_channel_names, epsil_dact_var_names,
                                              why, 2 };

/* Selection: the candidates are the effects not yet found in the order of the ranking of each
 * effect alone (made once), all fitted; the best held-out cut is kept (no parameter charge: the
 * fits are joint, every found parameter refitted with the candidate). */
static const epsil_dx_selection selection = { .min_explained = -INFINITY, .rank_once = 1 };

const char *epsil_dact_effect_name(int e)
{
    return e >= 0 && e < EPSIL_AFX_COUNT ? epsil_dxa_effects[e].name : "none";
}

int epsil_dact_effect_from_name(const char *name)
{
    for (int e = 0; e < EPSIL_AFX_COUNT; e++)
        if (name && strcmp(name, epsil_dxa_effects[e].name) == 0)
            return e;
    return -1;
}

static epsil_dact_options defaults(void)
{
    return (epsil_dact_options){ .fit_fraction = 0.6, .min_gain_pct = 10.0, .min_excess = 1.15,
                                 .max_findings = EPSIL_DACT_MAX_FINDINGS, .band_hz = 40.0,
                                 .min_duration_s = 5.0, .period_min_m = 1e-3,
                                 .period_max_m = 0.05 };
}

void epsil_dact_options_default(epsil_dact_options *o)
{
    *o = defaults();
}

/* ---------- the run ---------- */

static void place(const void *run, const char *name, size_t i, char *buf, size_t len)
{
    const epsil_dact_run *r = run;
    const char *src = r->source ? r->source : "run";
    if (r->row_line)
        snprintf(buf, len, "%s:%zu: column '%s'", src, r->row_line[i], name);
    else
        snprintf(buf, len, "%s: row %zu: column '%s'", src, i + 1, name);
}

static const double *col_of(const epsil_dact_run *r, int k)
{
    switch (k) {
    case 0: return r->t_s;
    case 1: return r->current_A[0];
    case 2: return r->current_A[1];
    case 3: return r->act_pos_m[0];
    case 4: return r->act_pos_m[1];
    case 5: return r->tierod_force_N[0];
    default: return r->tierod_force_N[1];
    }
}

/* The run's columns to check; with a model, the limits of its units (the drive cannot exceed
 * its current limit, the rod its end stops), checked side by side, row by row. */
static void run_columns(const epsil_dact_run *run, const epsil_params *model, epsil_dx_column *cols,
                        epsil_dx_runcheck *c)
{
    double lim[3] = { 0, 0, 0 };
    if (model) {
        lim[0] = 1.5 * model->actuator.i_max_A + 10.0 * model->sensors.current_noise_A + 0.1;
        lim[1] = 1.5 * model->rig.stroke_max_m;
        lim[2] = 1.5 * model->sensors.loadcell_range_N + 1.0;
    }
    static const char *const hint[3] = { "mA in an A column?", "millimetres in a metre column?",
                                         "kN/N mix-up or counts?" };
    cols[0] = (epsil_dx_column){ "t_s", run->t_s, 0.0, NULL, -1 };
    for (int k = 1; k < 7; k++) /* current, rod position, force; left, right */
        cols[k] = (epsil_dx_column){ epsil_dact_required_columns[k], col_of(run, k),
                                     lim[(k - 1) / 2], hint[(k - 1) / 2], (k - 1) % 2 };
    *c = (epsil_dx_runcheck){ run->n, cols, 7, place, run, " is NaN", " is infinite", 0.0, 0.005,
                              "the actuator level needs", "at most 5 ms" };
}

int epsil_dact_run_from_table(const epsil_run_table *t, epsil_dact_run *r, epsil_error *err)
{
    memset(r, 0, sizeof *r);
    for (int k = 0; epsil_dact_required_columns[k]; k++)
        if (epsil_run_table_find(t, epsil_dact_required_columns[k]) < 0)
            return epsil_dx_missing_column(t, epsil_dact_required_columns[k],
                                           "; the actuator level needs current, rod position and "
                                           "load-cell force per side",
                                           " (the actuator level needs t_s, current_*_A, "
                                           "act_pos_*_m, tierod_force_*_N)", err);
    r->n = t->nrows;
    r->t_s = epsil_run_table_column(t, "t_s");
    r->current_A[0] = epsil_run_table_column(t, "current_left_A");
    r->current_A[1] = epsil_run_table_column(t, "current_right_A");
    r->act_pos_m[0] = epsil_run_table_column(t, "act_pos_left_m");
    r->act_pos_m[1] = epsil_run_table_column(t, "act_pos_right_m");
    r->tierod_force_N[0] = epsil_run_table_column(t, "tierod_force_left_N");
    r->tierod_force_N[1] = epsil_run_table_column(t, "tierod_force_right_N");
    r->row_line = t->row_line;
    r->source = t->source;
    epsil_dx_column cols[7];
    epsil_dx_runcheck c;
    run_columns(r, NULL, cols, &c);
    return epsil_dx_check_values(&c, err);
}

int epsil_dact_run_check(const epsil_dact_run *run, const epsil_params *model,
                         double min_duration_s, epsil_error *err)
{
    for (int k = 0; k < 7; k++)
        if (!col_of(run, k))
            return epsil_fail(err, -EINVAL, "missing column '%s'", epsil_dact_required_columns[k]);
    if (run->n < 10)
        return epsil_fail(err, -EINVAL, "%s: %zu samples, too short", run->source ? run->source : "run",
                          run->n);
    epsil_dx_column cols[7];
    epsil_dx_runcheck c;
    run_columns(run, model, cols, &c);
    c.min_duration_s = min_duration_s;
    return epsil_dx_check_run(&c, run->t_s, err);
}

/* ---------- the level's interface to the engine ---------- */

typedef struct act {
    prep pp;
    const epsil_dact_options *opt;
    const epsil_params *model;
    const epsil_dact_run *run;
    theta t0;                      /* the model as given, its initial bristle states fitted */
    unsigned S;                    /* the effects found */
    double *mod[2], *res[2], *dir[2]; /* the structure analysis' signals */
} act;

/* ranking: the share of the fit-part cost each effect alone removes */
static int ac_rank(void *lv, const void *m, const int *excluded, epsil_dx_cand *c, int *nc,
                   epsil_error *err)
{
    act *A = lv;
    (void)excluded;
    (void)err;
    double J0 = epsil_dxa_fit_cost(&A->pp, m);
    J0 *= J0;
    for (int e = 0; e < EPSIL_AFX_COUNT; e++) {
        theta t;
        double ex = 0;
        if (epsil_dxa_fit_set(&A->pp, 1u << e, m, A->opt, &t) == 0) {
            double J = epsil_dxa_fit_cost(&A->pp, &t);
            ex = J0 > 0 ? 1.0 - J * J / J0 : 0.0;
        }
        c[e] = (epsil_dx_cand){ e, ex, 0.0, -1, 0.0 };
    }
    *nc = EPSIL_AFX_COUNT;
    return 0;
}

/* every candidate fitted jointly with those found */
static int ac_fit(void *lv, const epsil_dx_cand *k, const void *m, void *out, double *J)
{
    act *A = lv;
    *J = 0.0;
    if (epsil_dxa_fit_set(&A->pp, A->S | (1u << k->effect), m, A->opt, out) < 0 || !epsil_dxa_theta_valid(out))
        return -1;
    return 0;
}

static int ac_heldout(void *lv, const void *m, int current, double *rmse)
{
    act *A = lv;
    (void)current;
    epsil_dxa_rmse(&A->pp, m, A->pp.nfit, A->pp.i1, rmse);
    return 0;
}

static void ac_report(void *lv, const void *m, epsil_diag_finding *f)
{
    act *A = lv;
    const theta *t = m;
    double *v = f->params;
    switch (f->effect) {
    case EPSIL_AFX_ACTUATOR_MASS: v[0] = t->M - A->t0.M; break;
    case EPSIL_AFX_FORCE_CONSTANT: v[0] = t->k; break;
    case EPSIL_AFX_ACTUATOR_FRICTION: v[0] = t->c; break;
    default: v[0] = t->A; v[1] = t->P; break;
    }
}

static int ac_accept(void *lv, int e, const void *m, epsil_error *err)
{
    act *A = lv;
    (void)m;
    (void)err;
    A->S |= 1u << e;
    return 0;
}

/* The structure analysis on the scored range: the lag within 50 ms, all lags on one window;
 * the spectrum at every bin; both sides' residuals plotted against rod position, speed,
 * acceleration and current (catalogue). */
static const epsil_dx_analysis analysis = { .lag_max_s = 0.05, .lag_fixed_window = 1,
                                            .spectrum_floor = -1.0 };

static int ac_signals(void *lv, const void *m, epsil_dx_signals *s)
{
    act *A = lv;
    prep *pp = &A->pp;
    const theta *t = m;
    epsil_dxa_ensure(pp, t);
    s->n = pp->n;
    s->a = pp->i0;
    s->b = pp->i1;
    s->dt = pp->dt;
    s->t_s = A->run->t_s;
    for (int c = 0; c < 2; c++) {
        for (size_t i = 0; i < pp->n; i++) {
            A->mod[c][i] = epsil_dxa_predict(pp, c, i, t);
            A->res[c][i] = pp->F[c][i] - A->mod[c][i];
            A->dir[c][i] = (pp->v[c][i] > 0) - (pp->v[c][i] < 0);
        }
        s->res[c] = A->res[c];
        s->lag_y[c] = pp->F[c];
        s->lag_m[c] = A->mod[c];
        s->var[c][EPSIL_DACT_VAR_POS] = pp->s[c];
        s->var[c][EPSIL_DACT_VAR_SPEED] = pp->v[c];
        s->var[c][EPSIL_DACT_VAR_ACC] = pp->a[c];
        s->var[c][EPSIL_DACT_VAR_CURRENT] = pp->cur[c];
        s->var[c][EPSIL_DACT_VAR_DIRECTION] = A->dir[c];
    }
    return 0;
}

/* the residual's best position period (both sides) */
static void ac_structure(void *lv, const void *m, epsil_diag_structure *st)
{
    act *A = lv;
    double P, amp;
    double ex = epsil_dxa_ripple_scan(&A->pp, m, A->pp.i0, A->pp.i1, A->opt->period_min_m,
                            A->opt->period_max_m, &P, &amp);
    st->periodic_period_m = P;
    st->periodic_amplitude_N = amp;
    for (int c = 0; c < 2; c++)
        st->corr[c][EPSIL_DACT_VAR_PERIODIC] = sqrt(ex > 0 ? ex : 0);
}

/* the findings' final joint fit, the extended model, the inertia compensation check */
static void ac_finish(void *lv, const void *m, epsil_diag_result *res)
{
    act *A = lv;
    const theta *cur = m;
    for (int i = 0; i < res->nfindings; i++)
        ac_report(A, cur, &res->findings[i]);
    res->extended = *A->model;
    epsil_dxa_set_extended(&res->extended, cur, A->S);
    res->controller_mass_eq_kg = A->model->controller.mass_eq_kg;
    res->model_mass_kg = A->t0.M;
    res->found_mass_kg = (A->S & B_M) ? cur->M : NAN;
}

static void ac_describe(void *lv, const epsil_dx_cand *k, const void *m, double J, char *buf,
                        size_t len)
{
    const theta *t = m;
    (void)lv;
    (void)J;
    snprintf(buf, len, "%s: k %.6g M %.5g A %.4g P %.5g c %.5g", epsil_dxa_effects[k->effect].name, t->k, t->M,
             t->A, t->P, t->c);
}

static const epsil_dx_solver solver = { sizeof(theta), ac_rank, ac_fit, ac_heldout, NULL, NULL,
    ac_report, ac_accept, ac_signals, ac_structure, ac_finish, ac_describe, NULL,
    NULL };
const epsil_dx_level epsil_dx_actuator = { "actuator", "diagnose actuator", &catalogue, &analysis,
                                           &selection, &solver, &epsil_dx_report_actuator };

/* ---------- the diagnosis ---------- */

static void act_free(act *A)
{
    for (int c = 0; c < 2; c++) {
        free(A->mod[c]);
        free(A->res[c]);
        free(A->dir[c]);
    }
    epsil_dxa_prep_free(&A->pp);
}

/* the baseline: the model as given (its initial bristle states fitted), in band and unfiltered */
static void baseline(act *A, epsil_diag_result *res)
{
    prep *pp = &A->pp;
    const theta *t0 = &A->t0;
    epsil_dxa_rmse(pp, t0, pp->i0, pp->i1, res->baseline_rmse);
    for (int c = 0; c < 2; c++) {
        res->noise[c] = pp->sigma[c];
        double s = 0; /* unfiltered load cell against the model (same filtered motion terms) */
        for (size_t i = pp->i0; i < pp->i1; i++) {
            double f = epsil_dxa_predict(pp, c, i, t0) + t0->k * pp->eta[c][i] * (A->run->current_A[c][i] - pp->cur[c][i]);
            double r = A->run->tierod_force_N[c][i] - f;
            s += r * r;
        }
        res->baseline_rmse_raw[c] = sqrt(s / (double)(pp->i1 - pp->i0));
    }
}

int epsil_diagnose_actuator(const epsil_params *model, const epsil_dact_run *run,
                            const epsil_dact_options *opt_in, epsil_diag_result *res,
                            epsil_error *err)
{
    epsil_dx_begin(res, EPSIL_DIAG_ACTUATOR);
    const epsil_dact_options opt = opt_in ? *opt_in : defaults();
    int rc = epsil_dact_run_check(run, model, opt.min_duration_s, err);
    if (rc < 0)
        return rc;
    act A;
    memset(&A, 0, sizeof A);
    A.opt = &opt;
    A.model = model;
    A.run = run;
    if ((rc = epsil_dxa_prep_run(&A.pp, model, run, &opt, err)) < 0)
        goto out;
    size_t n = A.pp.n, nfit = (size_t)(opt.fit_fraction * (double)n);
    if (nfit < A.pp.i0 + 100 || A.pp.i1 < nfit + 100) {
        rc = epsil_fail(err, -EINVAL, "fit fraction %.3g leaves no fit or held-out part",
                        opt.fit_fraction);
        goto out;
    }
    A.pp.nfit = nfit;
    res->band_hz = opt.band_hz;
    res->n_fit = nfit;
    for (int c = 0; c < 2; c++)
        if (!(A.mod[c] = malloc(n * sizeof(double))) || !(A.res[c] = malloc(n * sizeof(double))) ||
            !(A.dir[c] = malloc(n * sizeof(double)))) {
            rc = epsil_fail(err, -ENOMEM, "out of memory");
            goto out;
        }
    A.t0 = A.pp.th0;
    if (epsil_dxa_fit_gn(&A.pp, 0, &A.t0) < 0)
        A.t0 = A.pp.th0;
    baseline(&A, res);
    theta cur = A.t0;
    epsil_dx_policy pol = { opt.min_gain_pct, opt.min_excess, opt.max_findings, EPSIL_AFX_COUNT,
                            opt.keep_series, opt.verbose };
    rc = epsil_dx_run(&epsil_dx_actuator, &A, &pol, &cur, res, err);
out:
    act_free(&A);
    if (rc < 0) {
        epsil_diag_result_free(res);
        res->nfindings = 0;
    }
    return rc;
}
