/* Arming FSM (thesis 4.4.2): 0 -> 2 -> 4 -> 6 -> 8 -> 10 in exactly 4 * step_cycles cycles, every
 * failed check returns to 0 with a ramp request and latches until arm is released. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>

#include "control/fsm.h"

static const epsil_fsm_checks all_ok = {1, 1, 1, 1, 1};

static void walks_in_exact_cycles(void **state)
{
    (void)state;
    for (int n = 1; n <= 7; n += 3) {
        epsil_fsm f;
        assert_int_equal(epsil_fsm_init(&f, n), 0);
        assert_int_equal(f.state, 0);
        int expect_seq[] = {2, 4, 6, 8, 10};
        for (int k = 1; k <= 4 * n; k++) {
            assert_int_equal(epsil_fsm_step(&f, &all_ok), 0);
            /* after cycle k the machine is in state 2 * (1 + floor(k / n)), capped at 10 */
            int st = expect_seq[k / n > 4 ? 4 : k / n];
            assert_int_equal(f.state, st);
            if (k < 4 * n)
                assert_true(f.state < 10);
        }
        assert_int_equal(f.state, 10);
        for (int k = 0; k < 100; k++)
            assert_int_equal(epsil_fsm_step(&f, &all_ok), 0);
        assert_int_equal(f.state, 10);
    }
    epsil_fsm f;
    assert_int_equal(epsil_fsm_init(&f, 0), -EINVAL);
}

static void idle_without_arm(void **state)
{
    (void)state;
    epsil_fsm f;
    epsil_fsm_init(&f, 3);
    epsil_fsm_checks c = all_ok;
    c.arm = 0;
    for (int k = 0; k < 50; k++)
        assert_int_equal(epsil_fsm_step(&f, &c), 0);
    assert_int_equal(f.state, 0);
}

/* Walk to `target_state`, then fail check `which` (0 fresh, 1 sensor, 2 stroke, 3 target). */
static void fault_in_state(int target_state, int which)
{
    const int n = 4;
    epsil_fsm f;
    epsil_fsm_init(&f, n);
    while (f.state != target_state)
        epsil_fsm_step(&f, &all_ok);
    epsil_fsm_checks c = all_ok;
    int *fld[] = {&c.fresh_ok, &c.sensor_ok, &c.stroke_ok, &c.target_ok};
    unsigned bits[] = {EPSIL_FSM_FAULT_STALE, EPSIL_FSM_FAULT_SENSOR, EPSIL_FSM_FAULT_STROKE,
                       EPSIL_FSM_FAULT_TARGET};
    *fld[which] = 0;
    int checked_here = target_state >= 2 * (which + 1);
    int r = epsil_fsm_step(&f, &c);
    if (checked_here) {
        assert_int_equal(r, 1);
        assert_int_equal(f.state, 0);
        assert_int_equal(f.last_fault, bits[which]);
        assert_int_equal(f.faults, 1);
        /* latched: arm held and everything fine again does not re-arm */
        for (int k = 0; k < 10 * n; k++)
            assert_int_equal(epsil_fsm_step(&f, &all_ok), 0);
        assert_int_equal(f.state, 0);
        /* release and give arm again: walks from 0 */
        epsil_fsm_checks off = all_ok;
        off.arm = 0;
        epsil_fsm_step(&f, &off);
        assert_int_equal(f.state, 0);
        for (int k = 0; k < 4 * n; k++)
            epsil_fsm_step(&f, &all_ok);
        assert_int_equal(f.state, 10);
    } else {
        /* a check of a later state is not verified yet: the walk goes on */
        assert_int_equal(r, 0);
        assert_int_equal(f.state, target_state);
    }
}

static void any_fault_returns_to_idle(void **state)
{
    (void)state;
    for (int s = 2; s <= 10; s += 2)
        for (int w = 0; w < 4; w++)
            fault_in_state(s, w);
}

static void disarm_ramps_and_rearms(void **state)
{
    (void)state;
    epsil_fsm f;
    epsil_fsm_init(&f, 2);
    for (int k = 0; k < 8; k++)
        epsil_fsm_step(&f, &all_ok);
    assert_int_equal(f.state, 10);
    epsil_fsm_checks off = all_ok;
    off.arm = 0;
    assert_int_equal(epsil_fsm_step(&f, &off), 1);
    assert_int_equal(f.state, 0);
    assert_int_equal(f.last_fault, EPSIL_FSM_FAULT_DISARM);
    assert_int_equal(f.faults, 0);
    for (int k = 0; k < 8; k++)
        epsil_fsm_step(&f, &all_ok);
    assert_int_equal(f.state, 10);
    /* disarm in the middle of the walk */
    epsil_fsm_step(&f, &off);
    epsil_fsm_step(&f, &all_ok);
    epsil_fsm_step(&f, &all_ok);
    epsil_fsm_step(&f, &all_ok);
    assert_int_equal(f.state, 4);
    assert_int_equal(epsil_fsm_step(&f, &off), 1);
    assert_int_equal(f.state, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(walks_in_exact_cycles),
        cmocka_unit_test(idle_without_arm),
        cmocka_unit_test(any_fault_returns_to_idle),
        cmocka_unit_test(disarm_ramps_and_rearms),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
