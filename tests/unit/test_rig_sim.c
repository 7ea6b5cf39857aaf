/* rig-sim step: determinism, sensor noise, drive current limit, late commands (held by the
 * plant; which one the intake applies: a command after its tick at the next tick, the newest of
 * two, none older than EPSIL_RIGSIM_LATE_MAX_CYCLES, only the cycle's own under --lockstep),
 * config errors. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "core/params.h"
#include "rig-sim/rig-sim.h"

static void drive(int k, epsil_DriverCommand *d, epsil_ActuatorCommand c[2])
{
    double t = (k + 1) * 1e-3, A = 0.4, w = 2 * M_PI * 1.0;
    memset(d, 0, sizeof *d);
    d->seq = (uint64_t)k;
    d->sw_angle_rad = A * sin(w * t);
    d->sw_rate_rad_per_s = A * w * cos(w * t);
    d->sw_acc_rad_per_s2 = -A * w * w * sin(w * t);
    d->vehicle_speed_mps = 20.0;
    memset(c, 0, 2 * sizeof *c);
    c[0].side = 0;
    c[1].side = 1;
    c[0].current_cmd_A = 0.5 * sin(2 * M_PI * 0.8 * t);
    c[1].current_cmd_A = -0.4 * sin(2 * M_PI * 1.3 * t);
}

static void run(const char *integrator, int seed, int n, epsil_RigSensors *S, epsil_ActuatorFeedback *F)
{
    epsil_params p;
    epsil_params_defaults(&p);
    snprintf(p.sim.integrator, sizeof p.sim.integrator, "%s", integrator);
    p.sim.seed = seed;
    epsil_rigsim *r = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &r, &err), 0);
    for (int k = 0; k < n; k++) {
        epsil_DriverCommand d;
        epsil_ActuatorCommand c[2];
        drive(k, &d, c);
        assert_int_equal(epsil_rigsim_step(r, &c[0], &c[1], &d, &S[k], &F[2 * k], &err), 0);
    }
    epsil_rigsim_free(r);
}

#define NRUN 400
static epsil_RigSensors S1[NRUN], S2[NRUN], S3[NRUN];
static epsil_ActuatorFeedback F1[2 * NRUN], F2[2 * NRUN], F3[2 * NRUN];

static void test_deterministic(void **st)
{
    (void)st;
    const char *integ[] = {"fixed", "cvode"};
    for (int m = 0; m < 2; m++) {
        run(integ[m], 7, NRUN, S1, F1);
        run(integ[m], 7, NRUN, S2, F2);
        assert_memory_equal(S1, S2, sizeof S1);
        assert_memory_equal(F1, F2, sizeof F1);
        run(integ[m], 8, NRUN, S3, F3); /* another seed: other noise */
        assert_true(memcmp(F1, F3, sizeof F1) != 0);
        for (int k = 0; k < NRUN; k++) {
            assert_true(S1[k].seq == (uint64_t)(k + 1));
            assert_true(S1[k].t_source_ns == (long long)(k + 1) * 1000000LL);
            assert_true(F1[2 * k].side == 0 && F1[2 * k + 1].side == 1);
            assert_true(F1[2 * k].seq == S1[k].seq);
        }
        /* the rack actually followed the wheel: laser swings by ~ rp * 0.4 rad */
        double xmax = 0;
        for (int k = 0; k < NRUN; k++)
            xmax = fmax(xmax, fabs(S1[k].rack_pos_laser_m));
        assert_true(xmax > 1e-3);
    }
}

static void test_loadcell_noise(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    p.sim.seed = 3;
    snprintf(p.sim.integrator, sizeof p.sim.integrator, "fixed");
    epsil_rigsim *r = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &r, &err), 0);
    /* bench at rest, no current: the true force is 0, what the cell reads is its noise */
    epsil_DriverCommand d = {0};
    epsil_ActuatorCommand c0 = {.side = 0}, c1 = {.side = 1};
    int n = 5000;
    double sum = 0, sum2 = 0, isum2 = 0;
    for (int k = 0; k < n; k++) {
        epsil_RigSensors s;
        epsil_ActuatorFeedback fb[2];
        assert_int_equal(epsil_rigsim_step(r, &c0, &c1, &d, &s, fb, &err), 0);
        epsil_rigsim_truth t;
        epsil_rigsim_truth_get(r, &t);
        assert_true(fabs(t.tierod_force_N[0]) < 1e-9);
        sum += fb[0].loadcell_force_N;
        sum2 += fb[0].loadcell_force_N * fb[0].loadcell_force_N;
        isum2 += fb[1].current_A * fb[1].current_A;
        /* resolution of the laser and of the wheel angle */
        double q = s.rack_pos_laser_m / p.sensors.laser_res_m;
        assert_true(fabs(q - nearbyint(q)) < 1e-6);
    }
    double mean = sum / n, sd = sqrt(sum2 / n - mean * mean);
    assert_true(fabs(mean) < 4.0 * p.sensors.loadcell_noise_N / sqrt(n));
    assert_true(fabs(sd / p.sensors.loadcell_noise_N - 1.0) < 0.05);
    assert_true(fabs(sqrt(isum2 / n) / p.sensors.current_noise_A - 1.0) < 0.05);
    epsil_rigsim_free(r);
}

static void test_current_limit(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_rigsim *r = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &r, &err), 0);
    /* huge opposite commands: the drives limit to i_max, the two units fight through the rack */
    epsil_ActuatorCommand c0 = {.side = 0, .current_cmd_A = 1e6}, c1 = {.side = 1, .current_cmd_A = -1e6};
    epsil_DriverCommand d = {0};
    for (int k = 0; k < 50; k++) {
        epsil_RigSensors s;
        epsil_ActuatorFeedback fb[2];
        assert_int_equal(epsil_rigsim_step(r, &c0, &c1, &d, &s, fb, &err), 0);
        epsil_rigsim_truth t;
        epsil_rigsim_truth_get(r, &t);
        assert_true(t.current_A[0] <= p.actuator.i_max_A + 1e-12);
        assert_true(t.current_A[1] >= -p.actuator.i_max_A - 1e-12);
        assert_true(fb[0].drive_fault == 1 && fb[1].drive_fault == 1);
        if (k == 49) {
            assert_true(fabs(t.current_A[0] - p.actuator.i_max_A) < 1e-6);
            /* the tie-rod force is bounded by what the limited current can push (+ inertia) */
            double Fmax = p.truth.k_act_scale * p.actuator.k_act_N_per_A * p.actuator.i_max_A;
            assert_true(fabs(t.tierod_force_N[0]) < 1.5 * Fmax);
        }
    }
    epsil_rigsim_free(r);
}

static void test_late_command_holds(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_rigsim *a = NULL, *b = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &a, &err), 0);
    assert_int_equal(epsil_rigsim_new(&p, &b, &err), 0);
    epsil_ActuatorCommand c0 = {.side = 0, .current_cmd_A = 2.0}, c1 = {.side = 1, .current_cmd_A = -1.0};
    epsil_DriverCommand d = {.sw_angle_rad = 0.1};
    epsil_RigSensors sa, sb;
    epsil_ActuatorFeedback fa[2], fbk[2];
    for (int k = 0; k < 60; k++) {
        int late = k >= 20 && k < 30;
        assert_int_equal(epsil_rigsim_step(a, late ? NULL : &c0, late && k % 2 ? NULL : &c1, &d, &sa, fa, &err), 0);
        assert_int_equal(epsil_rigsim_step(b, &c0, &c1, &d, &sb, fbk, &err), 0);
        assert_memory_equal(&sa, &sb, sizeof sa);
        assert_memory_equal(fa, fbk, sizeof fa);
    }
    assert_int_equal((int)epsil_rigsim_late_cycles(a), 10);
    assert_int_equal((int)epsil_rigsim_late_cycles(b), 0);
    /* a NULL driver command holds the previous target too */
    epsil_rigsim_step(a, &c0, &c1, NULL, &sa, fa, &err);
    epsil_rigsim_step(b, &c0, &c1, &d, &sb, fbk, &err);
    assert_memory_equal(&sa, &sb, sizeof sa);
    /* so does a corrupt one (NaN), and a NaN current command makes the drive output nothing */
    epsil_DriverCommand bad = d;
    bad.sw_angle_rad = NAN;
    epsil_rigsim_step(a, &c0, &c1, &bad, &sa, fa, &err);
    epsil_rigsim_step(b, &c0, &c1, &d, &sb, fbk, &err);
    assert_memory_equal(&sa, &sb, sizeof sa);
    epsil_ActuatorCommand cn = c0;
    cn.current_cmd_A = NAN;
    for (int k = 0; k < 20; k++)
        assert_int_equal(epsil_rigsim_step(a, &cn, &c1, &d, &sa, fa, &err), 0);
    epsil_rigsim_truth t;
    epsil_rigsim_truth_get(a, &t);
    assert_true(isfinite(t.rack_pos_m) && fabs(t.current_A[0]) < 1e-6);
    epsil_rigsim_free(a);
    epsil_rigsim_free(b);
}

static void test_hall_trip(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    p.rig.stroke_max_m = 0.003; /* a short stroke the static push exceeds (~5 mm of rack) */
    epsil_rigsim *r = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &r, &err), 0);
    epsil_ActuatorCommand c0 = {.side = 0, .current_cmd_A = 3.0}, c1 = {.side = 1, .current_cmd_A = 3.0};
    epsil_ActuatorCommand z0 = {.side = 0}, z1 = {.side = 1};
    epsil_DriverCommand d = {0};
    epsil_RigSensors s;
    epsil_ActuatorFeedback fb[2];
    epsil_rigsim_truth t;
    int tripped_at = -1;
    for (int k = 0; k < 1000 && tripped_at < 0; k++) {
        assert_int_equal(epsil_rigsim_step(r, &c0, &c1, &d, &s, fb, &err), 0);
        if (fb[0].drive_fault)
            tripped_at = k;
    }
    assert_true(tripped_at > 0);
    /* switched off: the current decays although the command stays */
    for (int k = 0; k < 20; k++)
        epsil_rigsim_step(r, &c0, &c1, &d, &s, fb, &err);
    epsil_rigsim_truth_get(r, &t);
    assert_true(fabs(t.current_A[0]) < 1e-3 && fb[0].drive_fault == 1);
    /* zero command, the torsion bar brings the rack back: re-enabled */
    for (int k = 0; k < 1000; k++)
        epsil_rigsim_step(r, &z0, &z1, &d, &s, fb, &err);
    epsil_rigsim_truth_get(r, &t);
    assert_true(fabs(t.rod_pos_m[0]) < p.rig.stroke_max_m);
    assert_true(fb[0].drive_fault == 0 && fb[1].drive_fault == 0);
    epsil_rigsim_free(r);
}

static void test_bad_integrator(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    snprintf(p.sim.integrator, sizeof p.sim.integrator, "euler");
    epsil_rigsim *r = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &r, &err), -EINVAL);
    assert_null(r);
    assert_non_null(strstr(err.msg, "integrator"));
    assert_non_null(strstr(err.msg, "euler"));
}

static void test_sample_before_step(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_rigsim *r = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &r, &err), 0);
    epsil_RigSensors s;
    epsil_ActuatorFeedback fb[2];
    epsil_rigsim_sample(r, &s, fb);
    assert_true(s.seq == 0 && s.t_source_ns == 0);
    assert_true(fabs(fb[0].loadcell_force_N) < 6 * p.sensors.loadcell_noise_N);
    epsil_rigsim_free(r);
}

/* Side 0's command of cycle q: a current that names it (side 1 is always on time). */
static epsil_ActuatorCommand cmd_of(int side, uint64_t q)
{
    epsil_ActuatorCommand c = {.side = (uint8_t)side, .seq = q, .current_cmd_A = 0.1 * (double)(q + 1)};
    return c;
}

/* A script of what rig-sim has at tick k for side 0 (-1: nothing), and what a drive applying
 * its newest set-point must do with it, worked out by hand from the rule in rig-sim.h. */
typedef struct tick {
    int exact;     /* ActuatorCommand[k] there at tick k (1) or not (0) */
    int newest;    /* seq of the newest command received, -1: none */
    int applied;   /* seq applied at this tick, -1: hold */
    int late;
} tick;

static void test_intake_late_commands(void **st)
{
    (void)st;
    static const tick script[] = {
        /* k 0 */ { 0, -1, -1, 0 },  /* nothing yet: the start-up holds, not late */
        /* k 1 */ { 1, 1, 1, 0 },    /* on time */
        /* k 2 */ { 0, 1, -1, 1 },   /* command 2 comes after tick 2: hold (1 was applied) */
        /* k 3 */ { 0, 2, 2, 1 },    /* ... and is applied at the next tick */
        /* k 4 */ { 1, 4, 4, 0 },    /* on time again (3, late too, is skipped: 4 is newer) */
        /* k 5 */ { 0, 4, -1, 1 },   /* 5 and 6 both late ... */
        /* k 6 */ { 0, 4, -1, 1 },
        /* k 7 */ { 0, 6, 6, 1 },    /* ... both there by tick 7: the newer, 6; 5 never */
        /* k 8 */ { 0, 6, -1, 1 },   /* each at most once */
        /* k 9 */ { 0, 6, -1, 1 },
        /* k 10 */ { 0, 8, 8, 1 },   /* two cycles old: still applied */
        /* k 11 */ { 0, 8, -1, 1 },
        /* k 12 */ { 0, 8, -1, 1 },
        /* k 13 */ { 0, 10, -1, 1 }, /* three cycles old: stale, held */
        /* k 14 */ { 0, 15, -1, 1 }, /* a command for a later cycle is not this tick's */
        /* k 15 */ { 1, 15, 15, 0 },
    };
    const int n = (int)(sizeof script / sizeof script[0]);
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_rigsim *a = NULL, *b = NULL;
    epsil_error err = {0};
    assert_int_equal(epsil_rigsim_new(&p, &a, &err), 0);
    assert_int_equal(epsil_rigsim_new(&p, &b, &err), 0);
    epsil_rigsim_intake in;
    epsil_rigsim_intake_init(&in, 0);
    assert_int_equal((int)in.max_behind, EPSIL_RIGSIM_LATE_MAX_CYCLES);
    epsil_DriverCommand d = {.sw_angle_rad = 0.05, .vehicle_speed_mps = 10.0};
    epsil_ActuatorCommand held = cmd_of(0, 0);
    held.current_cmd_A = 0.0;    /* the drive's set-point before any command */
    for (int k = 0; k < n; k++) {
        const tick *t = &script[k];
        epsil_ActuatorCommand x0 = cmd_of(0, (uint64_t)k), l0 = cmd_of(0, (uint64_t)(t->newest < 0 ? 0 : t->newest));
        epsil_ActuatorCommand x1 = cmd_of(1, (uint64_t)k);
        epsil_rigsim_arrivals arr = {
            .cmd_k = { t->exact ? &x0 : NULL, &x1 },
            .cmd_newest = { t->newest >= 0 ? &l0 : NULL, &x1 },
            .drv_next = NULL, .drv_newest = &d,
        };
        epsil_rigsim_choice c;
        epsil_rigsim_intake_pick(&in, (uint64_t)k, &arr, &c);
        if (t->applied < 0) {
            assert_null(c.cmd[0]);
        } else {
            assert_non_null(c.cmd[0]);
            assert_int_equal((int)c.cmd[0]->seq, t->applied);
            held = cmd_of(0, (uint64_t)t->applied);
        }
        assert_ptr_equal(c.cmd[1], &x1);
        assert_int_equal(c.late, t->late);
        assert_ptr_equal(c.drv, &d);
        /* the plant given the choice (NULL: hold) = the plant given the command by hand */
        epsil_RigSensors sa, sb;
        epsil_ActuatorFeedback fa[2], fbk[2];
        assert_int_equal(epsil_rigsim_step(a, c.cmd[0], c.cmd[1], c.drv, &sa, fa, &err), 0);
        assert_int_equal(epsil_rigsim_step(b, &held, &x1, &d, &sb, fbk, &err), 0);
        assert_memory_equal(&sa, &sb, sizeof sa);
        assert_memory_equal(fa, fbk, sizeof fa);
    }
    epsil_rigsim_free(a);
    epsil_rigsim_free(b);
}

static void test_intake_lockstep(void **st)
{
    (void)st;
    epsil_rigsim_intake in;
    epsil_rigsim_intake_init(&in, 1);
    epsil_ActuatorCommand c0 = cmd_of(0, 0), c1 = cmd_of(1, 0), late = cmd_of(0, 0);
    epsil_DriverCommand next = {.seq = 1, .sw_angle_rad = 0.2}, newest = {.seq = 0, .sw_angle_rad = 0.1};
    epsil_rigsim_arrivals arr = { .cmd_k = { &c0, &c1 }, .cmd_newest = { &c0, &c1 }, .drv_next = &next,
                                  .drv_newest = &newest };
    epsil_rigsim_choice c;
    epsil_rigsim_intake_pick(&in, 0, &arr, &c);
    assert_ptr_equal(c.cmd[0], &c0);
    assert_ptr_equal(c.cmd[1], &c1);
    assert_int_equal(c.late, 0);
    assert_ptr_equal(c.drv, &next);      /* DriverCommand[k+1] when it is there */
    /* tick 1 without command 1: the unapplied-but-older rule is off, only the cycle's own */
    c1 = cmd_of(1, 1);
    arr.cmd_k[0] = NULL;
    arr.cmd_newest[0] = &late;
    arr.drv_next = NULL;
    epsil_rigsim_intake_pick(&in, 1, &arr, &c);
    assert_null(c.cmd[0]);
    assert_int_equal(c.late, 1);
    assert_ptr_equal(c.drv, &newest);    /* else the newest */
    /* on the clock the newest driver command, whatever is there for k+1 */
    epsil_rigsim_intake_init(&in, 0);
    arr.drv_next = &next;
    epsil_rigsim_intake_pick(&in, 1, &arr, &c);
    assert_ptr_equal(c.drv, &newest);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_loadcell_noise),
        cmocka_unit_test(test_current_limit),
        cmocka_unit_test(test_late_command_holds),
        cmocka_unit_test(test_intake_late_commands),
        cmocka_unit_test(test_intake_lockstep),
        cmocka_unit_test(test_hall_trip),
        cmocka_unit_test(test_bad_integrator),
        cmocka_unit_test(test_sample_before_step),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
