/* EPS assist map (eq. 10, EPS form) and its first-order lag in the steering model. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "model/steering.h"

static epsil_assist_params default_as(void)
{
    epsil_params p;
    epsil_params_defaults(&p);
    return p.assist;
}

static void test_saturation_point(void **state)
{
    (void)state;
    epsil_assist_params as = default_as();
    double a = epsil_assist_map(&as, as.theta_sat_rad, 0.0);
    assert_true(fabs(a - as.Tmax_Nm) < 1e-9 * as.Tmax_Nm);
    /* just below: the progressive + linear law Tsat r^n + k th, Tsat = Tmax - k theta_sat */
    double th = 0.5 * as.theta_sat_rad, Tsat = as.Tmax_Nm - as.k_Nm_per_rad * as.theta_sat_rad;
    double expect = Tsat * pow(0.5, as.n) + as.k_Nm_per_rad * th;
    assert_true(fabs(epsil_assist_map(&as, th, 0.0) - expect) < 1e-9 * expect);
    /* saturated above */
    for (double f = 1.0; f < 5.0; f += 0.37)
        assert_true(fabs(epsil_assist_map(&as, f * as.theta_sat_rad, 0.0) - as.Tmax_Nm) < 1e-9);
    /* a non half-integer exponent takes the general path */
    as.n = 2.3;
    Tsat = as.Tmax_Nm - as.k_Nm_per_rad * as.theta_sat_rad;
    expect = Tsat * pow(0.5, 2.3) + as.k_Nm_per_rad * th;
    assert_true(fabs(epsil_assist_map(&as, th, 0.0) - expect) < 1e-9 * expect);
}

static void test_odd_and_monotone(void **state)
{
    (void)state;
    epsil_assist_params as = default_as();
    assert_true(epsil_assist_map(&as, 0.0, 10.0) == 0.0);
    double prev = -INFINITY;
    for (int i = -400; i <= 400; i++) {
        double th = i * 0.25e-3;
        double a = epsil_assist_map(&as, th, 12.0), b = epsil_assist_map(&as, -th, 12.0);
        assert_true(fabs(a + b) < 1e-12);
        assert_true(a >= prev); /* monotone non-decreasing */
        if (fabs(th) < as.theta_sat_rad && i != 0)
            assert_true(a > prev); /* strictly below saturation */
        prev = a;
    }
}

static void test_speed_scaling(void **state)
{
    (void)state;
    epsil_assist_params as = default_as();
    double th = 0.6 * as.theta_sat_rad;
    double a0 = epsil_assist_map(&as, th, 0.0), ah = epsil_assist_map(&as, th, as.v_ref_mps);
    assert_true(fabs(ah - 0.5 * a0) < 1e-12 * a0);
    double a3 = epsil_assist_map(&as, th, 3 * as.v_ref_mps);
    assert_true(fabs(a3 - 0.25 * a0) < 1e-12 * a0);
}

/* The lagged assist torque reaches 63.2 % of a step demand after tau_a. The rack is held by
 * very high friction; the torsion bar angle is beyond saturation so the demand is constant. */
static void test_lag_time_constant(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_steering_model m;
    epsil_steering_model_from_params(&m, &p);
    m.fr.Fc_N = 1e5;
    m.fr.Fs_N = 1e5;
    m.fr.sigma0_N_per_m = 1e9;
    double taus[] = {0.005, 0.02, 0.1};
    for (int k = 0; k < 3; k++) {
        m.as.tau_a_s = taus[k];
        epsil_steering_state s;
        epsil_steering_state_init(&s);
        epsil_steering_input in = {0};
        in.th1_rad = 2 * m.as.theta_sat_rad;
        in.speed_mps = 10.0;
        double target = m.as.Tmax_Nm / (1 + 10.0 / m.as.v_ref_mps);
        epsil_steering_output out;
        double dt = 1e-4, t63 = -1, Ta_prev = 0;
        for (int n = 1; n <= 20000; n++) {
            epsil_steering_step(&m, EPSIL_DRIVE_ANGLE, &s, &in, dt, 1, &out);
            if (t63 < 0 && out.Ta_Nm >= (1 - exp(-1)) * target) /* interpolate the crossing */
                t63 = dt * (n - 1 + ((1 - exp(-1)) * target - Ta_prev) / (out.Ta_Nm - Ta_prev));
            Ta_prev = out.Ta_Nm;
        }
        print_message("assist lag tau %.3f s: 63.2 %% reached at %.5f s, final %.3f / %.3f Nm\n",
                      taus[k], t63, out.Ta_Nm, target);
        assert_true(fabs(t63 - taus[k]) < 0.02 * taus[k]);
        assert_true(fabs(out.Ta_Nm - target) < 1e-3 * target);
        assert_true(fabs(out.a_demand_Nm - target) < 1e-9 * target);
    }
}

/* assist_gain_scale multiplies the demand. */
static void test_gain_scale(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_steering_model m;
    epsil_steering_model_from_params(&m, &p);
    m.fx.assist_gain_scale = 1.3;
    epsil_steering_state s;
    epsil_steering_state_init(&s);
    epsil_steering_input in = {0};
    in.th1_rad = 0.03;
    epsil_steering_output out;
    epsil_steering_deriv(&m, EPSIL_DRIVE_ANGLE, &s, &in, NULL, &out);
    assert_true(fabs(out.a_demand_Nm - 1.3 * epsil_assist_map(&m.as, 0.03, 0.0)) < 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_saturation_point),
        cmocka_unit_test(test_odd_and_monotone),
        cmocka_unit_test(test_speed_scaling),
        cmocka_unit_test(test_lag_time_constant),
        cmocka_unit_test(test_gain_scale),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
