/* The numerics both diagnose levels share (analysis/diagnose_level.h, diagnose_fit.c) and the
 * levels' zero-phase filter (signal/stats.h), against closed forms: a dense solve of a known
 * system and a singular one; golden section on a parabola; Gauss-Newton undamped on a linear
 * model (exact in one step) and damped on an exponential; the period scan finding a planted
 * sine; the noise-weighted rmse; the 4th-order zero-phase Butterworth: DC and ramps through,
 * the amplitude gain 1 / (1 + (tan(pi f dt) / tan(pi fc dt))^8) of its two passes (1/2 at fc). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "analysis/diagnose_level.h"
#include "signal/stats.h"

static void t_solve(void **s)
{
    (void)s;
    double A[EPSIL_DX_MAXP][EPSIL_DX_MAXP] = { { 4, 1, 0 }, { 1, 3, 1 }, { 0, 1, 2 } };
    const double xt[3] = { 1.0, -2.0, 3.0 };
    double b[3], x[3];
    for (int i = 0; i < 3; i++)
        b[i] = A[i][0] * xt[0] + A[i][1] * xt[1] + A[i][2] * xt[2];
    assert_int_equal(epsil_dx_solve(3, A, b, x), 0);
    for (int i = 0; i < 3; i++)
        assert_true(fabs(x[i] - xt[i]) < 1e-12);
    assert_true(A[0][0] == 4 && b[0] == 2.0); /* kept */
    double S[EPSIL_DX_MAXP][EPSIL_DX_MAXP] = { { 1, 2 }, { 2, 4 } };
    assert_int_equal(epsil_dx_solve(2, S, b, x), -1);
}

static double parabola(void *ctx, double x)
{
    int *n = ctx;
    (*n)++;
    return (x - 0.3) * (x - 0.3);
}

static void t_golden(void **s)
{
    (void)s;
    int n = 0;
    double a = 0.0, b = 1.0, f;
    double x = epsil_dx_golden(parabola, &n, &a, &b, 40, &f);
    assert_int_equal(n, 40);
    /* 38 reductions by the golden ratio leave a bracket of 0.618^38 around the minimum */
    assert_true(b - a < 2.0 * pow(0.6180339887498949, 38));
    assert_true(a <= 0.3 && 0.3 <= b);
    assert_true(fabs(x - 0.3) < 1e-7);
    assert_true(f < 1e-14);
}

/* y = p0 + p1 t (undamped, linear: one step lands on the least-squares line) or y = exp(k t)
 * (damped, in k); samples of the truth, exact */
typedef struct gnp {
    int expo;
    double p[2], trial_p[2];
    double t[20], y[20];
} gnp;

static double model(const gnp *g, const double *p, int i)
{
    return g->expo ? exp(p[0] * g->t[i]) : p[0] + p[1] * g->t[i];
}

static int lin(void *ctx, double A[][EPSIL_DX_MAXP], double *gr)
{
    gnp *g = ctx;
    int np = g->expo ? 1 : 2;
    memset(gr, 0, 2 * sizeof *gr);
    for (int i = 0; i < np; i++)
        for (int j = 0; j < np; j++)
            A[i][j] = 0.0;
    for (int i = 0; i < 20; i++) {
        double J[2] = { 1.0, g->t[i] }, r = g->y[i] - model(g, g->p, i);
        if (g->expo)
            J[0] = g->t[i] * exp(g->p[0] * g->t[i]);
        for (int a = 0; a < np; a++) {
            gr[a] += J[a] * r;
            for (int b = 0; b < np; b++)
                A[a][b] += J[a] * J[b];
        }
    }
    return 0;
}

static int trial(void *ctx, const double *d, double *J)
{
    gnp *g = ctx;
    g->trial_p[0] = g->p[0] + d[0];
    g->trial_p[1] = g->expo ? 0.0 : g->p[1] + d[1];
    double s = 0;
    for (int i = 0; i < 20; i++)
        s += pow(g->y[i] - model(g, g->trial_p, i), 2);
    *J = s;
    return 0;
}

static void take(void *ctx, double J)
{
    gnp *g = ctx;
    (void)J;
    memcpy(g->p, g->trial_p, sizeof g->p);
}

static void t_gauss_newton(void **s)
{
    (void)s;
    gnp g = { 0, { 0.0, 0.0 }, { 0 }, { 0 }, { 0 } };
    for (int i = 0; i < 20; i++) {
        g.t[i] = 0.1 * i;
        g.y[i] = 2.0 - 0.5 * g.t[i];
    }
    epsil_dx_gn lin1 = { 2, 1, 0.0, &g, lin, trial, take, NULL };
    double J = 1e300;
    assert_int_equal(epsil_dx_gauss_newton(&lin1, &J), 0);
    assert_true(fabs(g.p[0] - 2.0) < 1e-12 && fabs(g.p[1] + 0.5) < 1e-12);
    gnp e = { 1, { 0.2, 0.0 }, { 0 }, { 0 }, { 0 } };
    for (int i = 0; i < 20; i++) {
        e.t[i] = 0.1 * i;
        e.y[i] = exp(0.7 * e.t[i]);
    }
    J = 0;
    for (int i = 0; i < 20; i++)
        J += pow(e.y[i] - exp(0.2 * e.t[i]), 2);
    epsil_dx_gn dmp = { 1, 30, 1e-3, &e, lin, trial, take, NULL };
    assert_int_equal(epsil_dx_gauss_newton(&dmp, &J), 0);
    assert_true(fabs(e.p[0] - 0.7) < 1e-9);
    assert_true(J < 1e-15);
}

/* residual 3 sin(2 pi x / 0.004) over x in [0, 0.05): the sin/cos pair's normal equations */
typedef struct planted {
    double x[2000], r[2000];
} planted;

static void project(void *ctx, double P, double N[5])
{
    const planted *p = ctx;
    memset(N, 0, 5 * sizeof *N);
    for (int i = 0; i < 2000; i++) {
        double sn = sin(2.0 * M_PI * p->x[i] / P), cs = cos(2.0 * M_PI * p->x[i] / P);
        N[0] += sn * sn;
        N[1] += sn * cs;
        N[2] += cs * cs;
        N[3] += sn * p->r[i];
        N[4] += cs * p->r[i];
    }
}

static void t_scan(void **s)
{
    (void)s;
    planted *p = malloc(sizeof *p);
    assert_non_null(p);
    double rr = 0;
    for (int i = 0; i < 2000; i++) {
        p->x[i] = 0.05 * i / 2000.0;
        p->r[i] = 3.0 * sin(2.0 * M_PI * p->x[i] / 0.004);
        rr += p->r[i] * p->r[i];
    }
    /* log grid 1 mm .. 16 mm: 0.004 lies on it (k = 200 of 401: 1e-3 * 16^(200/400) = 4e-3) */
    epsil_dx_scan sc = { 1e-3, 16e-3, 401, 0.05, 0.0, p, project };
    double P = 0, amp = 0;
    double ex = epsil_dx_scan_period(&sc, &P, &amp);
    assert_true(fabs(P - 0.004) < 1e-9);
    assert_true(fabs(amp - 3.0) < 1e-6);
    assert_true(fabs(ex - rr) < 1e-6 * rr);
    /* the geometric grid of the actuator level: within one step P / (8 span) of the truth */
    epsil_dx_scan sg = { 1e-3, 20e-3, 0, 0.05, 1e-12, p, project };
    ex = epsil_dx_scan_period(&sg, &P, &amp);
    assert_true(fabs(P - 0.004) <= 0.004 * 0.004 / (8.0 * 0.05));
    assert_true(ex > 0.8 * rr);
    free(p);
}

static void t_wrmse(void **s)
{
    (void)s;
    const double rmse[2] = { 2.0, 3.0 }, wgt[2] = { 1.0 / 4.0, 1.0 / 9.0 };
    assert_true(fabs(epsil_dx_wrmse(rmse, wgt) - 1.0) < 1e-15);
}

/* amplitude of a sine of f in the middle half of a filtered run (dt 1 ms, fc 40 Hz): its
 * projection on sin and cos over a whole number of periods */
static double gain_at(double f)
{
    enum { N = 8000 };
    double *x = malloc(N * sizeof *x);
    assert_non_null(x);
    for (int i = 0; i < N; i++)
        x[i] = sin(2.0 * M_PI * f * 1e-3 * i);
    assert_int_equal(epsil_lowpass4_zero_phase(x, x, N, 40.0, 1e-3), 0); /* in place */
    double a = 0, b = 0;
    for (int i = N / 4; i < 3 * N / 4; i++) {
        a += x[i] * sin(2.0 * M_PI * f * 1e-3 * i);
        b += x[i] * cos(2.0 * M_PI * f * 1e-3 * i);
    }
    free(x);
    return hypot(a, b) * 2.0 / (N / 2);
}

static void t_lowpass4(void **s)
{
    (void)s;
    double y[1000], c[1000];
    for (int i = 0; i < 1000; i++)
        c[i] = 2.5;
    assert_int_equal(epsil_lowpass4_zero_phase(c, y, 1000, 40.0, 1e-3), 0);
    for (int i = 0; i < 1000; i++) /* DC, edges included */
        assert_true(fabs(y[i] - 2.5) < 1e-9);
    for (int i = 0; i < 1000; i++) /* a ramp passes a zero-phase filter of unit DC gain */
        c[i] = 0.01 * i;
    assert_int_equal(epsil_lowpass4_zero_phase(c, y, 1000, 40.0, 1e-3), 0);
    for (int i = 200; i < 800; i++)
        assert_true(fabs(y[i] - c[i]) < 1e-9);
    /* forward and backward: |H|^2 of the bilinear 4th-order Butterworth, pre-warped at fc */
    const double f[] = { 4.0, 40.0, 160.0 };
    for (size_t k = 0; k < sizeof f / sizeof f[0]; k++) {
        double expect = 1.0 / (1.0 + pow(tan(M_PI * f[k] * 1e-3) / tan(M_PI * 40.0 * 1e-3), 8));
        double g = gain_at(f[k]);
        print_message("  lowpass4 gain at %.0f Hz: %.6g (expected %.6g)\n", f[k], g, expect);
        assert_true(fabs(g - expect) < 1e-4 * expect + 1e-7);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(t_solve),        cmocka_unit_test(t_golden),
        cmocka_unit_test(t_gauss_newton), cmocka_unit_test(t_scan),
        cmocka_unit_test(t_wrmse),        cmocka_unit_test(t_lowpass4),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
