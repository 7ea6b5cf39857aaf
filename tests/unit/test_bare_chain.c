/* The bare chain (tools/bare_chain.c), the floor of a pipeline of processes: every token stage 0
 * sends reaches every stage (pipes lose nothing), a token's age only grows down the chain (so
 * every quantile of it does), and a stall of stage 0 is counted at every depth as the periods it
 * lasted, by the same rule as the bare loop's missed periods. Only lower bounds on misses: this
 * VM adds its own. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

#include <cmocka.h>

#include "core/histogram.h"
#include "tools/stack.h"

static void nap_ms(long ms)
{
    struct timespec ts = { ms / 1000, (ms % 1000) * 1000000L };
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}

static void test_bad_stage_count(void **state)
{
    (void)state;
    int fd = -1;
    assert_int_equal(epsil_bare_chain_start(1.0, 0, -1, 1, &fd), -EINVAL);
    assert_int_equal(epsil_bare_chain_start(1.0, 0, -1, EPSIL_BARE_CHAIN_MAX + 1, &fd), -EINVAL);
    assert_int_equal(fd, -1);
}

static void test_stall_counted_at_every_depth(void **state)
{
    (void)state;
    int fd = -1;
    pid_t pid = epsil_bare_chain_start(2.5, 0, -1, 6, &fd);
    assert_true(pid > 0);
    nap_ms(800);
    /* stage 0 (the leader, the chain's clock) stops for 60 ms: 60 periods without a token */
    assert_int_equal(kill(pid, SIGSTOP), 0);
    nap_ms(60);
    assert_int_equal(kill(pid, SIGCONT), 0);
    nap_ms(2500); /* it ends by itself */
    epsil_bare_chain_result r;
    assert_int_equal(epsil_bare_chain_finish(pid, fd, &r), 0);
    assert_int_equal(r.stages, 6);
    /* the loop's own missed periods: a wake-up 60 ms late misses 60 periods (59 at least, as
     * the stop can land just after a wake-up) */
    assert_true(r.loop.missed >= 59);
    assert_true(r.loop.cycles > 1000 && r.loop.cycles <= 2500);
    for (int h = 1; h < r.stages; h++) {
        /* one token per cycle of stage 0, none lost on the way */
        assert_int_equal(r.stage[h].samples, r.loop.cycles);
        /* a silence of >= 60 ms: one miss past 1 ms + 1 ms of tolerance, one per period after
         * (58); 55, as a token delayed just before the stop shortens the silence that follows */
        assert_true(r.stage[h].misses >= 55);
        assert_int_equal(r.stage[h].age.count, r.stage[h].samples);
        if (h > 1) {
            /* a token reaches stage h after stage h-1: its age there is at least as large, so
             * is every quantile of the ages */
            for (int q = 0; q < 3; q++) {
                double qq = q == 0 ? 0.5 : q == 1 ? 0.9 : 0.99;
                assert_true(epsil_hist_quantile(&r.stage[h].age, qq) >= epsil_hist_quantile(&r.stage[h - 1].age, qq));
            }
            assert_true(r.stage[h].age.max_ns >= r.stage[h - 1].age.max_ns);
        }
    }
    assert_true(isnan(epsil_bare_chain_floor(&r, 0)));
    assert_true(isnan(epsil_bare_chain_floor(&r, 6)));
    double rate5 = epsil_bare_chain_floor(&r, 5);
    assert_true(rate5 >= 55.0 / (double)(r.stage[5].samples + r.stage[5].misses) && rate5 < 1.0);
    /* the depth an input compares with: hops from rig-sim's publish */
    assert_int_equal(epsil_topic_hops("RigSensors"), 1);
    assert_int_equal(epsil_topic_hops("ActuatorFeedback/L"), 1);
    assert_int_equal(epsil_topic_hops("TieRodCommand"), 4);
    assert_int_equal(epsil_topic_hops("ActuatorCommand/R"), 5);
}

static void test_finish_stops_early(void **state)
{
    (void)state;
    int fd = -1;
    pid_t pid = epsil_bare_chain_start(60.0, 0, -1, 3, &fd);
    assert_true(pid > 0);
    nap_ms(500);
    epsil_bare_chain_result r;
    assert_int_equal(epsil_bare_chain_finish(pid, fd, &r), 0); /* well before 60 s */
    assert_int_equal(r.stages, 3);
    assert_true(r.loop.cycles > 50 && r.loop.cycles < 5000);
    assert_int_equal(r.stage[2].samples, r.loop.cycles);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_stage_count),
        cmocka_unit_test(test_stall_counted_at_every_depth),
        cmocka_unit_test(test_finish_stops_early),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
