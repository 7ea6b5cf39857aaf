/* Manoeuvres: ramp steer at exactly 5 deg/s and 100 km/h; weaves at 0.2 Hz (zero crossings
 * 2.5 s apart) at 60 / 120 km/h with the amplitude of 0.15 g by the linear steady-state gain
 * u^2 / (L + K u^2) (checked here, and in closed loop with the vehicle model: the peak lateral
 * acceleration is about 0.15 g); step to 30 deg in 0.15 s at 80 km/h; sweep 0.2 -> 3 Hz at
 * 80 km/h; rates and accelerations are the derivatives of the angles; unknown names list the
 * valid ones. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <math.h>
#include <string.h>

#include "model/manoeuvre.h"
#include "model/vehicle_model.h"

#define assert_double_equal(a, b, tol)                                                           \
    do {                                                                                         \
        const double a_ = (a), b_ = (b), t_ = (tol);                                             \
        if (!(fabs(a_ - b_) <= t_))                                                              \
            print_error("%s = %.12g, %s = %.12g, tol %.3g\n", #a, a_, #b, b_, t_);               \
        assert_true(fabs(a_ - b_) <= t_);                                                        \
    } while (0)

#define DEG (M_PI / 180)
static const epsil_manoeuvre_vehicle V = { 2.6, 9e-4, 0.008 / 0.13 };

static void ramp(void **state)
{
    (void)state;
    epsil_manoeuvre m;
    epsil_error err = { 0 };
    assert_int_equal(epsil_manoeuvre_init(&m, "ramp_steer", &V, 0, &err), 0);
    assert_double_equal(m.duration_s, 22, 1e-12);
    epsil_manoeuvre_out o;
    epsil_manoeuvre_eval(&m, 0.5, &o);
    assert_double_equal(o.sw_angle_rad, 0, 0);
    assert_double_equal(o.speed_mps, 100 / 3.6, 1e-12);
    for (double t = 1.0; t <= 21.0; t += 0.37) {
        epsil_manoeuvre_eval(&m, t, &o);
        assert_double_equal(o.sw_angle_rad, 5 * DEG * (t - 1.0), 1e-12);
        if (t > 1.0 && t < 21.0)
            assert_double_equal(o.sw_rate_rad_per_s, 5 * DEG, 1e-15);
    }
    epsil_manoeuvre_eval(&m, 21.5, &o);
    assert_double_equal(o.sw_angle_rad, 100 * DEG, 1e-12);
    assert_double_equal(o.sw_rate_rad_per_s, 0, 0);
    /* a longer run keeps ramping */
    assert_int_equal(epsil_manoeuvre_init(&m, "ramp_steer", &V, 41, &err), 0);
    epsil_manoeuvre_eval(&m, 31, &o);
    assert_double_equal(o.sw_angle_rad, 150 * DEG, 1e-12);
}

static void check_derivatives(const epsil_manoeuvre *m, double t0, double t1)
{
    const double h = 1e-5;
    for (double t = t0; t < t1; t += 0.0173) {
        epsil_manoeuvre_out a, b, c;
        epsil_manoeuvre_eval(m, t - h, &a);
        epsil_manoeuvre_eval(m, t, &b);
        epsil_manoeuvre_eval(m, t + h, &c);
        const double rate = (c.sw_angle_rad - a.sw_angle_rad) / (2 * h);
        const double acc = (c.sw_rate_rad_per_s - a.sw_rate_rad_per_s) / (2 * h);
        assert_double_equal(b.sw_rate_rad_per_s, rate, 1e-5 * (1 + fabs(rate)));
        assert_double_equal(b.sw_acc_rad_per_s2, acc, 1e-4 * (1 + fabs(acc)));
    }
}

static void weaves(void **state)
{
    (void)state;
    const char *names[] = { "weave60", "weave120" };
    const double kmh[] = { 60, 120 };
    for (int k = 0; k < 2; k++) {
        epsil_manoeuvre m;
        epsil_error err = { 0 };
        assert_int_equal(epsil_manoeuvre_init(&m, names[k], &V, 0, &err), 0);
        const double u = kmh[k] / 3.6;
        /* 0.15 g at the linear steady-state gain */
        const double gain = V.rw_per_sw * u * u / (V.L_m + V.K_rad_per_mps2 * u * u);
        assert_double_equal(m.amp_rad * gain, 0.15 * 9.80665, 1e-9);
        /* zero crossings every 2.5 s (0.2 Hz) */
        double last = -1, prev_sw = 0;
        int crossings = 0;
        for (int i = 1001; i < (int)(m.duration_s * 1000) - 1001; i++) {
            epsil_manoeuvre_out o;
            epsil_manoeuvre_eval(&m, i * 1e-3, &o);
            assert_double_equal(o.speed_mps, u, 1e-12);
            if (i > 1001 && (o.sw_angle_rad > 0) != (prev_sw > 0)) {
                const double tc = i * 1e-3;
                if (last > 0)
                    assert_double_equal(tc - last, 2.5, 1.1e-3);
                last = tc;
                crossings++;
            }
            prev_sw = o.sw_angle_rad;
        }
        assert_int_equal(crossings, 7); /* 4 periods: 7 inner crossings */
        check_derivatives(&m, 1.01, 20.9);
    }
}

/* the vehicle driven by weave120 with ideal steering: peak ay about 0.15 g */
static void weave_peak_lat_acc(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_vehicle *v = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_vehicle_new(&p.vehicle, &v, &err), 0);
    epsil_vehicle_linear lin;
    epsil_vehicle_linear_get(v, &lin);
    const epsil_manoeuvre_vehicle mv = { lin.L_m, lin.K_rad_per_mps2, p.steering.rp_m_per_rad / p.vehicle.steering_arm_m };
    const char *names[] = { "weave60", "weave120" };
    for (int k = 0; k < 2; k++) {
        epsil_manoeuvre m;
        assert_int_equal(epsil_manoeuvre_init(&m, names[k], &mv, 0, &err), 0);
        epsil_vehicle_reset(v, 0, 0, 0, m.speed_mps);
        double peak = 0;
        for (int i = 0; i < (int)(m.duration_s * 1000); i++) {
            epsil_manoeuvre_out o;
            epsil_manoeuvre_eval(&m, i * 1e-3, &o);
            epsil_vehicle_step(v, o.sw_angle_rad * p.steering.rp_m_per_rad, o.speed_mps, 1e-3);
            peak = fmax(peak, fabs(epsil_vehicle_state_get(v)->ay_mps2));
        }
        print_message("%s: sw amplitude %.2f deg, peak ay %.3f g\n", names[k], m.amp_rad / DEG, peak / 9.80665);
        assert_double_equal(peak, 0.15 * 9.80665, 0.1 * 0.15 * 9.80665);
    }
    epsil_vehicle_free(v);
}

static void step_and_sweep(void **state)
{
    (void)state;
    epsil_manoeuvre m;
    epsil_error err = { 0 };
    epsil_manoeuvre_out o;
    assert_int_equal(epsil_manoeuvre_init(&m, "step", &V, 0, &err), 0);
    epsil_manoeuvre_eval(&m, 0.999, &o);
    assert_double_equal(o.sw_angle_rad, 0, 0);
    assert_double_equal(o.speed_mps, 80 / 3.6, 1e-12);
    epsil_manoeuvre_eval(&m, 1.075, &o);
    assert_double_equal(o.sw_angle_rad, 15 * DEG, 1e-12); /* half way at half the rise */
    assert_double_equal(o.sw_rate_rad_per_s, 30 * DEG * M_PI / (2 * 0.15), 1e-9);
    epsil_manoeuvre_eval(&m, 1.15, &o);
    assert_double_equal(o.sw_angle_rad, 30 * DEG, 1e-12);
    epsil_manoeuvre_eval(&m, 5, &o);
    assert_double_equal(o.sw_angle_rad, 30 * DEG, 0);
    check_derivatives(&m, 1.0001, 1.1499);

    assert_int_equal(epsil_manoeuvre_init(&m, "sine_sweep", &V, 0, &err), 0);
    assert_double_equal(m.speed_mps, 80 / 3.6, 1e-12);
    /* instantaneous frequency from successive zero crossings: 0.2 Hz at the start, 3 Hz at the end */
    double tz[200];
    int nz = 0;
    double prev = 0;
    for (int i = 1001; i < 26000 && nz < 200; i++) {
        epsil_manoeuvre_eval(&m, i * 1e-3, &o);
        if (i > 1001 && (o.sw_angle_rad > 0) != (prev > 0))
            tz[nz++] = i * 1e-3;
        prev = o.sw_angle_rad;
    }
    assert_int_equal(nz, 79); /* 40 periods */
    const double f_start = 0.5 / (tz[1] - tz[0]), f_end = 0.5 / (tz[nz - 1] - tz[nz - 2]);
    const double t_mid0 = 0.5 * (tz[0] + tz[1]) - 1, t_mid1 = 0.5 * (tz[nz - 1] + tz[nz - 2]) - 1;
    assert_double_equal(f_start, 0.2 + 2.8 * t_mid0 / 25, 0.02);
    assert_double_equal(f_end, 0.2 + 2.8 * t_mid1 / 25, 0.05);
    assert_true(f_end > 2.8);
    epsil_manoeuvre_eval(&m, 26.0 - 1e-9, &o);
    assert_double_equal(o.sw_angle_rad, 0, 1e-6); /* ends on a whole period */
    check_derivatives(&m, 1.01, 25.9);
}

static void names(void **state)
{
    (void)state;
    epsil_manoeuvre m;
    epsil_error err = { 0 };
    assert_int_equal(epsil_manoeuvre_init(&m, "slalom", &V, 0, &err), -EINVAL);
    assert_non_null(strstr(err.msg, "'slalom'"));
    const char *valid[] = { "ramp_steer", "weave60", "weave120", "step", "sine_sweep", "lap:TRACK" };
    for (int k = 0; k < 6; k++)
        assert_non_null(strstr(err.msg, valid[k]));
    epsil_error e2 = { 0 };
    assert_int_equal(epsil_manoeuvre_init(&m, "lap:Monza", NULL, 0, &e2), 0);
    assert_int_equal(m.kind, EPSIL_MAN_LAP);
    assert_string_equal(m.track, "Monza");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ramp),
        cmocka_unit_test(weaves),
        cmocka_unit_test(weave_peak_lat_acc),
        cmocka_unit_test(step_and_sweep),
        cmocka_unit_test(names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
