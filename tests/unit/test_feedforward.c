/* Feed-forward laws and their filters against closed forms: eq. 15 steady state at constant
 * speed (s1 u^3 - s2 u^2 sign u + s3 u + s4 sign u), the z transient against an independent
 * RK4 integration of dz = s5 (u - |u| z), |z| <= 1 for random speeds, the inertia term, the
 * first-order low-pass step response, the second-order low-pass gain, and the state-variable
 * differentiator's acceleration of a sine against (j w)^2 wc^3 / (j w + wc)^3, and its exact
 * discretisation against an RK4 integration of the continuous filter with the input held. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <complex.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>

#include "control/feedforward.h"
#include "control/filters.h"

static double sgn(double x)
{
    return (x > 0) - (x < 0);
}

static void eq15_steady_state(void **state)
{
    (void)state;
    const double s1 = 2000.0, s2 = 400.0, s3 = 600.0, s4 = 80.0, s5 = 2500.0;
    const double speeds[] = {-0.2, -0.05, -0.004, 0.001, 0.01, 0.08, 0.3};
    for (size_t i = 0; i < sizeof speeds / sizeof speeds[0]; i++) {
        double u = speeds[i];
        epsil_ff_friction f;
        assert_int_equal(epsil_ff_friction_init(&f, s1, s2, s3, s4, s5), 0);
        double F = 0.0;
        /* settle: s5 |u| t >> 1 */
        int n = (int)(40.0 / (s5 * fabs(u) * 1e-3)) + 10;
        for (int k = 0; k < n; k++)
            F = epsil_ff_friction_step(&f, u, 1e-3);
        double Fa = s1 * u * u * u - s2 * u * u * sgn(u) + s3 * u + s4 * sgn(u);
        assert_true(fabs(F - Fa) < 1e-9 * (1.0 + fabs(Fa)));
        assert_true(fabs(epsil_ff_friction_steady(&f, u) - Fa) < 1e-12 * (1.0 + fabs(Fa)));
    }
    epsil_ff_friction f;
    assert_int_equal(epsil_ff_friction_init(&f, 0, 0, 0, 0, -1.0), -EINVAL);
    assert_int_equal(epsil_ff_friction_init(&f, NAN, 0, 0, 0, 1.0), -EINVAL);
}

static double dz(double s5, double u, double z)
{
    return s5 * (u - fabs(u) * z);
}

static void eq15_transient_vs_rk4(void **state)
{
    (void)state;
    const double s5 = 400.0, dt = 1e-3;
    epsil_ff_friction f;
    epsil_ff_friction_init(&f, 0, 0, 0, 1.0, s5);
    double z = 0.0; /* reference, RK4 with 100 sub-steps per period */
    double maxdev = 0.0;
    for (int k = 0; k < 3000; k++) {
        double u = 0.02 * sin(2.0 * M_PI * 1.0 * k * dt); /* held over the period */
        double F = epsil_ff_friction_step(&f, u, dt);
        double h = dt / 100;
        for (int j = 0; j < 100; j++) {
            double k1 = dz(s5, u, z), k2 = dz(s5, u, z + 0.5 * h * k1), k3 = dz(s5, u, z + 0.5 * h * k2),
                   k4 = dz(s5, u, z + h * k3);
            z += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
        }
        if (fabs(F - z) > maxdev) /* s4 = 1, others 0: F = z */
            maxdev = fabs(F - z);
    }
    assert_true(maxdev < 1e-8);
}

static void eq15_state_bounded(void **state)
{
    (void)state;
    srand(12345);
    epsil_ff_friction f;
    epsil_ff_friction_init(&f, 0, 0, 0, 1.0, 5000.0);
    for (int k = 0; k < 100000; k++) {
        double u = ((double)rand() / RAND_MAX - 0.5) * 2.0;
        epsil_ff_friction_step(&f, u, 1e-3);
        assert_true(fabs(f.z) <= 1.0 + 1e-12);
    }
    assert_true(fabs(epsil_ff_inertia(32.0, -2.5) + 80.0) < 1e-12);
}

static void lpf1_step_response(void **state)
{
    (void)state;
    const double fc = 10.0, dt = 1e-3, wc = 2 * M_PI * fc;
    epsil_lpf1 f;
    assert_int_equal(epsil_lpf1_init(&f, fc, dt), 0);
    epsil_lpf1_step(&f, 0.0);
    for (int k = 1; k <= 500; k++) {
        double y = epsil_lpf1_step(&f, 1.0);
        assert_true(fabs(y - (1.0 - exp(-wc * k * dt))) < 1e-12);
    }
    assert_int_equal(epsil_lpf1_init(&f, 0.0, dt), -EINVAL);
}

/* steady-state amplitude and phase of a sine through a filter, by correlation over whole periods */
static double complex phasor(const double *y, int n0, int n, double w, double dt)
{
    double complex acc = 0;
    for (int k = n0; k < n0 + n; k++)
        acc += y[k] * cexp(-I * w * k * dt);
    return 2.0 * acc / n;
}

static void lpf2_and_svd3_frequency_response(void **state)
{
    (void)state;
    const double dt = 1e-3;
    enum { N = 20000 };
    static double ylp[N], ya[N], yv[N];
    epsil_svf lp, sv;
    assert_int_equal(epsil_lpf2_init(&lp, 20.0, 0.7, dt), 0);
    assert_int_equal(epsil_svd3_init(&sv, 40.0, dt), 0);
    const double f = 5.0, w = 2 * M_PI * f, A = 0.004;
    epsil_svf_step(&lp, 0.0);
    epsil_svf_step(&sv, 0.0);
    for (int k = 0; k < N; k++) {
        /* the filters see the sample at k and hold it: evaluate the input at the period centre
         * so the half-period of the hold is not counted as filter phase */
        double u = A * sin(w * k * dt);
        ylp[k] = epsil_svf_step(&lp, u);
        epsil_svf_step(&sv, u);
        yv[k] = sv.x[1];
        ya[k] = sv.x[2];
    }
    /* zero-order hold of the input adds the factor (1 - e^{-jw dt}) / (jw dt) */
    double complex zoh = (1.0 - cexp(-I * w * dt)) / (I * w * dt);
    double complex in = A / I;                         /* phasor of A sin(w t) */
    double complex s = I * w;
    double wn = 2 * M_PI * 20.0, wc = 2 * M_PI * 40.0;
    double complex Hlp = wn * wn / (s * s + 2 * 0.7 * wn * s + wn * wn);
    double complex Hsv = wc * wc * wc / cpow(s + wc, 3);
    int n0 = 10000, n = 10000; /* 50 whole periods after the transient */
    double complex plp = phasor(ylp, n0, n, w, dt), pa = phasor(ya, n0, n, w, dt), pv = phasor(yv, n0, n, w, dt);
    double complex elp = in * Hlp * zoh * cexp(I * w * dt), ea = in * s * s * Hsv * zoh * cexp(I * w * dt),
                   ev = in * s * Hsv * zoh * cexp(I * w * dt);
    print_message("lpf2 %.5f/%.5f  acc %.5f/%.5f (phase %.4f/%.4f)  vel %.6f/%.6f\n", cabs(plp), cabs(elp),
                  cabs(pa), cabs(ea), carg(pa), carg(ea), cabs(pv), cabs(ev));
    assert_true(cabs(plp - elp) < 1e-3 * cabs(elp));
    /* the held input's images at fs -+ f reach the acceleration (gain w^2 there): 1.5 %, 0.04 rad here;
     * the exact check of the discretisation is the RK4 comparison below */
    assert_true(fabs(cabs(pa) / cabs(ea) - 1.0) < 0.03);
    assert_true(fabs(carg(pa / ea)) < 0.06);
    assert_true(cabs(pv - ev) < 1e-3 * cabs(ev));
    /* DC: unity gain of the low-pass and zero speed/acceleration on a constant */
    epsil_svf_reset(&lp);
    epsil_svf_reset(&sv);
    epsil_svf_step(&lp, 0.0);
    epsil_svf_step(&sv, 0.0);
    for (int k = 0; k < 3000; k++) {
        epsil_svf_step(&lp, 1.5);
        epsil_svf_step(&sv, 1.5);
    }
    assert_true(fabs(lp.x[0] - 1.5) < 1e-9);
    assert_true(fabs(sv.x[0] - 1.5) < 1e-9 && fabs(sv.x[1]) < 1e-6 && fabs(sv.x[2]) < 1e-4);
}

static void sv3_deriv(double w, double u, const double x[3], double d[3])
{
    d[0] = x[1];
    d[1] = x[2];
    d[2] = w * w * w * (u - x[0]) - 3 * w * w * x[1] - 3 * w * x[2];
}

static void svd3_matches_rk4(void **state)
{
    (void)state;
    const double dt = 1e-3, fc = 40.0, w = 2 * M_PI * fc;
    epsil_svf sv;
    epsil_svd3_init(&sv, fc, dt);
    srand(777);
    double x[3] = {0, 0, 0};
    epsil_svf_step(&sv, 0.0);
    double maxdev[3] = {0, 0, 0}, scale[3] = {1e-3, 1e-3 * w, 1e-3 * w * w};
    for (int k = 0; k < 2000; k++) {
        double u = 1e-3 * sin(2 * M_PI * 3.0 * k * dt) + 1e-4 * ((double)rand() / RAND_MAX - 0.5);
        epsil_svf_step(&sv, u);
        const int m = 200;
        double h = dt / m;
        for (int j = 0; j < m; j++) {
            double k1[3], k2[3], k3[3], k4[3], t[3];
            sv3_deriv(w, u, x, k1);
            for (int i = 0; i < 3; i++) t[i] = x[i] + 0.5 * h * k1[i];
            sv3_deriv(w, u, t, k2);
            for (int i = 0; i < 3; i++) t[i] = x[i] + 0.5 * h * k2[i];
            sv3_deriv(w, u, t, k3);
            for (int i = 0; i < 3; i++) t[i] = x[i] + h * k3[i];
            sv3_deriv(w, u, t, k4);
            for (int i = 0; i < 3; i++) x[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
        }
        for (int i = 0; i < 3; i++)
            if (fabs(sv.x[i] - x[i]) > maxdev[i])
                maxdev[i] = fabs(sv.x[i] - x[i]);
    }
    for (int i = 0; i < 3; i++)
        assert_true(maxdev[i] < 1e-7 * scale[i]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(eq15_steady_state),
        cmocka_unit_test(eq15_transient_vs_rk4),
        cmocka_unit_test(eq15_state_bounded),
        cmocka_unit_test(lpf1_step_response),
        cmocka_unit_test(lpf2_and_svd3_frequency_response),
        cmocka_unit_test(svd3_matches_rk4),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
