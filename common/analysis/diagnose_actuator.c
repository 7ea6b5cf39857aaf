/* epsil diagnose, actuator level. See diagnose_actuator.h.
 *
 * Method:
 *  1. every recorded signal passes one zero-phase low-pass (4th-order Butterworth forward and
 *     backward, band_hz); rod speed and acceleration are central differences of the filtered
 *     encoder position; the load-cell force is predicted from the filtered current and rod
 *     motion (the model of the header). The prediction is linear in k_act, M and the ripple
 *     amplitude A: F = k Ak + M Am + A eta sin(2 pi s / P) + rest, so fits are weighted linear
 *     least squares (both load cells, weights 1 / noise floor^2), the ripple period P by a scan
 *     of sin/cos projections over a grid of periods fine enough to keep the phase over the rod
 *     span, then a golden-section refinement of the phase-0 model ([effects] has no phase); the
 *     friction scale c (actuator_friction) by Gauss-Newton: the friction re-integrated along the
 *     rod speed at c and c + h, the difference one more regressor of the linear fit, to
 *     convergence;
 *  2. ranking: the share of the fit-part cost each effect alone removes;
 *  3. greedy rounds (up to max_findings): every effect not yet found is fitted jointly with
 *     those found on the first fit_fraction of the run and scored on the held-out rest; the best
 *     is kept when its held-out cut is at least min_gain_pct and the held-out error before it
 *     exceeds the noise floor by min_excess. The findings report the final joint fit.
 * Alignment details that matter at the noise floor (each ~1 N on the generator's plant): the
 * drive current is averaged with the kernel of the central second difference (current_tri),
 * the tie-rod end's acceleration includes the chain deflection (q'' = p'' - F''/k_chain), and
 * the unknown initial bristle state of each side is a linear nuisance parameter of every fit.
 * A short guard at both ends (filter edges) is not scored. */
#include "analysis/diagnose_actuator.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "model/actuator.h"
#include "model/rig.h"
#include "signal/stats.h"
#include "analysis/diagnose.h"

/* ---------- names ---------- */

typedef struct afxdef {
    const char *name;
    int np;
    const char *pn[EPSIL_DACT_MAX_PARAMS];
} afxdef;

static const afxdef AFX[EPSIL_AFX_COUNT] = {
    [EPSIL_AFX_ACTUATOR_MASS] = { "actuator_mass", 1, { "delta_mass_kg" } },
    [EPSIL_AFX_FORCE_CONSTANT] = { "force_constant", 1, { "k_act_N_per_A" } },
    [EPSIL_AFX_ACTUATOR_RIPPLE] = { "actuator_ripple", 2, { "amplitude_N", "period_m" } },
    [EPSIL_AFX_ACTUATOR_FRICTION] = { "actuator_friction", 1, { "scale" } },
};

const char *const epsil_dact_channel_names[EPSIL_DACT_NCH] = { "tierod_force_left_N",
                                                               "tierod_force_right_N" };
const char *const epsil_dact_var_names[EPSIL_DACT_NVAR] = {
    "rod_position", "rod_speed", "rod_acceleration", "current", "direction_of_motion",
    "position_periodic"
};
const char *const epsil_dact_required_columns[] = {
    "t_s", "current_left_A", "current_right_A", "act_pos_left_m", "act_pos_right_m",
    "tierod_force_left_N", "tierod_force_right_N", NULL
};

const char *epsil_dact_effect_name(int e)
{
    return e >= 0 && e < EPSIL_AFX_COUNT ? AFX[e].name : "none";
}

int epsil_dact_effect_from_name(const char *name)
{
    for (int e = 0; e < EPSIL_AFX_COUNT; e++)
        if (name && strcmp(name, AFX[e].name) == 0)
            return e;
    return -1;
}

void epsil_dact_options_default(epsil_dact_options *o)
{
    memset(o, 0, sizeof *o);
    o->fit_fraction = 0.6;
    o->min_gain_pct = 10.0;
    o->min_excess = 1.15;
    o->max_findings = EPSIL_DACT_MAX_FINDINGS;
    o->band_hz = 40.0;
    o->min_duration_s = 5.0;
    o->period_min_m = 1e-3;
    o->period_max_m = 0.05;
}

/* ---------- input ---------- */

static void where(const epsil_dact_run *r, size_t i, char *buf, size_t len)
{
    if (r->row_line)
        snprintf(buf, len, "%s:%zu", r->source ? r->source : "run", r->row_line[i]);
    else
        snprintf(buf, len, "%s: row %zu", r->source ? r->source : "run", i + 1);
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

int epsil_dact_run_from_table(const epsil_run_table *t, epsil_dact_run *r, epsil_error *err)
{
    const char *src = t->source ? t->source : "run";
    memset(r, 0, sizeof *r);
    for (int k = 0; epsil_dact_required_columns[k]; k++) {
        const char *name = epsil_dact_required_columns[k];
        if (epsil_run_table_find(t, name) >= 0)
            continue;
        const char *us = strrchr(name, '_');
        size_t stem = us ? (size_t)(us - name) : strlen(name);
        for (size_t c = 0; c < t->ncols; c++)
            if (strncmp(t->names[c], name, stem) == 0 && t->names[c][stem] == '_')
                return epsil_fail(err, -EINVAL, "%s: column '%s' has the wrong unit or name: "
                                  "expected '%s' (SI; the actuator level needs %s)", src,
                                  t->names[c], name, "current, rod position and load-cell force per side");
        return epsil_fail(err, -EINVAL, "%s: missing column '%s' (the actuator level needs t_s, "
                          "current_*_A, act_pos_*_m, tierod_force_*_N)", src, name);
    }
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
    char w[320];
    for (int k = 0; k < 7; k++) {
        const double *c = col_of(r, k);
        for (size_t i = 0; i < r->n; i++)
            if (!isfinite(c[i])) {
                where(r, i, w, sizeof w);
                return epsil_fail(err, -EINVAL, "%s: column '%s' is %s", w,
                                  epsil_dact_required_columns[k], isnan(c[i]) ? "NaN" : "infinite");
            }
    }
    return 0;
}

int epsil_dact_run_check(const epsil_dact_run *run, const epsil_params *model,
                         double min_duration_s, epsil_error *err)
{
    char w[320];
    for (int k = 0; k < 7; k++)
        if (!col_of(run, k))
            return epsil_fail(err, -EINVAL, "missing column '%s'", epsil_dact_required_columns[k]);
    if (run->n < 10)
        return epsil_fail(err, -EINVAL, "%s: %zu samples, too short", run->source ? run->source : "run",
                          run->n);
    for (int k = 0; k < 7; k++) {
        const double *c = col_of(run, k);
        for (size_t i = 0; i < run->n; i++)
            if (!isfinite(c[i])) {
                where(run, i, w, sizeof w);
                return epsil_fail(err, -EINVAL, "%s: column '%s' is %s", w,
                                  epsil_dact_required_columns[k], isnan(c[i]) ? "NaN" : "infinite");
            }
    }
    /* unit plausibility: the drive cannot exceed its limit, the rod its end stops */
    const double ilim = 1.5 * model->actuator.i_max_A + 10.0 * model->sensors.current_noise_A + 0.1;
    const double slim = 1.5 * model->rig.stroke_max_m;
    const double flim = 1.5 * model->sensors.loadcell_range_N + 1.0;
    for (int c = 0; c < EPSIL_DACT_NCH; c++)
        for (size_t i = 0; i < run->n; i++) {
            const char *what = NULL, *hint = NULL;
            double v = 0, lim = 0;
            int k = 0;
            if (fabs(run->current_A[c][i]) > ilim) {
                v = run->current_A[c][i], lim = ilim, k = 1 + c, hint = "mA in an A column?";
            } else if (fabs(run->act_pos_m[c][i]) > slim) {
                v = run->act_pos_m[c][i], lim = slim, k = 3 + c, hint = "millimetres in a metre column?";
            } else if (fabs(run->tierod_force_N[c][i]) > flim) {
                v = run->tierod_force_N[c][i], lim = flim, k = 5 + c, hint = "kN/N mix-up or counts?";
            }
            if (hint) {
                what = epsil_dact_required_columns[k];
                where(run, i, w, sizeof w);
                return epsil_fail(err, -EINVAL, "%s: column '%s': |%g| beyond %g (%s)", w, what, v,
                                  lim, hint);
            }
        }
    const double *t = run->t_s;
    double dt = (t[run->n - 1] - t[0]) / (double)(run->n - 1);
    for (size_t i = 1; i < run->n; i++) {
        double d = t[i] - t[i - 1];
        if (!(d > 0.0)) {
            where(run, i, w, sizeof w);
            return epsil_fail(err, -EINVAL, "%s: column 't_s': time not strictly increasing", w);
        }
        if (fabs(d - dt) > 0.01 * dt) {
            where(run, i, w, sizeof w);
            return epsil_fail(err, -EINVAL, "%s: column 't_s': non-uniform sampling (step %.6g s, "
                              "mean %.6g s)", w, d, dt);
        }
    }
    if (t[run->n - 1] - t[0] < min_duration_s)
        return epsil_fail(err, -EINVAL, "run lasts %.4g s, the actuator level needs at least %.4g s",
                          t[run->n - 1] - t[0], min_duration_s);
    if (dt > 0.005)
        return epsil_fail(err, -EINVAL, "column 't_s': step %.4g s too coarse (at most 5 ms)", dt);
    return 0;
}

/* ---------- signal helpers ---------- */

/* the zero-phase low-pass and the derivative are signal/stats.h's, the correlation diagnose.h's */

/* Gaussian elimination with partial pivoting, n <= 6; returns -1 if singular */
static int solve(int n, double A[6][6], double *b, double *x)
{
    for (int c = 0; c < n; c++) {
        int p = c;
        for (int r = c + 1; r < n; r++)
            if (fabs(A[r][c]) > fabs(A[p][c]))
                p = r;
        if (!(fabs(A[p][c]) > 1e-300))
            return -1;
        if (p != c) {
            for (int k = 0; k < n; k++) {
                double t = A[c][k];
                A[c][k] = A[p][k];
                A[p][k] = t;
            }
            double t = b[c];
            b[c] = b[p];
            b[p] = t;
        }
        for (int r = c + 1; r < n; r++) {
            double f = A[r][c] / A[c][c];
            for (int k = c; k < n; k++)
                A[r][k] -= f * A[c][k];
            b[r] -= f * b[c];
        }
    }
    for (int r = n - 1; r >= 0; r--) {
        double s = b[r];
        for (int k = r + 1; k < n; k++)
            s -= A[r][k] * x[k];
        x[r] = s / A[r][r];
    }
    for (int r = 0; r < n; r++)
        if (!isfinite(x[r]))
            return -1;
    return 0;
}

/* ---------- the model on a run ---------- */

typedef struct theta {
    double k, M, A, P;
    double c;       /* actuator friction scale (Fc, Fs, visc, quad together; 1 = the model's) */
    double z0[2];   /* initial bristle state per side (nuisance) */
} theta;

typedef struct prep {
    size_t n, i0, i1, nfit;
    double dt;
    double *s[2], *v[2], *a[2], *cur[2], *F[2], *eta[2];
    double *Ak[2], *Am[2], *rest[2], *Z[2];
    double *sw[2];         /* rod position, wide band (model nonlinearities) */
    double *vw[2];         /* rod speed, wide band (the friction's argument) */
    double *Ff[2], *dFf[2]; /* LP(-eta F_fric) at scale fr_c (z0 = 0) and its derivative in the scale */
    double fr_c;           /* scale the friction columns and Z hold (< 0: none yet) */
    epsil_actuator_model am; /* the model's actuator (nominal friction) */
    double *rip[2];        /* LP(eta sin(2 pi s_w / rip_P)): the ripple basis at rip_P */
    double rip_P;
    double *work;          /* n scratch */
    double fc, fw;         /* residual band, wide band */
    double sigma[2], wgt[2];
    double z_prior;        /* weight of the prior z0 = 0 (1 / (breakaway / sigma0)^2) */
    double span_m;
    theta th0;
    double *buf;
} prep;

static void prep_free(prep *p)
{
    free(p->buf);
    memset(p, 0, sizeof *p);
}

/* noise power gains: G0 of a white sample through the band filter, G2 of a white position
 * sample through the wide filter, twice differentiated, then the band filter */
static int filter_gains(double fc, double fw, double dt, double *G0, double *G2)
{
    size_t L = (size_t)(40.0 / (fc * dt)) + 64;
    double *x = calloc(3 * L, sizeof *x);
    if (!x)
        return -ENOMEM;
    double *y = x + L, *d = y + L;
    x[L / 2] = 1.0;
    int rc = epsil_lowpass4_zero_phase(x, y, L, fc, dt);
    double g0 = 0, g2 = 0;
    for (size_t i = 0; i < L; i++)
        g0 += y[i] * y[i];
    memset(x, 0, L * sizeof *x);
    x[L / 2] = 1.0;
    if (rc == 0)
        rc = epsil_lowpass4_zero_phase(x, y, L, fw, dt);
    epsil_derivative(y, d, L, dt);
    epsil_derivative(d, x, L, dt);
    if (rc == 0)
        rc = epsil_lowpass4_zero_phase(x, y, L, fc, dt);
    for (size_t i = 2; i + 2 < L; i++)
        g2 += y[i] * y[i];
    *G0 = g0;
    *G2 = g2;
    free(x);
    return rc;
}

/* The drive current between samples: a first-order loop (tau) on a command held over each
 * sample step, each sample taken at the end of a hold. The rod acceleration from the central
 * second difference of the position is the triangular average of the true acceleration over
 * +-dt; the current is averaged with the same kernel so that k i and M s'' stay aligned (with a
 * fast loop this is (i_k + i_k+1) / 2: the held current leads its sample by half a step). */
static double current_tri(const double *i, size_t n, size_t k, double dt, double tau)
{
    double r = tau > 0 ? exp(-dt / tau) : 0.0;
    if (r > 0.9 || k == 0 || k + 1 >= n)
        return i[k];
    double W = tau * dt - tau * tau * (1.0 - r);        /* int_0^dt (dt - u) e^-u/tau du */
    double V = tau * tau * (1.0 - r) - tau * dt * r;    /* int_0^dt u e^-u/tau du */
    double c1 = (i[k + 1] - i[k] * r) / (1.0 - r);      /* command held after sample k */
    double c0 = (i[k] - i[k - 1] * r) / (1.0 - r);      /* command held before it */
    double d2 = dt * dt;
    return 0.5 * c1 + (i[k] - c1) * W / d2 + 0.5 * c0 + (i[k - 1] - c0) * V / d2;
}

/* The actuator friction along the run at scale c of the model's Fc, Fs, visc, quad (as rig-sim
 * applies [truth] act_friction_scale): Ff = LP(-eta F_fric) from z0 = 0, dFf its derivative in c
 * (forward difference), and Z the regressor of the unknown initial bristle state. The bristle
 * state starts unknown (a hold before the run leaves it anywhere within the breakaway level).
 * Along a given speed z' = v - lambda(t) z is linear in z, so z = z_p + z0 Phi with z_p from
 * z0 = 0 and Phi = exp(-int lambda), and the friction sigma0 z + sigma1 z' + f_v is linear in z0:
 * Z = -eta (sigma0 - sigma1 lambda) Phi, a nuisance parameter of every fit (one per side).
 * Cached: a no-op when the columns already hold c. Returns 0 or -ENOMEM (columns unchanged). */
static int fric_cols(prep *pp, double c)
{
    if (c < 1e-3)
        c = 1e-3;
    if (pp->fr_c == c)
        return 0;
    const size_t n = pp->n;
    const double dt = pp->dt, h = 1e-4 * c;
    epsil_actuator_model mc[2] = { pp->am, pp->am };
    for (int k = 0; k < 2; k++) {
        double f = k == 0 ? c : c + h;
        mc[k].Fc_N *= f;
        mc[k].Fs_N *= f;
        mc[k].visc_Ns_per_m *= f;
        mc[k].quad_Ns2_per_m2 *= f;
    }
    const epsil_actuator_model *am = &mc[0], *ah = &mc[1];
    double *F0 = malloc(3 * n * sizeof *F0);
    if (!F0)
        return -ENOMEM;
    double *D0 = F0 + n, *Z0 = D0 + n;
    for (int side = 0; side < 2; side++) {
        const double *sw = pp->vw[side], *eta = pp->eta[side];
        double z = 0.0, zh = 0.0, Phi = 1.0;
        for (size_t i = 0; i < n; i++) {
            double v = sw[i];
            double Ffr = epsil_actuator_friction(am, z, v);
            double Ffh = epsil_actuator_friction(ah, zh, v);
            double g = epsil_actuator_g(am, v);
            double lam = g > 1e-9 ? am->sigma0_N_per_m * fabs(v) / g : 0.0;
            F0[i] = -eta[i] * Ffr;
            D0[i] = -eta[i] * (Ffh - Ffr) / h;
            Z0[i] = -eta[i] * (am->sigma0_N_per_m - am->sigma1_Ns_per_m * lam) * Phi;
            if (i + 1 < n) {
                double vm = 0.5 * (v + sw[i + 1]), gm = epsil_actuator_g(am, vm);
                z = epsil_actuator_z_update(am, z, vm, dt);
                zh = epsil_actuator_z_update(ah, zh, vm, dt);
                if (gm > 1e-9)
                    Phi *= exp(-am->sigma0_N_per_m * fabs(vm) / gm * dt);
                if (Phi < 1e-300)
                    Phi = 0.0;
            }
        }
        if (epsil_lowpass4_zero_phase(F0, F0, n, pp->fc, dt) < 0 || epsil_lowpass4_zero_phase(D0, D0, n, pp->fc, dt) < 0 ||
            epsil_lowpass4_zero_phase(Z0, Z0, n, pp->fc, dt) < 0) {
            free(F0);
            return -ENOMEM;
        }
        memcpy(pp->Ff[side], F0, n * sizeof *F0);
        memcpy(pp->dFf[side], D0, n * sizeof *D0);
        memcpy(pp->Z[side], Z0, n * sizeof *Z0);
    }
    free(F0);
    pp->fr_c = c;
    return 0;
}

static int prep_run(prep *pp, const epsil_params *model, const epsil_dact_run *run,
                    const epsil_dact_options *opt, epsil_error *err)
{
    memset(pp, 0, sizeof *pp);
    size_t n = run->n;
    pp->n = n;
    pp->dt = (run->t_s[n - 1] - run->t_s[0]) / (double)(n - 1);
    const double dt = pp->dt;
    double fc = opt->band_hz > 0 ? opt->band_hz : 40.0;
    if (fc > 0.3 / dt)
        fc = 0.3 / dt;
    double fw = fmin(0.3 / dt, fmax(150.0, 2.0 * fc));
    pp->fc = fc;
    pp->fw = fw;
    enum { NARR = 15 };
    pp->buf = malloc(((size_t)NARR * 2 + 3) * n * sizeof(double));
    if (!pp->buf)
        return epsil_fail(err, -ENOMEM, "out of memory");
    double *b = pp->buf;
    for (int c = 0; c < 2; c++) {
        double **arr[NARR] = { &pp->s[c], &pp->v[c], &pp->a[c], &pp->cur[c], &pp->F[c], &pp->eta[c],
                               &pp->Ak[c], &pp->Am[c], &pp->rest[c], &pp->sw[c], &pp->rip[c], &pp->Z[c],
                               &pp->vw[c], &pp->Ff[c], &pp->dFf[c] };
        for (int k = 0; k < NARR; k++) {
            *arr[k] = b;
            b += n;
        }
    }
    double *tmp = b, *tmp2 = b + n;
    pp->work = b + 2 * n;
    pp->rip_P = -1.0;
    pp->fr_c = -1.0;
    epsil_rig_geom g;
    int rc = epsil_rig_geom_from_params(&g, &model->rig, err);
    if (rc < 0)
        return rc;
    epsil_rig_kin_prep kp;
    epsil_rig_kin_prepare(&g, &kp);
    epsil_actuator_model_from_params(&pp->am, model);
    const epsil_actuator_model am = pp->am;
    const double m_side = model->rig.side_mass_kg, smax = model->rig.stroke_max_m;
    const double kstop = model->rig.rod_stop_N_per_m, cstop = model->rig.rod_stop_Ns_per_m;
    const double kch = model->rig.k_chain_N_per_m;
    double smin_all = INFINITY, smax_all = -INFINITY, eta2 = 0.0;
    for (int c = 0; c < 2; c++) {
        /* wide band: the model's terms at the run's own bandwidth; each term then passes the
         * band filter once, like the measured force */
        double *sw = pp->sw[c], *vw = pp->vw[c], *aw = pp->a[c], *eta = pp->eta[c];
        if (epsil_lowpass4_zero_phase(run->act_pos_m[c], sw, n, fw, dt) < 0)
            return epsil_fail(err, -ENOMEM, "out of memory");
        epsil_derivative(sw, vw, n, dt);
        epsil_derivative(vw, aw, n, dt);
        const double slim = 1.1 * smax;
        for (size_t i = 0; i < n; i++) {
            double s = sw[i];
            epsil_rig_kin k;
            epsil_rig_kin_of_rod_prep(&kp, s > slim ? slim : (s < -slim ? -slim : s), &k);
            eta[i] = k.eta;
            tmp[i] = k.tierod_pos_m;
            smin_all = fmin(smin_all, s);
            smax_all = fmax(smax_all, s);
            eta2 += k.eta * k.eta;
        }
        epsil_derivative(tmp, tmp2, n, dt);
        epsil_derivative(tmp2, tmp, n, dt); /* p'' */
        /* the tie-rod end lags the rocker by the chain deflection F_chain / k_chain (F_chain ~
         * the load-cell force): q'' = p'' - F''/k_chain */
        if (epsil_lowpass4_zero_phase(run->tierod_force_N[c], tmp2, n, fw, dt) < 0 || !(pp->work))
            return epsil_fail(err, -ENOMEM, "out of memory");
        epsil_derivative(tmp2, pp->work, n, dt);
        epsil_derivative(pp->work, tmp2, n, dt);
        for (size_t i = 0; i < n; i++)
            tmp[i] -= tmp2[i] / kch;
        for (size_t i = 0; i < n; i++) {
            double s = sw[i], v = vw[i];
            double pen = fabs(s) - smax, Fst = 0.0;
            if (pen > 0.0) {
                Fst = kstop * pen + cstop * fabs(v) * (s * v > 0.0);
                Fst = s > 0.0 ? Fst : -Fst;
            }
            pp->Ak[c][i] = eta[i] * current_tri(run->current_A[c], n, i, dt, am.current_tau_s);
            pp->Am[c][i] = -eta[i] * aw[i];
            pp->rest[c][i] = -eta[i] * Fst - m_side * tmp[i]; /* the friction: fric_cols */
        }
        if (epsil_lowpass4_zero_phase(pp->Ak[c], pp->Ak[c], n, fc, dt) < 0 || epsil_lowpass4_zero_phase(pp->Am[c], pp->Am[c], n, fc, dt) < 0 ||
            epsil_lowpass4_zero_phase(pp->rest[c], pp->rest[c], n, fc, dt) < 0 ||
            epsil_lowpass4_zero_phase(run->tierod_force_N[c], pp->F[c], n, fc, dt) < 0 ||
            epsil_lowpass4_zero_phase(run->current_A[c], pp->cur[c], n, fc, dt) < 0 ||
            epsil_lowpass4_zero_phase(run->act_pos_m[c], pp->s[c], n, fc, dt) < 0)
            return epsil_fail(err, -ENOMEM, "out of memory");
        /* the variables of the structure analysis, in band */
        epsil_derivative(pp->s[c], pp->v[c], n, dt);
        epsil_derivative(pp->v[c], aw, n, dt);
    }
    if (fric_cols(pp, 1.0) < 0)
        return epsil_fail(err, -ENOMEM, "out of memory");
    pp->span_m = smax_all - smin_all;
    eta2 /= (double)(2 * n);
    double G0, G2;
    if (filter_gains(fc, fw, dt, &G0, &G2) < 0)
        return epsil_fail(err, -ENOMEM, "out of memory");
    const epsil_sensors_params *S = &model->sensors;
    double sq = S->encoder_res_m / sqrt(12.0);
    double eta_r = sqrt(eta2);
    double var = G0 * (S->loadcell_noise_N * S->loadcell_noise_N +
                       pow(am.k_act_N_per_A * eta_r * S->current_noise_A, 2)) +
                 G2 * pow(sq * (eta_r * am.mass_kg + m_side / eta_r), 2);
    double sig = sqrt(var);
    if (!(sig > 1e-6))
        sig = 1e-6;
    for (int c = 0; c < 2; c++) {
        pp->sigma[c] = sig;
        pp->wgt[c] = 1.0 / (sig * sig);
    }
    size_t guard = (size_t)ceil(fmax(0.1, 3.0 / fc) / dt);
    if (2 * guard + 20 > n)
        return epsil_fail(err, -EINVAL, "run of %zu samples too short for the filter guard", n);
    pp->i0 = guard;
    pp->i1 = n - guard;
    {
        double zs = fmax(fmax(am.Fs_N, am.Fc_N), 1.0) / am.sigma0_N_per_m;
        pp->z_prior = 1.0 / (zs * zs);
    }
    pp->th0 = (theta){ am.k_act_N_per_A, am.mass_kg, am.ripple_amplitude_N, am.ripple_period_m, 1.0,
                       { 0, 0 } };
    return 0;
}

/* the band-filtered ripple basis at period P (cached) */
static void ripple_cols(prep *pp, double P)
{
    if (pp->rip_P == P)
        return;
    for (int c = 0; c < 2; c++) {
        for (size_t i = 0; i < pp->n; i++)
            pp->rip[c][i] = pp->eta[c][i] * sin(2.0 * M_PI * pp->sw[c][i] / P);
        if (epsil_lowpass4_zero_phase(pp->rip[c], pp->rip[c], pp->n, pp->fc, pp->dt) < 0)
            for (size_t i = 0; i < pp->n; i++) /* no memory: unfiltered */
                pp->rip[c][i] = pp->eta[c][i] * sin(2.0 * M_PI * pp->sw[c][i] / P);
    }
    pp->rip_P = P;
}

/* the model's load-cell force (band-filtered); the ripple basis must be cached at t->P */
static inline double predict(const prep *pp, int c, size_t i, const theta *t)
{
    double f = t->k * pp->Ak[c][i] + t->M * pp->Am[c][i] + pp->rest[c][i] + t->z0[c] * pp->Z[c][i] +
               pp->Ff[c][i] + (t->c - pp->fr_c) * pp->dFf[c][i]; /* exact: ensure() */
    if (t->A != 0.0)
        f += t->A * pp->rip[c][i];
    return f;
}

static void ensure(prep *pp, const theta *t)
{
    if (t->A != 0.0)
        ripple_cols(pp, t->P);
    fric_cols(pp, t->c); /* no memory: the linear correction in c stays */
}

/* per-channel rmse over [a, b) */
static void rmse_range(prep *pp, const theta *t, size_t a, size_t b, double *rmse)
{
    ensure(pp, t);
    for (int c = 0; c < 2; c++) {
        double s = 0;
        for (size_t i = a; i < b; i++) {
            double r = pp->F[c][i] - predict(pp, c, i, t);
            s += r * r;
        }
        rmse[c] = b > a ? sqrt(s / (double)(b - a)) : 0.0;
    }
}

static double wrmse(prep *pp, const double *rmse)
{
    double J = 0;
    for (int c = 0; c < 2; c++)
        J += rmse[c] * rmse[c] * pp->wgt[c];
    return sqrt(J / 2.0);
}

static double fit_cost(prep *pp, const theta *t)
{
    double r[2];
    rmse_range(pp, t, pp->i0, pp->nfit, r);
    return wrmse(pp, r);
}

enum { B_K = 1u << EPSIL_AFX_FORCE_CONSTANT, B_M = 1u << EPSIL_AFX_ACTUATOR_MASS,
       B_R = 1u << EPSIL_AFX_ACTUATOR_RIPPLE, B_F = 1u << EPSIL_AFX_ACTUATOR_FRICTION };

/* Linear least squares on the fit part for the parameters in S (k, M, A at the period t->P, and
 * one Gauss-Newton step in the friction scale c, linearised at t->c) and the initial bristle
 * states (always, with a weak prior of zero at the breakaway scale); the others keep their
 * values in t. Returns 0, or -1 when singular. */
static int fit_linear(prep *pp, unsigned S, theta *t)
{
    int nr = 0, idx[6];
    if (S & B_K)
        idx[nr++] = 0;
    if (S & B_M)
        idx[nr++] = 1;
    if (S & B_R)
        idx[nr++] = 2;
    if (S & B_F)
        idx[nr++] = 3;
    idx[nr++] = 4;
    idx[nr++] = 5;
    if ((S & B_R) || t->A != 0.0)
        ripple_cols(pp, t->P);
    fric_cols(pp, t->c); /* linearisation point (no memory: the previous one, corrected) */
    const double c0 = pp->fr_c;
    double A[6][6] = { { 0 } }, bv[6] = { 0 }, x[6] = { 0 };
    const int fr[4] = { !!(S & B_K), !!(S & B_M), !!(S & B_R), !!(S & B_F) };
    const double val[4] = { t->k, t->M, t->A, t->c - c0 };
    for (int c = 0; c < 2; c++) {
        const double w = pp->wgt[c];
        for (size_t i = pp->i0; i < pp->nfit; i++) {
            double rb = (S & B_R) || t->A != 0.0 ? pp->rip[c][i] : 0.0;
            double full[6] = { pp->Ak[c][i], pp->Am[c][i], rb, pp->dFf[c][i],
                               c == 0 ? pp->Z[0][i] : 0.0, c == 1 ? pp->Z[1][i] : 0.0 };
            double y = pp->F[c][i] - pp->rest[c][i] - pp->Ff[c][i];
            for (int j = 0; j < 4; j++)
                if (!fr[j])
                    y -= val[j] * full[j];
            double phi[6];
            for (int j = 0; j < nr; j++)
                phi[j] = full[idx[j]];
            for (int j = 0; j < nr; j++) {
                bv[j] += w * phi[j] * y;
                for (int l = 0; l < nr; l++)
                    A[j][l] += w * phi[j] * phi[l];
            }
        }
    }
    A[nr - 2][nr - 2] += pp->z_prior;
    A[nr - 1][nr - 1] += pp->z_prior;
    if (solve(nr, A, bv, x) < 0)
        return -1;
    for (int j = 0; j < nr; j++) {
        switch (idx[j]) {
        case 0: t->k = x[j]; break;
        case 1: t->M = x[j]; break;
        case 2: t->A = x[j]; break;
        case 3: t->c = c0 + x[j]; break;
        default: t->z0[idx[j] - 4] = x[j]; break;
        }
    }
    return 0;
}

/* Scan of the ripple period: share of the weighted residual (at t, on [a, b), every 4th
 * sample) that eta (a sin + b cos)(2 pi s / P) explains, over the period grid. */
static double ripple_scan(prep *pp, const theta *t, size_t a, size_t b, double Pmin,
                          double Pmax, double *Pbest, double *Abest)
{
    const size_t st = 4;
    size_t m = 0;
    for (size_t i = a; i < b; i += st)
        m++;
    double *r = malloc(2 * m * sizeof *r);
    if (!r) {
        *Pbest = Pmin;
        *Abest = 0;
        return 0.0;
    }
    ensure(pp, t);
    double rr = 0;
    for (int c = 0; c < 2; c++) {
        size_t j = 0;
        for (size_t i = a; i < b; i += st, j++) {
            r[c * m + j] = pp->F[c][i] - predict(pp, c, i, t);
            rr += pp->wgt[c] * r[c * m + j] * r[c * m + j];
        }
    }
    double span = pp->span_m > 1e-4 ? pp->span_m : 1e-4;
    double best = 0.0;
    *Pbest = Pmin;
    *Abest = 0.0;
    int npts = 0;
    /* a ripple is told from a position trend only over at least one period of travel */
    const double Ptop = fmin(Pmax, span);
    for (double P = Pmin; P <= Ptop && npts < 6000; P *= 1.0 + P / (8.0 * span), npts++) {
        double ss = 0, cc = 0, sc = 0, rs = 0, rc = 0;
        for (int c = 0; c < 2; c++) {
            const double w = pp->wgt[c];
            size_t j = 0;
            const double vmax = 0.6 * pp->fc * P; /* ripple frequency |v| / P inside the band */
            for (size_t i = a; i < b; i += st, j++) {
                if (fabs(pp->v[c][i]) > vmax)
                    continue;
                double ph = 2.0 * M_PI * pp->sw[c][i] / P, e = pp->eta[c][i];
                double sn = e * sin(ph), cs = e * cos(ph), y = r[c * m + j];
                ss += w * sn * sn;
                cc += w * cs * cs;
                sc += w * sn * cs;
                rs += w * y * sn;
                rc += w * y * cs;
            }
        }
        double det = ss * cc - sc * sc;
        if (!(det > 1e-12 * ss * cc))
            continue;
        double xa = (rs * cc - rc * sc) / det, xb = (rc * ss - rs * sc) / det;
        double ex = xa * rs + xb * rc;
        if (ex > best) {
            best = ex;
            *Pbest = P;
            *Abest = hypot(xa, xb);
        }
    }
    free(r);
    return rr > 0 ? best / rr : 0.0;
}

/* fit_linear, iterated to convergence in the friction scale when S holds it (Gauss-Newton: the
 * friction columns re-integrated at each new scale) */
static int fit_gn(prep *pp, unsigned S, theta *t)
{
    if (!(S & B_F))
        return fit_linear(pp, S, t);
    for (int it = 0; it < 12; it++) {
        double c0 = t->c;
        if (fit_linear(pp, S, t) < 0 || !isfinite(t->c))
            return -1;
        t->c = fmin(fmax(t->c, 0.5 * c0), 2.0 * c0); /* a step of at most x2 */
        if (fabs(t->c - c0) < 1e-6 * c0)
            break;
    }
    return 0;
}

/* Fit the set S jointly (from the values in t0; effects outside S keep them). */
static int fit_set(prep *pp, unsigned S, const theta *t0, const epsil_dact_options *opt,
                   theta *out)
{
    theta t = *t0;
    if (!(S & B_R)) {
        if (fit_gn(pp, S, &t) < 0)
            return -1;
        *out = t;
        return 0;
    }
    /* ripple: the others without any ripple, the scan on that residual, then the phase-0 model
     * refined in P by golden section within one grid step each way (the friction scale held at
     * its value without ripple), then everything in S together */
    t.A = 0.0;
    if (fit_gn(pp, S & ~B_R, &t) < 0)
        return -1;
    const unsigned Sg = S & ~B_F;
    double P, Ascan;
    ripple_scan(pp, &t, pp->i0, pp->nfit, opt->period_min_m, opt->period_max_m, &P, &Ascan);
    double span = pp->span_m > 1e-4 ? pp->span_m : 1e-4;
    double h = fmin(1.5 * P / (8.0 * span), 0.5);
    /* within the scanned range: with a few mm of travel the step is wide, and a refinement that
     * left the range (a 118 mm "ripple" on a clean weave60 with 3 mm of rod travel) fitted a
     * slow position trend, which no ripple of the ball screw is */
    const double Ptop = fmin(opt->period_max_m, span);
    double lo = log(fmax(P / (1.0 + h), opt->period_min_m)), hi = log(fmin(P * (1.0 + h), fmax(Ptop, P)));
    const double gr = 0.5 * (sqrt(5.0) - 1.0);
    theta ta = t, tb = t;
    double x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo);
    ta.P = exp(x1);
    tb.P = exp(x2);
    int ra = fit_linear(pp, Sg, &ta), rb = fit_linear(pp, Sg, &tb);
    double f1 = ra < 0 ? INFINITY : fit_cost(pp, &ta), f2 = rb < 0 ? INFINITY : fit_cost(pp, &tb);
    for (int it = 0; it < 40; it++) {
        if (f1 < f2) {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - gr * (hi - lo);
            ta = t;
            ta.P = exp(x1);
            f1 = fit_linear(pp, Sg, &ta) < 0 ? INFINITY : fit_cost(pp, &ta);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + gr * (hi - lo);
            tb = t;
            tb.P = exp(x2);
            f2 = fit_linear(pp, Sg, &tb) < 0 ? INFINITY : fit_cost(pp, &tb);
        }
    }
    theta tf = t;
    tf.P = exp(0.5 * (lo + hi));
    if (fit_gn(pp, S, &tf) < 0)
        return -1;
    *out = tf;
    return 0;
}

static int theta_valid(const theta *t)
{
    return t->k >= 1.0 && t->k <= 1e5 && t->M >= 0.01 && t->M <= 1e4 && t->A >= 0.0 && t->A <= 1e4 &&
           t->P >= 1e-5 && t->P <= 1.0 && t->c >= 0.05 && t->c <= 20.0 &&
           isfinite(t->k + t->M + t->A + t->P + t->c);
}

/* ---------- structure ---------- */

static void structure(prep *pp, const theta *t, const epsil_dact_options *opt,
                      epsil_dact_structure *st, double *res_out[2])
{
    memset(st, 0, sizeof *st);
    size_t n = pp->n, a = pp->i0, b = pp->i1;
    double *r = malloc(n * sizeof *r), *var = malloc(n * sizeof *var), *mod = malloc(n * sizeof *mod);
    if (!r || !var || !mod) {
        free(r);
        free(var);
        free(mod);
        return;
    }
    rmse_range(pp, t, a, b, st->rmse);
    for (int c = 0; c < 2; c++) {
        st->noise[c] = pp->sigma[c];
        for (size_t i = 0; i < n; i++) {
            mod[i] = predict(pp, c, i, t);
            r[i] = pp->F[c][i] - mod[i];
        }
        if (res_out && res_out[c])
            memcpy(res_out[c], r, n * sizeof *r);
        const double *vars[4] = { pp->s[c], pp->v[c], pp->a[c], pp->cur[c] };
        for (int k = 0; k < 4; k++)
            st->corr[c][k] = epsil_diag_corr(r, vars[k], a, b);
        for (size_t i = 0; i < n; i++)
            var[i] = (pp->v[c][i] > 0) - (pp->v[c][i] < 0);
        st->corr[c][EPSIL_DACT_VAR_DIRECTION] = epsil_diag_corr(r, var, a, b);
        /* lag of the measured force behind the model, +-50 ms */
        int L = (int)(0.05 / pp->dt), bestL = 0;
        double bestc = -2;
        for (int l = -L; l <= L; l++) {
            double sxy = 0, sxx = 0, syy = 0;
            for (size_t i = a + (size_t)L; i + (size_t)L < b; i += 2) {
                double x = pp->F[c][i], y = mod[(size_t)((long)i - l)];
                sxy += x * y;
                sxx += x * x;
                syy += y * y;
            }
            double cc = sxx > 0 && syy > 0 ? sxy / sqrt(sxx * syy) : 0;
            if (cc > bestc) {
                bestc = cc;
                bestL = l;
            }
        }
        st->lag_s[c] = bestL * pp->dt;
        /* dominant frequency of the residual above 0.05 Hz */
        size_t m = b - a, N = 1;
        while (N < m)
            N <<= 1;
        size_t nf = N / 2 + 1;
        double *f = malloc(nf * sizeof *f), *mag = malloc(nf * sizeof *mag);
        if (f && mag) {
            epsil_diag_spectrum(r + a, m, pp->dt, nf, f, mag);
            double best = -1;
            for (size_t k = 0; k < nf; k++)
                if (f[k] > 0.05 && mag[k] > best) {
                    best = mag[k];
                    st->dominant_freq_hz[c] = f[k];
                }
        }
        free(f);
        free(mag);
    }
    double P, A;
    double ex = ripple_scan(pp, t, a, b, opt->period_min_m, opt->period_max_m, &P, &A);
    st->periodic_period_m = P;
    st->periodic_amplitude_N = A;
    for (int c = 0; c < 2; c++) {
        st->corr[c][EPSIL_DACT_VAR_PERIODIC] = sqrt(ex > 0 ? ex : 0);
        int top = 0;
        for (int k = 1; k < EPSIL_DACT_NVAR; k++)
            if (fabs(st->corr[c][k]) > fabs(st->corr[c][top]))
                top = k;
        st->top_var[c] = top;
    }
    double w = wrmse(pp, st->rmse);
    if (w < opt->min_excess) {
        snprintf(st->hint, sizeof st->hint, "at the noise floor (%.2f x)", w);
    } else {
        static const char *const why[EPSIL_DACT_NVAR] = {
            "a position-dependent force (rocker geometry, ripple, end stops)",
            "friction of the actuator (its level: actuator_friction; else its law)",
            "inertia or chain dynamics",
            "the force constant or the drive (current sensor gain/offset)",
            "direction-dependent friction of the actuator (Coulomb level)",
            "a force periodic in the rod position (ripple)",
        };
        int top = st->top_var[0];
        if (fabs(st->corr[1][st->top_var[1]]) > fabs(st->corr[0][top]))
            top = st->top_var[1];
        int lagged = fabs(st->lag_s[0]) >= 0.003 || fabs(st->lag_s[1]) >= 0.003;
        snprintf(st->hint, sizeof st->hint, "%.2f x the noise floor; correlates most with %s: %s%s", w,
                 epsil_dact_var_names[top], why[top],
                 lagged ? "; the load cells and the model are shifted in time" : "");
    }
    free(r);
    free(var);
    free(mod);
}

/* ---------- diagnose ---------- */

static void set_extended(epsil_params *P, const theta *t, unsigned S)
{
    if (S & B_M)
        P->actuator.mass_kg = t->M;
    if (S & B_K)
        P->actuator.k_act_N_per_A = t->k;
    if (S & B_R) {
        P->effects.actuator_ripple_amplitude_N = t->A;
        P->effects.actuator_ripple_period_m = t->P;
    }
    if (S & B_F) { /* the model's friction times the scale, as rig-sim's act_friction_scale */
        P->actuator.Fc_N *= t->c;
        P->actuator.Fs_N *= t->c;
        P->actuator.visc_Ns_per_m *= t->c;
        P->actuator.quad_Ns2_per_m2 *= t->c;
    }
}

static void report_params(int e, const theta *t, const theta *t0, double *v)
{
    switch (e) {
    case EPSIL_AFX_ACTUATOR_MASS: v[0] = t->M - t0->M; break;
    case EPSIL_AFX_FORCE_CONSTANT: v[0] = t->k; break;
    case EPSIL_AFX_ACTUATOR_FRICTION: v[0] = t->c; break;
    default: v[0] = t->A; v[1] = t->P; break;
    }
}

int epsil_diagnose_actuator(const epsil_params *model, const epsil_dact_run *run,
                            const epsil_dact_options *opt_in, epsil_dact_result *res,
                            epsil_error *err)
{
    epsil_dact_options opt;
    if (opt_in)
        opt = *opt_in;
    else
        epsil_dact_options_default(&opt);
    memset(res, 0, sizeof *res);
    int rc = epsil_dact_run_check(run, model, opt.min_duration_s, err);
    if (rc < 0)
        return rc;
    prep pp;
    if ((rc = prep_run(&pp, model, run, &opt, err)) < 0) {
        prep_free(&pp);
        return rc;
    }
    size_t n = pp.n;
    size_t nfit = (size_t)(opt.fit_fraction * (double)n);
    if (nfit < pp.i0 + 100 || pp.i1 < nfit + 100) {
        prep_free(&pp);
        return epsil_fail(err, -EINVAL, "fit fraction %.3g leaves no fit or held-out part",
                          opt.fit_fraction);
    }
    pp.nfit = nfit;
    res->band_hz = opt.band_hz;
    res->n_fit = nfit;
    theta t0 = pp.th0; /* the model as given, its initial bristle states fitted */
    if (fit_linear(&pp, 0, &t0) < 0)
        t0 = pp.th0;
    rmse_range(&pp, &t0, pp.i0, pp.i1, res->baseline_rmse);
    for (int c = 0; c < 2; c++) {
        res->noise[c] = pp.sigma[c];
        double s = 0; /* unfiltered load cell against the model (same filtered motion terms) */
        for (size_t i = pp.i0; i < pp.i1; i++) {
            double f = predict(&pp, c, i, &t0) + t0.k * pp.eta[c][i] * (run->current_A[c][i] - pp.cur[c][i]);
            double r = run->tierod_force_N[c][i] - f;
            s += r * r;
        }
        res->baseline_rmse_raw[c] = sqrt(s / (double)(pp.i1 - pp.i0));
    }
    double *rb[2] = { NULL, NULL }, *ra[2] = { NULL, NULL };
    if (opt.keep_series) {
        res->n = n;
        for (int c = 0; c < 2; c++) {
            rb[c] = res->res_before[c] = malloc(n * sizeof(double));
            ra[c] = res->res_after[c] = malloc(n * sizeof(double));
            res->pos_m[c] = malloc(n * sizeof(double));
            res->vel_mps[c] = malloc(n * sizeof(double));
            res->acc_mps2[c] = malloc(n * sizeof(double));
            res->cur_A[c] = malloc(n * sizeof(double));
            if (!rb[c] || !ra[c] || !res->pos_m[c] || !res->vel_mps[c] || !res->acc_mps2[c] || !res->cur_A[c])
                goto nomem;
            memcpy(res->pos_m[c], pp.s[c], n * sizeof(double));
            memcpy(res->vel_mps[c], pp.v[c], n * sizeof(double));
            memcpy(res->acc_mps2[c], pp.a[c], n * sizeof(double));
            memcpy(res->cur_A[c], pp.cur[c], n * sizeof(double));
        }
        res->t_s = malloc(n * sizeof(double));
        if (!res->t_s)
            goto nomem;
        memcpy(res->t_s, run->t_s, n * sizeof(double));
    }
    structure(&pp, &t0, &opt, &res->before, rb);

    /* ranking: each effect alone */
    {
        double J0 = fit_cost(&pp, &t0);
        J0 *= J0;
        for (int e = 0; e < EPSIL_AFX_COUNT; e++) {
            theta t;
            double ex = 0;
            if (fit_set(&pp, 1u << e, &t0, &opt, &t) == 0) {
                double J = fit_cost(&pp, &t);
                ex = J0 > 0 ? 1.0 - J * J / J0 : 0.0;
            }
            res->rank[e].effect = e;
            res->rank[e].explained = ex;
        }
        res->nrank = EPSIL_AFX_COUNT;
        for (int i = 1; i < EPSIL_AFX_COUNT; i++) /* insertion sort, best first */
            for (int j = i; j > 0 && res->rank[j].explained > res->rank[j - 1].explained; j--) {
                epsil_dact_rank tr = res->rank[j];
                res->rank[j] = res->rank[j - 1];
                res->rank[j - 1] = tr;
            }
    }

    unsigned S = 0;
    theta cur = t0;
    int maxf = opt.max_findings > EPSIL_DACT_MAX_FINDINGS ? EPSIL_DACT_MAX_FINDINGS : opt.max_findings;
    for (int round = 0; round < maxf; round++) {
        double hb[2];
        rmse_range(&pp, &cur, nfit, pp.i1, hb);
        double wb = wrmse(&pp, hb);
        if (wb < opt.min_excess)
            break;
        int beste = -1;
        double bestgain = -1e9, best_after[2] = { 0, 0 };
        theta bestt = cur;
        for (int r = 0; r < res->nrank; r++) {
            int e = res->rank[r].effect;
            if (S & (1u << e))
                continue;
            theta t;
            if (fit_set(&pp, S | (1u << e), &cur, &opt, &t) < 0 || !theta_valid(&t))
                continue;
            double ha[2];
            rmse_range(&pp, &t, nfit, pp.i1, ha);
            double gain = 100.0 * (1.0 - wrmse(&pp, ha) / wb);
            if (opt.verbose)
                fprintf(stderr, "diagnose actuator: round %d %s: k %.6g M %.5g A %.4g P %.5g c %.5g, "
                        "held-out %.4g -> %.4g (%.1f %%)\n", round, AFX[e].name, t.k, t.M, t.A, t.P,
                        t.c, wb, wrmse(&pp, ha), gain);
            if (gain > bestgain) {
                bestgain = gain;
                beste = e;
                bestt = t;
                memcpy(best_after, ha, sizeof ha);
            }
        }
        if (beste < 0 || bestgain < opt.min_gain_pct)
            break;
        epsil_dact_finding *f = &res->findings[res->nfindings++];
        f->effect = beste;
        f->nparams = AFX[beste].np;
        for (int j = 0; j < f->nparams; j++)
            f->param_names[j] = AFX[beste].pn[j];
        memcpy(f->rmse_heldout_before, hb, sizeof hb);
        memcpy(f->rmse_heldout_after, best_after, sizeof best_after);
        f->gain_pct = bestgain;
        S |= 1u << beste;
        cur = bestt;
    }
    for (int i = 0; i < res->nfindings; i++)
        report_params(res->findings[i].effect, &cur, &t0, res->findings[i].params);
    res->extended = *model;
    set_extended(&res->extended, &cur, S);
    res->controller_mass_eq_kg = model->controller.mass_eq_kg;
    res->model_mass_kg = t0.M;
    res->found_mass_kg = (S & B_M) ? cur.M : NAN;
    structure(&pp, &cur, &opt, &res->after, ra);
    prep_free(&pp);
    return 0;
nomem:
    prep_free(&pp);
    epsil_dact_result_free(res);
    return epsil_fail(err, -ENOMEM, "out of memory");
}

void epsil_dact_result_free(epsil_dact_result *res)
{
    free(res->t_s);
    res->t_s = NULL;
    for (int c = 0; c < 2; c++) {
        double **p[6] = { &res->res_before[c], &res->res_after[c], &res->pos_m[c], &res->vel_mps[c],
                          &res->acc_mps2[c], &res->cur_A[c] };
        for (int k = 0; k < 6; k++) {
            free(*p[k]);
            *p[k] = NULL;
        }
    }
    res->n = 0;
}

/* ---------- output ---------- */

static cJSON *ch_obj(const double *v)
{
    cJSON *o = cJSON_CreateObject();
    for (int c = 0; c < 2; c++)
        cJSON_AddNumberToObject(o, epsil_dact_channel_names[c], v[c]);
    return o;
}

char *epsil_dact_result_json(const epsil_dact_result *res)
{
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "level", "actuator");
    cJSON_AddNumberToObject(root, "band_hz", res->band_hz);
    cJSON *base = cJSON_AddObjectToObject(root, "baseline");
    cJSON_AddItemToObject(base, "rmse", ch_obj(res->baseline_rmse));
    cJSON_AddItemToObject(base, "rmse_unfiltered", ch_obj(res->baseline_rmse_raw));
    cJSON_AddItemToObject(base, "noise_floor", ch_obj(res->noise));
    cJSON *fa = cJSON_AddArrayToObject(root, "findings");
    for (int i = 0; i < res->nfindings; i++) {
        const epsil_dact_finding *f = &res->findings[i];
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "effect", epsil_dact_effect_name(f->effect));
        cJSON *pr = cJSON_AddObjectToObject(o, "params");
        for (int j = 0; j < f->nparams; j++)
            cJSON_AddNumberToObject(pr, f->param_names[j], f->params[j]);
        cJSON_AddItemToObject(o, "rmse_heldout_before", ch_obj(f->rmse_heldout_before));
        cJSON_AddItemToObject(o, "rmse_heldout_after", ch_obj(f->rmse_heldout_after));
        cJSON_AddNumberToObject(o, "gain_pct", f->gain_pct);
        cJSON_AddItemToArray(fa, o);
    }
    const epsil_dact_structure *s = &res->after;
    cJSON *un = cJSON_AddObjectToObject(root, "unexplained");
    cJSON_AddItemToObject(un, "rmse", ch_obj(s->rmse));
    cJSON_AddItemToObject(un, "dominant_frequency_hz", ch_obj(s->dominant_freq_hz));
    cJSON *cw = cJSON_AddObjectToObject(un, "correlates_with");
    for (int c = 0; c < 2; c++) {
        cJSON *o = cJSON_AddObjectToObject(cw, epsil_dact_channel_names[c]);
        cJSON_AddStringToObject(o, "variable", epsil_dact_var_names[s->top_var[c]]);
        cJSON_AddNumberToObject(o, "correlation", s->corr[c][s->top_var[c]]);
    }
    cJSON_AddItemToObject(un, "lag_s", ch_obj(s->lag_s));
    cJSON *per = cJSON_AddObjectToObject(un, "position_periodic");
    cJSON_AddNumberToObject(per, "period_m", s->periodic_period_m);
    cJSON_AddNumberToObject(per, "amplitude_N", s->periodic_amplitude_N);
    cJSON_AddStringToObject(un, "description", s->hint);
    cJSON *rk = cJSON_AddArrayToObject(root, "ranking");
    for (int i = 0; i < res->nrank; i++) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "effect", epsil_dact_effect_name(res->rank[i].effect));
        cJSON_AddNumberToObject(o, "explained", res->rank[i].explained);
        cJSON_AddItemToArray(rk, o);
    }
    if (isfinite(res->found_mass_kg)) {
        cJSON *cm = cJSON_AddObjectToObject(root, "inertia_compensation");
        cJSON_AddNumberToObject(cm, "controller_mass_eq_kg", res->controller_mass_eq_kg);
        cJSON_AddNumberToObject(cm, "model_mass_kg", res->model_mass_kg);
        cJSON_AddNumberToObject(cm, "actuator_mass_kg", res->found_mass_kg);
        cJSON_AddNumberToObject(cm, "under_compensated_kg", res->found_mass_kg - res->controller_mass_eq_kg);
    }
    char *out = cJSON_Print(root);
    cJSON_Delete(root);
    return out;
}

static void print_structure(const epsil_dact_structure *s, FILE *f)
{
    for (int c = 0; c < 2; c++) {
        fprintf(f, "  %-20s rmse %.4g (noise %.3g), dominant %.3g Hz, lag %+.1f ms, correlates with",
                epsil_dact_channel_names[c], s->rmse[c], s->noise[c], s->dominant_freq_hz[c],
                1e3 * s->lag_s[c]);
        for (int k = 0; k < EPSIL_DACT_NVAR; k++)
            fprintf(f, " %s %+.2f", epsil_dact_var_names[k], s->corr[c][k]);
        fprintf(f, "\n");
    }
    fprintf(f, "  best position period %.4g mm (%.3g N); %s\n", 1e3 * s->periodic_period_m,
            s->periodic_amplitude_N, s->hint);
}

void epsil_dact_result_print(const epsil_dact_result *res, FILE *f)
{
    fprintf(f, "diagnose (actuator level, band 0-%.0f Hz): baseline rmse %s %.4g N, %s %.4g N "
            "(unfiltered %.4g, %.4g N; noise floor %.3g N)\n", res->band_hz,
            epsil_dact_channel_names[0], res->baseline_rmse[0], epsil_dact_channel_names[1],
            res->baseline_rmse[1], res->baseline_rmse_raw[0], res->baseline_rmse_raw[1], res->noise[0]);
    fprintf(f, "residual before:\n");
    print_structure(&res->before, f);
    fprintf(f, "ranking (share of the fit-part cost each effect alone explains):");
    for (int i = 0; i < res->nrank; i++)
        fprintf(f, " %s %.3f", epsil_dact_effect_name(res->rank[i].effect), res->rank[i].explained);
    fprintf(f, "\n");
    if (!res->nfindings)
        fprintf(f, "findings: none (no effect cuts the held-out error significantly)\n");
    for (int i = 0; i < res->nfindings; i++) {
        const epsil_dact_finding *x = &res->findings[i];
        fprintf(f, "finding %d: %s", i + 1, epsil_dact_effect_name(x->effect));
        for (int j = 0; j < x->nparams; j++)
            fprintf(f, " %s=%.5g", x->param_names[j], x->params[j]);
        fprintf(f, "\n  held-out rmse left %.4g -> %.4g N, right %.4g -> %.4g N, gain %.1f %%\n",
                x->rmse_heldout_before[0], x->rmse_heldout_after[0], x->rmse_heldout_before[1],
                x->rmse_heldout_after[1], x->gain_pct);
    }
    if (isfinite(res->found_mass_kg))
        fprintf(f, "inertia compensation: actuator mass %.4g kg (model %.4g kg), controller mass_eq_kg "
                "%.4g kg: %s by %.3g kg\n", res->found_mass_kg, res->model_mass_kg,
                res->controller_mass_eq_kg,
                res->found_mass_kg > res->controller_mass_eq_kg ? "under-compensated" : "over-compensated",
                fabs(res->found_mass_kg - res->controller_mass_eq_kg));
    fprintf(f, "unexplained:\n");
    print_structure(&res->after, f);
}
