/* actuator-controller closed loop against the real plant (rig-sim with the [truth] mismatch on:
 * the controller only knows the nominal parameters). Both sides; the steering robot drives a
 * weave of the wheel; the tie-rod targets are a sine plus a rack-position spring. RackState is
 * built from the rig-sim rack laser with a state-variable differentiator (control/filters.h),
 * and in a second variant taken from rack-fusion.
 * Checks: eq. 19 relative error (target - load cell) / max|target| with sigma < 1 % and
 * |skewness| <= 0.2 per actuator (weave, a faster profile, and a low-speed large-angle
 * "chicane" where the EPS boost is high; there a 5 ms assist lag must ring), the FSM
 * reaching 10 in exactly 4 fsm_step_cycles cycles, the safe ramp after stale targets (current
 * ~0 within ramp_time_s + 5 ms of the fault, state leaves 10 and does not re-arm by itself),
 * NaN / out-of-range / repeated-seq targets rejected, the current never beyond i_limit_A; and the
 * rocker correction against the virtual-work ratio of the rig kinematics. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "actuator-controller/actuator-controller.h"
#include "control/fsm.h"
#include "control/filters.h"
#include "control/rocker_correction.h"
#include "rack-fusion/rack-fusion.h"
#include "rig-sim/rig-sim.h"

#define DEG (M_PI / 180.0)

typedef struct profile {
    double sw_amp_rad, sw_freq_hz;     /* steering robot weave */
    double F_amp_N, F_freq_hz;         /* target sine per tie rod */
    double k_spring_N_per_m;           /* + k x_rack per tie rod (resists +x) */
    double duration_s, settle_s;       /* statistics after settle_s */
    double speed_mps;
} profile;

typedef struct loop_stats {
    double mean[2], sigma[2], skew[2], max_target[2];
    double i_abs_max[2];
    long cycles_to_active[2];
    long n;
} loop_stats;

typedef struct loop {
    epsil_params p;
    epsil_rigsim *rs;
    epsil_actctl *ac[2];
    epsil_svf rack_f;
    epsil_fusion *fusion;              /* non-NULL: RackState from helper-lead's rack-fusion */
    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_ActuatorCommand cmd[2];
    epsil_TieRodCommand trc;
    epsil_RackState rack;
    uint64_t k;
} loop;

static void loop_init_src(loop *L, const epsil_params *p, int use_fusion);

static void loop_init(loop *L, const epsil_params *p)
{
    loop_init_src(L, p, 0);
}

static void loop_init_src(loop *L, const epsil_params *p, int use_fusion)
{
    epsil_error err = {0};
    memset(L, 0, sizeof *L);
    L->p = *p;
    assert_int_equal(epsil_rigsim_new(&L->p, &L->rs, &err), 0);
    for (int s = 0; s < 2; s++) {
        int rc = epsil_actctl_new(&L->p, s, &L->ac[s], &err);
        if (rc < 0)
            print_error("%s\n", err.msg);
        assert_int_equal(rc, 0);
    }
    assert_int_equal(epsil_svd3_init(&L->rack_f, 15.0, L->p.sim.dt_s), 0);
    if (use_fusion) {
        int rc = epsil_fusion_new(&L->p, &L->fusion, &err);
        if (rc < 0)
            print_error("rack-fusion: %s\n", err.msg);
        assert_int_equal(rc, 0);
    }
    epsil_rigsim_sample(L->rs, &L->sens, L->fb);
}

static void loop_free(loop *L)
{
    epsil_actctl_free(L->ac[0]);
    epsil_actctl_free(L->ac[1]);
    epsil_rigsim_free(L->rs);
    if (L->fusion)
        epsil_fusion_free(L->fusion);
}

static double target_of(const profile *pr, double t, double x)
{
    return pr->F_amp_N * sin(2 * M_PI * pr->F_freq_hz * t) + pr->k_spring_N_per_m * x;
}

/* Rack state of cycle k: from the laser through the state-variable differentiator, or from
 * rack-fusion. */
static void make_rack(loop *L)
{
    epsil_svf_step(&L->rack_f, L->sens.rack_pos_laser_m);
    if (L->fusion) {
        assert_int_equal(epsil_fusion_step(L->fusion, &L->sens, &L->fb[0], &L->fb[1], &L->rack), 0);
        return;
    }
    memset(&L->rack, 0, sizeof L->rack);
    L->rack.seq = L->sens.seq;
    L->rack.t_source_ns = L->sens.t_source_ns;
    L->rack.rack_pos_m = L->rack_f.x[0];
    L->rack.rack_vel_mps = L->rack_f.x[1];
    L->rack.rack_acc_mps2 = L->rack_f.x[2];
    L->rack.sw_angle_rad = L->sens.sw_angle_rad;
    L->rack.sw_torque_Nm = L->sens.sw_torque_Nm;
}

/* One cycle: controllers on the inputs of cycle k (target may be withheld or spoiled by the
 * caller through *trc_override), plant to k+1. */
static void loop_cycle(loop *L, const profile *pr, const epsil_TieRodCommand *trc_override, int use_override,
                       int arm)
{
    double t = (double)L->k * L->p.sim.dt_s;
    make_rack(L);
    /* the targets' spring sees the filtered laser in both variants, so they compare the
     * controller, not two rack estimates */
    double F = target_of(pr, t, L->rack_f.x[0]);
    memset(&L->trc, 0, sizeof L->trc);
    L->trc.seq = L->k;
    L->trc.t_source_ns = L->sens.t_source_ns;
    L->trc.force_left_N = F;
    L->trc.force_right_N = F;
    const epsil_TieRodCommand *tp = use_override ? trc_override : &L->trc;
    for (int s = 0; s < 2; s++) {
        epsil_actctl_inputs in = {.target = tp, .rack = &L->rack, .fb = &L->fb[s], .arm = arm};
        assert_int_equal(epsil_actctl_step(L->ac[s], &in, &L->cmd[s]), 0);
        assert_true(fabs(L->cmd[s].current_cmd_A) <= L->p.controller.i_limit_A);
    }
    double tn = (double)(L->k + 1) * L->p.sim.dt_s, w = 2 * M_PI * pr->sw_freq_hz;
    epsil_DriverCommand drv = {
        .seq = L->k + 1,
        .sw_angle_rad = pr->sw_amp_rad * sin(w * tn),
        .sw_rate_rad_per_s = pr->sw_amp_rad * w * cos(w * tn),
        .sw_acc_rad_per_s2 = -pr->sw_amp_rad * w * w * sin(w * tn),
        .vehicle_speed_mps = pr->speed_mps,
    };
    epsil_error err = {0};
    int rc = epsil_rigsim_step(L->rs, &L->cmd[0], &L->cmd[1], &drv, &L->sens, L->fb, &err);
    if (rc < 0)
        print_error("rig-sim: %s\n", err.msg);
    assert_int_equal(rc, 0);
    L->k++;
}

/* Run a profile from rest with arm = 1; eq. 19 statistics after settle_s. */
static void run_profile_src(const epsil_params *p, const profile *pr, loop_stats *st, int use_fusion)
{
    loop L;
    loop_init_src(&L, p, use_fusion);
    memset(st, 0, sizeof *st);
    long n = (long)llround(pr->duration_s / p->sim.dt_s);
    long n0 = (long)llround(pr->settle_s / p->sim.dt_s);
    double *e[2], *tg[2];
    for (int s = 0; s < 2; s++) {
        e[s] = calloc((size_t)n, sizeof(double));
        tg[s] = calloc((size_t)n, sizeof(double));
        st->cycles_to_active[s] = -1;
    }
    long m = 0;
    for (long k = 0; k < n; k++) {
        /* the load cell of cycle k against the target of cycle k (what a recorder stores) */
        double lc[2] = {L.fb[0].loadcell_force_N, L.fb[1].loadcell_force_N};
        loop_cycle(&L, pr, NULL, 0, 1);
        for (int s = 0; s < 2; s++) {
            if (st->cycles_to_active[s] < 0 && L.cmd[s].fsm_state == 10)
                st->cycles_to_active[s] = k + 1;
            if (fabs(L.cmd[s].current_cmd_A) > st->i_abs_max[s])
                st->i_abs_max[s] = fabs(L.cmd[s].current_cmd_A);
            if (k >= n0) {
                tg[s][m] = s == 0 ? L.trc.force_left_N : L.trc.force_right_N;
                e[s][m] = tg[s][m] - lc[s];
            }
        }
        if (k >= n0)
            m++;
    }
    st->n = m;
    for (int s = 0; s < 2; s++) {
        double mx = 0, mean = 0, m2 = 0, m3 = 0;
        for (long i = 0; i < m; i++)
            if (fabs(tg[s][i]) > mx)
                mx = fabs(tg[s][i]);
        for (long i = 0; i < m; i++)
            mean += e[s][i] / mx;
        mean /= m;
        for (long i = 0; i < m; i++) {
            double d = e[s][i] / mx - mean;
            m2 += d * d;
            m3 += d * d * d;
        }
        m2 /= m;
        m3 /= m;
        st->max_target[s] = mx;
        st->mean[s] = mean;
        st->sigma[s] = sqrt(m2);
        st->skew[s] = m3 / pow(m2, 1.5);
        free(e[s]);
        free(tg[s]);
    }
    loop_free(&L);
}

static void run_profile(const epsil_params *p, const profile *pr, loop_stats *st)
{
    run_profile_src(p, pr, st, 0);
}

static profile weave = {
    .sw_amp_rad = 30 * DEG, .sw_freq_hz = 0.2, .F_amp_N = 1500.0, .F_freq_hz = 0.2,
    .k_spring_N_per_m = 1e5, .duration_s = 12.0, .settle_s = 2.0, .speed_mps = 10.0,
};
static profile fast = {
    .sw_amp_rad = 20 * DEG, .sw_freq_hz = 1.0, .F_amp_N = 1000.0, .F_freq_hz = 2.0,
    .k_spring_N_per_m = 1e5, .duration_s = 6.0, .settle_s = 1.0, .speed_mps = 20.0,
};

/* The bench of the tests: the project defaults, [truth] mismatch on. (An earlier default EPS,
 * theta_sat_rad 0.07 behind a 20 ms lag, then 0.15 behind 5 ms, rang at 18-50 Hz by itself once
 * the tie-rod forces were prescribed, and these tests had to use theta_sat_rad = 0.3; with the
 * ~1 ms assist lag of a real EPS ([assist] tau_a_s) the defaults are stable.) */
static void bench_params(epsil_params *p)
{
    epsil_params_defaults(p);
}

static void check_truth_mismatch(const epsil_params *p)
{
    /* the plant must not be the controller's nominal model */
    assert_true(fabs(p->truth.act_mass_scale - 1.0) > 0.01);
    assert_true(fabs(p->truth.act_friction_scale - 1.0) > 0.01);
    assert_true(fabs(p->truth.k_act_scale - 1.0) > 0.01);
}

static void report_and_check(const char *name, const epsil_params *p, const loop_stats *st)
{
    for (int s = 0; s < 2; s++) {
        print_message("%s side %d: eq.19 mean %.4f %% sigma %.4f %% skew %.3f (max|target| %.0f N, "
                      "|i|max %.2f A, active after %ld cycles)\n", name, s, 100 * st->mean[s],
                      100 * st->sigma[s], st->skew[s], st->max_target[s], st->i_abs_max[s],
                      st->cycles_to_active[s]);
        assert_true(st->sigma[s] < 0.01);
        assert_true(fabs(st->skew[s]) <= 0.2);
        assert_true(fabs(st->mean[s]) < 0.005);
        assert_int_equal(st->cycles_to_active[s], 4L * p->controller.fsm_step_cycles);
        assert_true(st->i_abs_max[s] <= p->controller.i_limit_A);
    }
}

static void closed_loop_weave(void **state)
{
    (void)state;
    epsil_params p;
    bench_params(&p);
    check_truth_mismatch(&p);
    loop_stats st;
    run_profile(&p, &weave, &st);
    report_and_check("weave 0.2 Hz", &p, &st);
}

static void closed_loop_fast(void **state)
{
    (void)state;
    epsil_params p;
    bench_params(&p);
    check_truth_mismatch(&p);
    loop_stats st;
    run_profile(&p, &fast, &st);
    report_and_check("fast 2 Hz", &p, &st);
}

/* Low speed, large steering angle: the Monza chicane regime (9 m/s, 120 deg of wheel at up to
 * 6.6 rad/s, ~1000 N per tie rod from the aligning stiffness), where the boost speed factor s(v)
 * is high: the EPS boost B = s(v) a'(th_tb) / k1 is ~7 on centre and more towards theta_sat.
 * A static boost curve behind the motor lag alone is stable only for
 * B < (I2 + c tau_a)(c + k1 tau_a) / (tau_a I2 k1) - 1 (Routh-Hurwitz of
 * I2 th2'' + c th2' + k1 (1 + B / (1 + tau_a s)) th2 = 0): ~1 with the defaults' I2 and c2
 * (plus the rack's viscous friction). So the default EPS, with its torque-derivative
 * compensation and active damping (test_eps: stable at any boost the map gives), tracks, and the
 * same bench with both switched off rings (the instability a bare assist map has). */
static const profile chicane = {
    .sw_amp_rad = 120 * DEG, .sw_freq_hz = 0.5, .F_amp_N = 200.0, .F_freq_hz = 0.5,
    .k_spring_N_per_m = 6e4, .duration_s = 8.0, .settle_s = 2.0, .speed_mps = 9.0,
};

static void closed_loop_low_speed_chicane(void **state)
{
    (void)state;
    epsil_params p;
    bench_params(&p);
    check_truth_mismatch(&p);
    loop_stats st;
    run_profile(&p, &chicane, &st);
    report_and_check("chicane 9 m/s", &p, &st);
    p.assist.td_s = 0.0;
    p.assist.damping_Nms_per_rad = 0.0;
    run_profile(&p, &chicane, &st);
    print_message("chicane 9 m/s, no torque-derivative compensation nor active damping: sigma "
                  "%.2f %% / %.2f %%\n", 100 * st.sigma[0], 100 * st.sigma[1]);
    assert_true(st.sigma[0] > 0.02 && st.sigma[1] > 0.02);
}

/* The same with the RackState of rack-fusion (Kalman filter of laser + encoders). */
static void closed_loop_with_rack_fusion(void **state)
{
    (void)state;
    epsil_params p;
    bench_params(&p);
    loop_stats st;
    run_profile_src(&p, &weave, &st, 1);
    report_and_check("weave 0.2 Hz, rack-fusion", &p, &st);
    run_profile_src(&p, &fast, &st, 1);
    report_and_check("fast 2 Hz, rack-fusion", &p, &st);
}

/* Walk to 10 under the weave, then withhold the target. */
static void stale_target_ramps_to_zero(void **state)
{
    (void)state;
    epsil_params p;
    bench_params(&p);
    loop L;
    loop_init(&L, &p);
    const double dt = p.sim.dt_s;
    while (L.k < 1500) /* t = 1.5 s: target ~ +1400 N, current well away from 0 */
        loop_cycle(&L, &weave, NULL, 0, 1);
    assert_int_equal(epsil_actctl_state(L.ac[0]), 10);
    double i0 = L.cmd[0].current_cmd_A;
    assert_true(fabs(i0) > 0.3);
    const int lim = p.controller.stale_limit_cycles;
    long k_fault = -1, k_zero = -1;
    for (int j = 1; j <= 400; j++) {
        loop_cycle(&L, &weave, NULL, 1, 1); /* target NULL: stale */
        assert_int_equal(L.cmd[0].misses, (unsigned long)j);
        if (j <= lim) {
            /* holding the last target: still active */
            assert_int_equal(L.cmd[0].fsm_state, 10);
        } else if (k_fault < 0) {
            assert_int_equal(L.cmd[0].fsm_state, 0);
            assert_int_equal(L.cmd[1].fsm_state, 0);
            k_fault = j;
        }
        if (k_fault > 0 && k_zero < 0 && fabs(L.cmd[0].current_cmd_A) < 1e-9 &&
            fabs(L.cmd[1].current_cmd_A) < 1e-9)
            k_zero = j;
        if (k_fault > 0) /* monotonic ramp, never a kick */
            assert_true(fabs(L.cmd[0].current_cmd_A) <= fabs(i0) + 0.5);
    }
    assert_true(k_fault == lim + 1);
    assert_true(k_zero > 0);
    double t_ramp = (k_zero - k_fault + 1) * dt;
    print_message("stale: fault after %d missed cycles, current 0 after %.1f ms (ramp_time %.1f ms)\n",
                  lim + 1, 1e3 * t_ramp, 1e3 * p.controller.ramp_time_s);
    assert_true(t_ramp <= p.controller.ramp_time_s + 0.005);
    /* targets back, arm still 1: never re-arms by itself */
    for (int j = 0; j < 1000; j++) {
        loop_cycle(&L, &weave, NULL, 0, 1);
        assert_int_equal(L.cmd[0].fsm_state, 0);
        assert_true(fabs(L.cmd[0].current_cmd_A) < 1e-12);
    }
    /* release and arm again: walks 0..10 again */
    loop_cycle(&L, &weave, NULL, 0, 0);
    long walk = 0;
    while (L.cmd[0].fsm_state != 10 && walk < 10000) {
        loop_cycle(&L, &weave, NULL, 0, 1);
        walk++;
    }
    assert_int_equal(walk, 4L * p.controller.fsm_step_cycles);
    loop_free(&L);
}

static void bad_targets_rejected(void **state)
{
    (void)state;
    epsil_params p;
    bench_params(&p);
    loop L;
    loop_init(&L, &p);
    while (L.k < 1500)
        loop_cycle(&L, &weave, NULL, 0, 1);
    assert_int_equal(epsil_actctl_state(L.ac[0]), 10);
    const int lim = p.controller.stale_limit_cycles;
    epsil_TieRodCommand bad;
    /* NaN, out of range, and a repeated seq: each held as stale, counted, FSM stays 10 */
    for (int kind = 0; kind < 3; kind++) {
        double i_before = L.cmd[0].current_cmd_A;
        uint64_t seq_accepted = L.trc.seq; /* the last good sample's seq */
        for (int j = 1; j <= lim; j++) {
            bad = L.trc;
            bad.seq = L.k;
            if (kind == 0)
                bad.force_left_N = bad.force_right_N = NAN;
            else if (kind == 1)
                bad.force_left_N = bad.force_right_N = 2.0 * p.controller.force_limit_N;
            else
                bad.seq = seq_accepted - (uint64_t)(j % 2); /* repeated or older: not new */
            loop_cycle(&L, &weave, &bad, 1, 1);
            assert_int_equal(L.cmd[0].misses, (unsigned long)j);
            assert_int_equal(L.cmd[0].fsm_state, 10);
            assert_true(isfinite(L.cmd[0].current_cmd_A));
            /* the held target keeps the command where it was (a few hundredths of an ampere) */
            assert_true(fabs(L.cmd[0].current_cmd_A - i_before) < 0.2);
            assert_true(fabs(L.cmd[0].force_target_N) <= p.controller.force_limit_N);
        }
        loop_cycle(&L, &weave, NULL, 0, 1); /* a good sample clears the count */
        assert_int_equal(L.cmd[0].misses, 0);
    }
    /* NaN for longer than the limit: safe ramp */
    for (int j = 1; j <= lim + 1; j++) {
        bad = L.trc;
        bad.seq = L.k;
        bad.force_left_N = bad.force_right_N = NAN;
        loop_cycle(&L, &weave, &bad, 1, 1);
    }
    assert_int_equal(L.cmd[0].fsm_state, 0);
    loop_free(&L);
}

static void current_limit_holds(void **state)
{
    (void)state;
    epsil_params p;
    bench_params(&p);
    p.controller.i_limit_A = 1.0; /* the weave needs ~1.9 A: saturates at the peaks */
    loop_stats st;
    profile pr = weave;
    pr.duration_s = 6.0;
    run_profile(&p, &pr, &st); /* asserts |i| <= i_limit_A every cycle */
    for (int s = 0; s < 2; s++)
        assert_true(fabs(st.i_abs_max[s] - 1.0) < 1e-12);
}

static void rocker_correction_virtual_work(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_rocker r;
    epsil_error err = {0};
    assert_int_equal(epsil_rocker_init(&r, &p.rig, &err), 0);
    /* at rest the rod is tangent to the arm and the output arm across the rack: eta = R / r_out */
    assert_true(fabs(epsil_rocker_factor(&r, 0.0) - p.rig.rocker_arm_m / p.rig.tierod_arm_m) < 1e-12);
    /* elsewhere eta = ds/dp (virtual work): central differences of the kinematic chain */
    for (double s = -0.08; s <= 0.08; s += 0.02) {
        double pp = epsil_rig_rod_to_tierod(&r.g, s), h = 1e-6;
        double ds = epsil_rig_tierod_to_rod(&r.g, pp + h) - epsil_rig_tierod_to_rod(&r.g, pp - h);
        double eta = ds / (2 * h);
        assert_true(fabs(epsil_rocker_factor(&r, s) / eta - 1.0) < 1e-6);
        assert_true(fabs(epsil_rocker_correct(&r, 1000.0, s) - 1000.0 / eta) < 1e-3);
    }
    /* invalid geometry is an error naming the keys */
    epsil_params q = p;
    q.rig.pivot_x_m = 0.0;
    q.rig.pivot_y_m = 0.05;
    assert_true(epsil_rocker_init(&r, &q.rig, &err) < 0);
    assert_non_null(strstr(err.msg, "rocker_arm_m"));
    epsil_actctl *c = NULL;
    assert_true(epsil_actctl_new(&p, 2, &c, &err) < 0);
    assert_null(c);
}

/* Without the plant: synthetic fresh inputs walk the FSM; each input going stale for more than
 * stale_limit_cycles, a drive fault, a stroke beyond stroke_limit_m and a disarm each take it
 * back to 0 with the current ramping to zero. */
static int synth_step(epsil_actctl *c, uint64_t k, int drop, double rod_pos, int drive_fault, int arm,
                      epsil_ActuatorCommand *cmd)
{
    epsil_TieRodCommand t = {.seq = k, .force_left_N = 1000.0, .force_right_N = 1000.0};
    epsil_RackState r = {.seq = k};
    epsil_ActuatorFeedback f = {.side = 0, .seq = k, .rod_pos_m = rod_pos, .loadcell_force_N = 900.0,
                                .drive_fault = (uint8_t)drive_fault};
    epsil_actctl_inputs in = {.target = drop == 1 ? NULL : &t, .rack = drop == 2 ? NULL : &r,
                              .fb = drop == 3 ? NULL : &f, .arm = arm};
    assert_int_equal(epsil_actctl_step(c, &in, cmd), 0);
    return cmd->fsm_state;
}

static void synthetic_faults(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_error err = {0};
    const int n = p.controller.fsm_step_cycles, lim = p.controller.stale_limit_cycles;
    const int ramp = (int)ceil(p.controller.ramp_time_s / p.sim.dt_s - 1e-9);
    for (int kind = 0; kind < 6; kind++) {
        epsil_actctl *c = NULL;
        assert_int_equal(epsil_actctl_new(&p, 0, &c, &err), 0);
        epsil_ActuatorCommand cmd;
        uint64_t k = 1;
        for (int j = 0; j < 4 * n; j++)
            synth_step(c, k++, 0, 0.0, 0, 1, &cmd);
        assert_int_equal(cmd.fsm_state, 10);
        for (int j = 0; j < 200; j++) /* the integrator pushes the current up: 100 N error */
            synth_step(c, k++, 0, 0.0, 0, 1, &cmd);
        double i0 = cmd.current_cmd_A;
        if (!(i0 > 0.5 && i0 <= p.controller.i_limit_A))
            print_error("kind %d i0 %g state %d\n", kind, i0, cmd.fsm_state);
        assert_true(i0 > 0.5 && i0 <= p.controller.i_limit_A);
        int cycles_to_0 = 0;
        if (kind <= 2) { /* 0 target, 1 rack, 2 feedback stale */
            for (int j = 1; j <= lim; j++)
                assert_int_equal(synth_step(c, k++, kind + 1, 0.0, 0, 1, &cmd), 10);
            assert_int_equal(synth_step(c, k++, kind + 1, 0.0, 0, 1, &cmd), 0);
        } else if (kind == 3) {
            assert_int_equal(synth_step(c, k++, 0, 0.0, 1, 1, &cmd), 0);
        } else if (kind == 4) {
            assert_int_equal(synth_step(c, k++, 0, 0.0, 0, 1, &cmd), 10);
            assert_int_equal(synth_step(c, k++, 0, p.controller.stroke_limit_m * 1.01, 0, 1, &cmd), 0);
        } else {
            assert_int_equal(synth_step(c, k++, 0, 0.0, 0, 0, &cmd), 0);
        }
        /* the trip names the failed check and the numbers behind it */
        const epsil_actctl_trip *tr = epsil_actctl_last_trip(c);
        assert_non_null(tr);
        assert_int_equal(tr->count, 1);
        assert_int_equal(tr->from_state, 10);
        static const unsigned want[6] = { EPSIL_FSM_FAULT_STALE, EPSIL_FSM_FAULT_STALE, EPSIL_FSM_FAULT_STALE,
                                          EPSIL_FSM_FAULT_SENSOR, EPSIL_FSM_FAULT_STROKE, EPSIL_FSM_FAULT_DISARM };
        assert_true(tr->fault & want[kind]);
        char why[320];
        epsil_actctl_trip_format(tr, why, sizeof why);
        static const char *const words[6] = { "TieRodCommand", "RackState", "ActuatorFeedback", "drive fault",
                                              "stroke", "disarmed" };
        if (!strstr(why, words[kind]))
            print_error("kind %d: '%s' lacks '%s'\n", kind, why, words[kind]);
        assert_non_null(strstr(why, words[kind]));
        if (kind <= 2) {
            assert_int_equal(tr->miss[kind], (unsigned)lim + 1);
            assert_int_equal(tr->why[kind], EPSIL_ACTCTL_MISS_ABSENT);
            assert_non_null(strstr(why, "not arrived"));
        }
        /* linear ramp from i0: zero after exactly ramp cycles (the first is the fault cycle) */
        cycles_to_0 = 1;
        double prev = cmd.current_cmd_A;
        assert_true(prev < i0 && prev > 0.0);
        while (cmd.current_cmd_A != 0.0 && cycles_to_0 < 10 * ramp) {
            synth_step(c, k++, 0, 0.0, 0, kind == 5 ? 0 : 1, &cmd);
            assert_true(cmd.current_cmd_A <= prev);
            prev = cmd.current_cmd_A;
            cycles_to_0++;
        }
        assert_int_equal(cycles_to_0, ramp);
        assert_int_equal(cmd.fsm_state, 0);
        epsil_actctl_free(c);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(rocker_correction_virtual_work),
        cmocka_unit_test(closed_loop_weave),
        cmocka_unit_test(closed_loop_fast),
        cmocka_unit_test(closed_loop_low_speed_chicane),
        cmocka_unit_test(closed_loop_with_rack_fusion),
        cmocka_unit_test(stale_target_ramps_to_zero),
        cmocka_unit_test(bad_targets_rejected),
        cmocka_unit_test(current_limit_holds),
        cmocka_unit_test(synthetic_faults),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
