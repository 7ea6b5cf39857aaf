/* What no catalogue effect explains (diagnose_level.h): the plausible ranges of the steering
 * catalogue's parameters, and the verdict on the final residual with its signature.
 *
 * Plausible ranges. A fit is a finding only when its parameters stay strictly inside the range
 * a real steering system of the model's kind can have (a fit within 1 % of a bound "hits" it;
 * 1 % of the log range where the range spans decades): an effect the catalogue lacks otherwise comes out as a catalogue effect bent to stand in for
 * it (a speed-dependent rack damping as friction_scale 2.0, or as a Coulomb friction of 2.8 x
 * the model's). A rejected fit is noted in the result: evidence for the unexplained verdict.
 *
 * The verdict, on the held-out part of the final residual (what the findings were not fitted
 * on), per channel:
 *  - excess: rmse over the noise floor ([sensors]);
 *  - the structure band: the residual through a zero-phase low-pass at 6 Hz (the manoeuvres
 *    reach 2 Hz, their harmonics and the steering's own dynamics of interest stay below); white
 *    noise at the floor leaves sigma sqrt(2 x 1.026 fc dt) there (the filter's |H|^2 =
 *    1 / (1 + (f/fc)^8) has a noise bandwidth of (pi/8) / sin(pi/8) fc); band_excess is the
 *    in-band rms over that;
 *  - structured_excess: the part of the in-band rms the regressors explain jointly beyond
 *    chance (a band-limited residual of effective bandwidth B over T has ~2 B T degrees of
 *    freedom, p regressors explain p / 2 B T of anything), over white noise's;
 *  - hidden_excess: a hidden rack force f(x, v) reaches a channel through the model as g(t) f,
 *    g the model's response to a unit rack force (the boost curve and the speed schedule move
 *    it); a catalogue effect fitted for it takes a part F of the prediction (the final model's
 *    less the model's as given) and leaves g f - F, which neither g f nor F follows alone (a
 *    centring spring under a fitted ripple, stiction or inertia scale: 0.2-0.3 of the in-band
 *    variance with the motion regressors). The share of the in-band variance g x, g v,
 *    g |v| v and g sign(v) explain jointly beyond F (F first: a spurious finding's own misfit
 *    on the held-out part is F's), less chance as below, as structured_excess;
 *  - significant: a channel's excess above SIG_EXCESS AND its structured_excess above
 *    SIG_STRUCTURED, or its excess above the floor and its hidden_excess above SIG_STRUCTURED
 *    with the hidden force explaining most (2/3) of what is left by a passive law (coefficient
 *    > 0), or an offset and drift in time holding most of a large in-band residual.
 *    The model's own mismatch on clean runs (the filtered inputs under the EPS's phase lead
 *    leave up to 1.7 x the floor on some multisines and weaves) follows none of the regressors:
 *    band_excess alone would flag it, the structure does not (0 of 120 clean runs flagged,
 *    docs/performance.md).
 * Ringing (before the band's low-pass): a narrow peak above 15 Hz in the held-out residual's
 * Welch spectrum holding most of what the residual has over the floor is a loop's limit cycle
 * (on the mid boost an assist lag 2.7 x its own rings at 45-48 Hz): significant, named as such;
 * no catalogue fit follows a limit cycle's phase.
 * Signature (in-band residual r against the regressors of epsil_diag_sig_names, each low-passed
 * alike; position is the model's, the measured one holds the rack residual): slope and
 * correlation of r on each alone; the phase of r against each at the residual's spectral peak
 * (r = a u + b u' / w: atan2(b, a), r leading positive); the hysteresis loops sum r dx /
 * sum |dx| (a damping or a friction: the loop's half height; a spring or a sensor gain: none)
 * and sum r dv / sum |dv| (a position law against the speed); the parts of r = a sign(v) +
 * b |v| v (a friction or a damping law); the share of the in-band power an offset and a linear
 * drift in time explain; the band of the in-band power (25 % to 75 %); the hidden force's law
 * (the one of the four explaining most beyond F) and its coefficient fitted with F (g x: the
 * spring's k in N/m). The hint puts the hidden force's law into words where its part is the
 * larger and the law passive (coefficient > 0), else the best-followed regressor. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/diagnose_level.h"
#include "signal/stats.h"

const char *const epsil_diag_sig_names[EPSIL_DIAG_NSIG] = {
    "rack_position", "rack_speed", "rack_force", "model_output", "speed_squared",
    "direction_of_motion", "direction_times_load", "time", "model_output_rate",
    "hidden_force_position", "hidden_force_speed", "hidden_force_speed_squared",
    "hidden_force_direction"
};

/* ---------- plausible ranges ---------- */

/* Each parameter's range, in the reported convention; rel: a multiple of the model's value
 * (rel_key), where the range scales with the unit at hand. Why each:
 *  - assist_lag tau_a_s <= 0.25 s: a motor torque lag (current loop, torque-sensor filter) of
 *    more than a quarter second is a filter the EPS does not have;
 *  - assist_gain scale [0.5, 2]: from the half assist of an EPS's reduced-assist fallback to
 *    twice its map; beyond, it is another EPS (or another effect in its clothes). [0.6, 1.6]
 *    rejected fits of a boost 0.64 x on holds, which come out up to a tenth low (0.58);
 *  - rack_inertia: total I2 within [0.3, 10] x the model's (the wheels about the kingpins seen
 *    at the pinion are 3-6 x the rack's own); column_inertia: I1 within [0.3, 3] x;
 *  - coulomb_friction Fc within [0.3, 3] x the model's; stiction Fs within [0.3, 4] x the
 *    model's, the Stribeck speed within 0.5-40 mm/s; load_friction omega <= 0.8;
 *  - position_ripple: amplitude <= 1.5 x the model's Fc, period 0.5-60 mm (a tooth pitch to a
 *    pinion revolution, 2 pi rp = 50 mm, with margin);
 *  - torsion_stiffness k1 within [0.4, 2.5] x; backlash <= 0.08 rad (4.6 deg);
 *  - delay <= 60 ms: a recording or bus latency; a longer one is a filter or a clock fault;
 *  - presliding sigma0 within [0.01, 20] x (bristles a decade stiffer still plausible); direction_asymmetry |offset| <= 1.2 x the model's Fc;
 *  - friction_scale and inertia_scale within [0.5, 2] (a unit a few tens of per cent off);
 *  - rack_viscous_damping: the total viscous rack damping sigma2 + c within [0.2, 15] x the
 *    model's sigma2 (c from -0.8 to 14 x sigma2);
 *  - torque_sensor_gain within [0.75, 1.33]: a sensor a quarter off its calibration;
 *  - active_damping <= 3 N m s/rad (5 x the boosted default; a unit that damps more would not
 *    return), active_return <= 20 N m/rad (10 x the default). */
enum { ABS = 0, REL_I1, REL_I2, REL_FC, REL_FS, REL_K1, REL_S0, REL_S2 };

typedef struct prange {
    double lo, hi;
    int rel;
} prange;

static const prange ranges[EPSIL_FX_COUNT][EPSIL_DIAG_MAX_PARAMS] = {
    [EPSIL_FX_ASSIST_LAG] = { { 0.0, 0.25, ABS } },
    [EPSIL_FX_ASSIST_GAIN] = { { 0.5, 2.0, ABS } },
    [EPSIL_FX_RACK_INERTIA] = { { -0.7, 9.0, REL_I2 } },
    [EPSIL_FX_COLUMN_INERTIA] = { { -0.7, 2.0, REL_I1 } },
    [EPSIL_FX_COULOMB_FRICTION] = { { 0.3, 3.0, REL_FC } },
    [EPSIL_FX_STICTION] = { { 0.3, 4.0, REL_FS }, { 5e-4, 0.04, ABS } },
    [EPSIL_FX_LOAD_FRICTION] = { { 0.0, 0.8, ABS } },
    [EPSIL_FX_POSITION_RIPPLE] = { { 0.0, 1.5, REL_FC }, { 5e-4, 0.06, ABS }, { -1e9, 1e9, ABS } },
    [EPSIL_FX_TORSION_STIFFNESS] = { { 0.4, 2.5, REL_K1 } },
    [EPSIL_FX_BACKLASH] = { { 0.0, 0.08, ABS } },
    [EPSIL_FX_DELAY] = { { 0.0, 0.06, ABS } },
    [EPSIL_FX_PRESLIDING] = { { 0.01, 20.0, REL_S0 } },
    [EPSIL_FX_DIRECTION_ASYMMETRY] = { { -1.2, 1.2, REL_FC } },
    [EPSIL_FX_FRICTION_SCALE] = { { 0.5, 2.0, ABS } },
    [EPSIL_FX_INERTIA_SCALE] = { { 0.5, 2.0, ABS } },
    [EPSIL_FX_RACK_VISCOUS_DAMPING] = { { -0.8, 14.0, REL_S2 } },
    [EPSIL_FX_TORQUE_SENSOR_GAIN] = { { 0.75, 1.33, ABS } },
    [EPSIL_FX_ACTIVE_DAMPING] = { { 0.0, 3.0, ABS } },
    [EPSIL_FX_ACTIVE_RETURN] = { { 0.0, 20.0, ABS } },
};

static double rel_of(const epsil_params *m, int rel)
{
    switch (rel) {
    case REL_I1: return m->steering.I1_kgm2;
    case REL_I2: return m->steering.I2_kgm2;
    case REL_FC: return m->friction_rack.Fc_N;
    case REL_FS: return m->friction_rack.Fs_N;
    case REL_K1: return m->steering.k1_Nm_per_rad;
    case REL_S0: return m->friction_rack.sigma0_N_per_m;
    case REL_S2: return m->friction_rack.sigma2_Ns_per_m;
    default: return 1.0;
    }
}

int epsil_dxs_plausible(const epsil_params *model, const epsil_diag_finding *f,
                        epsil_diag_rejected *why)
{
    if (f->effect < 0 || f->effect >= EPSIL_FX_COUNT)
        return 1;
    for (int j = 0; j < f->nparams && j < EPSIL_DIAG_MAX_PARAMS; j++) {
        const prange *r = &ranges[f->effect][j];
        if (!(r->hi > r->lo))
            continue;
        double k = rel_of(model, r->rel), lo = r->lo * k, hi = r->hi * k;
        double v = f->params[j], tol = 0.01 * (hi - lo); /* within 1 %: it hits the bound */
        if (r->lo == 0.0 && v >= 0.0) /* a range from nil: only its top is a bound */
            tol = 0.01 * hi;
        int inside = isfinite(v) && v < hi - tol && (r->lo == 0.0 ? v >= 0.0 : v > lo + tol);
        if (lo > 0.0 && hi > 10.0 * lo) { /* decades wide (bristles): 1 % of the log range, else
                                           * a tenth of the range is lost at the bottom */
            const double lt = 0.01 * log(hi / lo);
            inside = isfinite(v) && v > 0.0 && log(v / lo) > lt && log(hi / v) > lt;
        }
        if (!inside) {
            *why = (epsil_diag_rejected){ f->effect, j, v, lo, hi };
            return 0;
        }
    }
    return 1;
}

void epsil_dx_note_rejected(epsil_diag_result *res, const epsil_diag_rejected *why)
{
    epsil_diag_unexplained *u = &res->unexplained;
    for (int i = 0; i < u->nrejected; i++)
        if (u->rejected[i].effect == why->effect) {
            u->rejected[i] = *why;
            return;
        }
    if (u->nrejected < EPSIL_DIAG_MAX_REJECTED)
        u->rejected[u->nrejected++] = *why;
}

/* ---------- the signature ---------- */

#define BAND_CUT_HZ 6.0
/* the verdict's margins (calibrated on clean generated runs, docs/performance.md) */
#define SIG_EXCESS 1.05    /* a channel's held-out rmse over its floor */
#define SIG_STRUCTURED 1.5 /* the regressors' part of the in-band rms over white noise's */
#define SIG_DRIFT 0.5      /* or: an offset and a drift hold this share of the in-band power ... */
#define SIG_DRIFT_BAND 5.0 /* ... and the in-band rms is this many times white noise's */
/* a hidden rack force's part s (in-band, over white noise's) raises the broadband excess only to
 * sqrt(1 + s^2 x 2 x 1.026 fc dt): 1.03 at s = 2.3 (fc 6 Hz, 1 kHz); SIG_EXCESS would ask
 * s > 2.9. The hidden-force test is specific (beyond what the findings took, a law of the
 * motion through the model's own response): it needs the residual above the floor only */
#define SIG_EXCESS_HIDDEN 1.0
/* ... and the force then explains most of what is left (the hypothesis is that the residual is
 * g f - F: a law that explains less is a trait of another residual, the model's own mismatch on
 * holds, which the motion regressors judge), its law passive (a spring, a damping, a friction
 * opposing the motion: coefficient > 0; a sensor filter reads as a negative damping) */
#define SIG_HIDDEN_SHARE (2.0 / 3.0)

static double dot(const double *a, const double *b, size_t n)
{
    double s = 0;
    for (size_t i = 0; i < n; i++)
        s += a[i] * b[i];
    return s;
}

static void centre(double *x, size_t n)
{
    double m = 0;
    for (size_t i = 0; i < n; i++)
        m += x[i];
    m /= (double)n;
    for (size_t i = 0; i < n; i++)
        x[i] -= m;
}

/* peak and quartiles of the in-band power of r (5 ms block means); returns the power's
 * effective bandwidth (sum P)^2 / sum P^2 x df, Hz */
static double band_of(const double *r, size_t n, double dt, epsil_diag_signature *sg)
{
    double beff = 0.0;
    size_t blk = (size_t)fmax(1.0, 0.005 / dt), m = n / blk;
    sg->peak_hz = sg->band_lo_hz = sg->band_hi_hz = 0.0;
    if (m < 32)
        return 0.0;
    size_t N = 1;
    while (N < m)
        N <<= 1;
    size_t nf = N / 2 + 1;
    double *d = malloc(m * sizeof *d), *f = malloc(nf * sizeof *f), *a = malloc(nf * sizeof *a);
    if (d && f && a) {
        for (size_t i = 0; i < m; i++) {
            double s = 0;
            for (size_t j = 0; j < blk; j++)
                s += r[i * blk + j];
            d[i] = s / (double)blk;
        }
        epsil_diag_spectrum(d, m, dt * (double)blk, nf, f, a);
        double tot = 0, best = 0, sq = 0;
        for (size_t k = 0; k < nf; k++)
            if (f[k] > 0.05 && f[k] <= BAND_CUT_HZ) {
                tot += a[k] * a[k];
                sq += a[k] * a[k] * a[k] * a[k];
                if (a[k] > best) {
                    best = a[k];
                    sg->peak_hz = f[k];
                }
            }
        double cum = 0;
        for (size_t k = 0; k < nf && tot > 0; k++)
            if (f[k] > 0.05 && f[k] <= BAND_CUT_HZ) {
                double c0 = cum;
                cum += a[k] * a[k];
                if (c0 < 0.25 * tot && cum >= 0.25 * tot)
                    sg->band_lo_hz = f[k];
                if (c0 < 0.75 * tot && cum >= 0.75 * tot)
                    sg->band_hi_hz = f[k];
            }
        beff = sq > 0 ? tot * tot / sq * (f[1] - f[0]) : 0.0;
    }
    free(d);
    free(f);
    free(a);
    return beff;
}

/* share of sum r^2 an offset and a linear drift in time explain */
static double drift_share(const double *r, const double *t, size_t n)
{
    double mt = 0, mr = 0, ss = 0;
    for (size_t i = 0; i < n; i++) {
        mt += t[i];
        mr += r[i];
        ss += r[i] * r[i];
    }
    mt /= (double)n;
    mr /= (double)n;
    double stt = 0, str = 0;
    for (size_t i = 0; i < n; i++) {
        stt += (t[i] - mt) * (t[i] - mt);
        str += (t[i] - mt) * (r[i] - mr);
    }
    double expl = (double)n * mr * mr + (stt > 0 ? str * str / stt : 0.0);
    return ss > 0 ? expl / ss : 0.0;
}

/* phase of r against u at angular frequency w: r = a u + b u' / w */
static double phase_of(const double *r, const double *u, size_t n, double dt, double w)
{
    if (!(w > 0) || n < 3)
        return 0.0;
    double A11 = 0, A12 = 0, A22 = 0, b1 = 0, b2 = 0;
    for (size_t i = 1; i + 1 < n; i++) {
        double q = (u[i + 1] - u[i - 1]) / (2.0 * dt * w);
        A11 += u[i] * u[i];
        A12 += u[i] * q;
        A22 += q * q;
        b1 += u[i] * r[i];
        b2 += q * r[i];
    }
    double det = A11 * A22 - A12 * A12;
    if (!(det > 1e-12 * A11 * A22))
        return 0.0;
    double a = (b1 * A22 - A12 * b2) / det, b = (A11 * b2 - A12 * b1) / det;
    return 180.0 / M_PI * atan2(b, a);
}

/* sum r du / sum |du| */
static double loop_of(const double *r, const double *u, size_t n)
{
    double s = 0, d = 0;
    for (size_t i = 0; i + 1 < n; i++) {
        double du = u[i + 1] - u[i];
        s += 0.5 * (r[i] + r[i + 1]) * du;
        d += fabs(du);
    }
    return d > 0 ? s / d : 0.0;
}

#define TAKEN EPSIL_DIAG_NSIG /* u[TAKEN]: the findings' part of the prediction */
#define NHF (EPSIL_DIAG_NSIG - EPSIL_DIAG_NSIG_MOTION)

/* the regressors of channel c on [a, b), low-passed like the residual, into u[k] (m each;
 * k <= TAKEN) */
static int regressors(const epsil_dx_signals *s, int c, size_t a, size_t m, double **u)
{
    const double *v = s->var[c][EPSIL_DIAG_VAR_SPEED], *x = s->lag_m[EPSIL_DIAG_CH_RACK];
    for (size_t i = 0; i < m; i++) {
        size_t j = a + i;
        u[EPSIL_DIAG_SIG_POS][i] = s->lag_m[EPSIL_DIAG_CH_RACK][j]; /* the model's: the measured
                                                                   * one holds the rack residual */
        u[EPSIL_DIAG_SIG_SPEED][i] = v[j];
        u[EPSIL_DIAG_SIG_FORCE][i] = s->var[c][EPSIL_DIAG_VAR_FORCE][j];
        u[EPSIL_DIAG_SIG_OUTPUT][i] = s->lag_m[c][j];
        u[EPSIL_DIAG_SIG_SPEED_SQ][i] = fabs(v[j]) * v[j];
        u[EPSIL_DIAG_SIG_DIRECTION][i] = s->var[c][EPSIL_DIAG_VAR_DIRECTION][j];
        u[EPSIL_DIAG_SIG_DIRECTION_LOAD][i] = s->var[c][EPSIL_DIAG_VAR_DIRECTION][j] *
                                              fabs(s->var[c][EPSIL_DIAG_VAR_FORCE][j]);
        u[EPSIL_DIAG_SIG_TIME][i] = s->t_s[j];
        /* a hidden rack force f(x, v) as the channel sees it: the model's response to a unit
         * rack force (the boost curve and the speed schedule move it along the run) times f */
        double g = s->sens_force[c] ? s->sens_force[c][j] : 0.0;
        u[EPSIL_DIAG_SIG_HF_POS][i] = g * x[j];
        u[EPSIL_DIAG_SIG_HF_SPEED][i] = g * v[j];
        u[EPSIL_DIAG_SIG_HF_SPEED_SQ][i] = g * fabs(v[j]) * v[j];
        u[EPSIL_DIAG_SIG_HF_DIRECTION][i] = g * s->var[c][EPSIL_DIAG_VAR_DIRECTION][j];
        u[TAKEN][i] = s->taken[c] ? s->taken[c][j] : 0.0; /* what the findings took */
    }
    for (int k = 0; k <= TAKEN; k++)
        if (k != EPSIL_DIAG_SIG_OUTPUT_RATE &&
            epsil_lowpass4_zero_phase(u[k], u[k], m, BAND_CUT_HZ, s->dt) < 0)
            return -ENOMEM;
    return epsil_derivative(u[EPSIL_DIAG_SIG_OUTPUT], u[EPSIL_DIAG_SIG_OUTPUT_RATE], m, s->dt);
}

/* share of r's variance (r and u centred) the regressors u explain jointly: r projected on
 * their Gram-Schmidt orthonormal basis (a regressor dependent on the earlier ones adds none,
 * and is not counted in *used); u is left orthonormalised */
static double joint_r2(const double *r, double **u, int nu, size_t m, double keep, int *used)
{
    double rr = dot(r, r, m), ex = 0;
    *used = 0;
    for (int k = 0; k < nu && rr > 0; k++) {
        double n0 = sqrt(dot(u[k], u[k], m));
        for (int pass = 0; pass < 2; pass++) /* modified Gram-Schmidt, twice: orthogonal to the
                                              * rounding */
            for (int j = 0; j < k; j++) {
                double p = dot(u[k], u[j], m);
                for (size_t i = 0; i < m; i++)
                    u[k][i] -= p * u[j][i];
            }
        double nk = sqrt(dot(u[k], u[k], m));
        /* what is left of a regressor nearly dependent on the earlier ones (the force is the
         * vehicle law's K x + c v) is their noise, not a regressor: kept above keep x its norm */
        double sc = nk > keep * n0 && nk > 0 ? 1.0 / nk : 0.0;
        *used += sc > 0.0;
        for (size_t i = 0; i < m; i++)
            u[k][i] *= sc;
        double p = dot(r, u[k], m);
        ex += p * p;
    }
    return rr > 0 ? ex / rr : 0.0;
}

/* A hidden rack force f(x, v) reaches channel c as g(t) f (g: the model's response to a unit
 * rack force); the findings may have bent to stand in for it, taking a part F of the
 * prediction, and leave r = g f - F. The share of r's variance the hidden-force regressors
 * explain jointly beyond F (F first in the Gram-Schmidt order: the findings' own misfit, a
 * spurious fit worse on the held-out part, is F's and does not count); the law that explains
 * most beyond F alone, and its coefficient fitted with F (u and r centred; the hidden-force
 * regressors and u[TAKEN] are left orthonormalised). */
static void hidden_test(const double *r, double **u, size_t m, epsil_diag_signature *sg)
{
    const double *F = u[TAKEN];
    double rr = dot(r, r, m), ff = dot(F, F, m), rf = dot(r, F, m), best = 0.0;
    sg->hidden_law = EPSIL_DIAG_SIG_HF_POS;
    sg->hidden_coef = sg->r2_hidden = 0.0;
    for (int k = EPSIL_DIAG_NSIG_MOTION; k < EPSIL_DIAG_NSIG && rr > 0; k++) {
        double hh = dot(u[k], u[k], m), hf = dot(u[k], F, m), rh = dot(r, u[k], m);
        double det = hh * ff - hf * hf;
        if (!(hh > 0.0))
            continue;
        double pr = ff > 0 ? rh - hf * rf / ff : rh, pn = ff > 0 ? det / ff : hh; /* h less F */
        double part = pn > 1e-12 * hh ? pr * pr / pn / rr : 0.0;
        if (part > best) {
            best = part;
            sg->hidden_law = k;
            sg->hidden_coef = ff > 0 && det > 1e-12 * hh * ff ? (rh * ff - hf * rf) / det : rh / hh;
        }
    }
    double *h[NHF + 1] = { u[TAKEN] };
    for (int k = 0; k < NHF; k++)
        h[k + 1] = u[EPSIL_DIAG_SIG_HF_POS + k];
    int used;
    double rf2 = ff > 0 && rr > 0 ? rf * rf / (ff * rr) : 0.0;
    sg->r2_hidden = fmax(0.0, joint_r2(r, h, NHF + 1, m, 1e-4, &used) - rf2);
}

/* r = a u1 + b u2 (centred): the rms of each part, signed as its coefficient */
static void two_parts(const double *r, const double *u1, const double *u2, size_t m, double *p1,
                      double *p2)
{
    double A11 = dot(u1, u1, m), A12 = dot(u1, u2, m), A22 = dot(u2, u2, m);
    double b1 = dot(u1, r, m), b2 = dot(u2, r, m), det = A11 * A22 - A12 * A12;
    *p1 = *p2 = 0.0;
    if (!(det > 1e-9 * A11 * A22))
        return;
    double a = (b1 * A22 - A12 * b2) / det, b = (A11 * b2 - A12 * b1) / det;
    *p1 = a * sqrt(A11 / (double)m);
    *p2 = b * sqrt(A22 / (double)m);
}

/* channel c's signature on [a, b); rl: scratch, u: the regressors' scratch */
static int signature(const epsil_dx_signals *s, int c, size_t a, double noise, double *rl,
                     double **u, epsil_diag_signature *sg)
{
    size_t m = s->b - a;
    const double *r = s->res[c] + a;
    double ss = dot(r, r, m);
    sg->rmse = sqrt(ss / (double)m);
    sg->excess = sg->rmse / noise;
    sg->band_cut_hz = BAND_CUT_HZ;
    if (epsil_lowpass4_zero_phase(r, rl, m, BAND_CUT_HZ, s->dt) < 0 || regressors(s, c, a, m, u) < 0)
        return -ENOMEM;
    double band_rms = sqrt(dot(rl, rl, m) / (double)m);
    sg->band_excess = band_rms / (noise * sqrt(2.0 * 1.026 * BAND_CUT_HZ * s->dt));
    sg->drift_share = drift_share(rl, u[EPSIL_DIAG_SIG_TIME], m);
    double beff = band_of(rl, m, s->dt, sg);
    /* the loops on the residual as it is, the slopes on it and the regressors centred */
    sg->loop_pos = loop_of(rl, u[EPSIL_DIAG_SIG_POS], m);
    sg->loop_speed = loop_of(rl, u[EPSIL_DIAG_SIG_SPEED], m);
    centre(rl, m);
    double rr = dot(rl, rl, m), rms = sqrt(rr / (double)m);
    sg->loop_pos_norm = rms > 0 ? sg->loop_pos / rms : 0.0;
    sg->loop_speed_norm = rms > 0 ? sg->loop_speed / rms : 0.0;
    double w = 2.0 * M_PI * sg->peak_hz;
    sg->follows = 0;
    for (int k = 0; k < EPSIL_DIAG_NSIG; k++) {
        centre(u[k], m);
        double uu = dot(u[k], u[k], m), ru = dot(rl, u[k], m);
        sg->coef[k] = uu > 0 ? ru / uu : 0.0;
        sg->corr[k] = uu > 0 && rr > 0 ? ru / sqrt(uu * rr) : 0.0;
        sg->phase_deg[k] = k == EPSIL_DIAG_SIG_TIME ? 0.0 : phase_of(rl, u[k], m, s->dt, w);
        if (k < EPSIL_DIAG_NSIG_MOTION && fabs(sg->corr[k]) > fabs(sg->corr[sg->follows]))
            sg->follows = k;
    }
    two_parts(rl, u[EPSIL_DIAG_SIG_DIRECTION], u[EPSIL_DIAG_SIG_SPEED_SQ], m, &sg->friction_part,
              &sg->damping_part);
    centre(u[TAKEN], m);
    hidden_test(rl, u, m, sg); /* before joint_r2: it leaves the motion regressors orthonormal */
    int used;
    sg->r2 = joint_r2(rl, u, EPSIL_DIAG_NSIG_MOTION, m, 0.3, &used);
    /* a band-limited residual has about 2 beff T degrees of freedom: p regressors explain
     * p / (2 beff T) of it by chance, whatever it is; what they explain beyond counts. Taken at
     * most a half: on a weave every regressor is the weave's sine and its harmonics, the dof
     * are few, and what follows the motion is what the regressors can tell */
    (void)used;
    double dof = fmax(1.0, 2.0 * beff * (double)m * s->dt);
    double chance = fmin(0.5, EPSIL_DIAG_NSIG_MOTION / dof);
    double r2a = fmax(0.0, (sg->r2 - chance) / (1.0 - chance));
    sg->structured_excess = sg->band_excess * sqrt(r2a);
    chance = fmin(0.5, NHF / dof);
    sg->hidden_excess = sg->band_excess * sqrt(fmax(0.0, (sg->r2_hidden - chance) / (1.0 - chance)));
    return 0;
}

/* ---------- the hint ---------- */

/* the hidden rack force's law in words */
static void hidden_hint(const char *ch, const epsil_diag_signature *g, char *h, size_t len)
{
    static const char *const law[] = {
        [EPSIL_DIAG_SIG_HF_POS - EPSIL_DIAG_SIG_HF_POS] =
            "in phase with position (%+.3g N/m)%s: a centring spring / stiffness not in the model",
        [EPSIL_DIAG_SIG_HF_SPEED - EPSIL_DIAG_SIG_HF_POS] =
            "in phase with speed (%+.3g N s/m)%s: a damping law not in the model",
        [EPSIL_DIAG_SIG_HF_SPEED_SQ - EPSIL_DIAG_SIG_HF_POS] =
            "growing with |speed| (|v| v, %+.3g N s^2/m^2)%s: a damping law not in the model",
        [EPSIL_DIAG_SIG_HF_DIRECTION - EPSIL_DIAG_SIG_HF_POS] =
            "switching with the direction of motion (%+.3g N)%s: a friction law not in the model",
    };
    int n = snprintf(h, len, "%s: a rack force ", ch);
    if (n < 0 || (size_t)n >= len)
        return;
    char how[96];
    snprintf(how, sizeof how, ", %.0f %% of the in-band power beyond what the findings took",
             100.0 * g->r2_hidden);
    snprintf(h + n, len - (size_t)n, law[g->hidden_law - EPSIL_DIAG_SIG_HF_POS], g->hidden_coef,
             how);
}

static void hint_of(const epsil_dx_level *L, epsil_diag_unexplained *un)
{
    int c = un->channel;
    const epsil_diag_signature *g = &un->sig[c];
    const char *ch = L->cat->channels[c];
    char *h = un->hint;
    size_t len = sizeof un->hint;
    if (!un->significant) {
        snprintf(h, len, "nothing significant left: %.2f x the noise floor, in-band %.2f x what noise "
                 "leaves", un->excess, un->band_excess);
        return;
    }
    if (un->ring_channel >= 0) {
        snprintf(h, len, "%s: an oscillation at %.1f Hz (%.3g rms, %.0f %% of what is left over the "
                 "noise) the model does not make: a loop rings, the assist's lag or gain past the "
                 "model's stability margin (the model as given is stable on this run)",
                 L->cat->channels[un->ring_channel], un->ring_hz, un->ring_rms, 100.0 * un->ring_share);
        return;
    }
    int k = g->follows;
    double cr = g->corr[k];
    if (g->drift_share > 0.5 || k == EPSIL_DIAG_SIG_TIME) {
        snprintf(h, len, "%s: slow in time, follows no motion (offset and drift %.0f %% of the "
                 "in-band power, %+.3g per s): a sensor offset or drift, not in the model", ch,
                 100.0 * g->drift_share, g->coef[EPSIL_DIAG_SIG_TIME]);
    } else if (g->hidden_excess > g->structured_excess && g->hidden_coef > 0.0) {
        /* a passive law (a spring, a damping or a friction that opposes the motion): a sensor
         * filter reads as a negative damping through the boost, and is named below */
        hidden_hint(ch, g, h, len);
    } else if (k == EPSIL_DIAG_SIG_OUTPUT_RATE || (k == EPSIL_DIAG_SIG_OUTPUT &&
                                                     fabs(g->phase_deg[k]) > 30.0)) {
        snprintf(h, len, "%s: follows the rate of its own model value (corr %+.2f, %+.3g s), i.e. "
                 "%s the model: a filter or a delay in the sensor path, not in the model", ch,
                 g->corr[EPSIL_DIAG_SIG_OUTPUT_RATE], g->coef[EPSIL_DIAG_SIG_OUTPUT_RATE],
                 g->coef[EPSIL_DIAG_SIG_OUTPUT_RATE] < 0 ? "lags" : "leads");
    } else if (k == EPSIL_DIAG_SIG_OUTPUT) {
        snprintf(h, len, "%s: in proportion to its own model value (corr %+.2f, slope %+.3g, in "
                 "phase): a sensor gain (x %.3g) or scale error, not in the model", ch, cr,
                 g->coef[k], 1.0 + g->coef[k]);
    } else if ((k == EPSIL_DIAG_SIG_SPEED || k == EPSIL_DIAG_SIG_SPEED_SQ ||
                k == EPSIL_DIAG_SIG_DIRECTION || k == EPSIL_DIAG_SIG_DIRECTION_LOAD) &&
               g->damping_part > fabs(g->friction_part)) {
        /* dissipative, and r = a sign(v) + b |v| v has the larger part in b > 0: it grows
         * with the speed faster than a friction (a friction fitted for it leaves a < 0) */
        int grows = fabs(g->corr[EPSIL_DIAG_SIG_SPEED_SQ]) > fabs(g->corr[EPSIL_DIAG_SIG_SPEED]);
        snprintf(h, len, "%s: in phase with rack speed (corr %+.2f, loop vs position %+.2f of its "
                 "rms)%s: a damping law not in the model", ch, g->corr[EPSIL_DIAG_SIG_SPEED],
                 g->loop_pos_norm, grows ? ", grows with |speed| (|v| v fits better than v)" : "");
    } else if (k == EPSIL_DIAG_SIG_DIRECTION || k == EPSIL_DIAG_SIG_DIRECTION_LOAD ||
               k == EPSIL_DIAG_SIG_SPEED || k == EPSIL_DIAG_SIG_SPEED_SQ) {
        snprintf(h, len, "%s: switches with the direction of motion (corr %+.2f, loop vs position "
                 "%+.2f of its rms)%s: a friction law not in the model", ch, cr, g->loop_pos_norm,
                 fabs(g->corr[EPSIL_DIAG_SIG_DIRECTION_LOAD]) > fabs(g->corr[EPSIL_DIAG_SIG_DIRECTION])
                     ? ", grows with the load (a load- or torque-dependent friction)" : "");
    } else if (k == EPSIL_DIAG_SIG_POS) {
        snprintf(h, len, "%s: follows rack position (corr %+.2f, slope %+.3g per m)%s: a spring, "
                 "a position-sensor gain or a position-dependent force, not in the model", ch, cr,
                 g->coef[k], fabs(g->loop_pos_norm) < 0.3 ? " without hysteresis" : " with a loop");
    } else {
        snprintf(h, len, "%s: follows the rack force (corr %+.2f, slope %+.3g per N): a "
                 "load-dependent term (compliance, load-dependent friction), not in the model", ch,
                 cr, g->coef[k]);
    }
}

/* Ringing: the residual's Welch spectrum (1 s segments) above RING_MIN_HZ; the peak bin and its
 * neighbours (+-2 Hz) less the white floor's share there is an oscillation of rms ring_rms; it
 * counts when that is over RING_RMS x the floor and holds RING_SHARE of what the residual has
 * over the floor (a limit cycle of the assist loop: the model as given is stable there, no
 * catalogue parameter makes it ring in phase). */
#define RING_MIN_HZ 15.0
#define RING_RMS 2.0
#define RING_SHARE 0.5
static void ringing(const double *r, size_t n, double dt, double sigma, double *f_hz, double *rms,
                    double *share)
{
    enum { NSEG = 1024 };
    double psd[NSEG / 2 + 1], f[NSEG / 2 + 1];
    *f_hz = *rms = *share = 0.0;
    long nb = n >= NSEG ? epsil_welch_psd(r, n, 1.0 / dt, NSEG, psd, f) : -1;
    if (nb < 8)
        return;
    const double df = f[1] - f[0], N0 = 2.0 * sigma * sigma * dt; /* white: one-sided density */
    long kp = -1;
    double var = 0;
    for (long k = 1; k < nb; k++) {
        var += psd[k] * df;
        if (f[k] >= RING_MIN_HZ && (kp < 0 || psd[k] > psd[kp]))
            kp = k;
    }
    if (kp < 0)
        return;
    const long w = (long)ceil(2.0 / df);
    double p = 0;
    for (long k = kp - w; k <= kp + w; k++)
        if (k >= 1 && k < nb)
            p += (psd[k] - N0) * df;
    const double over = var - sigma * sigma;
    if (!(p > 0) || !(over > 0))
        return;
    *f_hz = f[kp];
    *rms = sqrt(p);
    *share = fmin(p / over, 1.0);
}

int epsil_dx_unexplained(const epsil_dx_level *L, void *lv, const void *m, epsil_diag_result *res)
{
    epsil_diag_unexplained *un = &res->unexplained;
    un->ring_channel = un->ring_effect = -1;
    if (L->sol->plausible == NULL) {
        snprintf(un->hint, sizeof un->hint, "not assessed at this level");
        return 0;
    }
    epsil_dx_signals s;
    memset(&s, 0, sizeof s);
    if (L->sol->signals(lv, m, &s) < 0)
        return 0;
    /* the residual less what the input sensors' noise does to the prediction (errors in the
     * variables: on holds the model's rack is dithered loose by load-cell noise the real rack
     * never felt): what the model itself leaves */
    const epsil_dx_eiv *ev = epsil_dx_eiv_of(L);
    double *corr[EPSIL_DIAG_NCH] = { 0 }, *sf[EPSIL_DIAG_NCH] = { 0 }, *tk[EPSIL_DIAG_NCH] = { 0 };
    if (L->sol->hidden_force) {
        int ok = 1;
        for (int c = 0; c < EPSIL_DIAG_NCH; c++)
            ok &= (sf[c] = malloc(s.n * sizeof(double))) && (tk[c] = malloc(s.n * sizeof(double)));
        if (ok && L->sol->hidden_force(lv, m, sf, tk) == 0)
            for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
                s.sens_force[c] = sf[c];
                s.taken[c] = tk[c];
            }
    }
    if (ev && ev->bias) {
        int ok = 1;
        for (int c = 0; c < EPSIL_DIAG_NCH; c++)
            ok &= (corr[c] = malloc(s.n * sizeof(double))) != NULL;
        if (ok && ev->bias(lv, m, corr) == 0)
            for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
                for (size_t i = 0; i < s.n; i++)
                    corr[c][i] = s.res[c][i] + corr[c][i];
                s.res[c] = corr[c];
            }
    }
    size_t a = res->n_fit > s.a && res->n_fit + 64 < s.b ? res->n_fit : s.a;
    size_t n = s.b - a;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        double fr, rr, sh;
        ringing(s.res[c] + a, n, s.dt, res->noise[c], &fr, &rr, &sh);
        if (rr > RING_RMS * res->noise[c] && sh > RING_SHARE &&
            (un->ring_channel < 0 || rr / res->noise[c] > un->ring_rms / res->noise[un->ring_channel])) {
            un->ring_channel = c;
            un->ring_hz = fr;
            un->ring_rms = rr;
            un->ring_share = sh;
        }
    }
    double *rl = malloc(n * sizeof *rl), *u[TAKEN + 1] = { 0 };
    int rc = rl ? 0 : -ENOMEM;
    for (int k = 0; k <= TAKEN && rc == 0; k++)
        if (!(u[k] = malloc(n * sizeof(double))))
            rc = -ENOMEM;
    for (int c = 0; c < EPSIL_DIAG_NCH && rc == 0; c++)
        rc = signature(&s, c, a, res->noise[c], rl, u, &un->sig[c]);
    free(rl);
    for (int k = 0; k <= TAKEN; k++)
        free(u[k]);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        free(corr[c]);
        free(sf[c]);
        free(tk[c]);
    }
    if (rc < 0)
        return rc;
    un->assessed = 1;
    double e2 = 0;
    un->band_excess = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        e2 += un->sig[c].excess * un->sig[c].excess / EPSIL_DIAG_NCH;
        un->band_excess = fmax(un->band_excess, un->sig[c].band_excess);
    }
    un->excess = sqrt(e2);
    /* the flagged channel: the larger structured part (of the two when neither is flagged) */
    double best = -1.0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        const epsil_diag_signature *g = &un->sig[c];
        int drift = g->drift_share > SIG_DRIFT && g->band_excess > SIG_DRIFT_BAND;
        double st = fmax(g->structured_excess, g->hidden_excess);
        int flag = (g->excess > SIG_EXCESS && (g->structured_excess > SIG_STRUCTURED || drift)) ||
                   (g->excess > SIG_EXCESS_HIDDEN && g->hidden_excess > SIG_STRUCTURED &&
                    g->r2_hidden > SIG_HIDDEN_SHARE && g->hidden_coef > 0.0);
        double score = flag * 1e9 + st + (drift ? g->band_excess : 0.0);
        if (score > best) {
            best = score;
            un->channel = c;
            un->significant = flag;
        }
    }
    un->flagged_signature = un->significant;
    if (un->ring_channel >= 0) {
        un->significant = 1;
        un->channel = un->ring_channel;
    }
    hint_of(L, un);
    return 0;
}
