/* On-centre metrics: the computation. See metrics.h. */
#include "analysis/metrics.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "signal/stats.h"

#define RAD2DEG (180.0 / M_PI)

void epsil_metrics_defaults(epsil_metrics_options *o)
{
    o->feel_window_mps2 = 0.5;
    o->lin_window_g = 0.15;
    o->sens_window_g = 0.2;
    o->stiff_frac = 0.2;
    o->zero_torque_frac = 0.2;
    o->rate_frac = 0.1;
    o->rate_window_s = 0.05;
    o->min_points = 20;
}

int epsil_metrics_branches(const double *t, const double *a, size_t n, const epsil_metrics_options *o,
                           signed char *br)
{
    if (n < 3)
        return -EINVAL;
    double dt = (t[n - 1] - t[0]) / (double)(n - 1);
    size_t hw = (size_t)fmax(1.0, nearbyint(0.5 * o->rate_window_s / dt));
    double *r = malloc(n * sizeof *r);
    if (!r)
        return -ENOMEM;
    epsil_derivative_window(a, t, n, hw, dt, r);
    double rmax = 0.0;
    for (size_t i = 0; i < n; i++)
        rmax = fmax(rmax, fabs(r[i]));
    for (size_t i = 0; i < n; i++)
        br[i] = fabs(r[i]) <= o->rate_frac * rmax ? 0 : (r[i] > 0 ? 1 : -1);
    free(r);
    return 0;
}

/* y = slope x + intercept per branch over |w| <= wmax (w the window variable); xs, ys: n scratch */
static void fit(const double *x, const double *y, const double *w, double wmax, const signed char *br, size_t n,
                size_t min_pts, double *xs, double *ys, epsil_metrics_line out[2])
{
    for (int b = 0; b < 2; b++) {
        int want = b == 0 ? 1 : -1;
        size_t m = 0;
        for (size_t i = 0; i < n; i++) {
            if (br[i] != want || !(fabs(w[i]) <= wmax))
                continue;
            xs[m] = x[i];
            ys[m++] = y[i];
        }
        out[b].n = m;
        out[b].slope = out[b].intercept = NAN;
        epsil_linfit f;
        if (m < min_pts || m < 2 || epsil_linear_fit(xs, ys, m, &f) < 0)
            continue;
        out[b].slope = f.slope;
        out[b].intercept = f.intercept;
    }
}

static double mean2(double a, double b) { return 0.5 * (a + b); }

/* The metrics measure a weave (or ramp) through centre on both branches: each of the fits behind
 * the headline figures (torque feel around 0 g, stiffness around 0 deg, sensitivity within
 * +-0.2 g) needs min_points samples on the rising and on the falling branch. A run without that
 * (a run cut short, a step, a one-way ramp) gives slopes of nothing (NaN, or an enclosed angle
 * below zero): refused, naming the fit and its counts, instead of printed. */
static int contains_manoeuvre(const epsil_metrics *m, const epsil_metrics_options *o, double dur_s,
                              epsil_error *err)
{
    const struct {
        const char *what;
        const epsil_metrics_line *l;
    } fits[] = { { "torque feel around 0 g", m->feel }, { "stiffness around 0 deg", m->stiff },
                 { "sensitivity within +-0.2 g", m->sens } };
    for (size_t i = 0; i < sizeof fits / sizeof fits[0]; i++) {
        const epsil_metrics_line *l = fits[i].l;
        if (isfinite(l[0].slope) && isfinite(l[1].slope))
            continue;
        return epsil_fail(err, -EINVAL,
                          "metrics: the run (%.3g s) does not contain the manoeuvre the metrics measure, a weave "
                          "through centre on both branches: the %s fit has %zu samples on the rising and %zu on "
                          "the falling branch (%zu needed on each)",
                          dur_s, fits[i].what, l[0].n, l[1].n, o->min_points);
    }
    if (!(m->sens_angle_02g_deg > 0.0) || !isfinite(m->on_centre_gradient_Nm_per_g) ||
        !isfinite(m->torque_stiffness_Nm_per_deg))
        return epsil_fail(err, -EINVAL,
                          "metrics: the run (%.3g s) does not contain the manoeuvre the metrics measure: the "
                          "steering angle does not rise with lateral acceleration (angle enclosed by +-0.2 g "
                          "%.4g deg), not a weave through centre", dur_s, m->sens_angle_02g_deg);
    return 0;
}

int epsil_metrics_compute(const double *t, const double *swa, const double *swt, const double *ay,
                          const double *spd, size_t n, const epsil_metrics_options *o, epsil_metrics *m,
                          epsil_error *err)
{
    memset(m, 0, sizeof *m);
    if (n < 100)
        return epsil_fail(err, -EINVAL, "metrics: %zu samples (need at least 100)", n);
    static const char *const names[5] = {"t_s", "sw_angle_rad", "sw_torque_Nm", "lat_acc_mps2", "vehicle_speed_mps"};
    const double *cols[5] = {t, swa, swt, ay, spd};
    for (int c = 0; c < 5; c++) {
        if (!cols[c])
            continue;
        for (size_t i = 0; i < n; i++)
            if (!isfinite(cols[c][i]))
                return epsil_fail(err, -EINVAL, "metrics: column %s: non-finite value at sample %zu", names[c], i);
    }
    for (size_t i = 1; i < n; i++)
        if (!(t[i] > t[i - 1]))
            return epsil_fail(err, -EINVAL, "metrics: column t_s: time does not increase at sample %zu", i);
    double amin = INFINITY, amax = -INFINITY;
    for (size_t i = 0; i < n; i++) {
        amin = fmin(amin, swa[i]);
        amax = fmax(amax, swa[i]);
        m->ay_max_mps2 = fmax(m->ay_max_mps2, fabs(ay[i]));
        m->angle_max_deg = fmax(m->angle_max_deg, fabs(swa[i]) * RAD2DEG);
        m->torque_max_Nm = fmax(m->torque_max_Nm, fabs(swt[i]));
        m->speed_mean_mps += spd ? spd[i] / (double)n : 0.0;
    }
    if (!(amin < 0.0 && amax > 0.0))
        return epsil_fail(err, -EINVAL,
                          "metrics: the steering angle stays on one side of zero (%.3g .. %.3g rad): not a weave "
                          "or ramp through centre", amin, amax);
    signed char *br = malloc(n);
    if (!br)
        return epsil_fail(err, -ENOMEM, "metrics: out of memory");
    int rc = epsil_metrics_branches(t, swa, n, o, br);
    if (rc < 0) {
        free(br);
        return epsil_fail(err, rc, "metrics: branch split failed");
    }
    m->n = n;
    for (size_t i = 0; i < n; i++) {
        if (br[i] > 0)
            m->n_branch[0]++;
        else if (br[i] < 0)
            m->n_branch[1]++;
    }
    size_t mp = o->min_points;
    double g = EPSIL_G_MPS2;
    double *deg = malloc(3 * n * sizeof *deg);
    if (!deg) {
        free(br);
        return epsil_fail(err, -ENOMEM, "metrics: out of memory");
    }
    double *xs = deg + n, *ys = deg + 2 * n;
    for (size_t i = 0; i < n; i++)
        deg[i] = swa[i] * RAD2DEG;
    fit(ay, swt, ay, o->feel_window_mps2, br, n, mp, xs, ys, m->feel);
    fit(ay, swt, ay, o->lin_window_g * g, br, n, mp, xs, ys, m->lin);
    double tz = o->zero_torque_frac * m->torque_max_Nm;
    fit(swt, ay, swt, tz, br, n, mp, xs, ys, m->ret_ay);
    fit(swt, deg, swt, tz, br, n, mp, xs, ys, m->ret_angle);
    double amax_abs = fmax(-amin, amax) * RAD2DEG;
    fit(deg, swt, deg, o->stiff_frac * amax_abs, br, n, mp, xs, ys, m->stiff);
    fit(deg, ay, ay, o->sens_window_g * g, br, n, mp, xs, ys, m->sens);
    free(deg);
    free(br);

    m->torque_at_0g_Nm = mean2(m->feel[0].intercept, m->feel[1].intercept);
    m->torque_hysteresis_0g_Nm = fabs(m->feel[0].intercept - m->feel[1].intercept);
    m->on_centre_gradient_Nm_per_g = g * mean2(m->feel[0].slope, m->feel[1].slope);
    m->gradient_015g_Nm_per_g = g * mean2(m->lin[0].slope, m->lin[1].slope);
    m->torque_linearity = m->gradient_015g_Nm_per_g / m->on_centre_gradient_Nm_per_g;
    m->returnability_ay_mps2 = mean2(m->ret_ay[0].intercept, m->ret_ay[1].intercept);
    m->returnability_ay_hysteresis_mps2 = fabs(m->ret_ay[0].intercept - m->ret_ay[1].intercept);
    m->angle_at_0T_deg = mean2(m->ret_angle[0].intercept, m->ret_angle[1].intercept);
    m->deadband_deg = fabs(m->ret_angle[0].intercept - m->ret_angle[1].intercept);
    m->torque_stiffness_Nm_per_deg = mean2(m->stiff[0].slope, m->stiff[1].slope);
    double sl = mean2(m->sens[0].slope, m->sens[1].slope); /* m/s^2 per deg */
    m->sensitivity_g_per_100deg = sl * 100.0 / g;
    m->sens_angle_02g_deg = 2.0 * o->sens_window_g * g / sl;
    /* angle at ay = 0 per branch: ay = s deg + c -> deg = -c / s */
    double d0 = -m->sens[0].intercept / m->sens[0].slope, d1 = -m->sens[1].intercept / m->sens[1].slope;
    m->angle_hysteresis_0g_deg = fabs(d0 - d1);
    return contains_manoeuvre(m, o, t[n - 1] - t[0], err);
}

const char *const epsil_metrics_columns[] = {"t_s", "sw_angle_rad", "sw_torque_Nm", "lat_acc_mps2", NULL};

int epsil_metrics_table(epsil_run_table *t, double skip_s, const epsil_metrics_options *o, epsil_metrics *m,
                        epsil_error *err)
{
    for (const char *const *c = epsil_metrics_columns; *c; c++)
        if (!epsil_run_table_column(t, *c))
            return epsil_fail(err, -EINVAL, "metrics: the run has no column '%s'", *c);
    const double *ts = epsil_run_table_column(t, "t_s");
    size_t i0 = 0;
    while (i0 < t->nrows && ts[i0] - ts[0] < skip_s)
        i0++;
    if (i0 > 0) {
        /* drop the skipped rows (in place, column by column) */
        for (size_t c = 0; c < t->ncols; c++)
            memmove(t->cols[c], t->cols[c] + i0, (t->nrows - i0) * sizeof(double));
        if (t->row_line)
            memmove(t->row_line, t->row_line + i0, (t->nrows - i0) * sizeof(size_t));
        epsil_run_table_resize(t, t->nrows - i0, NULL);
    }
    return epsil_metrics_compute(epsil_run_table_column(t, "t_s"), epsil_run_table_column(t, "sw_angle_rad"),
                                 epsil_run_table_column(t, "sw_torque_Nm"), epsil_run_table_column(t, "lat_acc_mps2"),
                                 epsil_run_table_column(t, "vehicle_speed_mps"), t->nrows, o, m, err);
}
