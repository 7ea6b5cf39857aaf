/* rack-fusion: the Kalman estimates of a known sinusoidal rack motion, measured with the
 * laser's noise and 0.1 mm resolution (appendix D) and the encoders through the rocker, match
 * the analytic speed and acceleration; outliers are gated; stale input holds. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "model/rig.h"
#include "rack-fusion/rack-fusion.h"

static double gauss(uint64_t *s)
{
    /* splitmix64 + Box-Muller, seeded */
    double u[2];
    for (int i = 0; i < 2; i++) {
        uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        z ^= z >> 31;
        u[i] = ((double)(z >> 11) + 0.5) / 9007199254740992.0;
    }
    return sqrt(-2.0 * log(u[0])) * cos(2.0 * M_PI * u[1]);
}

typedef struct { double pos_rms, vel_rms, acc_rms, vel_amp, acc_amp; } errs;

static errs run(int use_encoders, double f_hz, double amp_m)
{
    epsil_params p;
    epsil_params_defaults(&p);
    p.fusion.use_encoders = use_encoders;
    epsil_fusion *f;
    epsil_error err = { 0 };
    assert_int_equal(epsil_fusion_new(&p, &f, &err), 0);
    epsil_rig_geom g;
    assert_int_equal(epsil_rig_geom_from_params(&g, &p.rig, &err), 0);
    uint64_t seed = 42;
    const double w = 2 * M_PI * f_hz, dt = p.sim.dt_s;
    double se[3] = { 0 };
    int n = 0;
    for (int k = 0; k < 10000; k++) {
        const double t = k * dt;
        const double x = amp_m * sin(w * t), v = amp_m * w * cos(w * t), a = -amp_m * w * w * sin(w * t);
        epsil_RigSensors s = { .seq = (uint64_t)k + 1, .t_source_ns = (int64_t)(t * 1e9) };
        const double res = p.sensors.laser_res_m;
        s.rack_pos_laser_m = res * round((x + p.sensors.laser_noise_m * gauss(&seed)) / res);
        epsil_ActuatorFeedback fb[2];
        for (int i = 0; i < 2; i++) {
            memset(&fb[i], 0, sizeof fb[i]);
            fb[i].side = (uint8_t)i;
            fb[i].seq = s.seq;
            fb[i].rod_pos_m = epsil_rig_tierod_to_rod(&g, -x);
            fb[i].rod_vel_mps = -v * epsil_rig_eta_of_rod(&g, fb[i].rod_pos_m) +
                                p.fusion.encoder_vel_noise_mps * 0.3 * gauss(&seed);
        }
        epsil_RackState r;
        assert_int_equal(epsil_fusion_step(f, &s, &fb[0], &fb[1], &r), 0);
        assert_int_equal(r.seq, s.seq);
        if (k > 2000) { /* after the filter settled */
            se[0] += (r.rack_pos_m - x) * (r.rack_pos_m - x);
            se[1] += (r.rack_vel_mps - v) * (r.rack_vel_mps - v);
            se[2] += (r.rack_acc_mps2 - a) * (r.rack_acc_mps2 - a);
            n++;
        }
    }
    epsil_fusion_free(f);
    errs e = { sqrt(se[0] / n), sqrt(se[1] / n), sqrt(se[2] / n), amp_m * w, amp_m * w * w };
    return e;
}

static void tracks_weave_laser_only(void **state)
{
    (void)state;
    /* weave-like rack motion: 20 mm at 1 Hz */
    errs e = run(0, 1.0, 0.02);
    print_message("laser only: pos %.2e m vel %.2e m/s (amp %.3f) acc %.3f m/s2 (amp %.3f)\n",
                  e.pos_rms, e.vel_rms, e.vel_amp, e.acc_rms, e.acc_amp);
    /* below the laser's own error (0.1 mm resolution + noise): the filter averages */
    assert_true(e.pos_rms < 6e-5);
    assert_true(e.vel_rms < 0.05 * e.vel_amp);
    assert_true(e.acc_rms < 0.5 * e.acc_amp);
}

static void encoders_improve_speed(void **state)
{
    (void)state;
    errs lo = run(0, 1.0, 0.02), en = run(1, 1.0, 0.02);
    print_message("with encoders: vel %.2e (laser only %.2e), acc %.3f (laser only %.3f)\n",
                  en.vel_rms, lo.vel_rms, en.acc_rms, lo.acc_rms);
    assert_true(en.vel_rms < 0.5 * lo.vel_rms);
    assert_true(en.acc_rms < lo.acc_rms);
    assert_true(en.vel_rms < 0.01 * en.vel_amp);
    assert_true(en.acc_rms < 0.1 * en.acc_amp);
}

static void stale_and_outlier(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    p.fusion.use_encoders = 0;
    epsil_fusion *f;
    epsil_error err = { 0 };
    assert_int_equal(epsil_fusion_new(&p, &f, &err), 0);
    epsil_RigSensors s = { 0 };
    epsil_RackState r;
    for (int k = 1; k <= 500; k++) {
        s.seq = (uint64_t)k;
        s.rack_pos_laser_m = 0.01;
        epsil_fusion_step(f, &s, NULL, NULL, &r);
    }
    assert_true(fabs(r.rack_pos_m - 0.01) < 1e-5);
    /* a repeated seq is rejected and the estimate held */
    assert_int_equal(epsil_fusion_step(f, &s, NULL, NULL, &r), -EAGAIN);
    /* NaN is rejected */
    s.seq++;
    s.rack_pos_laser_m = NAN;
    assert_int_equal(epsil_fusion_step(f, &s, NULL, NULL, &r), -EAGAIN);
    assert_true(isfinite(r.rack_pos_m));
    /* a 5 cm laser spike is gated */
    s.seq++;
    s.rack_pos_laser_m = 0.06;
    epsil_fusion_step(f, &s, NULL, NULL, &r);
    assert_true(fabs(r.rack_pos_m - 0.01) < 1e-4);
    /* no input at all: hold */
    assert_int_equal(epsil_fusion_step(f, NULL, NULL, NULL, &r), -EAGAIN);
    assert_true(fabs(r.rack_pos_m - 0.01) < 1e-4);
    epsil_fusion_free(f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(tracks_weave_laser_only),
        cmocka_unit_test(encoders_improve_speed),
        cmocka_unit_test(stale_and_outlier),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
