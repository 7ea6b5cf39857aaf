/* What a run file must satisfy when it is read, and the masking of a few time-stamp faults
 * (see runfile.h epsil_run_check_read and epsil_run_mask_time). */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/runfile.h"
#include "io/runfile_priv.h"
#include "signal/stats.h"

/* The median of the positive steps of ts (n >= 2): the period a few faults cannot shift; <= 0
 * when no step is positive or no memory. */
static double median_step(const double *ts, size_t n)
{
    double *steps = malloc((n - 1) * sizeof(double));
    if (!steps)
        return -1.0;
    size_t m = 0;
    for (size_t r = 1; r < n; r++)
        if (ts[r] > ts[r - 1])
            steps[m++] = ts[r] - ts[r - 1];
    double dt = m ? epsil_percentile(steps, m, 50.0) : 0.0;
    free(steps);
    return dt;
}

/* The check every run passed before masking (the message of a refusal): strictly increasing,
 * then uniform (each step within 1 % of the median step). */
static int strict_time(const epsil_run_table *t, int tc, epsil_error *err)
{
    if (t->nrows < 2)
        return 0;
    char loc[300];
    const double *ts = t->cols[tc];
    for (size_t r = 1; r < t->nrows; r++) {
        double d = ts[r] - ts[r - 1];
        if (!(d > 0.0)) {
            epsil_run_loc(t, r, tc, loc, sizeof loc);
            return epsil_fail(err, -EINVAL, "%stime t_s not increasing: %.9g after %.9g", loc, ts[r], ts[r - 1]);
        }
    }
    double *steps = malloc((t->nrows - 1) * sizeof(double));
    if (!steps)
        return epsil_fail(err, -ENOMEM, "%s: out of memory", t->source ? t->source : "run");
    for (size_t r = 1; r < t->nrows; r++)
        steps[r - 1] = ts[r] - ts[r - 1];
    double dt = epsil_percentile(steps, t->nrows - 1, 50.0);
    free(steps);
    for (size_t r = 1; r < t->nrows; r++) {
        double d = ts[r] - ts[r - 1];
        /* 1 % of a step, plus what printing t_s with 15 digits can cost */
        double tol = 0.01 * dt + 4e-15 * fabs(ts[r]);
        if (fabs(d - dt) > tol) {
            epsil_run_loc(t, r, tc, loc, sizeof loc);
            return epsil_fail(err, -EINVAL, "%stime t_s not uniform: step %.9g s from %.9g to %.9g, median step %.9g s",
                              loc, d, ts[r - 1], ts[r], dt);
        }
    }
    return 0;
}

typedef struct time_plan {
    size_t repeated;         /* rows dropped: time stamp not after the last kept one */
    size_t missing;          /* rows to insert: steps of a whole number of periods */
} time_plan;

/* Classify every step against the period dt: not after the last kept row (a repeat, or a
 * backwards stamp: dropped), or a whole number m of periods (m - 1 samples missing); -EINVAL on
 * any other step (jitter, a shifted clock: nothing to mask). */
static int plan_time(const epsil_run_table *t, int tc, double dt, time_plan *p)
{
    const double *ts = t->cols[tc];
    memset(p, 0, sizeof *p);
    double last = ts[0];
    for (size_t r = 1; r < t->nrows; r++) {
        double d = ts[r] - last;
        if (!(d > 0.0)) {
            p->repeated++;
            continue;
        }
        /* 1 % of a step per period, plus what printing t_s with 15 digits can cost */
        double m = nearbyint(d / dt);
        if (m < 1.0 || fabs(d - m * dt) > 0.01 * dt * m + 4e-15 * fabs(ts[r]))
            return -EINVAL;
        p->missing += (size_t)m - 1;
        last = ts[r];
    }
    return 0;
}

/* Rebuild the table on the uniform grid: repeated rows dropped, missing ones interpolated
 * linearly between their neighbours (row_line: the following row's line). */
static int apply_plan(epsil_run_table *t, int tc, double dt, const time_plan *p, epsil_error *err)
{
    const size_t n0 = t->nrows, n1 = n0 - p->repeated + p->missing;
    double **nc = calloc(t->ncols, sizeof *nc);
    size_t *nl = t->row_line ? malloc(n1 * sizeof *nl) : NULL;
    int rc = nc && (!t->row_line || nl) ? 0 : -ENOMEM;
    for (size_t c = 0; c < t->ncols && rc == 0; c++)
        if (!(nc[c] = malloc(n1 * sizeof(double))))
            rc = -ENOMEM;
    if (rc == 0) {
        const double *ts = t->cols[tc];
        size_t k = 0, prev = 0;
        for (size_t r = 0; r < n0; r++) {
            if (r > 0 && !(ts[r] - ts[prev] > 0.0))
                continue; /* a repeat of the last kept row (plan_time) */
            size_t m = r == 0 ? 1 : (size_t)nearbyint((ts[r] - ts[prev]) / dt);
            for (size_t j = 1; j < m; j++, k++) {
                double f = (double)j / (double)m;
                for (size_t c = 0; c < t->ncols; c++)
                    nc[c][k] = t->cols[c][prev] + f * (t->cols[c][r] - t->cols[c][prev]);
                if (nl)
                    nl[k] = t->row_line[r];
            }
            for (size_t c = 0; c < t->ncols; c++)
                nc[c][k] = t->cols[c][r];
            if (nl)
                nl[k] = t->row_line[r];
            k++;
            prev = r;
        }
        rc = epsil_run_table_resize(t, n1, err);
        for (size_t c = 0; c < t->ncols && rc == 0; c++)
            memcpy(t->cols[c], nc[c], n1 * sizeof(double));
        if (rc == 0 && nl)
            memcpy(t->row_line, nl, n1 * sizeof *nl);
    }
    for (size_t c = 0; nc && c < t->ncols; c++)
        free(nc[c]);
    free(nc);
    free(nl);
    return rc == -ENOMEM ? epsil_fail(err, rc, "%s: out of memory", t->source ? t->source : "run") : rc;
}

int epsil_run_mask_time(epsil_run_table *t, double max_share, epsil_error *err)
{
    char loc[300];
    int tc = epsil_run_table_find(t, "t_s");
    if (tc < 0 || t->nrows < 2)
        return 0;
    const double *ts = t->cols[tc];
    for (size_t r = 0; r < t->nrows; r++)
        if (!isfinite(ts[r])) {
            epsil_run_loc(t, r, tc, loc, sizeof loc);
            return epsil_fail(err, -EINVAL, "%scolumn 't_s' is %s", loc, isnan(ts[r]) ? "NaN" : "infinite");
        }
    epsil_error strict = { 0 };   /* the refusal's message, if the run is not masked */
    int rc = strict_time(t, tc, &strict);
    if (rc == 0)
        return 0;
    /* refused as it stands: masked if the faults are repeats and whole missing periods, and few */
    double dt = median_step(ts, t->nrows);
    time_plan p;
    if (rc == -ENOMEM || !(dt > 0.0) || plan_time(t, tc, dt, &p) < 0)
        return epsil_fail(err, rc, "%s", strict.msg);
    const double share = (double)(p.repeated + p.missing) / (double)t->nrows;
    if (share > max_share)
        return epsil_fail(err, rc, "%s (%zu missing samples and %zu repeated or backwards time stamps: %.2f %% of "
                          "the rows, more than the %.2f %% masked)", strict.msg, p.missing, p.repeated,
                          100.0 * share, 100.0 * max_share);
    if ((rc = apply_plan(t, tc, dt, &p, err)) < 0)
        return rc;
    epsil_run_table_set_metaf(t, NULL, "masked_missing_rows", "%zu", p.missing);
    epsil_run_table_set_metaf(t, NULL, "masked_repeated_rows", "%zu", p.repeated);
    epsil_run_table_set_metaf(t, NULL, "masked_share", "%.6g", share);
    return 0;
}

int epsil_run_check_read(epsil_run_table *t, epsil_error *err)
{
    const char *src = t->source ? t->source : "run";
    if (t->ncols == 0)
        return epsil_fail(err, -EINVAL, "%s: no columns", src);
    if (t->nrows < 2)
        return epsil_fail(err, -EINVAL, "%s: too short: %zu data row%s, at least 2 needed", src, t->nrows,
                          t->nrows == 1 ? "" : "s");
    return epsil_run_mask_time(t, EPSIL_RUN_MASK_MAX_SHARE, err);
}

int epsil_run_check_columns(const epsil_run_table *t, const char *const *cols, epsil_error *err)
{
    char loc[300];
    const char *src = t->source ? t->source : "run";
    for (size_t i = 0; cols[i]; i++)
        if (epsil_run_table_find(t, cols[i]) < 0)
            return epsil_fail(err, -EINVAL, "%s: missing required column '%s'", src, cols[i]);
    for (size_t i = 0; cols[i]; i++) {
        int c = epsil_run_table_find(t, cols[i]);
        for (size_t r = 0; r < t->nrows; r++) {
            double v = t->cols[c][r];
            if (!isfinite(v)) {
                epsil_run_loc(t, r, c, loc, sizeof loc);
                return epsil_fail(err, -EINVAL, "%scolumn '%s' is %s", loc, t->names[c], isnan(v) ? "NaN" : "infinite");
            }
        }
    }
    return 0;
}

int epsil_run_check_time(const epsil_run_table *t, epsil_error *err)
{
    char loc[300];
    int tc = epsil_run_table_find(t, "t_s");
    if (tc < 0)
        return 0;
    for (size_t r = 0; r < t->nrows; r++)
        if (!isfinite(t->cols[tc][r])) {
            epsil_run_loc(t, r, tc, loc, sizeof loc);
            return epsil_fail(err, -EINVAL, "%scolumn 't_s' is %s", loc, isnan(t->cols[tc][r]) ? "NaN" : "infinite");
        }
    return strict_time(t, tc, err);
}
