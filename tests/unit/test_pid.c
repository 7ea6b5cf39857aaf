/* PID of eq. 16 against closed forms: P and PI control of a first-order plant
 * tau y' = -y + K u (step responses from the closed-loop transfer function), the filtered
 * derivative on a ramp, output saturation, and anti-windup recovering faster than plain
 * integration after saturation. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <complex.h>
#include <errno.h>
#include <math.h>

#include "control/pid.h"

/* exact ZOH step of the plant tau y' = -y + K u over dt */
static double plant_step(double y, double u, double K, double tau, double dt)
{
    double a = exp(-dt / tau);
    return a * y + (1.0 - a) * K * u;
}

static void p_only_first_order(void **state)
{
    (void)state;
    const double K = 2.0, tau = 0.5, kp = 3.0, dt = 1e-5;
    epsil_pid pid;
    epsil_pid_config c = {.kp = kp, .dt_s = dt, .out_min = -1e9, .out_max = 1e9};
    assert_int_equal(epsil_pid_init(&pid, &c), 0);
    /* closed loop: y = K kp / (1 + K kp) (1 - exp(-t (1 + K kp) / tau)) for a unit step */
    double yinf = K * kp / (1.0 + K * kp), tcl = tau / (1.0 + K * kp);
    double y = 0.0, maxdev = 0.0;
    for (int k = 0; k < 100000; k++) { /* 1 s */
        double u = epsil_pid_step(&pid, 1.0 - y, 0.0);
        y = plant_step(y, u, K, tau, dt);
        double t = (k + 1) * dt;
        double ya = yinf * (1.0 - exp(-t / tcl));
        if (fabs(y - ya) > maxdev)
            maxdev = fabs(y - ya);
    }
    assert_true(maxdev < 2e-3 * yinf);
}

static void pi_first_order_analytic(void **state)
{
    (void)state;
    const double K = 2.0, tau = 0.5, kp = 0.5, ki = 8.0, dt = 1e-5;
    epsil_pid pid;
    epsil_pid_config c = {.kp = kp, .ki = ki, .dt_s = dt, .out_min = -1e9, .out_max = 1e9,
                          .aw = EPSIL_PID_AW_BACKCALC};
    assert_int_equal(epsil_pid_init(&pid, &c), 0);
    /* Y/R = N/D, N = K (kp s + ki), D = tau s^2 + (1 + K kp) s + K ki: complex poles here.
     * Step: y(t) = N(0)/D(0) + sum_i N(p_i) / (p_i D'(p_i)) exp(p_i t). */
    double a2 = tau, a1 = 1.0 + K * kp, a0 = K * ki;
    double complex disc = csqrt(a1 * a1 - 4.0 * a2 * a0);
    double complex p[2] = {(-a1 + disc) / (2.0 * a2), (-a1 - disc) / (2.0 * a2)};
    assert_true(fabs(cimag(p[0])) > 0.0); /* the interesting (oscillatory) case */
    double y = 0.0, maxdev = 0.0;
    for (int k = 0; k < 600000; k++) { /* 6 s */
        double u = epsil_pid_step(&pid, 1.0 - y, 0.0);
        y = plant_step(y, u, K, tau, dt);
        double t = (k + 1) * dt;
        double complex ya = 1.0;
        for (int i = 0; i < 2; i++) {
            double complex N = K * (kp * p[i] + ki), Dd = 2.0 * a2 * p[i] + a1;
            ya += N / (p[i] * Dd) * cexp(p[i] * t);
        }
        if (fabs(y - creal(ya)) > maxdev)
            maxdev = fabs(y - creal(ya));
    }
    assert_true(maxdev < 3e-3);
    assert_true(fabs(y - 1.0) < 1e-3); /* integral action: no steady error */
}

static void derivative_filter_ramp(void **state)
{
    (void)state;
    /* e = t: D(s) = kd s / (1 + s Td) -> d(t) = kd (1 - exp(-t / Td)) */
    const double kd = 0.3, fd = 50.0, dt = 1e-5, td = 1.0 / (2.0 * M_PI * fd);
    epsil_pid pid;
    epsil_pid_config c = {.kd = kd, .d_filter_hz = fd, .dt_s = dt, .out_min = -1e9, .out_max = 1e9};
    assert_int_equal(epsil_pid_init(&pid, &c), 0);
    double maxdev = 0.0;
    for (int k = 0; k <= 20000; k++) {
        double t = k * dt;
        double u = epsil_pid_step(&pid, t, 0.0);
        if (k > 0) {
            double ua = kd * (1.0 - exp(-(t - dt) / td)); /* the first sample has no history */
            if (fabs(u - ua) > maxdev)
                maxdev = fabs(u - ua);
        }
    }
    assert_true(maxdev < 0.01 * kd);
}

static void saturation_and_bias(void **state)
{
    (void)state;
    epsil_pid pid;
    epsil_pid_config c = {.kp = 10.0, .ki = 100.0, .dt_s = 1e-3, .out_min = -2.0, .out_max = 3.0,
                          .aw = EPSIL_PID_AW_CONDITIONAL};
    assert_int_equal(epsil_pid_init(&pid, &c), 0);
    for (int k = 0; k < 1000; k++) {
        double u = epsil_pid_step(&pid, (k % 200 < 100) ? 5.0 : -5.0, 0.5);
        assert_true(u <= 3.0 && u >= -2.0);
    }
    /* the bias adds before the limit */
    epsil_pid_reset(&pid);
    assert_true(fabs(epsil_pid_step(&pid, 0.1, 0.5) - (0.5 + 1.0)) < 1e-12);
    epsil_pid_config bad = c;
    bad.dt_s = 0.0;
    assert_int_equal(epsil_pid_init(&pid, &bad), -EINVAL);
    bad = c;
    bad.out_min = 4.0;
    assert_int_equal(epsil_pid_init(&pid, &bad), -EINVAL);
}

/* Step to r = 1 of tau y' = -y + K u with |u| <= umax (steady u = 1/K needs 80 % of the limit),
 * then back to 0.5. Returns the settling time (last time |y - r| > 2 % of the step) after the
 * first step and the overshoot. */
static void windup_run(epsil_pid_antiwindup aw, double *t_settle, double *overshoot)
{
    const double K = 2.0, tau = 0.2, dt = 1e-4, umax = 0.625;
    epsil_pid pid;
    epsil_pid_config c = {.kp = 2.0, .ki = 40.0, .dt_s = dt, .out_min = -umax, .out_max = umax, .aw = aw};
    assert_int_equal(epsil_pid_init(&pid, &c), 0);
    double y = 0.0, last_out = 0.0, ymax = 0.0;
    for (int k = 0; k < 30000; k++) { /* 3 s */
        double t = k * dt;
        double u = epsil_pid_step(&pid, 1.0 - y, 0.0);
        assert_true(fabs(u) <= umax + 1e-12);
        y = plant_step(y, u, K, tau, dt);
        if (y > ymax)
            ymax = y;
        if (fabs(y - 1.0) > 0.02)
            last_out = t;
    }
    *t_settle = last_out;
    *overshoot = ymax - 1.0;
}

static void antiwindup_recovers_faster(void **state)
{
    (void)state;
    double ts_none, os_none, ts_cond, os_cond, ts_bc, os_bc;
    windup_run(EPSIL_PID_AW_NONE, &ts_none, &os_none);
    windup_run(EPSIL_PID_AW_CONDITIONAL, &ts_cond, &os_cond);
    windup_run(EPSIL_PID_AW_BACKCALC, &ts_bc, &os_bc);
    print_message("settling none %.3f s (overshoot %.3f), conditional %.3f s (%.3f), back-calc %.3f s (%.3f)\n",
                  ts_none, os_none, ts_cond, os_cond, ts_bc, os_bc);
    assert_true(os_none > 0.05);            /* the unprotected integrator winds up */
    assert_true(ts_cond < 0.7 * ts_none);
    assert_true(ts_bc < 0.7 * ts_none);
    assert_true(os_cond < 0.5 * os_none);
    assert_true(os_bc < 0.5 * os_none);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(p_only_first_order),
        cmocka_unit_test(pi_first_order_analytic),
        cmocka_unit_test(derivative_filter_ramp),
        cmocka_unit_test(saturation_and_bias),
        cmocka_unit_test(antiwindup_recovers_faster),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
