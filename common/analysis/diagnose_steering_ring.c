/* The steering level's match of a ringing run (diagnose_steering.h): when the measured output
 * carries a limit cycle the model as given does not make (unexplained.ringing), no time-domain
 * fit can follow it (the phase of a limit cycle is the run's own) and the rounds name whatever
 * cuts the residual most. The match compares spectra instead. Each effect that can close a loop
 * (loop_effects) is set over its fit range, the model simulated over the part of the run that
 * holds the ring (ring_span), and the log Welch spectrum of its output on the ringing channel
 * compared with the measured one from RING_LO_HZ to three times the ring (the white floor added
 * to both: bins at the floor weigh nothing). The effect whose best value cuts that distance most
 * (to RING_CUT of the model's as given at most), rings within RING_TOL of the measured frequency
 * and is plausible is the ring's cause; those within RING_ALT of its distance its alternatives.
 * A model that rings there itself (RING_OWN of the run's power, its peak within RING_TOL: a
 * model extended by an earlier diagnose) is told apart: its phase is its own, nothing to name. */
#include "analysis/diagnose_steering.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/diagnose_level.h"
#include "signal/stats.h"

#define RING_LO_HZ 15.0
#define RING_NSEG 1024 /* EPSIL_DXS_RING_NBINS = RING_NSEG / 2 + 1 */
#define RING_GRID 21
#define RING_REFINE 8
#define RING_CUT 0.3  /* the cause's distance at most this share of the model's as given */
#define RING_TOL 0.1  /* its ring within 10 % of the measured frequency */
#define RING_ALT 1.25 /* alternatives: within 25 % of the cause's distance */
#define RING_OWN 0.5  /* the model as given rings itself: half the run's ring power or more */
/* The interval: the values whose distance stays within D_min (1 + RING_CI_K / M) over the M bins
 * compared: a likelihood-ratio bound (chi2 0.95 of one parameter, 3.84) on a sum of squared log
 * ratios whose per-bin variance is D_min, the bins counted as M / 4 independent ones (the Hann
 * window pairs neighbouring bins, the half-overlapping segments pair their estimates). On 15
 * development runs (lags 2.8-5 x, two designs) M / 2 held the truth in all, one at its edge. */
#define RING_CI_K 15.36
#define RING_CI_BISECT 6

typedef struct ring_ctx {
    epsil_dxs_prep *pp;
    epsil_dxs_sim *work;
    const epsil_params *P;
    int effect, ch;
    size_t n;          /* the samples compared: 0 .. n-1 */
    long k0, k1;       /* the bins compared */
    const double *lpy; /* ln of the measured spectrum plus the floor */
    double N0;         /* the white floor's one-sided density */
    double *psd, *f;
    double peak_hz;    /* the last evaluation's peak above RING_LO_HZ */
} ring_ctx;

static long spectrum(ring_ctx *c, const double *y)
{
    return epsil_welch_psd(y, c->n, 1.0 / c->pp->dt, RING_NSEG, c->psd, c->f);
}

/* the log-spectral distance of the model with the effect at u (HUGE_VAL when it diverges) */
static double distance_at(void *ctx, double u)
{
    ring_ctx *c = ctx;
    epsil_params Q;
    double uu[EPSIL_DIAG_MAX_PARAMS] = { u };
    if (c->effect >= 0)
        epsil_dxs_set(c->effect, c->P, c->pp->orig, uu, &Q);
    else
        Q = *c->P;
    epsil_error e2 = { 0 };
    if (epsil_dxs_simulate(c->pp, &Q, c->n, 1, c->work, &e2) < 0 || spectrum(c, c->work->y[c->ch]) < c->k1)
        return HUGE_VAL;
    double d = 0.0;
    long kp = c->k0;
    for (long k = c->k0; k < c->k1; k++) {
        double r = log(c->psd[k] + c->N0) - c->lpy[k];
        d += r * r;
        if (c->psd[k] > c->psd[kp])
            kp = k;
    }
    c->peak_hz = c->f[kp];
    return d / (double)(c->k1 - c->k0);
}

/* the power over the white floor within 2 Hz of f_hz */
static double ring_power(const double *psd, const double *f, long nb, double f_hz, double N0)
{
    const double df = f[1] - f[0];
    double p = 0.0;
    for (long k = 1; k < nb; k++)
        if (fabs(f[k] - f_hz) <= 2.0)
            p += (psd[k] - N0) * df;
    return p;
}

/* effect e's parameter as reported (actual, deltas where the name says so) at u in the fit space */
static double reported_at(const ring_ctx *c, int e, double u)
{
    epsil_params Q;
    double uu[EPSIL_DIAG_MAX_PARAMS] = { u }, v[EPSIL_DIAG_MAX_PARAMS];
    epsil_dxs_set(e, c->P, c->pp->orig, uu, &Q);
    epsil_dxs_report(e, &Q, c->pp->orig, v);
    return v[0];
}

typedef struct ring_best {
    int effect;
    double u, d, peak_hz;
} ring_best;

/* from u0 (within the bound) towards the side's range end: where the distance crosses thr, in the
 * fit space (the range end when it stays below) */
static double ci_end(ring_ctx *c, double u0, double step, double lim, double thr)
{
    double a = u0, b = u0;
    const double dir = lim > u0 ? 1.0 : -1.0;
    for (;;) { /* step out until above */
        b = a + dir * step;
        if (dir * (b - lim) >= 0.0) {
            b = lim;
            if (!(distance_at(c, b) > thr))
                return lim;
            break;
        }
        if (distance_at(c, b) > thr)
            break;
        a = b;
    }
    for (int k = 0; k < RING_CI_BISECT; k++) {
        const double m = 0.5 * (a + b);
        if (distance_at(c, m) > thr)
            b = m;
        else
            a = m;
    }
    return 0.5 * (a + b);
}

/* effect e's least distance over its range: a grid, then golden sections about its best point */
static ring_best best_of(ring_ctx *c, int e)
{
    epsil_dx_param v[EPSIL_DIAG_MAX_PARAMS];
    epsil_dxs_vars(e, c->P, c->pp->orig, v);
    c->effect = e;
    ring_best b = { e, 0.0, HUGE_VAL, 0.0 };
    double step = (v[0].hi - v[0].lo) / (RING_GRID - 1);
    int kb = -1;
    for (int k = 0; k < RING_GRID; k++) {
        double u = v[0].lo + step * k, d = distance_at(c, u);
        if (d < b.d) {
            b = (ring_best){ e, u, d, c->peak_hz };
            kb = k;
        }
    }
    if (kb < 0)
        return b;
    double a = fmax(v[0].lo, b.u - step), z = fmin(v[0].hi, b.u + step), dg;
    double ug = epsil_dx_golden(distance_at, c, &a, &z, RING_REFINE, &dg);
    if (dg < b.d) {
        b.d = distance_at(c, ug); /* the peak at ug */
        b.u = ug;
        b.peak_hz = c->peak_hz;
    }
    return b;
}

/* The effects that move the assist loop's gain or phase, or the mechanical modes it closes
 * around (a limit cycle above the manoeuvres' band needs one of those); the frictions damp or
 * stick-slip slowly, a measurement delay is outside the loop. */
static const int loop_effects[] = { EPSIL_FX_ASSIST_LAG, EPSIL_FX_ASSIST_GAIN, EPSIL_FX_TORQUE_SENSOR_GAIN,
                                    EPSIL_FX_TORSION_STIFFNESS, EPSIL_FX_RACK_INERTIA, EPSIL_FX_COLUMN_INERTIA,
                                    EPSIL_FX_INERTIA_SCALE, EPSIL_FX_ACTIVE_DAMPING, EPSIL_FX_RACK_VISCOUS_DAMPING,
                                    EPSIL_FX_PRESLIDING, EPSIL_FX_BACKLASH };

/* The samples compared: from the start (a simulation starts there) until the measured output
 * has had RING_S seconds' worth of its mean high-frequency energy (its first differences
 * squared: the ring's where it dominates), at most RING_SPAN of it: a steady ring is compared
 * over its first RING_S, one that sets in late until it has rung as long. */
#define RING_SPAN 0.6
#define RING_S 6.0
static size_t ring_span(const epsil_dxs_prep *pp, int ch)
{
    const double *y = pp->y[ch];
    double tot = 0.0, cum = 0.0;
    for (size_t i = 1; i < pp->n; i++)
        tot += (y[i] - y[i - 1]) * (y[i] - y[i - 1]);
    const double share = fmin(RING_SPAN, RING_S / (pp->dt * (double)pp->n));
    size_t i = 1;
    for (; i < pp->n && cum < share * tot; i++)
        cum += (y[i] - y[i - 1]) * (y[i] - y[i - 1]);
    if (i < 2 * RING_NSEG)
        i = 2 * RING_NSEG;
    return i < pp->n ? i : pp->n;
}

static void to_db(const double *psd, long n, double *out)
{
    for (long k = 0; k < n; k++)
        out[k] = 10.0 * log10(fmax(psd[k], 1e-300));
}

int epsil_dxs_ring_match(epsil_dxs_prep *pp, epsil_dxs_sim *work, const epsil_params *P, int ch,
                         double ring_hz, epsil_diag_finding *f, double *u, double *const *spec,
                         size_t *nspec)
{
    memset(f, 0, sizeof *f);
    f->effect = -1;
    const double fs = 1.0 / pp->dt;
    if (pp->n < RING_NSEG || !(ring_hz > RING_LO_HZ) || ch < 0 || ch >= EPSIL_DIAG_NCH)
        return 0;
    const long nb = RING_NSEG / 2 + 1;
    double *psd = malloc(nb * sizeof *psd), *fr = malloc(nb * sizeof *fr), *lpy = malloc(nb * sizeof *lpy);
    int rc = -ENOMEM;
    if (!psd || !fr || !lpy)
        goto out;
    ring_ctx c = { pp, work, P, -1, ch, ring_span(pp, ch), 0, 0, lpy, 2.0 * pp->sigma[ch] * pp->sigma[ch] * pp->dt, psd, fr, 0.0 };
    if (spectrum(&c, pp->y[ch]) < 8) {
        rc = 0;
        goto out;
    }
    const double df = fr[1] - fr[0], f_hi = fmin(3.0 * ring_hz, 0.45 * fs);
    c.k0 = (long)ceil(RING_LO_HZ / df);
    c.k1 = (long)floor(f_hi / df) + 1;
    if (c.k1 > nb)
        c.k1 = nb;
    for (long k = 0; k < nb; k++)
        lpy[k] = log(psd[k] + c.N0);
    const double p_run = ring_power(psd, fr, nb, ring_hz, c.N0);
    if (spec) {
        memcpy(spec[0], fr, nb * sizeof *fr);
        to_db(psd, nb, spec[1]);
    }
    const double d0 = distance_at(&c, 0.0);
    if (spec)
        to_db(psd, nb, spec[2]);
    if (ring_power(psd, fr, nb, ring_hz, c.N0) >= RING_OWN * p_run && fabs(c.peak_hz - ring_hz) <= RING_TOL * ring_hz) {
        rc = 2; /* the model as given rings there itself */
        goto out;
    }
    ring_best all[EPSIL_FX_COUNT];
    int na = 0;
    for (size_t q = 0; q < sizeof loop_effects / sizeof loop_effects[0]; q++) {
        const int e = loop_effects[q];
        ring_best b = best_of(&c, e);
        if (!(b.d < RING_CUT * d0) || fabs(b.peak_hz - ring_hz) > RING_TOL * ring_hz)
            continue;
        epsil_diag_finding t = { .effect = e, .nparams = 1, .params = { reported_at(&c, e, b.u) } };
        epsil_diag_rejected why;
        if (!epsil_dxs_plausible(pp->orig, &t, &why))
            continue;
        all[na++] = b;
    }
    rc = 0;
    if (na == 0)
        goto out;
    int bi = 0;
    for (int i = 1; i < na; i++)
        if (all[i].d < all[bi].d)
            bi = i;
    const ring_best *b = &all[bi];
    *u = b->u;
    f->effect = b->effect;
    f->nparams = 1;
    f->param_names[0] = epsil_dxs_effects[b->effect].p[0].name;
    f->params[0] = reported_at(&c, b->effect, b->u);
    f->basis = EPSIL_DIAG_BASIS_SPECTRUM;
    f->ring_hz = b->peak_hz;
    f->gain_pct = 100.0 * (1.0 - b->d / d0);
    for (int pass = 0; pass < EPSIL_DIAG_MAX_ALT; pass++) { /* the closest others */
        int pick = -1;
        for (int i = 0; i < na; i++) {
            int taken = i == bi;
            for (int a = 0; a < f->nalt; a++)
                taken |= f->alt_effect[a] == all[i].effect;
            if (!taken && all[i].d <= RING_ALT * b->d && (pick < 0 || all[i].d < all[pick].d))
                pick = i;
        }
        if (pick < 0)
            break;
        f->alt_effect[f->nalt] = all[pick].effect;
        f->alt_param[f->nalt] = reported_at(&c, all[pick].effect, all[pick].u);
        f->alt_gain_pct[f->nalt] = 100.0 * (1.0 - all[pick].d / d0);
        f->nalt++;
    }
    { /* the interval, the model's own value, whether the run determines it */
        epsil_dx_param v[EPSIL_DIAG_MAX_PARAMS];
        epsil_dxs_vars(b->effect, P, pp->orig, v);
        c.effect = b->effect;
        const double thr = b->d * (1.0 + RING_CI_K / (double)(c.k1 - c.k0)), step = (v[0].hi - v[0].lo) / (RING_GRID - 1);
        const double ve[2] = { reported_at(&c, b->effect, ci_end(&c, b->u, 0.25 * step, v[0].lo, thr)),
                               reported_at(&c, b->effect, ci_end(&c, b->u, 0.25 * step, v[0].hi, thr)) };
        double vm[EPSIL_DIAG_MAX_PARAMS];
        epsil_dxs_report(b->effect, pp->orig, pp->orig, vm);
        f->ci_lo[0] = fmin(fmin(ve[0], ve[1]), f->params[0]);
        f->ci_hi[0] = fmax(fmax(ve[0], ve[1]), f->params[0]);
        f->model_value = vm[0];
        f->needs = epsil_dx_needs(EPSIL_DIAG_STEERING, b->effect);
        f->determined = !(f->ci_lo[0] <= f->model_value && f->model_value <= f->ci_hi[0]);
    }
    if (spec) { /* the cause's spectrum, and the bins shown */
        c.effect = b->effect;
        distance_at(&c, b->u);
        to_db(psd, nb, spec[3]);
        *nspec = (size_t)c.k1;
    }
    rc = 1;
out:
    free(psd);
    free(fr);
    free(lpy);
    return rc;
}
