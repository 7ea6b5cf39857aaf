/* epsil diagnose, steering level. See diagnose.h.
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
 * [sensors]; a pure-noise residual gives J ~ 2. */
#include "analysis/diagnose.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cjson/cJSON.h>

#include "model/steering.h"
#include "signal/stats.h"

const char *const epsil_diag_channel_names[EPSIL_DIAG_NCH] = { "sw_torque_Nm", "rack_pos_m" };
const char *const epsil_diag_var_names[EPSIL_DIAG_NVAR] = {
    "rack_position", "rack_speed", "rack_acceleration", "rack_force", "direction_of_motion",
    "torque_rate"
};

/* ---------- effect catalogue ---------- */

typedef struct fxdef {
    const char *name;
    int np;
    const char *pn[EPSIL_DIAG_MAX_PARAMS];
} fxdef;

static const fxdef FX[EPSIL_FX_COUNT] = {
    [EPSIL_FX_ASSIST_LAG] = { "assist_lag", 1, { "tau_a_s" } },
    [EPSIL_FX_ASSIST_GAIN] = { "assist_gain", 1, { "scale" } },
    [EPSIL_FX_RACK_INERTIA] = { "rack_inertia", 1, { "delta_I2_kgm2" } },
    [EPSIL_FX_COLUMN_INERTIA] = { "column_inertia", 1, { "delta_I1_kgm2" } },
    [EPSIL_FX_COULOMB_FRICTION] = { "coulomb_friction", 1, { "Fc_N" } },
    [EPSIL_FX_STICTION] = { "stiction", 2, { "Fs_N", "vs_m_per_s" } },
    [EPSIL_FX_LOAD_FRICTION] = { "load_friction", 1, { "omega" } },
    [EPSIL_FX_POSITION_RIPPLE] = { "position_ripple", 3, { "amplitude_N", "period_m", "phase_rad" } },
    [EPSIL_FX_TORSION_STIFFNESS] = { "torsion_stiffness", 1, { "k1_Nm_per_rad" } },
    [EPSIL_FX_BACKLASH] = { "backlash", 1, { "width_rad" } },
    [EPSIL_FX_DELAY] = { "delay", 1, { "delay_s" } },
    [EPSIL_FX_PRESLIDING] = { "presliding", 1, { "sigma0_N_per_m" } },
    [EPSIL_FX_DIRECTION_ASYMMETRY] = { "direction_asymmetry", 1, { "offset_N" } },
    [EPSIL_FX_FRICTION_SCALE] = { "friction_scale", 1, { "scale" } },
    [EPSIL_FX_INERTIA_SCALE] = { "inertia_scale", 1, { "scale" } },
};

const char *epsil_diag_effect_name(int e)
{
    return e >= 0 && e < EPSIL_FX_COUNT ? FX[e].name : "none";
}

int epsil_diag_effect_from_name(const char *name)
{
    for (int e = 0; e < EPSIL_FX_COUNT; e++)
        if (strcmp(FX[e].name, name) == 0)
            return e;
    return -1;
}

void epsil_diag_options_default(epsil_diag_options *o)
{
    memset(o, 0, sizeof *o);
    o->fit_fraction = 0.6;
    o->min_gain_pct = 10.0;
    o->min_excess = 1.15;
    o->max_findings = 3;
    o->max_candidates = 6;
    o->nsub = 10;
    o->fit_decimation = 2;
    o->min_duration_s = 5.0;
}

/* ---------- run validation ---------- */

static const char *col_name(int k)
{
    static const char *const names[] = { "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m",
        "tierod_force_left_N", "tierod_force_right_N", "vehicle_speed_mps", "tierod_perp_left_N",
        "tierod_perp_right_N" };
    return names[k];
}

static const double *col_ptr(const epsil_diag_run *r, int k)
{
    const double *p[] = { r->t_s, r->sw_angle_rad, r->sw_torque_Nm, r->rack_pos_m,
        r->tierod_force_left_N, r->tierod_force_right_N, r->vehicle_speed_mps,
        r->tierod_perp_left_N, r->tierod_perp_right_N };
    return p[k];
}

static void where(const epsil_diag_run *r, size_t i, char *buf, size_t len)
{
    if (r->row_line)
        snprintf(buf, len, "line %zu", r->row_line[i]);
    else
        snprintf(buf, len, "sample %zu", i);
}

/* a required column that is absent: name it, and a same-stem column with another unit if any */
static int missing_column(const epsil_run_table *t, const char *name, epsil_error *err)
{
    const char *us = strrchr(name, '_');
    size_t stem = us ? (size_t)(us - name) : strlen(name);
    for (size_t c = 0; c < t->ncols; c++)
        if (strncmp(t->names[c], name, stem) == 0 && t->names[c][stem] == '_')
            return epsil_fail(err, -EINVAL,
                              "%s: column '%s' has the wrong unit or name: expected '%s' (SI)",
                              t->source ? t->source : "run", t->names[c], name);
    return epsil_fail(err, -EINVAL, "%s: missing column '%s'", t->source ? t->source : "run", name);
}

int epsil_diag_run_from_table(const epsil_run_table *t, epsil_diag_run *r, epsil_error *err)
{
    static const char *const req[] = { "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m",
        "tierod_force_left_N", "tierod_force_right_N", "vehicle_speed_mps" };
    for (size_t k = 0; k < sizeof req / sizeof req[0]; k++)
        if (epsil_run_table_find(t, req[k]) < 0)
            return missing_column(t, req[k], err);
    int rc = epsil_run_check(t, err);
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

int epsil_diag_run_check(const epsil_diag_run *run, double min_duration_s, epsil_error *err)
{
    char w[64];
    for (int k = 0; k < 7; k++)
        if (!col_ptr(run, k))
            return epsil_fail(err, -EINVAL, "missing column '%s'", col_name(k));
    if ((run->tierod_perp_left_N == NULL) != (run->tierod_perp_right_N == NULL))
        return epsil_fail(err, -EINVAL, "column '%s' without '%s'",
                          run->tierod_perp_left_N ? "tierod_perp_left_N" : "tierod_perp_right_N",
                          run->tierod_perp_left_N ? "tierod_perp_right_N" : "tierod_perp_left_N");
    if (run->n < 3)
        return epsil_fail(err, -EINVAL, "run has %zu samples, too short", run->n);
    for (int k = 0; k < 9; k++) {
        const double *c = col_ptr(run, k);
        if (!c)
            continue;
        for (size_t i = 0; i < run->n; i++)
            if (!isfinite(c[i])) {
                where(run, i, w, sizeof w);
                return epsil_fail(err, -EINVAL, "column '%s', %s: value is not finite",
                                  col_name(k), w);
            }
    }
    /* unit plausibility: the sensors of appendix D cannot read beyond these */
    static const struct { int k; double lim; const char *hint; } lim[] = {
        { 1, 25.0, "degrees in a radian column?" },     /* wheel range +-1250 deg = 21.8 rad */
        { 2, 500.0, "N.mm or N.cm in a N.m column?" },
        { 3, 0.5, "millimetres in a metre column?" },
        { 4, 1e5, "kN/N mix-up or load-cell counts?" },
        { 5, 1e5, "kN/N mix-up or load-cell counts?" },
        { 6, 120.0, "km/h in a m/s column?" },
    };
    for (size_t j = 0; j < sizeof lim / sizeof lim[0]; j++) {
        const double *c = col_ptr(run, lim[j].k);
        for (size_t i = 0; i < run->n; i++)
            if (fabs(c[i]) > lim[j].lim) {
                where(run, i, w, sizeof w);
                return epsil_fail(err, -EINVAL, "column '%s', %s: |%g| beyond %g (%s)",
                                  col_name(lim[j].k), w, c[i], lim[j].lim, lim[j].hint);
            }
    }
    const double *t = run->t_s;
    double dt = (t[run->n - 1] - t[0]) / (double)(run->n - 1);
    for (size_t i = 1; i < run->n; i++) {
        double d = t[i] - t[i - 1];
        if (!(d > 0.0)) {
            where(run, i, w, sizeof w);
            return epsil_fail(err, -EINVAL, "column 't_s', %s: time not strictly increasing", w);
        }
        if (fabs(d - dt) > 0.01 * dt) {
            where(run, i, w, sizeof w);
            return epsil_fail(err, -EINVAL,
                              "column 't_s', %s: non-uniform sampling (step %.6g s, mean %.6g s)",
                              w, d, dt);
        }
    }
    double dur = t[run->n - 1] - t[0];
    if (dur < min_duration_s)
        return epsil_fail(err, -EINVAL, "run lasts %.4g s, diagnose needs at least %.4g s", dur,
                          min_duration_s);
    if (dt > 0.01)
        return epsil_fail(err, -EINVAL, "column 't_s': step %.4g s too coarse (at most 0.01 s)", dt);
    return 0;
}

/* ---------- signal helpers ---------- */

double epsil_diag_corr(const double *a, const double *b, size_t i0, size_t i1)
{
    double ma = 0, mb = 0;
    size_t n = i1 - i0;
    if (n < 2)
        return 0.0;
    for (size_t i = i0; i < i1; i++) {
        ma += a[i];
        mb += b[i];
    }
    ma /= n;
    mb /= n;
    double sab = 0, saa = 0, sbb = 0;
    for (size_t i = i0; i < i1; i++) {
        double u = a[i] - ma, v = b[i] - mb;
        sab += u * v;
        saa += u * u;
        sbb += v * v;
    }
    return saa > 0 && sbb > 0 ? sab / sqrt(saa * sbb) : 0.0;
}

void epsil_diag_spectrum(const double *x, size_t n, double dt_s, size_t nf, double *freq_hz,
                         double *mag)
{
    size_t N = 1;
    while (N < n)
        N <<= 1;
    double *re = calloc(N, sizeof *re), *im = calloc(N, sizeof *im);
    if (!re || !im) {
        free(re);
        free(im);
        for (size_t k = 0; k < nf; k++)
            freq_hz[k] = mag[k] = 0.0;
        return;
    }
    double m = 0;
    for (size_t i = 0; i < n; i++)
        m += x[i];
    m /= (double)n;
    for (size_t i = 0; i < n; i++) /* Hann window */
        re[i] = (x[i] - m) * (0.5 - 0.5 * cos(2.0 * M_PI * (double)i / (double)(n - 1)));
    epsil_fft(re, im, N, 0);
    for (size_t k = 0; k < nf; k++) {
        size_t b = nf > 1 ? k * (N / 2) / (nf - 1) : 0;
        if (b > N / 2)
            b = N / 2;
        freq_hz[k] = (double)b / ((double)N * dt_s);
        mag[k] = 4.0 * hypot(re[b], im[b]) / (double)n; /* Hann: amplitude of a sine */
    }
    free(re);
    free(im);
}

/* dominant frequency of x above 0.05 Hz (block-averaged to ~200 Hz first) */
static double dominant_freq(const double *x, size_t n, double dt)
{
    size_t blk = (size_t)(0.005 / dt);
    if (blk < 1)
        blk = 1;
    size_t m = n / blk;
    if (m < 16)
        return 0.0;
    double *d = malloc(m * sizeof *d);
    if (!d)
        return 0.0;
    for (size_t i = 0; i < m; i++) {
        double s = 0;
        for (size_t j = 0; j < blk; j++)
            s += x[i * blk + j];
        d[i] = s / (double)blk;
    }
    size_t nf = 2048;
    double *f = malloc(nf * sizeof *f), *a = malloc(nf * sizeof *a);
    double best = 0, fbest = 0;
    if (f && a) {
        epsil_diag_spectrum(d, m, dt * (double)blk, nf, f, a);
        for (size_t k = 0; k < nf; k++)
            if (f[k] > 0.05 && a[k] > best) {
                best = a[k];
                fbest = f[k];
            }
    }
    free(f);
    free(a);
    free(d);
    return fbest;
}

/* ---------- prepared run and simulation ---------- */

typedef struct prep {
    size_t n, n_fit;
    double dt;
    double *th1, *w1, *a1, *F, *Fp, *spd; /* model inputs */
    const double *y[EPSIL_DIAG_NCH];      /* measured outputs */
    double sigma[EPSIL_DIAG_NCH], wgt[EPSIL_DIAG_NCH];
    int have_perp;
    int nsub, decim;
    int nsims;
    double angle_cutoff_hz, force_cutoff_hz; /* low-passes applied to the angle, the forces */
    const epsil_params *orig;             /* the model as given (deltas refer to it) */
} prep;

typedef struct simout {
    double *y[EPSIL_DIAG_NCH];
    double *v, *a; /* optional (full runs) */
    size_t n;      /* samples simulated: 0 .. n-1 */
    int stride;
} simout;

static int simout_alloc(simout *s, size_t n, int with_va)
{
    memset(s, 0, sizeof *s);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        if (!(s->y[c] = calloc(n, sizeof(double))))
            return -ENOMEM;
    if (with_va && (!(s->v = calloc(n, sizeof(double))) || !(s->a = calloc(n, sizeof(double)))))
        return -ENOMEM;
    return 0;
}

static void simout_free(simout *s)
{
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        free(s->y[c]);
    free(s->v);
    free(s->a);
    memset(s, 0, sizeof *s);
}

/* Simulate samples 0 .. n_end-1 with a step of `stride` samples (outputs at multiples of
 * stride). Fails with -ERANGE when the simulation diverges. */
static int simulate(prep *pp, const epsil_params *p, size_t n_end, int stride, simout *o,
                    epsil_error *err)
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
    o->y[0][0] = out.T_sw_Nm;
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
        o->y[0][k] = out.T_sw_Nm;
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

static int delay_channel_index(const epsil_params *p)
{
    if (p->effects.delay_s <= 0.0)
        return -1;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        if (strcmp(p->effects.delay_channel, epsil_diag_channel_names[c]) == 0)
            return c;
    return -1;
}

/* Prediction of channel c at sample i: the simulated output, lagged by the model's delay. */
static inline double pred_at(const simout *o, int c, size_t i, int dch, double dsamp)
{
    if (c != dch)
        return o->y[c][i];
    double u = (double)i - dsamp;
    if (u <= 0.0)
        return o->y[c][0];
    size_t k = (size_t)u;
    double f = u - (double)k;
    if (k + 1 >= o->n)
        return o->y[c][o->n - 1];
    return o->y[c][k] * (1.0 - f) + o->y[c][k + 1] * f;
}

/* Noise-weighted cost over samples [i0, i1) with the given stride; rmse per channel optional. */
static double cost(const prep *pp, const epsil_params *p, const simout *o, size_t i0, size_t i1,
                   int stride, double *rmse)
{
    int dch = delay_channel_index(p);
    double dsamp = dch >= 0 ? p->effects.delay_s / pp->dt : 0.0;
    double J = 0;
    if (i1 > o->n)
        i1 = o->n;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        double s = 0;
        size_t cnt = 0;
        for (size_t i = i0; i < i1; i += (size_t)stride) {
            double r = pp->y[c][i] - pred_at(o, c, i, dch, dsamp);
            s += r * r;
            cnt++;
        }
        double ms = cnt ? s / (double)cnt : 0.0;
        if (rmse)
            rmse[c] = sqrt(ms);
        J += ms * pp->wgt[c];
    }
    return J;
}

static void residual(const prep *pp, const epsil_params *p, const simout *o, int c, double *r)
{
    int dch = delay_channel_index(p);
    double dsamp = dch >= 0 ? p->effects.delay_s / pp->dt : 0.0;
    for (size_t i = 0; i < o->n; i++)
        r[i] = pp->y[c][i] - pred_at(o, c, i, dch, dsamp);
}

/* ---------- effect parameters (fit space u: log for scale-like parameters) ---------- */

/* friction_scale multiplies the EPS's friction as a whole (rack Fc_N, Fs_N, sigma2_Ns_per_m
 * and column Tc_Nm; the bristles sigma0, sigma1 and the Stribeck speed stay), inertia_scale
 * both inertias (I1, I2): what a real unit's friction or inertia a few per cent off nominal
 * does. The current scale is read from the keys no other effect moves (sigma2 and Tc; I1 and
 * I2 as a geometric mean), so that a scale fitted after coulomb_friction or an inertia delta
 * multiplies the model as it stands. */
static double ratio_log(double v, double v0, int *n)
{
    if (!(v0 > 0.0) || !(v > 0.0))
        return 0.0;
    (*n)++;
    return log(v / v0);
}

static double friction_scale_of(const epsil_params *p, const epsil_params *o)
{
    int n = 0;
    double s = ratio_log(p->friction_rack.sigma2_Ns_per_m, o->friction_rack.sigma2_Ns_per_m, &n) +
               ratio_log(p->friction_column.Tc_Nm, o->friction_column.Tc_Nm, &n);
    if (n == 0)
        s = ratio_log(p->friction_rack.Fc_N, o->friction_rack.Fc_N, &n) +
            ratio_log(p->friction_rack.Fs_N, o->friction_rack.Fs_N, &n);
    return n ? exp(s / n) : 1.0;
}

static double inertia_scale_of(const epsil_params *p, const epsil_params *o)
{
    int n = 0;
    double s = ratio_log(p->steering.I1_kgm2, o->steering.I1_kgm2, &n) +
               ratio_log(p->steering.I2_kgm2, o->steering.I2_kgm2, &n);
    return n ? exp(s / n) : 1.0;
}

typedef struct fitvar {
    double lo, hi;   /* bounds in u */
    double du;       /* sensitivity step in u */
    int logsp;
} fitvar;

static void fx_vars(int e, const epsil_params *p, const epsil_params *orig, fitvar *v)
{
    memset(v, 0, sizeof(fitvar) * EPSIL_DIAG_MAX_PARAMS);
    switch (e) {
    case EPSIL_FX_ASSIST_LAG: v[0] = (fitvar){ log(2e-4), log(0.5), 0.5, 1 }; break;
    case EPSIL_FX_ASSIST_GAIN: v[0] = (fitvar){ 0.1, 5.0, 0.1, 0 }; break;
    case EPSIL_FX_RACK_INERTIA: /* log of the total I2 (the response is far from linear in it) */
        v[0] = (fitvar){ log(0.1 * orig->steering.I2_kgm2), log(50.0 * orig->steering.I2_kgm2), 0.7, 1 };
        break;
    case EPSIL_FX_COLUMN_INERTIA:
        v[0] = (fitvar){ -0.9 * orig->steering.I1_kgm2, 1.0, 0.01 + 0.1 * orig->steering.I1_kgm2, 0 };
        break;
    case EPSIL_FX_COULOMB_FRICTION:
        v[0] = (fitvar){ 0.0, 1e4, 0.2 * p->friction_rack.Fc_N + 20.0, 0 };
        break;
    case EPSIL_FX_STICTION:
        v[0] = (fitvar){ p->friction_rack.Fc_N, 2e4,
                         0.3 * (p->friction_rack.Fs_N - p->friction_rack.Fc_N) + 30.0, 0 };
        v[1] = (fitvar){ log(2e-4), log(0.05), 0.4, 1 };
        break;
    case EPSIL_FX_LOAD_FRICTION: v[0] = (fitvar){ 0.0, 1.0, 0.05, 0 }; break;
    case EPSIL_FX_POSITION_RIPPLE:
        v[0] = (fitvar){ 0.0, 1e4, 10.0, 0 };
        v[1] = (fitvar){ log(2e-4), log(0.5), 0.01, 1 };
        v[2] = (fitvar){ -10.0, 10.0, 0.1, 0 };
        break;
    case EPSIL_FX_TORSION_STIFFNESS: v[0] = (fitvar){ log(1.0), log(1e5), 0.2, 1 }; break;
    case EPSIL_FX_BACKLASH: v[0] = (fitvar){ 0.0, 0.2, 0.005, 0 }; break;
    case EPSIL_FX_DELAY: v[0] = (fitvar){ 0.0, 0.5, 0.005, 0 }; break;
    case EPSIL_FX_PRESLIDING: v[0] = (fitvar){ log(10.0), log(1e9), 1.0, 1 }; break;
    case EPSIL_FX_DIRECTION_ASYMMETRY: v[0] = (fitvar){ -5e3, 5e3, 20.0, 0 }; break;
    case EPSIL_FX_FRICTION_SCALE: v[0] = (fitvar){ 0.5, 2.0, 0.05, 0 }; break;
    case EPSIL_FX_INERTIA_SCALE: v[0] = (fitvar){ 0.5, 2.0, 0.1, 0 }; break;
    default: break;
    }
}

/* current values in u */
static void fx_get(int e, const epsil_params *p, const epsil_params *orig, double *u)
{
    switch (e) {
    case EPSIL_FX_ASSIST_LAG: u[0] = log(p->assist.tau_a_s); break;
    case EPSIL_FX_ASSIST_GAIN: u[0] = p->effects.assist_gain_scale; break;
    case EPSIL_FX_RACK_INERTIA: u[0] = log(p->steering.I2_kgm2); break;
    case EPSIL_FX_COLUMN_INERTIA: u[0] = p->steering.I1_kgm2 - orig->steering.I1_kgm2; break;
    case EPSIL_FX_COULOMB_FRICTION: u[0] = p->friction_rack.Fc_N; break;
    case EPSIL_FX_STICTION:
        u[0] = p->friction_rack.Fs_N;
        u[1] = log(p->friction_rack.vs_m_per_s);
        break;
    case EPSIL_FX_LOAD_FRICTION: u[0] = p->friction_rack.omega; break;
    case EPSIL_FX_POSITION_RIPPLE:
        u[0] = p->effects.ripple_amplitude_N;
        u[1] = log(p->effects.ripple_period_m);
        u[2] = p->effects.ripple_phase_rad;
        break;
    case EPSIL_FX_TORSION_STIFFNESS: u[0] = log(p->steering.k1_Nm_per_rad); break;
    case EPSIL_FX_BACKLASH: u[0] = p->effects.backlash_width_rad; break;
    case EPSIL_FX_DELAY: u[0] = p->effects.delay_s; break;
    case EPSIL_FX_PRESLIDING: u[0] = log(p->friction_rack.sigma0_N_per_m); break;
    case EPSIL_FX_DIRECTION_ASYMMETRY: u[0] = p->effects.asymmetry_offset_N; break;
    case EPSIL_FX_FRICTION_SCALE: u[0] = friction_scale_of(p, orig); break;
    case EPSIL_FX_INERTIA_SCALE: u[0] = inertia_scale_of(p, orig); break;
    default: break;
    }
}

/* q = p with the effect's parameters set to u (clipped to the bounds) */
static void fx_set(int e, const epsil_params *p, const epsil_params *orig, const double *u_in,
                   epsil_params *q)
{
    fitvar v[EPSIL_DIAG_MAX_PARAMS];
    fx_vars(e, p, orig, v);
    double u[EPSIL_DIAG_MAX_PARAMS];
    for (int j = 0; j < FX[e].np; j++)
        u[j] = fmin(fmax(u_in[j], v[j].lo), v[j].hi);
    *q = *p;
    switch (e) {
    case EPSIL_FX_ASSIST_LAG: q->assist.tau_a_s = exp(u[0]); break;
    case EPSIL_FX_ASSIST_GAIN: q->effects.assist_gain_scale = u[0]; break;
    case EPSIL_FX_RACK_INERTIA: q->steering.I2_kgm2 = exp(u[0]); break;
    case EPSIL_FX_COLUMN_INERTIA: q->steering.I1_kgm2 = orig->steering.I1_kgm2 + u[0]; break;
    case EPSIL_FX_COULOMB_FRICTION:
        q->friction_rack.Fc_N = u[0];
        q->friction_rack.Fs_N = u[0] + (p->friction_rack.Fs_N - p->friction_rack.Fc_N);
        if (q->friction_rack.Fs_N < 0.0)
            q->friction_rack.Fs_N = 0.0;
        break;
    case EPSIL_FX_STICTION:
        q->friction_rack.Fs_N = u[0];
        q->friction_rack.vs_m_per_s = exp(u[1]);
        break;
    case EPSIL_FX_LOAD_FRICTION: q->friction_rack.omega = u[0]; break;
    case EPSIL_FX_POSITION_RIPPLE:
        q->effects.ripple_amplitude_N = u[0];
        q->effects.ripple_period_m = exp(u[1]);
        q->effects.ripple_phase_rad = remainder(u[2], 2.0 * M_PI);
        break;
    case EPSIL_FX_TORSION_STIFFNESS: q->steering.k1_Nm_per_rad = exp(u[0]); break;
    case EPSIL_FX_BACKLASH: q->effects.backlash_width_rad = u[0]; break;
    case EPSIL_FX_DELAY: q->effects.delay_s = u[0]; break;
    case EPSIL_FX_PRESLIDING: q->friction_rack.sigma0_N_per_m = exp(u[0]); break;
    case EPSIL_FX_DIRECTION_ASYMMETRY: q->effects.asymmetry_offset_N = u[0]; break;
    case EPSIL_FX_FRICTION_SCALE: { /* the model's own keys, relative to its current scale */
        double f = u[0] / friction_scale_of(p, orig);
        q->friction_rack.Fc_N = p->friction_rack.Fc_N * f;
        q->friction_rack.Fs_N = p->friction_rack.Fs_N * f;
        q->friction_rack.sigma2_Ns_per_m = p->friction_rack.sigma2_Ns_per_m * f;
        q->friction_column.Tc_Nm = p->friction_column.Tc_Nm * f;
        break;
    }
    case EPSIL_FX_INERTIA_SCALE: {
        double f = u[0] / inertia_scale_of(p, orig);
        q->steering.I1_kgm2 = p->steering.I1_kgm2 * f;
        q->steering.I2_kgm2 = p->steering.I2_kgm2 * f;
        break;
    }
    default: break;
    }
}

/* reported values (actual, deltas where the name says so) */
static void fx_report(int e, const epsil_params *p, const epsil_params *orig, double *val)
{
    double u[EPSIL_DIAG_MAX_PARAMS] = { 0 };
    fx_get(e, p, orig, u);
    fitvar v[EPSIL_DIAG_MAX_PARAMS];
    fx_vars(e, p, orig, v);
    for (int j = 0; j < FX[e].np; j++)
        val[j] = v[j].logsp ? exp(u[j]) : u[j];
    if (e == EPSIL_FX_POSITION_RIPPLE)
        val[2] = u[2];
    if (e == EPSIL_FX_RACK_INERTIA)
        val[0] = p->steering.I2_kgm2 - orig->steering.I2_kgm2;
}

/* ---------- fitting machinery ---------- */

typedef struct ctx {
    prep *pp;
    size_t nfit;          /* fit part: samples [0, nfit) */
    int stride;           /* fit simulations' step in samples */
    simout base;          /* current model on the fit part */
    simout work;          /* scratch */
    double *r[EPSIL_DIAG_NCH];   /* current residual on the fit part */
    double *S[4][EPSIL_DIAG_NCH]; /* sensitivities scratch */
    double J0;
    double x_range;       /* rack travel on the fit part */
    epsil_error *err;
} ctx;

/* J on the fit part for params q (simulated into c->work) */
static int fit_cost(ctx *c, const epsil_params *q, double *J)
{
    int rc = simulate(c->pp, q, c->nfit, c->stride, &c->work, c->err);
    if (rc < 0) {
        *J = INFINITY; /* a diverging trial is just a bad trial */
        c->err->code = 0;
        c->err->msg[0] = '\0';
        return 0;
    }
    *J = cost(c->pp, q, &c->work, 0, c->nfit, c->stride, NULL);
    return 0;
}

/* sensitivity of the predicted outputs: (pred(q) - pred(p)) / du, into S[slot] */
static int sensitivity(ctx *c, const epsil_params *p, const epsil_params *q, double du, int slot)
{
    int rc = simulate(c->pp, q, c->nfit, c->stride, &c->work, c->err);
    if (rc < 0) {
        c->err->code = 0;
        c->err->msg[0] = '\0';
        for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
            memset(c->S[slot][ch], 0, c->nfit * sizeof(double));
        return -1;
    }
    int dq = delay_channel_index(q), dp = delay_channel_index(p);
    double sq = dq >= 0 ? q->effects.delay_s / c->pp->dt : 0, sp = dp >= 0 ? p->effects.delay_s / c->pp->dt : 0;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        for (size_t i = 0; i < c->nfit; i += (size_t)c->stride)
            c->S[slot][ch][i] = (pred_at(&c->work, ch, i, dq, sq) - pred_at(&c->base, ch, i, dp, sp)) / du;
    return 0;
}

static double dotw(const ctx *c, double *const a[EPSIL_DIAG_NCH], double *const b[EPSIL_DIAG_NCH])
{
    double s = 0;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++) {
        double t = 0;
        size_t cnt = 0;
        for (size_t i = 0; i < c->nfit; i += (size_t)c->stride) {
            t += a[ch][i] * b[ch][i];
            cnt++;
        }
        s += c->pp->wgt[ch] * t / (double)cnt;
    }
    return s;
}

static int set_base(ctx *c, const epsil_params *p)
{
    int rc = simulate(c->pp, p, c->nfit, c->stride, &c->base, c->err);
    if (rc < 0)
        return rc;
    c->J0 = cost(c->pp, p, &c->base, 0, c->nfit, c->stride, NULL);
    int dch = delay_channel_index(p);
    double ds = dch >= 0 ? p->effects.delay_s / c->pp->dt : 0;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        for (size_t i = 0; i < c->nfit; i++)
            c->r[ch][i] = c->pp->y[ch][i] - pred_at(&c->base, ch, i, dch, ds);
    return 0;
}

/* golden section in the first parameter of effect e (u space) on [a, b], the others held at
 * u_rest; n evaluations */
static double golden(ctx *c, int e, const epsil_params *p, const double *u_rest, double a, double b,
                     int n, double *Jbest)
{
    const double g = 0.6180339887498949;
    epsil_params q;
    double u[EPSIL_DIAG_MAX_PARAMS];
    memcpy(u, u_rest, sizeof u);
    double x1 = b - g * (b - a), x2 = a + g * (b - a), f1, f2;
    u[0] = x1;
    fx_set(e, p, c->pp->orig, u, &q);
    fit_cost(c, &q, &f1);
    u[0] = x2;
    fx_set(e, p, c->pp->orig, u, &q);
    fit_cost(c, &q, &f2);
    for (int k = 2; k < n; k++) {
        if (f1 < f2) {
            b = x2; x2 = x1; f2 = f1;
            x1 = b - g * (b - a);
            u[0] = x1;
            fx_set(e, p, c->pp->orig, u, &q);
            fit_cost(c, &q, &f1);
        } else {
            a = x1; x1 = x2; f1 = f2;
            x2 = a + g * (b - a);
            u[0] = x2;
            fx_set(e, p, c->pp->orig, u, &q);
            fit_cost(c, &q, &f2);
        }
    }
    *Jbest = f1 < f2 ? f1 : f2;
    return f1 < f2 ? x1 : x2;
}

/* 1-D fit of the first parameter: bracket from the Gauss-Newton step beta (in u), golden
 * section, extension when the minimum sits on a bracket edge that is not a bound. */
static void fit_1d(ctx *c, int e, const epsil_params *p, double beta, epsil_params *best, double *Jb)
{
    fitvar v[EPSIL_DIAG_MAX_PARAMS];
    fx_vars(e, p, c->pp->orig, v);
    double u[EPSIL_DIAG_MAX_PARAMS] = { 0 };
    fx_get(e, p, c->pp->orig, u);
    double u0 = u[0];
    double ug = u0 + beta;
    double span = fmax(fabs(beta), v[0].du);
    double a = fmin(u0, ug) - 0.5 * span, b = fmax(u0, ug) + 0.5 * span;
    int neval = 12;
    if (e == EPSIL_FX_BACKLASH) {
        /* a dead zone acts at second order from zero width: the step says little, search
         * the plausible widths (up to 0.06 rad, 3.4 deg) */
        a = fmax(0.0, u0 - 0.02);
        b = u0 + 0.06;
        neval = 16;
    }
    a = fmax(a, v[0].lo);
    b = fmin(b, v[0].hi);
    double J;
    double ub = golden(c, e, p, u, a, b, neval, &J);
    for (int ext = 0; ext < 2; ext++) {
        double w = b - a;
        if (ub - a < 0.03 * w && a > v[0].lo) {
            b = a + 0.1 * w;
            a = fmax(v[0].lo, a - 2.0 * w);
        } else if (b - ub < 0.03 * w && b < v[0].hi) {
            a = b - 0.1 * w;
            b = fmin(v[0].hi, b + 2.0 * w);
        } else {
            break;
        }
        double J2;
        double u2 = golden(c, e, p, u, a, b, 12, &J2);
        if (J2 < J) {
            J = J2;
            ub = u2;
        }
    }
    u[0] = ub;
    fx_set(e, p, c->pp->orig, u, best);
    *Jb = J;
}

/* small dense solve (n <= 3) with partial pivoting; returns -1 if singular */
static int solve(int n, double A[3][3], double *b, double *x)
{
    double M[3][4];
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++)
            M[i][j] = A[i][j];
        M[i][n] = b[i];
    }
    for (int k = 0; k < n; k++) {
        int piv = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(M[i][k]) > fabs(M[piv][k]))
                piv = i;
        if (fabs(M[piv][k]) < 1e-300)
            return -1;
        for (int j = 0; j <= n; j++) {
            double t = M[k][j]; M[k][j] = M[piv][j]; M[piv][j] = t;
        }
        for (int i = k + 1; i < n; i++) {
            double f = M[i][k] / M[k][k];
            for (int j = k; j <= n; j++)
                M[i][j] -= f * M[k][j];
        }
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = M[i][n];
        for (int j = i + 1; j < n; j++)
            s -= M[i][j] * x[j];
        x[i] = s / M[i][i];
    }
    return 0;
}

/* damped Gauss-Newton in u for a multi-parameter effect, starting at p's values */
static void fit_gn(ctx *c, int e, const epsil_params *p0, int iters, epsil_params *best, double *Jb)
{
    int np = FX[e].np;
    epsil_params p = *p0, q;
    fitvar v[EPSIL_DIAG_MAX_PARAMS];
    double lambda = 1e-3;
    if (set_base(c, &p) < 0) {
        *best = p;
        *Jb = INFINITY;
        return;
    }
    double J = c->J0;
    for (int it = 0; it < iters; it++) {
        fx_vars(e, &p, c->pp->orig, v);
        double u[EPSIL_DIAG_MAX_PARAMS] = { 0 };
        fx_get(e, &p, c->pp->orig, u);
        for (int j = 0; j < np; j++) {
            double uj[EPSIL_DIAG_MAX_PARAMS];
            memcpy(uj, u, sizeof uj);
            double du = v[j].du;
            if (uj[j] + du > v[j].hi)
                du = -du;
            uj[j] += du;
            fx_set(e, &p, c->pp->orig, uj, &q);
            sensitivity(c, &p, &q, du, j);
        }
        double A[3][3], g[3];
        for (int i = 0; i < np; i++) {
            g[i] = dotw(c, c->r, c->S[i]);
            for (int j = 0; j < np; j++)
                A[i][j] = dotw(c, c->S[i], c->S[j]);
        }
        int improved = 0;
        for (int tr = 0; tr < 4 && !improved; tr++) {
            double Ad[3][3], d[3];
            for (int i = 0; i < np; i++)
                for (int j = 0; j < np; j++)
                    Ad[i][j] = A[i][j] + (i == j ? lambda * A[i][i] + 1e-30 : 0.0);
            if (solve(np, Ad, g, d) < 0)
                break;
            double un[EPSIL_DIAG_MAX_PARAMS] = { 0 };
            for (int j = 0; j < np; j++)
                un[j] = u[j] + d[j];
            fx_set(e, &p, c->pp->orig, un, &q);
            double Jn;
            fit_cost(c, &q, &Jn);
            if (Jn < J) {
                improved = 1;
                lambda *= 0.3;
                p = q;
                J = Jn;
                /* the trial's simulation is the new base */
                simout t = c->base;
                c->base = c->work;
                c->work = t;
                c->J0 = J;
                int dch = delay_channel_index(&p);
                double ds = dch >= 0 ? p.effects.delay_s / c->pp->dt : 0;
                for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
                    for (size_t i = 0; i < c->nfit; i += (size_t)c->stride)
                        c->r[ch][i] = c->pp->y[ch][i] - pred_at(&c->base, ch, i, dch, ds);
            } else {
                lambda = lambda < 1e-3 ? 1e-1 : lambda * 10.0;
            }
        }
        if (!improved)
            break;
    }
    *best = p;
    *Jb = J;
}

/* ---------- ranking ---------- */

typedef struct cand {
    int effect;
    double explained;   /* fraction of J0 */
    double beta;        /* GN step in u (1-D) */
    int channel;        /* delay */
    double period_m;    /* ripple */
} cand;

static int cmp_cand(const void *a, const void *b)
{
    double x = ((const cand *)a)->explained, y = ((const cand *)b)->explained;
    return (x < y) - (x > y);
}

/* ripple: best period from the rack-force sensitivity g (slot 3) modulated by sin/cos(2 pi x/P) */
static double ripple_scan(ctx *c, const double *x_m, double *best_expl)
{
    prep *pp = c->pp;
    int stride = c->stride * 5; /* the scan needs no 1 kHz resolution */
    double xmin = 1e9, xmax = -1e9;
    for (size_t i = 0; i < c->nfit; i += (size_t)stride) {
        xmin = fmin(xmin, x_m[i]);
        xmax = fmax(xmax, x_m[i]);
    }
    double range = xmax - xmin, bestP = 0.0, best = 0.0;
    if (range < 1e-3) {
        *best_expl = 0.0;
        return 0.0;
    }
    /* at least one period over the travelled range, or a ripple is just an offset */
    double Pmin = 5e-4, Pmax = fmin(0.2, range);
    c->x_range = range;
    int np = 400;
    for (int k = 0; k < np; k++) {
        double P = Pmin * pow(Pmax / Pmin, (double)k / (np - 1));
        double A11 = 0, A12 = 0, A22 = 0, b1 = 0, b2 = 0;
        for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++) {
            double t11 = 0, t12 = 0, t22 = 0, s1 = 0, s2 = 0;
            size_t cnt = 0;
            for (size_t i = 0; i < c->nfit; i += (size_t)stride) {
                double ph = 2.0 * M_PI * x_m[i] / P;
                double gs = c->S[3][ch][i] * sin(ph), gc = c->S[3][ch][i] * cos(ph);
                t11 += gs * gs; t12 += gs * gc; t22 += gc * gc;
                s1 += gs * c->r[ch][i]; s2 += gc * c->r[ch][i];
                cnt++;
            }
            double w = pp->wgt[ch] / (double)cnt;
            A11 += w * t11; A12 += w * t12; A22 += w * t22; b1 += w * s1; b2 += w * s2;
        }
        double det = A11 * A22 - A12 * A12;
        if (det <= 0)
            continue;
        double a = (b1 * A22 - A12 * b2) / det, b = (A11 * b2 - A12 * b1) / det;
        double expl = a * b1 + b * b2;
        if (expl > best) {
            best = expl;
            bestP = P;
        }
    }
    *best_expl = best / c->J0;
    return bestP;
}

static int rank_effects(ctx *c, const epsil_params *p, const int *excluded, const double *xsim,
                        cand *cands, int *ncand)
{
    int n = 0;
    fitvar v[EPSIL_DIAG_MAX_PARAMS];
    epsil_params q;
    /* the response to a constant rack force (slot 3) serves direction_asymmetry and ripple */
    int have_g = 0;
    {
        double u = p->effects.asymmetry_offset_N + 20.0;
        fx_set(EPSIL_FX_DIRECTION_ASYMMETRY, p, c->pp->orig, &u, &q);
        have_g = sensitivity(c, p, &q, 20.0, 3) == 0;
    }
    for (int e = 0; e < EPSIL_FX_COUNT; e++) {
        if (excluded[e] || e == EPSIL_FX_POSITION_RIPPLE || e == EPSIL_FX_DELAY)
            continue;
        if (e == EPSIL_FX_DIRECTION_ASYMMETRY) {
            if (!have_g)
                continue;
            double rs = dotw(c, c->r, c->S[3]), ss = dotw(c, c->S[3], c->S[3]);
            cand k = { e, ss > 0 ? rs * rs / ss / c->J0 : 0.0, ss > 0 ? rs / ss : 0.0, -1, 0 };
            cands[n++] = k;
            continue;
        }
        if (e == EPSIL_FX_LOAD_FRICTION && !c->pp->have_perp)
            continue;
        if (e == EPSIL_FX_BACKLASH && p->effects.backlash_width_rad < 1e-4) {
            /* a dead zone acts at second order from zero width, its linear share is nil: rank
             * it by trial widths across the plausible range (0.5 to 3.4 deg) */
            static const double widths[] = { 0.01, 0.025, 0.06 };
            cand k = { e, 0.0, 0.0, -1, 0 };
            for (size_t j = 0; j < sizeof widths / sizeof widths[0]; j++) {
                double uw = widths[j], Jt;
                fx_set(e, p, c->pp->orig, &uw, &q);
                fit_cost(c, &q, &Jt);
                if ((c->J0 - Jt) / c->J0 > k.explained) {
                    k.explained = (c->J0 - Jt) / c->J0;
                    k.beta = uw;
                }
            }
            cands[n++] = k;
            continue;
        }
        fx_vars(e, p, c->pp->orig, v);
        double u[EPSIL_DIAG_MAX_PARAMS] = { 0 };
        fx_get(e, p, c->pp->orig, u);
        double du = v[0].du;
        if (u[0] + du > v[0].hi)
            du = -du;
        u[0] += du;
        fx_set(e, p, c->pp->orig, u, &q);
        int slot = 0;
        if (sensitivity(c, p, &q, du, slot) < 0)
            continue;
        double rs = dotw(c, c->r, c->S[slot]), ss = dotw(c, c->S[slot], c->S[slot]);
        cand k = { e, ss > 0 ? rs * rs / ss / c->J0 : 0.0, ss > 0 ? rs / ss : 0.0, -1, 0 };
        /* nonlinear effects: the linear share misleads, so the Gauss-Newton step is tried
         * (one more simulation) and the actual drop ranks the effect */
        if (k.explained > 0.01) {
            double step = fmax(-10.0 * fabs(du), fmin(10.0 * fabs(du), k.beta));
            if (v[0].logsp)
                step = fmax(-2.0, fmin(2.0, k.beta));
            double ut[EPSIL_DIAG_MAX_PARAMS] = { 0 };
            fx_get(e, p, c->pp->orig, ut);
            ut[0] += step;
            fx_set(e, p, c->pp->orig, ut, &q);
            double Jt;
            fit_cost(c, &q, &Jt);
            for (int bt = 0; bt < 2 && !(Jt < c->J0); bt++) { /* overshoot: back-track */
                step *= 0.25;
                ut[0] -= 3.0 * step;
                fx_set(e, p, c->pp->orig, ut, &q);
                fit_cost(c, &q, &Jt);
            }
            /* improving: expand along the step (doubling) while it keeps improving */
            for (int ex = 0; ex < 3 && Jt < c->J0; ex++) {
                double un = ut[0] + step;
                double ut2[EPSIL_DIAG_MAX_PARAMS];
                memcpy(ut2, ut, sizeof ut2);
                ut2[0] = un;
                fx_set(e, p, c->pp->orig, ut2, &q);
                double J2;
                fit_cost(c, &q, &J2);
                if (!(J2 < Jt))
                    break;
                Jt = J2;
                ut[0] = un;
                step *= 2.0;
            }
            double actual = (c->J0 - Jt) / c->J0;
            if (actual > k.explained)
                k.explained = actual;
            else if (actual < 0.5 * k.explained)
                k.explained = 0.5 * (k.explained + fmax(actual, 0.0));
            double u0v[EPSIL_DIAG_MAX_PARAMS] = { 0 };
            fx_get(e, p, c->pp->orig, u0v);
            k.beta = ut[0] - u0v[0];
        }
        cands[n++] = k;
    }
    /* ripple from the constant-force sensitivity (slot 3, computed by direction_asymmetry) */
    if (!excluded[EPSIL_FX_POSITION_RIPPLE] && have_g) {
        double ex;
        double P = ripple_scan(c, xsim, &ex);
        if (P > 0) {
            cand k = { EPSIL_FX_POSITION_RIPPLE, ex, 0.0, -1, P };
            cands[n++] = k;
        }
    }
    /* delay: sensitivity of a lagged output = - its time derivative */
    if (!excluded[EPSIL_FX_DELAY]) {
        cand best = { EPSIL_FX_DELAY, 0.0, 0.0, -1, 0 };
        for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++) {
            double rs = 0, ss = 0;
            size_t cnt = 0;
            int st = c->stride;
            for (size_t i = (size_t)st; i + (size_t)st < c->nfit; i += (size_t)st) {
                double d = -(c->base.y[ch][i + st] - c->base.y[ch][i - st]) / (2.0 * st * c->pp->dt);
                rs += d * c->r[ch][i];
                ss += d * d;
                cnt++;
            }
            if (ss <= 0 || !cnt)
                continue;
            double w = c->pp->wgt[ch] / (double)cnt;
            double ex = w * rs * rs / ss / c->J0, beta = rs / ss;
            if (ex > best.explained && beta > 0) {
                best.explained = ex;
                best.beta = beta;
                best.channel = ch;
            }
        }
        if (best.channel >= 0)
            cands[n++] = best;
    }
    qsort(cands, (size_t)n, sizeof *cands, cmp_cand);
    *ncand = n;
    return 0;
}

/* fit one candidate on the fit part; returns the extended params in *q */
static void fit_candidate(ctx *c, const cand *k, const epsil_params *p, epsil_params *q, double *J)
{
    int e = k->effect;
    if (e == EPSIL_FX_DELAY) {
        epsil_params p2 = *p;
        snprintf(p2.effects.delay_channel, sizeof p2.effects.delay_channel, "%s",
                 epsil_diag_channel_names[k->channel]);
        /* delay needs no simulation: the base outputs are shifted */
        const double g = 0.6180339887498949;
        double a = 0.0, b = fmin(0.2, fmax(3.0 * k->beta, 0.02));
        double x1 = b - g * (b - a), x2 = a + g * (b - a), f1, f2;
        p2.effects.delay_s = x1;
        f1 = cost(c->pp, &p2, &c->base, 0, c->nfit, 1, NULL);
        p2.effects.delay_s = x2;
        f2 = cost(c->pp, &p2, &c->base, 0, c->nfit, 1, NULL);
        for (int it = 0; it < 30; it++) {
            if (f1 < f2) {
                b = x2; x2 = x1; f2 = f1; x1 = b - g * (b - a);
                p2.effects.delay_s = x1;
                f1 = cost(c->pp, &p2, &c->base, 0, c->nfit, 1, NULL);
            } else {
                a = x1; x1 = x2; f1 = f2; x2 = a + g * (b - a);
                p2.effects.delay_s = x2;
                f2 = cost(c->pp, &p2, &c->base, 0, c->nfit, 1, NULL);
            }
        }
        p2.effects.delay_s = f1 < f2 ? x1 : x2;
        *J = fmin(f1, f2);
        *q = p2;
        return;
    }
    if (e == EPSIL_FX_POSITION_RIPPLE) {
        /* start: amplitude and phase from two simulations (sin and cos) at the scanned period */
        epsil_params ps = *p, pc;
        double A0 = 20.0;
        ps.effects.ripple_period_m = k->period_m;
        ps.effects.ripple_amplitude_N = A0;
        ps.effects.ripple_phase_rad = 0.0;
        pc = ps;
        pc.effects.ripple_phase_rad = M_PI / 2;
        sensitivity(c, p, &ps, A0, 0);
        sensitivity(c, p, &pc, A0, 1);
        double A[3][3] = { { dotw(c, c->S[0], c->S[0]), dotw(c, c->S[0], c->S[1]) },
                           { dotw(c, c->S[1], c->S[0]), dotw(c, c->S[1], c->S[1]) } };
        double g[3] = { dotw(c, c->r, c->S[0]), dotw(c, c->r, c->S[1]) }, d[3] = { 0 };
        epsil_params start = ps;
        if (solve(2, A, g, d) == 0) {
            start.effects.ripple_amplitude_N = hypot(d[0], d[1]);
            start.effects.ripple_phase_rad = atan2(d[1], d[0]);
        }
        fit_gn(c, e, &start, 4, q, J);
        if (q->effects.ripple_period_m > 1.2 * c->x_range)
            *J = INFINITY; /* drifted into a constant offset: not a ripple */
        set_base(c, p);
        return;
    }
    if (e == EPSIL_FX_STICTION) {
        /* Fs by golden section first (vs kept), then both by Gauss-Newton */
        epsil_params q1;
        double J1;
        fit_1d(c, e, p, k->beta, &q1, &J1);
        fit_gn(c, e, &q1, 3, q, J);
        if (J1 < *J) {
            *q = q1;
            *J = J1;
        }
        set_base(c, p);
        return;
    }
    fit_1d(c, e, p, k->beta, q, J);
}

/* ---------- structure of the residual ---------- */

static void structure(const prep *pp, const epsil_params *p, const simout *o, const double *x_m,
                      epsil_diag_structure *s, double *rbuf[EPSIL_DIAG_NCH])
{
    size_t n = o->n;
    double *var[EPSIL_DIAG_NVAR];
    double *dir = malloc(n * sizeof *dir), *trate = malloc(n * sizeof *trate);
    if (!dir || !trate) {
        free(dir);
        free(trate);
        return;
    }
    for (size_t i = 0; i < n; i++)
        dir[i] = o->v[i] > 1e-4 ? 1.0 : (o->v[i] < -1e-4 ? -1.0 : 0.0);
    epsil_derivative(o->y[0], trate, n, pp->dt);
    var[EPSIL_DIAG_VAR_POS] = (double *)x_m;
    var[EPSIL_DIAG_VAR_SPEED] = o->v;
    var[EPSIL_DIAG_VAR_ACC] = o->a;
    var[EPSIL_DIAG_VAR_FORCE] = pp->F;
    var[EPSIL_DIAG_VAR_DIRECTION] = dir;
    var[EPSIL_DIAG_VAR_TORQUE_RATE] = trate;
    cost(pp, p, o, 0, n, 1, s->rmse);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        s->noise[c] = pp->sigma[c];
        residual(pp, p, o, c, rbuf[c]);
        double best = 0;
        s->top_var[c] = 0;
        for (int k = 0; k < EPSIL_DIAG_NVAR; k++) {
            s->corr[c][k] = epsil_diag_corr(rbuf[c], var[k], 0, n);
            if (fabs(s->corr[c][k]) > best) {
                best = fabs(s->corr[c][k]);
                s->top_var[c] = k;
            }
        }
        s->dominant_freq_hz[c] = dominant_freq(rbuf[c], n, pp->dt);
        /* lag of measured behind simulated: argmax_L epsil_diag_corr(y(t), sim(t - L)), |L| <= 0.2 s */
        int Lmax = (int)(0.2 / pp->dt), st = pp->dt < 0.002 ? 2 : 1;
        double bc = -2;
        int bl = 0;
        for (int L = -Lmax; L <= Lmax; L += st) {
            double sab = 0, saa = 0, sbb = 0;
            size_t i0 = (size_t)(L > 0 ? L : 0) + 1, i1 = n - (size_t)(L < 0 ? -L : 0) - 1;
            for (size_t i = i0; i < i1; i += 2) {
                double a = pp->y[c][i], b = o->y[c][(size_t)((long)i - L)];
                sab += a * b;
                saa += a * a;
                sbb += b * b;
            }
            double r = saa > 0 && sbb > 0 ? sab / sqrt(saa * sbb) : 0;
            if (r > bc) {
                bc = r;
                bl = L;
            }
        }
        s->lag_s[c] = bl * pp->dt;
    }
    free(dir);
    free(trate);
}

/* ---------- the diagnosis ---------- */

static void prep_free(prep *pp)
{
    free(pp->th1);
    free(pp->w1);
    free(pp->a1);
    free(pp->F);
    free(pp->Fp);
    free(pp->spd);
}

static int prep_run(prep *pp, const epsil_params *model, const epsil_diag_run *run,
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
    /* The forces through a zero-phase low-pass too: load-cell noise driven into the model would
     * dither the rack friction (the real rack never felt it). The cut-off keeps the band of the
     * rack's own dynamics on the bench: the presliding mode of stiff bristles (sqrt(sigma0 rp^2 /
     * I2) / 2 pi, 56 Hz at 5e6 N/m) and the ringing of the assist loop (35-50 Hz) are in the
     * load cells' record and the model must feel them as the rack did. */
    double fcF = fmin(opt->force_cutoff_hz > 0.0 ? opt->force_cutoff_hz : 60.0, 0.2 / pp->dt);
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
    pp->sigma[0] = sqrt(se->sw_torque_noise_Nm * se->sw_torque_noise_Nm + 0.1 * k1 * k1 * sth2);
    pp->sigma[1] = sqrt(se->laser_noise_m * se->laser_noise_m + se->laser_res_m * se->laser_res_m / 12.0);
    pp->sigma[0] = fmax(pp->sigma[0], 1e-4);
    pp->sigma[1] = fmax(pp->sigma[1], 1e-6);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        pp->wgt[c] = 1.0 / (pp->sigma[c] * pp->sigma[c]);
    pp->nsub = opt->nsub > 0 ? opt->nsub : 10;
    pp->decim = opt->fit_decimation > 0 ? opt->fit_decimation : 1;
    pp->orig = model;
    return 0;
}

static double wrmse(const prep *pp, const double *rmse)
{
    double J = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        J += rmse[c] * rmse[c] * pp->wgt[c];
    return sqrt(J / EPSIL_DIAG_NCH);
}

static int ctx_alloc(ctx *c, size_t n)
{
    if (simout_alloc(&c->base, n, 0) < 0 || simout_alloc(&c->work, n, 0) < 0)
        return -ENOMEM;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++) {
        if (!(c->r[ch] = calloc(n, sizeof(double))))
            return -ENOMEM;
        for (int s = 0; s < 4; s++)
            if (!(c->S[s][ch] = calloc(n, sizeof(double))))
                return -ENOMEM;
    }
    return 0;
}

static void ctx_free(ctx *c)
{
    simout_free(&c->base);
    simout_free(&c->work);
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++) {
        free(c->r[ch]);
        for (int s = 0; s < 4; s++)
            free(c->S[s][ch]);
    }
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

/* effects a later round may refit alone: one parameter, and not the delay (its channel is a
 * discrete choice fitted with it) */
static int refittable(int e)
{
    return FX[e].np == 1 && e != EPSIL_FX_DELAY;
}

/* Before a later round: each one-parameter finding refitted from where it stands with the
 * others held (its first fit had a wide bracket, and the later findings were not in yet).
 * A refit is kept when it lowers the fit-part cost and does not raise the held-out error; the
 * last finding's held-out figures are then those of the polished model, the next round's
 * start. The next candidates are so credited only with what they explain themselves. */
static void polish(ctx *c, prep *pp, const epsil_params *model, epsil_params *P, simout *cur,
                   simout *trial, epsil_diag_result *res, size_t n, size_t nfit)
{
    epsil_diag_finding *fl = &res->findings[res->nfindings - 1];
    for (int j = 0; j < res->nfindings; j++) {
        int ej = res->findings[j].effect;
        if (!refittable(ej))
            continue;
        if (set_base(c, P) < 0)
            return;
        epsil_params Q;
        double Jq;
        fit_1d(c, ej, P, 0.0, &Q, &Jq);
        if (!(Jq < c->J0))
            continue;
        epsil_error e2 = { 0 };
        if (simulate(pp, &Q, n, 1, trial, &e2) < 0)
            continue;
        double before[EPSIL_DIAG_NCH], after[EPSIL_DIAG_NCH];
        cost(pp, P, cur, nfit, n, 1, before);
        cost(pp, &Q, trial, nfit, n, 1, after);
        if (wrmse(pp, after) > wrmse(pp, before))
            continue;
        *P = Q;
        simout t = *cur;
        *cur = *trial;
        *trial = t;
        fx_report(ej, P, model, res->findings[j].params);
        memcpy(fl->rmse_heldout_after, after, sizeof after);
        fl->gain_pct = 100.0 * (1.0 - wrmse(pp, after) / wrmse(pp, fl->rmse_heldout_before));
    }
}

/* Joint refit of a later round's candidate: the earlier findings were fitted before the
 * candidate was in the model and may have bent to stand in for it (a friction a few per cent
 * off pulls a fitted assist lag). Refit the parameter of each earlier one-parameter finding
 * with the candidate in, then the candidate's own (one-parameter effects); each step is kept
 * when it lowers the fit-part cost. refitted[j] says which findings moved. c's base is left at
 * P, as the other candidates' fits expect. */
static void refit_joint(ctx *c, const epsil_params *P, const epsil_diag_result *res, int ecand,
                        epsil_params *Q, double *Jq, int *refitted)
{
    for (int j = 0; j < res->nfindings; j++)
        refitted[j] = 0;
    for (int jj = 0; jj <= 2 * res->nfindings + 1; jj++) {
        int j = jj % (res->nfindings + 1);
        int ej = j < res->nfindings ? res->findings[j].effect : ecand;
        if (!refittable(ej))
            continue;
        if (set_base(c, Q) < 0)
            break;
        epsil_params Q2;
        double J2;
        fit_1d(c, ej, Q, 0.0, &Q2, &J2);
        if (J2 < c->J0) {
            *Q = Q2;
            *Jq = J2;
            if (j < res->nfindings)
                refitted[j] = 1;
        }
    }
    set_base(c, P);
}

int epsil_diagnose_steering(const epsil_params *model, const epsil_diag_run *run,
                            const epsil_diag_options *opt_in, epsil_diag_result *res,
                            epsil_error *err)
{
    epsil_diag_options opt;
    if (opt_in)
        opt = *opt_in;
    else
        epsil_diag_options_default(&opt);
    memset(res, 0, sizeof *res);
    int rc = epsil_diag_run_check(run, opt.min_duration_s, err);
    if (rc < 0)
        return rc;
    if ((rc = check_model(model, err)) < 0)
        return rc;
    prep pp;
    ctx c;
    memset(&c, 0, sizeof c);
    simout cur, trial;
    memset(&cur, 0, sizeof cur);
    memset(&trial, 0, sizeof trial);
    double *rb[EPSIL_DIAG_NCH] = { 0 };
    if ((rc = prep_run(&pp, model, run, &opt)) < 0)
        goto nomem;
    size_t n = pp.n;
    size_t nfit = (size_t)(opt.fit_fraction * (double)n);
    if (nfit < 10 || n - nfit < 10) {
        rc = epsil_fail(err, -EINVAL, "fit fraction %.3g leaves no held-out part", opt.fit_fraction);
        goto out;
    }
    pp.n_fit = nfit;
    c.pp = &pp;
    c.nfit = nfit;
    c.stride = pp.decim;
    c.err = err;
    if (ctx_alloc(&c, n) < 0 || simout_alloc(&cur, n, 1) < 0 || simout_alloc(&trial, n, 1) < 0)
        goto nomem;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        if (!(rb[ch] = malloc(n * sizeof(double))))
            goto nomem;

    epsil_params P = *model;
    if ((rc = simulate(&pp, &P, n, 1, &cur, err)) < 0)
        goto out;
    double rmse[EPSIL_DIAG_NCH];
    cost(&pp, &P, &cur, 0, n, 1, res->baseline_rmse);
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        res->noise[ch] = pp.sigma[ch];
    structure(&pp, &P, &cur, run->rack_pos_m, &res->before, rb);
    if (opt.keep_series) {
        res->n = n;
        for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++) {
            res->res_before[ch] = malloc(n * sizeof(double));
            if (!res->res_before[ch])
                goto nomem;
            memcpy(res->res_before[ch], rb[ch], n * sizeof(double));
        }
    }

    int excluded[EPSIL_FX_COUNT] = { 0 };
    int maxf = opt.max_findings > EPSIL_DIAG_MAX_FINDINGS ? EPSIL_DIAG_MAX_FINDINGS : opt.max_findings;
    for (int round = 0; round < maxf; round++) {
        if (round > 0)
            polish(&c, &pp, model, &P, &cur, &trial, res, n, nfit);
        double ho_before[EPSIL_DIAG_NCH];
        cost(&pp, &P, &cur, nfit, n, 1, ho_before);
        double wb = wrmse(&pp, ho_before);
        if (wb < opt.min_excess)
            break; /* the held-out residual is already at the noise floor */
        if (set_base(&c, &P) < 0) {
            rc = -ERANGE;
            goto out;
        }
        cand cands[EPSIL_FX_COUNT + 2];
        int ncand = 0;
        rank_effects(&c, &P, excluded, cur.y[1], cands, &ncand);
        if (round == 0) {
            for (int k = 0; k < ncand && k < EPSIL_FX_COUNT; k++) {
                res->rank[k].effect = cands[k].effect;
                res->rank[k].explained = cands[k].explained;
            }
            res->nrank = ncand < EPSIL_FX_COUNT ? ncand : EPSIL_FX_COUNT;
        }
        if (opt.verbose)
            for (int k = 0; k < ncand; k++)
                fprintf(stderr, "diagnose: round %d rank %d %s explained %.3f beta %.4g\n", round,
                        k, FX[cands[k].effect].name, cands[k].explained, cands[k].beta);
        /* each candidate fitted and scored on the held-out part */
        typedef struct scored {
            int k, tried;
            double score, gain, Jf, after[EPSIL_DIAG_NCH];
            int refitted[EPSIL_DIAG_MAX_FINDINGS];
            epsil_params Q;
        } scored;
        scored sc[EPSIL_FX_COUNT + 2];
        int nsc = 0;
        for (int k = 0; k < ncand && k < opt.max_candidates; k++) {
            if (cands[k].explained < 0.03)
                break;
            scored *s = &sc[nsc];
            memset(s->refitted, 0, sizeof s->refitted);
            s->tried = 0;
            double Jf;
            fit_candidate(&c, &cands[k], &P, &s->Q, &Jf);
            s->Jf = Jf;
            if (!(Jf < c.J0))
                continue;
            epsil_error e2 = { 0 };
            if (simulate(&pp, &s->Q, n, 1, &trial, &e2) < 0)
                continue;
            cost(&pp, &s->Q, &trial, nfit, n, 1, s->after);
            double wa = wrmse(&pp, s->after);
            s->k = k;
            s->gain = 100.0 * (1.0 - wa / wb);
            /* Candidates compete on the held-out mean square left (noise included, so the
             * comparison stays sharp when the best ones both come close to the noise floor,
             * where their gains differ by a point or two); Occam: each extra parameter must
             * cut the held-out mean square by 2 % more. */
            s->score = -log(wa * wa) - 0.02 * (FX[cands[k].effect].np - 1);
            if (opt.verbose)
                fprintf(stderr, "diagnose: round %d fit %s: J fit %.4g -> %.4g, held-out %.4g -> %.4g (%.1f %%)\n",
                        round, FX[cands[k].effect].name, c.J0, Jf, wb, wa, s->gain);
            nsc++;
        }
        /* later rounds: the two best promising candidates refitted jointly with the earlier
         * findings, which were fitted without them and may have bent to stand in for them */
        for (int pass = 0; pass < 2 && res->nfindings > 0; pass++) {
            int bi = -1;
            for (int i = 0; i < nsc; i++)
                if (!sc[i].tried && sc[i].gain >= 0.5 * opt.min_gain_pct &&
                    (bi < 0 || sc[i].score > sc[bi].score))
                    bi = i;
            if (bi < 0)
                break;
            scored *s = &sc[bi];
            s->tried = 1;
            epsil_params Qj = s->Q;
            double Jq = s->Jf, Jj = s->Jf, after_j[EPSIL_DIAG_NCH];
            int rf[EPSIL_DIAG_MAX_FINDINGS] = { 0 };
            refit_joint(&c, &P, res, cands[s->k].effect, &Qj, &Jj, rf);
            epsil_error e2 = { 0 };
            if (!(Jj < Jq) || simulate(&pp, &Qj, n, 1, &trial, &e2) < 0)
                continue;
            cost(&pp, &Qj, &trial, nfit, n, 1, after_j);
            /* the refitted earlier parameters count as extra parameters (Occam, as above) */
            int nrf = 0;
            for (int j = 0; j < res->nfindings; j++)
                nrf += rf[j];
            double wj = wrmse(&pp, after_j);
            double sj = -log(wj * wj) - 0.02 * (FX[cands[s->k].effect].np - 1 + nrf);
            if (opt.verbose)
                fprintf(stderr, "diagnose: round %d refit %s with the earlier findings: J fit %.4g -> %.4g, held-out %.4g (%.1f %%)\n",
                        round, FX[cands[s->k].effect].name, Jq, Jj, wj, 100.0 * (1.0 - wj / wb));
            if (sj > s->score) {
                s->Q = Qj;
                s->score = sj;
                s->gain = 100.0 * (1.0 - wj / wb);
                memcpy(s->after, after_j, sizeof after_j);
                memcpy(s->refitted, rf, sizeof rf);
            }
        }
        int besti = -1;
        for (int i = 0; i < nsc; i++)
            if (besti < 0 || sc[i].score > sc[besti].score)
                besti = i;
        if (besti < 0)
            break;
        const scored *b = &sc[besti];
        /* a finding that needs earlier ones refitted must cut 2 points more per refitted one */
        int best_nrf = 0;
        for (int j = 0; j < res->nfindings; j++)
            best_nrf += b->refitted[j];
        if (b->gain < opt.min_gain_pct + 2.0 * best_nrf)
            break;
        for (int j = 0; j < res->nfindings; j++) /* refitted with this one in */
            if (b->refitted[j])
                fx_report(res->findings[j].effect, &b->Q, model, res->findings[j].params);
        epsil_diag_finding *f = &res->findings[res->nfindings++];
        int e = cands[b->k].effect;
        f->effect = e;
        f->nparams = FX[e].np;
        for (int j = 0; j < FX[e].np; j++)
            f->param_names[j] = FX[e].pn[j];
        fx_report(e, &b->Q, model, f->params);
        if (e == EPSIL_FX_DELAY)
            snprintf(f->channel, sizeof f->channel, "%s", b->Q.effects.delay_channel);
        memcpy(f->rmse_heldout_before, ho_before, sizeof ho_before);
        memcpy(f->rmse_heldout_after, b->after, sizeof b->after);
        f->gain_pct = b->gain;
        excluded[e] = 1;
        P = b->Q;
        if ((rc = simulate(&pp, &P, n, 1, &cur, err)) < 0)
            goto out;
    }
    res->extended = P;
    cost(&pp, &P, &cur, 0, n, 1, rmse);
    structure(&pp, &P, &cur, run->rack_pos_m, &res->after, rb);
    if (opt.keep_series) {
        res->t_s = malloc(n * sizeof(double));
        res->x_m = malloc(n * sizeof(double));
        res->v_mps = malloc(n * sizeof(double));
        res->a_mps2 = malloc(n * sizeof(double));
        res->F_rack_N = malloc(n * sizeof(double));
        for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
            res->res_after[ch] = malloc(n * sizeof(double));
        if (!res->t_s || !res->x_m || !res->v_mps || !res->a_mps2 || !res->F_rack_N ||
            !res->res_after[0] || !res->res_after[1])
            goto nomem;
        memcpy(res->t_s, run->t_s, n * sizeof(double));
        memcpy(res->x_m, run->rack_pos_m, n * sizeof(double));
        memcpy(res->v_mps, cur.v, n * sizeof(double));
        memcpy(res->a_mps2, cur.a, n * sizeof(double));
        memcpy(res->F_rack_N, pp.F, n * sizeof(double));
        for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
            memcpy(res->res_after[ch], rb[ch], n * sizeof(double));
    }
    res->nsims = pp.nsims;
    res->n_fit = nfit;
    res->angle_cutoff_hz = pp.angle_cutoff_hz;
    res->force_cutoff_hz = pp.force_cutoff_hz;
    rc = 0;
    goto out;
nomem:
    rc = epsil_fail(err, -ENOMEM, "out of memory");
out:
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        free(rb[ch]);
    simout_free(&cur);
    simout_free(&trial);
    ctx_free(&c);
    prep_free(&pp);
    if (rc < 0) {
        epsil_diag_result_free(res);
        res->nfindings = 0;
    }
    return rc;
}

void epsil_diag_result_free(epsil_diag_result *res)
{
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++) {
        free(res->res_before[ch]);
        free(res->res_after[ch]);
        res->res_before[ch] = res->res_after[ch] = NULL;
    }
    free(res->t_s);
    free(res->x_m);
    free(res->v_mps);
    free(res->a_mps2);
    free(res->F_rack_N);
    res->t_s = res->x_m = res->v_mps = res->a_mps2 = res->F_rack_N = NULL;
}

/* ---------- output ---------- */

static cJSON *rmse_obj(const double *v)
{
    cJSON *o = cJSON_CreateObject();
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        cJSON_AddNumberToObject(o, epsil_diag_channel_names[c], v[c]);
    return o;
}

char *epsil_diag_result_json(const epsil_diag_result *res)
{
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "level", "steering");
    cJSON *base = cJSON_AddObjectToObject(root, "baseline");
    cJSON_AddItemToObject(base, "rmse", rmse_obj(res->baseline_rmse));
    cJSON_AddItemToObject(base, "noise_floor", rmse_obj(res->noise));
    cJSON *inp = cJSON_AddObjectToObject(root, "inputs");
    cJSON_AddNumberToObject(inp, "angle_cutoff_hz", res->angle_cutoff_hz);
    cJSON_AddNumberToObject(inp, "force_cutoff_hz", res->force_cutoff_hz);
    cJSON *fa = cJSON_AddArrayToObject(root, "findings");
    for (int i = 0; i < res->nfindings; i++) {
        const epsil_diag_finding *f = &res->findings[i];
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "effect", epsil_diag_effect_name(f->effect));
        cJSON *pr = cJSON_AddObjectToObject(o, "params");
        for (int j = 0; j < f->nparams; j++)
            cJSON_AddNumberToObject(pr, f->param_names[j], f->params[j]);
        if (f->effect == EPSIL_FX_DELAY)
            cJSON_AddStringToObject(pr, "channel", f->channel);
        cJSON_AddItemToObject(o, "rmse_heldout_before", rmse_obj(f->rmse_heldout_before));
        cJSON_AddItemToObject(o, "rmse_heldout_after", rmse_obj(f->rmse_heldout_after));
        cJSON_AddNumberToObject(o, "gain_pct", f->gain_pct);
        cJSON_AddItemToArray(fa, o);
    }
    cJSON *un = cJSON_AddObjectToObject(root, "unexplained");
    cJSON_AddItemToObject(un, "rmse", rmse_obj(res->after.rmse));
    cJSON *df = cJSON_AddObjectToObject(un, "dominant_frequency_hz");
    cJSON *cw = cJSON_AddObjectToObject(un, "correlates_with");
    cJSON *lag = cJSON_AddObjectToObject(un, "lag_s");
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        cJSON_AddNumberToObject(df, epsil_diag_channel_names[c], res->after.dominant_freq_hz[c]);
        cJSON *o = cJSON_AddObjectToObject(cw, epsil_diag_channel_names[c]);
        int k = res->after.top_var[c];
        cJSON_AddStringToObject(o, "variable", epsil_diag_var_names[k]);
        cJSON_AddNumberToObject(o, "correlation", res->after.corr[c][k]);
        cJSON_AddNumberToObject(lag, epsil_diag_channel_names[c], res->after.lag_s[c]);
    }
    cJSON *rk = cJSON_AddArrayToObject(root, "ranking");
    for (int i = 0; i < res->nrank; i++) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "effect", epsil_diag_effect_name(res->rank[i].effect));
        cJSON_AddNumberToObject(o, "explained", res->rank[i].explained);
        cJSON_AddItemToArray(rk, o);
    }
    char *s = cJSON_Print(root);
    cJSON_Delete(root);
    return s;
}

static void print_structure(const epsil_diag_structure *s, FILE *f)
{
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        fprintf(f, "  %-13s rmse %.4g (noise %.3g), dominant %.3g Hz, lag %+.1f ms, correlates with",
                epsil_diag_channel_names[c], s->rmse[c], s->noise[c], s->dominant_freq_hz[c],
                1e3 * s->lag_s[c]);
        for (int k = 0; k < EPSIL_DIAG_NVAR; k++)
            fprintf(f, " %s %+.2f", epsil_diag_var_names[k], s->corr[c][k]);
        fprintf(f, "\n");
    }
}

void epsil_diag_result_print(const epsil_diag_result *res, FILE *f)
{
    fprintf(f, "diagnose (steering level): baseline rmse sw_torque_Nm %.4g, rack_pos_m %.4g\n",
            res->baseline_rmse[0], res->baseline_rmse[1]);
    fprintf(f, "inputs low-passed (zero phase): angle %.3g Hz, forces %.3g Hz\n", res->angle_cutoff_hz,
            res->force_cutoff_hz);
    fprintf(f, "residual before:\n");
    print_structure(&res->before, f);
    if (res->nrank) {
        fprintf(f, "ranking (share of the fit-part cost each effect explains, first round):");
        for (int i = 0; i < res->nrank && i < 6; i++)
            fprintf(f, " %s %.2f", epsil_diag_effect_name(res->rank[i].effect), res->rank[i].explained);
        fprintf(f, "\n");
    }
    if (!res->nfindings)
        fprintf(f, "findings: none (no effect cuts the held-out error significantly)\n");
    for (int i = 0; i < res->nfindings; i++) {
        const epsil_diag_finding *x = &res->findings[i];
        fprintf(f, "finding %d: %s", i + 1, epsil_diag_effect_name(x->effect));
        for (int j = 0; j < x->nparams; j++)
            fprintf(f, " %s=%.5g", x->param_names[j], x->params[j]);
        if (x->effect == EPSIL_FX_DELAY)
            fprintf(f, " channel=%s", x->channel);
        fprintf(f, "\n  held-out rmse sw_torque_Nm %.4g -> %.4g, rack_pos_m %.4g -> %.4g, gain %.1f %%\n",
                x->rmse_heldout_before[0], x->rmse_heldout_after[0], x->rmse_heldout_before[1],
                x->rmse_heldout_after[1], x->gain_pct);
    }
    fprintf(f, "unexplained:\n");
    print_structure(&res->after, f);
}
