/* Linear actuator: fig. 56 friction law at constant speed, breakaway, current limit and lag. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "core/params.h"
#include "model/actuator.h"

static epsil_actuator_model model(void)
{
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_actuator_model m;
    epsil_actuator_model_from_params(&m, &p);
    return m;
}

/* fig. 56, written from the parameters: Coulomb + Stribeck bump + viscous - quadratic */
static double law(const epsil_actuator_params *a, double v)
{
    double av = fabs(v);
    double f = a->Fc_N + (a->Fs_N - a->Fc_N) * exp(-(av / a->vs_m_per_s) * (av / a->vs_m_per_s))
               + a->visc_Ns_per_m * av - a->quad_Ns2_per_m2 * av * av;
    return v > 0 ? f : -f;
}

static void test_steady_friction(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_actuator_model m = model();
    const double speeds[] = {0.002, 0.005, 0.01, 0.05, 0.1, 0.2, 0.3};
    for (size_t k = 0; k < sizeof speeds / sizeof speeds[0]; k++) {
        for (int dir = -1; dir <= 1; dir += 2) {
            double v = dir * speeds[k];
            /* integrate the bristle ODE at constant speed with small explicit steps */
            double rate = m.sigma0_N_per_m * fabs(v) / law(&p.actuator, fabs(v)); /* relaxation, 1/s */
            double z = 0.0, h = 0.002 / rate;
            for (int i = 0; i < 20000; i++)
                z += h * epsil_actuator_dz(&m, z, v);
            double F = epsil_actuator_friction(&m, z, v);
            assert_true(fabs(F - law(&p.actuator, v)) < 1e-3 * fabs(law(&p.actuator, v)));
            assert_true(fabs(epsil_actuator_friction_steady(&m, v) - law(&p.actuator, v)) < 1e-9);
            /* the exact-exponential update reaches the same state */
            double z2 = 0.0;
            for (int i = 0; i < 400; i++)
                z2 = epsil_actuator_z_update(&m, z2, v, 0.1 / rate);
            assert_true(fabs(epsil_actuator_friction(&m, z2, v) - F) < 1e-3 * fabs(F));
        }
    }
    /* quadratic with negative gradient: the slope falls with speed (fig. 56) */
    double s1 = (law(&p.actuator, 0.11) - law(&p.actuator, 0.09)) / 0.02;
    double s2 = (law(&p.actuator, 0.31) - law(&p.actuator, 0.29)) / 0.02;
    double m1 = (epsil_actuator_friction_steady(&m, 0.11) - epsil_actuator_friction_steady(&m, 0.09)) / 0.02;
    double m2 = (epsil_actuator_friction_steady(&m, 0.31) - epsil_actuator_friction_steady(&m, 0.29)) / 0.02;
    assert_true(m2 < m1);
    assert_true(fabs(m1 - s1) < 1e-6 && fabs(m2 - s2) < 1e-6);
}

static void test_breakaway(void **st)
{
    (void)st;
    epsil_actuator_model m = model();
    /* slow force ramp on the free rod: it sticks (pre-sliding of the bristles, creeping at
     * ~rate/sigma0 = 0.5 mm/s) until ~Fs, then slides */
    double s = 0, v = 0, z = 0, h = 2e-6, rate = 100.0; /* N/s */
    double F_break = -1.0;
    for (int i = 0; i < 1000000; i++) {
        double F = rate * i * h;
        double fr = epsil_actuator_friction(&m, z, v);
        v += h * (F - fr) / m.mass_kg;
        s += h * v;
        z = epsil_actuator_z_update(&m, z, v, h);
        if (F < 0.5 * m.Fc_N)
            assert_true(fabs(s) < 2.0 * m.Fs_N / m.sigma0_N_per_m);
        if (v > 0.01) {
            F_break = F;
            break;
        }
    }
    assert_true(F_break > m.Fc_N);
    assert_true(F_break < 1.15 * m.Fs_N);
}

static void test_current_limit(void **st)
{
    (void)st;
    epsil_actuator_model m = model();
    assert_true(epsil_actuator_current_limit(&m, 1e6) == m.i_max_A);
    assert_true(epsil_actuator_current_limit(&m, -1e6) == -m.i_max_A);
    assert_true(epsil_actuator_current_limit(&m, 0.5 * m.i_max_A) == 0.5 * m.i_max_A);
    assert_true(epsil_actuator_current_limit(&m, NAN) == 0.0);
    double i = 0;
    for (int k = 0; k < 1000; k++)
        i = epsil_actuator_current_update(&m, i, 1e4, 1e-4);
    assert_true(fabs(i - m.i_max_A) < 1e-9);
    assert_true(fabs(epsil_actuator_force(&m, i, 0.0) - m.k_act_N_per_A * m.i_max_A) < 1e-6);
}

static void test_current_lag(void **st)
{
    (void)st;
    epsil_actuator_model m = model();
    double tau = m.current_tau_s, ic = 5.0;
    /* ODE integrated with fine explicit steps up to t = tau */
    int n = 100000;
    double i = 0.0, h = tau / n;
    for (int k = 0; k < n; k++)
        i += h * epsil_actuator_di(&m, i, ic);
    assert_true(fabs(i / ic - (1.0 - exp(-1.0))) < 1e-4);
    assert_true(fabs(i / ic - 0.632) < 0.001);
    /* exact update in one step */
    double i1 = epsil_actuator_current_update(&m, 0.0, ic, tau);
    assert_true(fabs(i1 / ic - (1.0 - exp(-1.0))) < 1e-12);
}

static void test_ripple(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    p.effects.actuator_ripple_amplitude_N = 20.0;
    epsil_actuator_model m;
    epsil_actuator_model_from_params(&m, &p);
    double per = p.effects.actuator_ripple_period_m;
    assert_true(fabs(epsil_actuator_ripple(&m, per / 4) - 20.0) < 1e-9);
    assert_true(fabs(epsil_actuator_ripple(&m, per)) < 1e-9);
    assert_true(fabs(epsil_actuator_force(&m, 1.0, per / 4) - (m.k_act_N_per_A + 20.0)) < 1e-9);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_steady_friction),
        cmocka_unit_test(test_breakaway),
        cmocka_unit_test(test_current_limit),
        cmocka_unit_test(test_current_lag),
        cmocka_unit_test(test_ripple),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
