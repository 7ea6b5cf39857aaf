/* The actuator level's model prepared on a run and its fits (see diagnose_actuator.c for the
 * model and the method): the filtered terms of the predicted load-cell force, the noise floor
 * through the filters, the friction columns, weighted linear least squares iterated in the
 * friction scale, the ripple period's scan and refinement. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/diagnose_actuator.h"
#include "model/rig.h"
#include "signal/stats.h"


void epsil_dxa_prep_free(prep *p)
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

int epsil_dxa_prep_run(prep *pp, const epsil_params *model, const epsil_dact_run *run,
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
static void epsil_dxa_ripple_cols(prep *pp, double P)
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

void epsil_dxa_ensure(prep *pp, const theta *t)
{
    if (t->A != 0.0)
        epsil_dxa_ripple_cols(pp, t->P);
    fric_cols(pp, t->c); /* no memory: the linear correction in c stays */
}

/* per-channel rmse over [a, b) */
void epsil_dxa_rmse(prep *pp, const theta *t, size_t a, size_t b, double *rmse)
{
    epsil_dxa_ensure(pp, t);
    for (int c = 0; c < 2; c++) {
        double s = 0;
        for (size_t i = a; i < b; i++) {
            double r = pp->F[c][i] - epsil_dxa_predict(pp, c, i, t);
            s += r * r;
        }
        rmse[c] = b > a ? sqrt(s / (double)(b - a)) : 0.0;
    }
}

double epsil_dxa_fit_cost(prep *pp, const theta *t)
{
    double r[2];
    epsil_dxa_rmse(pp, t, pp->i0, pp->nfit, r);
    return epsil_dx_wrmse(r, pp->wgt);
}

/* ---------- fits ---------- */

/* Linear least squares on the fit part for the parameters in S (k, M, A at the period t->P, and
 * one Gauss-Newton step in the friction scale c, linearised at t->c) and the initial bristle
 * states (always, with a weak prior of zero at the breakaway scale); the others keep their
 * values in t. With c in S the steps are iterated to convergence (the friction columns
 * re-integrated at each new scale, a step of at most x2). */
typedef struct lsq {
    prep *pp;
    unsigned S;
    theta *t;
    int nr, idx[6];
    double c0;     /* linearisation point of the friction scale */
    double cstart; /* the scale before the step */
} lsq;

static int lsq_linearise(void *ctx, double A[][EPSIL_DX_MAXP], double *bv)
{
    lsq *l = ctx;
    prep *pp = l->pp;
    theta *t = l->t;
    const unsigned S = l->S;
    const int nr = l->nr;
    l->cstart = t->c;
    if ((S & B_R) || t->A != 0.0)
        epsil_dxa_ripple_cols(pp, t->P);
    fric_cols(pp, t->c); /* linearisation point (no memory: the previous one, corrected) */
    const double c0 = l->c0 = pp->fr_c;
    for (int j = 0; j < nr; j++) {
        bv[j] = 0.0;
        for (int k = 0; k < nr; k++)
            A[j][k] = 0.0;
    }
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
                phi[j] = full[l->idx[j]];
            for (int j = 0; j < nr; j++) {
                bv[j] += w * phi[j] * y;
                for (int k = 0; k < nr; k++)
                    A[j][k] += w * phi[j] * phi[k];
            }
        }
    }
    A[nr - 2][nr - 2] += pp->z_prior;
    A[nr - 1][nr - 1] += pp->z_prior;
    return 0;
}

/* the model is linear in all but c: x holds the values, c's step from its linearisation */
static int lsq_trial(void *ctx, const double *x, double *J)
{
    lsq *l = ctx;
    theta *t = l->t;
    for (int j = 0; j < l->nr; j++) {
        switch (l->idx[j]) {
        case 0: t->k = x[j]; break;
        case 1: t->M = x[j]; break;
        case 2: t->A = x[j]; break;
        case 3: t->c = l->c0 + x[j]; break;
        default: t->z0[l->idx[j] - 4] = x[j]; break;
        }
    }
    *J = 0.0;
    return isfinite(t->c) ? 0 : -1;
}

static void lsq_accept(void *ctx, double J)
{
    lsq *l = ctx;
    (void)J;
    if (l->S & B_F)
        l->t->c = fmin(fmax(l->t->c, 0.5 * l->cstart), 2.0 * l->cstart);
}

static int lsq_done(void *ctx)
{
    const lsq *l = ctx;
    return !(l->S & B_F) || fabs(l->t->c - l->cstart) < 1e-6 * l->cstart;
}

/* Returns 0, or -1 when singular. */
int epsil_dxa_fit_gn(prep *pp, unsigned S, theta *t)
{
    lsq l = { pp, S, t, 0, { 0 }, 0.0, 0.0 };
    if (S & B_K)
        l.idx[l.nr++] = 0;
    if (S & B_M)
        l.idx[l.nr++] = 1;
    if (S & B_R)
        l.idx[l.nr++] = 2;
    if (S & B_F)
        l.idx[l.nr++] = 3;
    l.idx[l.nr++] = 4;
    l.idx[l.nr++] = 5;
    epsil_dx_gn gn = { l.nr, (S & B_F) ? 12 : 1, 0.0, &l, lsq_linearise, lsq_trial, lsq_accept,
                       lsq_done };
    double J = 0.0;
    return epsil_dx_gauss_newton(&gn, &J);
}

/* the scan's projections: eta sin/cos(2 pi s / P) against the residual r (every st-th sample of
 * [a, b), where the ripple's frequency |v| / P stays inside the band) */
typedef struct rscan {
    const prep *pp;
    const double *r;
    size_t m, a, b, st;
} rscan;

static void ripple_project(void *ctx, double P, double N[5])
{
    const rscan *s = ctx;
    const prep *pp = s->pp;
    double ss = 0, cc = 0, sc = 0, rs = 0, rc = 0;
    for (int c = 0; c < 2; c++) {
        const double w = pp->wgt[c];
        size_t j = 0;
        const double vmax = 0.6 * pp->fc * P;
        for (size_t i = s->a; i < s->b; i += s->st, j++) {
            if (fabs(pp->v[c][i]) > vmax)
                continue;
            double ph = 2.0 * M_PI * pp->sw[c][i] / P, e = pp->eta[c][i];
            double sn = e * sin(ph), cs = e * cos(ph), y = s->r[c * s->m + j];
            ss += w * sn * sn;
            cc += w * cs * cs;
            sc += w * sn * cs;
            rs += w * y * sn;
            rc += w * y * cs;
        }
    }
    N[0] = ss;
    N[1] = sc;
    N[2] = cc;
    N[3] = rs;
    N[4] = rc;
}

/* Scan of the ripple period: share of the weighted residual (at t, on [a, b), every 4th
 * sample) that eta (a sin + b cos)(2 pi s / P) explains, over the period grid. */
double epsil_dxa_ripple_scan(prep *pp, const theta *t, size_t a, size_t b, double Pmin,
                          double Pmax, double *Pbest, double *Abest)
{
    rscan s = { pp, NULL, 0, a, b, 4 };
    for (size_t i = a; i < b; i += s.st)
        s.m++;
    double *r = malloc(2 * s.m * sizeof *r);
    *Pbest = Pmin;
    *Abest = 0.0;
    if (!r)
        return 0.0;
    epsil_dxa_ensure(pp, t);
    double rr = 0;
    for (int c = 0; c < 2; c++) {
        size_t j = 0;
        for (size_t i = a; i < b; i += s.st, j++) {
            r[c * s.m + j] = pp->F[c][i] - epsil_dxa_predict(pp, c, i, t);
            rr += pp->wgt[c] * r[c * s.m + j] * r[c * s.m + j];
        }
    }
    s.r = r;
    double span = pp->span_m > 1e-4 ? pp->span_m : 1e-4;
    /* a ripple is told from a position trend only over at least one period of travel */
    epsil_dx_scan sc = { Pmin, fmin(Pmax, span), 0, span, 1e-12, &s, ripple_project };
    double best = epsil_dx_scan_period(&sc, Pbest, Abest);
    free(r);
    return rr > 0 ? best / rr : 0.0;
}

typedef struct pline {
    prep *pp;
    unsigned S;
    const theta *t;
} pline;

/* the phase-0 ripple model at period exp(x), the others in S but the friction scale refitted */
static double pline_cost(void *ctx, double x)
{
    pline *l = ctx;
    theta ta = *l->t;
    ta.P = exp(x);
    return epsil_dxa_fit_gn(l->pp, l->S, &ta) < 0 ? INFINITY : epsil_dxa_fit_cost(l->pp, &ta);
}

/* Fit the set S jointly (from the values in t0; effects outside S keep them). */
int epsil_dxa_fit_set(prep *pp, unsigned S, const theta *t0, const epsil_dact_options *opt,
                   theta *out)
{
    theta t = *t0;
    if (!(S & B_R)) {
        if (epsil_dxa_fit_gn(pp, S, &t) < 0)
            return -1;
        *out = t;
        return 0;
    }
    /* ripple: the others without any ripple, the scan on that residual, then the phase-0 model
     * refined in P by golden section within one grid step each way (the friction scale held at
     * its value without ripple), then everything in S together */
    t.A = 0.0;
    if (epsil_dxa_fit_gn(pp, S & ~B_R, &t) < 0)
        return -1;
    double P, Ascan;
    epsil_dxa_ripple_scan(pp, &t, pp->i0, pp->nfit, opt->period_min_m, opt->period_max_m, &P, &Ascan);
    double span = pp->span_m > 1e-4 ? pp->span_m : 1e-4;
    double h = fmin(1.5 * P / (8.0 * span), 0.5);
    /* within the scanned range: with a few mm of travel the step is wide, and a refinement that
     * left the range (a 118 mm "ripple" on a clean weave60 with 3 mm of rod travel) fitted a
     * slow position trend, which no ripple of the ball screw is */
    const double Ptop = fmin(opt->period_max_m, span);
    double lo = log(fmax(P / (1.0 + h), opt->period_min_m)), hi = log(fmin(P * (1.0 + h), fmax(Ptop, P)));
    pline l = { pp, S & ~B_F, &t };
    double f;
    epsil_dx_golden(pline_cost, &l, &lo, &hi, 42, &f);
    theta tf = t;
    tf.P = exp(0.5 * (lo + hi));
    if (epsil_dxa_fit_gn(pp, S, &tf) < 0)
        return -1;
    *out = tf;
    return 0;
}

/* the model value each parameter of the catalogue sets */
static double theta_value(const theta *t, int e, int j)
{
    switch (e) {
    case EPSIL_AFX_ACTUATOR_MASS: return t->M;
    case EPSIL_AFX_FORCE_CONSTANT: return t->k;
    case EPSIL_AFX_ACTUATOR_FRICTION: return t->c;
    default: return j == 0 ? t->A : t->P;
    }
}

/* every value within the catalogue's plausible range */
int epsil_dxa_theta_valid(const theta *t)
{
    for (int e = 0; e < EPSIL_AFX_COUNT; e++)
        for (int j = 0; j < epsil_dxa_effects[e].np; j++) {
            double v = theta_value(t, e, j);
            if (!(v >= epsil_dxa_effects[e].p[j].lo && v <= epsil_dxa_effects[e].p[j].hi))
                return 0;
        }
    return 1;
}

/* ---------- the extended model ---------- */

void epsil_dxa_set_extended(epsil_params *P, const theta *t, unsigned S)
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


