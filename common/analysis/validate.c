/* epsil validate's engine: repeated runs of one manoeuvre -> per-channel band, the model's
 * simulation against it, the metrics of the repeats and of the simulation (analysis/validate.h). */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/validate.h"
#include "signal/stats.h"

const char *const epsil_validate_channel_names[EPSIL_VAL_NCH] = { "sw_torque_Nm", "rack_pos_m",
    "tierod_force_left_N", "tierod_force_right_N", "sw_angle_rad" };
static const char *const channel_unit[EPSIL_VAL_NCH] = { "N.m", "m", "N", "N", "rad" };
static const char *const channel_suffix[EPSIL_VAL_NCH] = { "Nm", "m", "N", "N", "rad" };

const char *const epsil_validate_metric_names[EPSIL_VAL_NMET] = { "on_centre_gradient_Nm_per_g",
    "torque_hysteresis_0g_Nm", "torque_at_01g_Nm", "torque_at_0g_Nm", "gradient_015g_Nm_per_g" };
static const char *const metric_title[EPSIL_VAL_NMET] = { "on-centre gradient (torque vs lat. acc. at 0 g)",
    "torque hysteresis at 0 g (loop width)", "torque at 0.1 g", "torque at 0 g (offset)",
    "torque gradient within +-0.15 g" };
static const char *const metric_unit[EPSIL_VAL_NMET] = { "N m/g", "N m", "N m", "N m", "N m/g" };

const char *const epsil_validate_required_columns[] = { "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m",
    "tierod_force_left_N", "tierod_force_right_N", "vehicle_speed_mps", NULL };

void epsil_validate_defaults(epsil_validate_options *o)
{
    memset(o, 0, sizeof *o);
    o->k = 2.0;
    o->min_band_frac = 0.01;
    o->spread_window_s = 0.02;
    o->metric_floor_frac = 0.02;
    o->pass_pct = 90.0;
    o->skip_s = 0.0;
    o->align = EPSIL_VAL_ALIGN_AUTO;
    o->max_shift_s = 2.0;
    o->nsub = 10;
    o->angle_cutoff_hz = 10.0;
    o->force_cutoff_hz = 0.0; /* adaptive, as diagnose's */
    epsil_metrics_defaults(&o->metrics);
}

/* ---------- step 1: the runs ---------- */

static int has_all(const epsil_run_table *const *runs, int nruns, const char *col)
{
    for (int r = 0; r < nruns; r++)
        if (epsil_run_table_find(runs[r], col) < 0)
            return 0;
    return 1;
}

static int check_columns(const epsil_run_table *t, const char *name, int perp, int lat, epsil_error *err)
{
    for (const char *const *c = epsil_validate_required_columns; *c; c++)
        if (epsil_run_table_find(t, *c) < 0)
            return epsil_fail(err, -EINVAL,
                              "run '%s' has no column '%s' (validate needs t_s, sw_angle_rad, sw_torque_Nm, "
                              "rack_pos_m, tierod_force_left_N, tierod_force_right_N, vehicle_speed_mps)",
                              name, *c);
    const char *used[12];
    int nu = 0;
    for (const char *const *c = epsil_validate_required_columns; *c; c++)
        used[nu++] = *c;
    if (perp) {
        used[nu++] = "tierod_perp_left_N";
        used[nu++] = "tierod_perp_right_N";
    }
    if (lat)
        used[nu++] = "lat_acc_mps2";
    used[nu] = NULL;
    int rc = epsil_run_validate(t, used, err);
    if (rc < 0 && !strstr(err->msg, name))
        epsil_error_prefix(err, "run '%s': ", name);
    return rc;
}

int epsil_validate_check_runs(const epsil_run_table *const *runs, const char *const *names, int nruns,
                              const char *assumed, char *manoeuvre, size_t len, epsil_error *err)
{
    if (nruns < 2)
        return epsil_fail(err, -EINVAL,
                          "validate needs at least 2 repeated runs of one manoeuvre, got %d%s%s%s: the band "
                          "is the repeats' spread", nruns, nruns == 1 ? " ('" : "", nruns == 1 ? names[0] : "",
                          nruns == 1 ? "')" : "");
    if (nruns > EPSIL_VAL_MAX_RUNS)
        return epsil_fail(err, -E2BIG, "validate takes at most %d runs, got %d", EPSIL_VAL_MAX_RUNS, nruns);
    const char *first = NULL;
    int ifirst = 0;
    for (int r = 0; r < nruns; r++) {
        const char *m = epsil_run_table_meta(runs[r], "manoeuvre");
        if (m && !*m)
            m = NULL;
        if (!m && !assumed)
            return epsil_fail(err, -EINVAL,
                              "run '%s' names no manoeuvre (no 'manoeuvre' in its metadata): validate compares "
                              "repeats of one manoeuvre; give --manoeuvre NAME if it is one", names[r]);
        if (!m)
            m = assumed;
        if (assumed && strcmp(m, assumed) != 0)
            return epsil_fail(err, -EINVAL, "run '%s' is a run of manoeuvre '%s', not '%s' (--manoeuvre)",
                              names[r], m, assumed);
        if (!first) {
            first = m;
            ifirst = r;
        } else if (strcmp(m, first) != 0) {
            return epsil_fail(err, -EINVAL,
                              "runs of different manoeuvres: '%s' is '%s', '%s' is '%s'; validate compares "
                              "repeats of one manoeuvre", names[ifirst], first, names[r], m);
        }
    }
    int perp = has_all(runs, nruns, "tierod_perp_left_N") && has_all(runs, nruns, "tierod_perp_right_N");
    int lat = has_all(runs, nruns, "lat_acc_mps2");
    for (int r = 0; r < nruns; r++) {
        int rc = check_columns(runs[r], names[r], perp, lat, err);
        if (rc < 0)
            return rc;
    }
    snprintf(manoeuvre, len, "%s", first);
    return 0;
}

/* ---------- step 2: alignment and the common grid ---------- */

/* column col of t at time tr (seconds since its first row) by linear interpolation, held at the
 * ends; the run's step is uniform (checked), its index is tr / dt */
static double sample_at(const double *y, size_t n, double dt, double tr)
{
    double f = tr / dt;
    double fr = nearbyint(f);
    if (fabs(f - fr) < 1e-6)
        f = fr;
    if (f <= 0.0)
        return y[0];
    size_t k = (size_t)f;
    if (k + 1 >= n)
        return y[n - 1];
    double w = f - (double)k;
    return w == 0.0 ? y[k] : y[k] * (1.0 - w) + y[k + 1] * w;
}

static void resample(const epsil_run_table *t, const char *col, double shift_s, double t0_s, double dt_s,
                     size_t n, double *out)
{
    const double *y = epsil_run_table_column(t, col);
    double dtr = epsil_run_table_dt(t);
    for (size_t i = 0; i < n; i++)
        out[i] = sample_at(y, t->nrows, dtr, t0_s + (double)i * dt_s + shift_s);
}


/* the lag of run b's steering angle behind run a's (ALIGN_ANGLE), over their common length */
static int angle_shift(const epsil_run_table *a, const epsil_run_table *b, double max_shift_s, double *shift_s,
                       epsil_error *err)
{
    double dt = epsil_run_table_dt(a);
    const double *ta = epsil_run_table_column(a, "t_s"), *tb = epsil_run_table_column(b, "t_s");
    double dur = fmin(ta[a->nrows - 1] - ta[0], tb[b->nrows - 1] - tb[0]);
    size_t n = (size_t)(dur / dt) + 1;
    long max_lag = (long)(max_shift_s / dt);
    if (max_lag >= (long)n / 2)
        max_lag = (long)n / 2 - 1;
    double *xa = malloc(2 * n * sizeof *xa);
    if (!xa)
        return epsil_fail(err, -ENOMEM, "validate: out of memory for the alignment");
    double *xb = xa + n;
    resample(a, "sw_angle_rad", 0.0, 0.0, dt, n, xa);
    resample(b, "sw_angle_rad", 0.0, 0.0, dt, n, xb);
    long lag = 0;
    int rc = max_lag > 0 ? epsil_xcorr_lag(xa, xb, n, max_lag, &lag, NULL) : 0;
    free(xa);
    if (rc < 0)
        return epsil_fail(err, rc, "validate: the steering angles could not be cross-correlated for alignment");
    *shift_s = (double)lag * dt;
    return 0;
}

/* shifts, overlap, grid: res->t_s over [lo, hi] of manoeuvre time at the first run's step */
static int align(const epsil_run_table *const *runs, int nruns, const epsil_validate_options *o,
                 epsil_validate_result *res, epsil_error *err)
{
    res->dt_s = epsil_run_table_dt(runs[0]);
    res->align = o->align == EPSIL_VAL_ALIGN_ANGLE ? EPSIL_VAL_ALIGN_ANGLE : EPSIL_VAL_ALIGN_START;
    for (int r = 0; o->align == EPSIL_VAL_ALIGN_AUTO && r < nruns; r++)
        if (epsil_run_table_meta(runs[r], "seq0"))
            res->align = EPSIL_VAL_ALIGN_ANGLE;
    double lo = 0.0, hi = INFINITY, dmin = INFINITY, dmax = 0.0;
    for (int r = 0; r < nruns; r++) {
        const double *t = epsil_run_table_column(runs[r], "t_s");
        size_t n = runs[r]->nrows;
        res->run_start_s[r] = t[0];
        res->run_duration_s[r] = t[n - 1] - t[0];
        double dtr = epsil_run_table_dt(runs[r]);
        if (fabs(dtr - res->dt_s) > 1e-3 * res->dt_s)
            res->steps_differ = 1;
        res->shift_s[r] = 0.0;
        if (res->align == EPSIL_VAL_ALIGN_ANGLE && r > 0) {
            int rc = angle_shift(runs[0], runs[r], o->max_shift_s, &res->shift_s[r], err);
            if (rc < 0)
                return rc;
        }
        lo = fmax(lo, -res->shift_s[r]);
        hi = fmin(hi, res->run_duration_s[r] - res->shift_s[r]);
        dmin = fmin(dmin, res->run_duration_s[r]);
        dmax = fmax(dmax, res->run_duration_s[r]);
    }
    res->durations_differ = dmax - dmin > 1.5 * res->dt_s;
    if (!(hi - lo > 10.0 * res->dt_s))
        return epsil_fail(err, -EINVAL, "validate: the aligned runs share %.3g s only (shifts up to %.3g s)",
                          fmax(hi - lo, 0.0), o->max_shift_s);
    res->t0_s = lo;
    res->n = (size_t)floor((hi - lo) / res->dt_s + 1e-6) + 1;
    res->overlap_s = (double)(res->n - 1) * res->dt_s;
    if (!(res->t_s = malloc(res->n * sizeof(double))))
        return epsil_fail(err, -ENOMEM, "validate: out of memory for the grid");
    for (size_t i = 0; i < res->n; i++)
        res->t_s[i] = lo + (double)i * res->dt_s;
    res->i0 = 0;
    while (res->i0 + 1 < res->n && res->t_s[res->i0] - lo < o->skip_s - 1e-9)
        res->i0++;
    if (res->n - res->i0 < 10)
        return epsil_fail(err, -EINVAL, "validate: --skip %.3g s leaves %zu samples of the %.3g s the runs share",
                          o->skip_s, res->n - res->i0, res->overlap_s);
    return 0;
}

/* ---------- step 3: the band ---------- */

int epsil_validate_band(const double *const *rep, int nrep, size_t n, double k, double u, double floor,
                        size_t hw, double *mean, double *std, double *half)
{
    if (nrep < 2 || n == 0)
        return -EINVAL;
    for (size_t i = 0; i < n; i++) {
        double s = 0.0;
        for (int r = 0; r < nrep; r++)
            s += rep[r][i];
        double m = s / nrep, q = 0.0;
        for (int r = 0; r < nrep; r++)
            q += (rep[r][i] - m) * (rep[r][i] - m);
        mean[i] = m;
        std[i] = q / (nrep - 1); /* the variance, for the window */
    }
    if (hw > 0) {
        double *v = malloc(n * sizeof *v);
        if (!v)
            return -ENOMEM;
        epsil_moving_mean(std, n, hw, v);
        memcpy(std, v, n * sizeof *v);
        free(v);
    }
    for (size_t i = 0; i < n; i++) {
        std[i] = sqrt(std[i]);
        half[i] = fmax(floor, k * sqrt(std[i] * std[i] + u * u));
    }
    return 0;
}

double epsil_validate_inside(const double *mean, const double *half, const double *pred, size_t n,
                             double *rmse, double *rmse_outside)
{
    size_t in = 0, out = 0;
    double s2 = 0.0, e2 = 0.0;
    for (size_t i = 0; i < n; i++) {
        double d = pred[i] - mean[i];
        s2 += d * d;
        if (fabs(d) <= half[i]) {
            in++;
        } else {
            out++;
            e2 += (fabs(d) - half[i]) * (fabs(d) - half[i]);
        }
    }
    if (rmse)
        *rmse = n ? sqrt(s2 / (double)n) : NAN;
    if (rmse_outside)
        *rmse_outside = out ? sqrt(e2 / (double)out) : 0.0;
    return n ? 100.0 * (double)in / (double)n : NAN;
}

/* the sensor's 1-sigma uncertainty of channel c ([sensors]: noise, and resolution / sqrt 12) */
static double sensor_uncertainty(const epsil_sensors_params *se, int c)
{
    switch (c) {
    case EPSIL_VAL_TORQUE: return se->sw_torque_noise_Nm;
    case EPSIL_VAL_RACK: return sqrt(se->laser_noise_m * se->laser_noise_m + se->laser_res_m * se->laser_res_m / 12.0);
    case EPSIL_VAL_ANGLE:
        return sqrt(se->sw_angle_noise_rad * se->sw_angle_noise_rad + se->sw_angle_res_rad * se->sw_angle_res_rad / 12.0);
    default: return se->loadcell_noise_N;
    }
}

/* the band of channel c from the repeats rep over [i0, n): h_min from the mean's range there */
static int channel_band(epsil_validate_channel *ch, const double *const *rep, int nrep, size_t n, size_t i0,
                        size_t hw, const epsil_validate_options *o)
{
    int rc = epsil_validate_band(rep, nrep, n, o->k, ch->sensor_u, 0.0, hw, ch->mean, ch->std, ch->half);
    if (rc < 0)
        return rc;
    double lo = INFINITY, hi = -INFINITY;
    for (size_t i = i0; i < n; i++) {
        lo = fmin(lo, ch->mean[i]);
        hi = fmax(hi, ch->mean[i]);
    }
    ch->floor = o->min_band_frac * (hi - lo);
    for (size_t i = 0; i < n; i++)
        ch->half[i] = fmax(ch->floor, ch->half[i]);
    return 0;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* the band's figures over [i0, n) and each repeat against the band of the others */
static int channel_figures(epsil_validate_channel *ch, int nrep, size_t n, size_t i0, size_t hw,
                           const epsil_validate_options *o)
{
    size_t m = n - i0;
    double *tmp = malloc(3 * n * sizeof *tmp);
    if (!tmp)
        return -ENOMEM;
    memcpy(tmp, ch->half + i0, m * sizeof *tmp);
    qsort(tmp, m, sizeof *tmp, cmp_double);
    ch->halfwidth_median = m % 2 ? tmp[m / 2] : 0.5 * (tmp[m / 2 - 1] + tmp[m / 2]);
    ch->halfwidth_max = tmp[m - 1];
    double s2 = 0.0;
    for (size_t i = i0; i < n; i++)
        s2 += ch->std[i] * ch->std[i];
    ch->std_rms = sqrt(s2 / (double)m);
    ch->repeat_inside_pct = NAN;
    if (nrep >= 3) {
        double *mu = tmp, *sd = tmp + n, *hh = tmp + 2 * n, sum = 0.0;
        const double *others[EPSIL_VAL_MAX_RUNS];
        for (int r = 0; r < nrep; r++) {
            int k = 0;
            for (int q = 0; q < nrep; q++)
                if (q != r)
                    others[k++] = ch->run[q];
            epsil_validate_band(others, nrep - 1, n, o->k, ch->sensor_u, ch->floor, hw, mu, sd, hh);
            sum += epsil_validate_inside(mu + i0, hh + i0, ch->run[r] + i0, m, NULL, NULL);
        }
        ch->repeat_inside_pct = sum / nrep;
    }
    free(tmp);
    return 0;
}

/* the longest stretches of samples outside the band (a gap of up to 10 ms inside joins two) */
static void misses(epsil_validate_channel *ch, const double *t, size_t i0, size_t n, double dt)
{
    size_t join = (size_t)lround(0.01 / dt), nout = 0, held = 0;
    ch->nmiss = 0;
    size_t i = i0;
    while (i < n) {
        if (fabs(ch->sim[i] - ch->mean[i]) <= ch->half[i]) {
            i++;
            continue;
        }
        size_t a = i, b = i, cnt = 0, gap = 0;
        double ex = 0.0;
        for (; i < n && gap <= join; i++) {
            double e = fabs(ch->sim[i] - ch->mean[i]) - ch->half[i];
            if (e > 0.0) {
                b = i;
                gap = 0;
                cnt++;
                ex = fmax(ex, e);
            } else {
                gap++;
            }
        }
        i = b + 1;
        nout += cnt;
        /* insert by duration into the top list */
        int k = ch->nmiss < EPSIL_VAL_NMISS ? ch->nmiss++ : EPSIL_VAL_NMISS;
        double dur = t[b] - t[a];
        if (k == EPSIL_VAL_NMISS) {
            if (dur <= ch->miss[k - 1].t1_s - ch->miss[k - 1].t0_s)
                continue;
            k--;
        }
        while (k > 0 && ch->miss[k - 1].t1_s - ch->miss[k - 1].t0_s < dur) {
            ch->miss[k] = ch->miss[k - 1];
            k--;
        }
        ch->miss[k].t0_s = t[a];
        ch->miss[k].t1_s = t[b];
        ch->miss[k].excess = ex;
    }
    /* the share of the misses the listed stretches hold */
    for (int k = 0; k < ch->nmiss; k++) {
        size_t a = (size_t)lround((ch->miss[k].t0_s - t[0]) / dt), b = (size_t)lround((ch->miss[k].t1_s - t[0]) / dt);
        for (size_t j = a; j <= b && j < n; j++)
            held += fabs(ch->sim[j] - ch->mean[j]) > ch->half[j];
    }
    ch->miss_outside_pct = nout ? 100.0 * (double)held / (double)nout : 0.0;
}

/* ---------- step 5: the metrics ---------- */

/* T(a) on branch b from the line over |ay - a| <= 0.03 g; NaN below min_points */
static double torque_at(const double *ay, const double *T, const signed char *br, size_t n, int b, double a,
                        double w, size_t min_points, double *x, double *y)
{
    size_t m = 0;
    for (size_t i = 0; i < n; i++)
        if (br[i] == b && fabs(ay[i] - a) <= w) {
            x[m] = ay[i];
            y[m++] = T[i];
        }
    epsil_linfit f;
    if (m < min_points || m < 2 || epsil_linear_fit(x, y, m, &f) < 0)
        return NAN;
    return f.slope * a + f.intercept;
}

double epsil_validate_torque_at_01g(const double *t_s, const double *sw_angle_rad, const double *sw_torque_Nm,
                                    const double *lat_acc_mps2, size_t n, const epsil_metrics_options *o)
{
    signed char *br = malloc(n);
    double *x = malloc(2 * n * sizeof *x);
    if (!br || !x || epsil_metrics_branches(t_s, sw_angle_rad, n, o, br) < 0) {
        free(br);
        free(x);
        return NAN;
    }
    const double a = 0.1 * EPSIL_G_MPS2, w = 0.03 * EPSIL_G_MPS2;
    double v = 0.0;
    for (int b = 1; b >= -1; b -= 2) {
        double tp = torque_at(lat_acc_mps2, sw_torque_Nm, br, n, b, a, w, o->min_points, x, x + n);
        double tm = torque_at(lat_acc_mps2, sw_torque_Nm, br, n, b, -a, w, o->min_points, x, x + n);
        v += 0.25 * (tp - tm);
    }
    free(br);
    free(x);
    return v;
}

/* the metrics of one series (NaN where a window is not reached) */
static int metrics_of(const double *t, const double *ang, const double *T, const double *ay, const double *spd,
                      size_t n, const epsil_metrics_options *o, double *v, epsil_error *err)
{
    epsil_metrics m;
    for (int k = 0; k < EPSIL_VAL_NMET; k++)
        v[k] = NAN;
    int rc = epsil_metrics_compute(t, ang, T, ay, spd, n, o, &m, err);
    if (rc < 0)
        return rc;
    v[EPSIL_VAL_M_GRADIENT] = m.on_centre_gradient_Nm_per_g;
    v[EPSIL_VAL_M_HYSTERESIS] = m.torque_hysteresis_0g_Nm;
    v[EPSIL_VAL_M_T01G] = epsil_validate_torque_at_01g(t, ang, T, ay, n, o);
    v[EPSIL_VAL_M_T0G] = m.torque_at_0g_Nm;
    v[EPSIL_VAL_M_GRADIENT015] = m.gradient_015g_Nm_per_g;
    return 0;
}

static void metric_stats(epsil_validate_metric *mt, int nrep, double k, double floor_frac)
{
    double s = 0.0, q = 0.0;
    mt->nvalid = 0;
    mt->min = INFINITY;
    mt->max = -INFINITY;
    for (int r = 0; r < nrep; r++)
        if (isfinite(mt->run[r])) {
            s += mt->run[r];
            mt->nvalid++;
            mt->min = fmin(mt->min, mt->run[r]);
            mt->max = fmax(mt->max, mt->run[r]);
        }
    mt->mean = mt->nvalid ? s / mt->nvalid : NAN;
    for (int r = 0; r < nrep; r++)
        if (isfinite(mt->run[r]))
            q += (mt->run[r] - mt->mean) * (mt->run[r] - mt->mean);
    mt->std = mt->nvalid >= 2 ? sqrt(q / (mt->nvalid - 1)) : NAN;
    if (!mt->nvalid)
        mt->min = mt->max = NAN;
    mt->spread = k * mt->std;
    mt->tol = fmax(floor_frac * fabs(mt->mean), k * sqrt(mt->std * mt->std + mt->sensor_u * mt->sensor_u));
    double d = fabs(mt->sim - mt->mean);
    mt->within_spread = isfinite(mt->sim) && isfinite(mt->spread) && d <= mt->spread;
    mt->within = isfinite(mt->sim) && isfinite(mt->tol) && d <= mt->tol;
}

static void all_metrics(epsil_validate_result *res, const double *const *lat, double u_torque)
{
    const epsil_validate_options *o = &res->opt;
    size_t i0 = res->i0, m = res->n - i0;
    const double *t = res->t_s + i0, *spd = res->speed_mean + i0;
    double v[EPSIL_VAL_NMET];
    epsil_error e = { 0 };
    int nok = 0;
    for (int r = 0; r < res->nruns; r++) {
        epsil_error er = { 0 };
        if (metrics_of(t, res->ch[EPSIL_VAL_ANGLE].run[r] + i0, res->ch[EPSIL_VAL_TORQUE].run[r] + i0, lat[r] + i0,
                       spd, m, &o->metrics, v, &er) == 0)
            nok++;
        else if (!e.code) {
            e = er;
            epsil_error_prefix(&e, "run '%s': ", res->run_names[r]);
        }
        for (int k = 0; k < EPSIL_VAL_NMET; k++)
            res->met[k].run[r] = v[k];
    }
    epsil_error es = { 0 };
    int sim_ok = metrics_of(t, res->ch[EPSIL_VAL_ANGLE].mean + i0, res->ch[EPSIL_VAL_TORQUE].sim + i0,
                            res->lat_acc_mean + i0, spd, m, &o->metrics, v, &es) == 0;
    for (int k = 0; k < EPSIL_VAL_NMET; k++) {
        epsil_validate_metric *mt = &res->met[k];
        mt->key = epsil_validate_metric_names[k];
        mt->name = metric_title[k];
        mt->unit = metric_unit[k];
        mt->sim = v[k];
        mt->sensor_u = strstr(mt->key, "_per_g") ? 0.0 : u_torque;
        metric_stats(mt, res->nruns, o->k, o->metric_floor_frac);
    }
    res->have_metrics = nok >= 2;
    if (e.code)
        snprintf(res->metrics_note, sizeof res->metrics_note, "%s", e.msg);
    else if (!sim_ok)
        snprintf(res->metrics_note, sizeof res->metrics_note, "the simulation's metrics: %s", es.msg);
}

/* ---------- the whole comparison ---------- */

void epsil_validate_result_free(epsil_validate_result *res)
{
    for (int r = 0; r < EPSIL_VAL_MAX_RUNS; r++)
        free(res->run_names[r]);
    for (int c = 0; c < EPSIL_VAL_NCH; c++) {
        epsil_validate_channel *ch = &res->ch[c];
        free(ch->mean);
        free(ch->std);
        free(ch->half);
        free(ch->sim);
        for (int r = 0; r < EPSIL_VAL_MAX_RUNS; r++)
            free(ch->run[r]);
    }
    free(res->t_s);
    free(res->lat_acc_mean);
    free(res->speed_mean);
    memset(res, 0, sizeof *res);
}

static int alloc_channels(epsil_validate_result *res, int lat)
{
    size_t b = res->n * sizeof(double);
    for (int c = 0; c < EPSIL_VAL_NCH; c++) {
        epsil_validate_channel *ch = &res->ch[c];
        if (!(ch->mean = malloc(b)) || !(ch->std = malloc(b)) || !(ch->half = malloc(b)))
            return -ENOMEM;
        if (c < EPSIL_VAL_NSIM && !(ch->sim = malloc(b)))
            return -ENOMEM;
        for (int r = 0; r < res->nruns; r++)
            if (!(ch->run[r] = malloc(b)))
                return -ENOMEM;
    }
    if (!(res->speed_mean = calloc(res->n, sizeof(double))))
        return -ENOMEM;
    if (lat && !(res->lat_acc_mean = calloc(res->n, sizeof(double))))
        return -ENOMEM;
    return 0;
}

/* the mean over the runs of column col (scratch: n doubles) into out */
static void mean_column(const epsil_run_table *const *runs, const epsil_validate_result *res, const char *col,
                        double *scratch, double *out)
{
    memset(out, 0, res->n * sizeof *out);
    for (int r = 0; r < res->nruns; r++) {
        resample(runs[r], col, res->shift_s[r], res->t0_s, res->dt_s, res->n, scratch);
        for (size_t i = 0; i < res->n; i++)
            out[i] += scratch[i] / res->nruns;
    }
}

/* the mean run's inputs through the model (validate_sim.c) */
static int simulate(const epsil_run_table *const *runs, const epsil_params *model, epsil_validate_result *res,
                    epsil_error *err)
{
    size_t n = res->n;
    double *F = malloc(4 * n * sizeof *F);
    if (!F)
        return epsil_fail(err, -ENOMEM, "validate: out of memory for the simulation");
    double *Fp = F + n, *scratch = F + 2 * n, *right = F + 3 * n;
    for (size_t i = 0; i < n; i++)
        F[i] = res->ch[EPSIL_VAL_TIEROD_L].mean[i] + res->ch[EPSIL_VAL_TIEROD_R].mean[i];
    if (res->have_perp) {
        mean_column(runs, res, "tierod_perp_left_N", scratch, Fp);
        mean_column(runs, res, "tierod_perp_right_N", scratch, right);
        for (size_t i = 0; i < n; i++)
            Fp[i] += right[i];
    }
    const epsil_validate_options *o = &res->opt;
    /* the forces' corner as diagnose sets it, for the mean of the repeats: two load cells'
     * noise over the square root of their number */
    const double fa = fmin(o->angle_cutoff_hz > 0.0 ? o->angle_cutoff_hz : 10.0, 0.2 / res->dt_s);
    const double fcF = o->force_cutoff_hz > 0.0
                           ? o->force_cutoff_hz
                           : epsil_band_corner_hz(F, n, res->dt_s,
                                                  M_SQRT2 * model->sensors.loadcell_noise_N / sqrt((double)res->nruns),
                                                  fa, 60.0);
    epsil_validate_sim_input in = { n, res->dt_s, res->ch[EPSIL_VAL_ANGLE].mean, F, res->have_perp ? Fp : NULL,
                                    res->speed_mean, o->nsub, o->angle_cutoff_hz, fcF };
    int rc = epsil_validate_simulate(model, &in, res->ch[EPSIL_VAL_TORQUE].sim, res->ch[EPSIL_VAL_RACK].sim, err);
    free(F);
    snprintf(res->sim_note, sizeof res->sim_note,
             "angle-driven, the mean run's inputs: angle low-passed at %.3g Hz, tie-rod forces at %.3g Hz, "
             "%d sub-steps per sample, started at rest", fa, fmin(fcF, 0.2 / res->dt_s),
             o->nsub > 0 ? o->nsub : 10);
    return rc;
}

static int compare(const epsil_run_table *const *runs, const epsil_params *model, epsil_validate_result *res,
                   epsil_error *err)
{
    int lat = has_all(runs, res->nruns, "lat_acc_mps2");
    res->have_perp = has_all(runs, res->nruns, "tierod_perp_left_N") &&
                     has_all(runs, res->nruns, "tierod_perp_right_N");
    if (alloc_channels(res, lat) < 0)
        return epsil_fail(err, -ENOMEM, "validate: out of memory for %zu samples of %d runs", res->n, res->nruns);
    const epsil_validate_options *o = &res->opt;
    size_t hw = o->spread_window_s > 0.0 ? (size_t)lround(o->spread_window_s / res->dt_s) : 0;
    for (int c = 0; c < EPSIL_VAL_NCH; c++) {
        epsil_validate_channel *ch = &res->ch[c];
        ch->name = epsil_validate_channel_names[c];
        ch->unit = channel_unit[c];
        ch->suffix = channel_suffix[c];
        ch->simulated = c < EPSIL_VAL_NSIM;
        ch->sensor_u = sensor_uncertainty(&model->sensors, c);
        for (int r = 0; r < res->nruns; r++)
            resample(runs[r], ch->name, res->shift_s[r], res->t0_s, res->dt_s, res->n, ch->run[r]);
        if (channel_band(ch, (const double *const *)ch->run, res->nruns, res->n, res->i0, hw, o) < 0 ||
            channel_figures(ch, res->nruns, res->n, res->i0, hw, o) < 0)
            return epsil_fail(err, -ENOMEM, "validate: out of memory for the band");
    }
    double *tmp = malloc(res->n * sizeof *tmp);
    if (!tmp)
        return epsil_fail(err, -ENOMEM, "validate: out of memory");
    mean_column(runs, res, "vehicle_speed_mps", tmp, res->speed_mean);
    if (lat)
        mean_column(runs, res, "lat_acc_mps2", tmp, res->lat_acc_mean);
    free(tmp);
    int rc = simulate(runs, model, res, err);
    if (rc < 0)
        return rc;
    res->pass = 1;
    for (int c = 0; c < EPSIL_VAL_NSIM; c++) {
        epsil_validate_channel *ch = &res->ch[c];
        size_t i0 = res->i0;
        ch->inside_pct = epsil_validate_inside(ch->mean + i0, ch->half + i0, ch->sim + i0, res->n - i0, &ch->rmse,
                                               &ch->rmse_outside);
        ch->pass = ch->inside_pct >= o->pass_pct;
        res->pass &= ch->pass;
        misses(ch, res->t_s, i0, res->n, res->dt_s);
    }
    if (!lat) {
        snprintf(res->metrics_note, sizeof res->metrics_note,
                 "no metrics: not every run has the column lat_acc_mps2 (the metrics are torque against lateral "
                 "acceleration)");
        return 0;
    }
    /* the runs' lateral accelerations on the grid, for the metrics */
    double *latr[EPSIL_VAL_MAX_RUNS] = { 0 };
    for (int r = 0; r < res->nruns; r++) {
        if (!(latr[r] = malloc(res->n * sizeof(double)))) {
            for (int q = 0; q < r; q++)
                free(latr[q]);
            return epsil_fail(err, -ENOMEM, "validate: out of memory");
        }
        resample(runs[r], "lat_acc_mps2", res->shift_s[r], res->t0_s, res->dt_s, res->n, latr[r]);
    }
    all_metrics(res, (const double *const *)latr, res->ch[EPSIL_VAL_TORQUE].sensor_u);
    for (int r = 0; r < res->nruns; r++)
        free(latr[r]);
    if (res->have_metrics)
        for (int k = 0; k < EPSIL_VAL_NMET; k++)
            if (isfinite(res->met[k].sim) && isfinite(res->met[k].tol))
                res->pass &= res->met[k].within;
    return 0;
}

int epsil_validate_runs(const epsil_run_table *const *runs, const char *const *names, int nruns,
                        const epsil_params *model, const epsil_validate_options *o,
                        epsil_validate_result *res, epsil_error *err)
{
    memset(res, 0, sizeof *res);
    epsil_validate_options def;
    if (!o) {
        epsil_validate_defaults(&def);
        o = &def;
    }
    if (!(o->k > 0.0) || !(o->min_band_frac >= 0.0) || !(o->metric_floor_frac >= 0.0) ||
        !(o->spread_window_s >= 0.0) || !(o->skip_s >= 0.0))
        return epsil_fail(err, -EINVAL, "validate: k must be > 0; the floors, the spread window and the skip "
                                        ">= 0");
    int rc = epsil_validate_check_runs(runs, names, nruns, o->manoeuvre, res->manoeuvre, sizeof res->manoeuvre,
                                       err);
    if (rc < 0)
        return rc;
    res->opt = *o;
    res->opt.manoeuvre = NULL; /* not owned */
    res->nruns = nruns;
    for (int r = 0; r < nruns; r++)
        if (!(res->run_names[r] = strdup(names[r]))) {
            epsil_validate_result_free(res);
            return epsil_fail(err, -ENOMEM, "validate: out of memory");
        }
    if ((rc = align(runs, nruns, o, res, err)) < 0 || (rc = compare(runs, model, res, err)) < 0) {
        epsil_validate_result_free(res);
        return rc;
    }
    return 0;
}
