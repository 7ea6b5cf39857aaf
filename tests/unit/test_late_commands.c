/* What rig-sim does with an ActuatorCommand that comes after its tick: its intake's rule
 * (rig-sim.h, epsil_rigsim_intake_pick), the one services/rig-sim/main.c runs, is given what
 * rig-sim has at each tick. The whole chain in lockstep through the services' step functions,
 * weave 60 km/h: after the controllers are armed, every command of cycle k reaches rig-sim only
 * after tick k (one cycle late, as when the chain runs a little over the period for a while):
 * at tick k command k is not there, the newest there is k-1.
 *  - The rule on the clock (a command that came after its tick is applied at the next one, what
 *    a drive does with its latest set-point) adds one period to the force loop's delay: the loop
 *    keeps tracking, its error within a few times the on-time run's.
 *  - Holding the last command applied on time (the rule under --lockstep, and rig-sim's before
 *    2026-12-13: only command k at tick k): with every command late the loop is open (the force
 *    stays while the target weaves); with 90 % late (seeded) the sporadic updates drive it
 *    unstable, the run-away with ±10 A and a saturated load cell seen in a three-host delay
 *    test. Either way it is lost.
 * The same holds for one to two cycles (EPSIL_RIGSIM_LATE_MAX_CYCLES); this tests the one-cycle
 * case. Expectations are relative to the on-time run of the same chain and seed. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "actuator-controller/actuator-controller.h"
#include "core/rng.h"
#include "rack-fusion/rack-fusion.h"
#include "rig-sim/rig-sim.h"
#include "sim/lockstep.h"
#include "shaper/shaper.h"
#include "vehicle-gateway/vehicle-gateway.h"

enum { ON_TIME, NEWEST_LATE, HOLD };

typedef struct outcome {
    double rms_err_N;      /* load cell - target, both sides, after the arm */
    double max_abs_force_N;
    int fsm[2];
} outcome;

/* p_late: the fraction of cycles whose command comes late (seeded), 1 = every one */
static void run(int policy, double p_late, double duration_s, outcome *o)
{
    epsil_rng rng;
    epsil_rng_seed(&rng, 20261213);
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_error err = { 0 };
    epsil_chain ch;
    assert_int_equal(epsil_chain_new(&p, "weave60", duration_s + 1.0, &ch, &err), 0);
    epsil_rigsim *rig = ch.rig;
    epsil_fusion *fu = ch.fusion;
    epsil_gateway *gw = ch.gw;
    epsil_shaper *sh = ch.shaper;
    epsil_actctl *const *ctl = ch.ctl;

    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_RackState rack;
    epsil_TieRodTarget tgt;
    epsil_TieRodCommand trc;
    epsil_VehicleState veh;
    epsil_DriverCommand drv, drv_next;
    epsil_ActuatorCommand cmd[2], prev[2];
    epsil_rigsim_sample(rig, &sens, fb);
    epsil_gateway_first_command(gw, &drv);
    memset(o, 0, sizeof *o);
    double se = 0.0;
    long n = 0;
    int armed = 0, have_prev = 0;
    epsil_rigsim_intake intake; /* HOLD: the lockstep rule, only command k at tick k */
    epsil_rigsim_intake_init(&intake, policy == HOLD);
    const long run_cycles = (long)llround(duration_s / p.sim.dt_s);
    long ran = 0;
    for (long k = 0; ran < run_cycles; k++) {
        assert_true(k < run_cycles + 5000); /* the pre-roll arms within 5 s */
        if (armed)
            ran++;
        memset(&rack, 0, sizeof rack);
        assert_int_equal(epsil_fusion_step(fu, &sens, &fb[0], &fb[1], &rack), 0);
        if (!armed) { /* pre-roll: zero forces until both controllers are at 10, commands on time */
            memset(&trc, 0, sizeof trc);
        } else {
            assert_int_equal(epsil_gateway_step(gw, &rack, &tgt, &veh, &drv_next), 0);
            assert_int_equal(epsil_shaper_step(sh, &tgt, &rack, &trc), 0);
            drv = drv_next;
        }
        trc.seq = rack.seq;
        trc.t_source_ns = rack.t_source_ns;
        for (int s = 0; s < 2; s++) {
            epsil_actctl_inputs in = { .target = &trc, .rack = &rack, .fb = &fb[s], .arm = 1 };
            assert_int_equal(epsil_actctl_step(ctl[s], &in, &cmd[s]), 0);
        }
        if (armed) {
            for (int s = 0; s < 2; s++) {
                double f = fb[s].loadcell_force_N, t = s ? trc.force_right_N : trc.force_left_N;
                se += (f - t) * (f - t);
                n++;
                if (fabs(f) > o->max_abs_force_N)
                    o->max_abs_force_N = fabs(f);
            }
        }
        /* what rig-sim has at tick k: command k, or (late) only the ones before it */
        int late = armed && policy != ON_TIME && epsil_rng_unit(&rng) < p_late;
        epsil_rigsim_arrivals arr = { .drv_newest = &drv };
        for (int s = 0; s < 2; s++) {
            arr.cmd_k[s] = late ? NULL : &cmd[s];
            arr.cmd_newest[s] = !late ? &cmd[s] : have_prev ? &prev[s] : NULL;
        }
        epsil_rigsim_choice use;
        epsil_rigsim_intake_pick(&intake, (uint64_t)k, &arr, &use);
        assert_int_equal(use.late, late);
        assert_int_equal(epsil_rigsim_step(rig, use.cmd[0], use.cmd[1], use.drv, &sens, fb, &err), 0);
        prev[0] = cmd[0];
        prev[1] = cmd[1];
        have_prev = 1;
        if (!armed && epsil_actctl_state(ctl[0]) == 10 && epsil_actctl_state(ctl[1]) == 10)
            armed = 1;
    }
    o->rms_err_N = n ? sqrt(se / (double)n) : 0.0;
    o->fsm[0] = epsil_actctl_state(ctl[0]);
    o->fsm[1] = epsil_actctl_state(ctl[1]);
    epsil_chain_free(&ch);
}

static void newest_late_command_keeps_tracking_hold_does_not(void **state)
{
    (void)state;
    outcome on, late, hold, late90, hold90;
    run(ON_TIME, 0.0, 6.0, &on);
    run(NEWEST_LATE, 1.0, 6.0, &late);
    run(HOLD, 1.0, 6.0, &hold);
    run(NEWEST_LATE, 0.9, 6.0, &late90);
    run(HOLD, 0.9, 6.0, &hold90);
    print_message("rms error: on time %.1f N; every command late: newest %.1f N, hold %.1f N; 90 %% late: "
                  "newest %.1f N, hold %.1f N (max |F| %.0f N, states %d/%d)\n",
                  on.rms_err_N, late.rms_err_N, hold.rms_err_N, late90.rms_err_N, hold90.rms_err_N,
                  hold90.max_abs_force_N, hold90.fsm[0], hold90.fsm[1]);
    assert_int_equal(on.fsm[0], 10);
    for (int s = 0; s < 2; s++) {
        assert_int_equal(late.fsm[s], 10);
        assert_int_equal(late90.fsm[s], 10);
    }
    /* one more period in the loop: still tracking, within a few times the on-time error */
    assert_true(late.rms_err_N <= 3.0 * on.rms_err_N + 5.0);
    assert_true(late90.rms_err_N <= 3.0 * on.rms_err_N + 5.0);
    /* holding: open loop (every command late) or sporadic updates (90 %): lost, the controllers
     * leave state 10 or the error is an order of magnitude larger */
    assert_true(hold.fsm[0] != 10 || hold.fsm[1] != 10 || hold.rms_err_N >= 10.0 * late.rms_err_N);
    assert_true(hold90.fsm[0] != 10 || hold90.fsm[1] != 10 || hold90.rms_err_N >= 10.0 * late90.rms_err_N);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(newest_late_command_keeps_tracking_hold_does_not),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
