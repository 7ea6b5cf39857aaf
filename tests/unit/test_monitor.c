/* The input monitor's deadline arithmetic (dds/monitor.h), against hand-counted timelines at
 * 1 kHz: a miss is a cycle whose sample came more than one period late, or never. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "core/histogram.h"
#include "dds/monitor.h"

#define MS 1000000LL

static int add_input(epsil_monitor *m)
{
    epsil_monitor_init(m);
    int idx = epsil_monitor_add(m, "RigSensors", MS, -1);
    assert_int_equal(idx, 0);
    return idx;
}

/* on time with jitter below one period: no miss, however the jitter falls */
static void test_jitter_is_no_miss(void **state)
{
    (void)state;
    epsil_monitor m;
    int i = add_input(&m);
    for (uint64_t k = 1; k <= 1000; k++) {
        int64_t t = (int64_t)k * MS + (k % 3 == 0 ? 900000 : 0); /* every third 0.9 ms late */
        epsil_monitor_check(&m, t);
        assert_int_equal(epsil_monitor_arrival(&m, i, k, t - 50000, t), 1);
    }
    assert_int_equal(m.in[i].deadline_misses, 0);
    assert_int_equal(m.in[i].samples, 1000);
}

/* a sample 1.2 ms late is one miss (the bare loop counts a wake 1.2 ms late as one missed period);
 * a sample 0.6 ms late is none (nor is a wake 0.6 ms late) */
static void test_late_sample(void **state)
{
    (void)state;
    epsil_monitor m;
    int i = add_input(&m);
    epsil_monitor_arrival(&m, i, 1, 1 * MS, 1 * MS);
    epsil_monitor_arrival(&m, i, 2, 2 * MS, 2 * MS + 600000);
    assert_int_equal(m.in[i].deadline_misses, 0);
    epsil_monitor_arrival(&m, i, 3, 3 * MS, 3 * MS);
    epsil_monitor_check(&m, 4 * MS + 1200000);
    epsil_monitor_arrival(&m, i, 4, 4 * MS, 4 * MS + 1200000);
    assert_int_equal(m.in[i].deadline_misses, 1);
}

/* a silent source: one miss per period of silence after period + tolerance, counted by the check
 * alone (no arrival needed: a dead publisher shows up) */
static void test_silence(void **state)
{
    (void)state;
    epsil_monitor m;
    int i = add_input(&m);
    epsil_monitor_check(&m, 50 * MS); /* silence before the first arrival: no miss */
    assert_int_equal(m.in[i].deadline_misses, 0);
    epsil_monitor_arrival(&m, i, 1, 100 * MS, 100 * MS);
    /* last arrival at 100 ms: cycle 2 due by 102 ms; at 110.5 ms cycles 2..10 (due by 102..110) missed */
    epsil_monitor_check(&m, 110 * MS + 500000);
    assert_int_equal(m.in[i].deadline_misses, 9);
    /* the source catches up in order (no seq gap): nothing more */
    for (uint64_t k = 2; k <= 11; k++)
        epsil_monitor_arrival(&m, i, k, (int64_t)(99 + k) * MS, 110 * MS + 600000);
    assert_int_equal(m.in[i].deadline_misses, 9);
    assert_int_equal(m.in[i].seq_gaps, 0);
}

/* lost samples: each lost cycle is a miss, once, whether or not the silence around it was long
 * enough for the deadline check to see it (1 % loss must show as 1 % misses) */
static void test_lost_samples(void **state)
{
    (void)state;
    epsil_monitor m;
    int i = add_input(&m);
    uint64_t lost = 0;
    uint64_t seq = 0;
    for (uint64_t k = 1; k <= 10000; k++) {
        int64_t t = (int64_t)k * MS + (int64_t)(k * 7919 % 200) * 1000; /* 0..0.2 ms jitter */
        epsil_monitor_check(&m, t);
        if (k % 100 == 50) { /* every 100th sample lost */
            lost++;
            continue;
        }
        seq = k;
        epsil_monitor_arrival(&m, i, seq, t - 50000, t);
    }
    assert_int_equal(lost, 100);
    assert_int_equal(m.in[i].seq_gaps, 100);
    assert_int_equal(m.in[i].deadline_misses, 100);

    /* a burst of 5 lost within a 6-period silence: the silence counted them, no double count */
    epsil_monitor n;
    i = add_input(&n);
    epsil_monitor_arrival(&n, i, 1, 1 * MS, 1 * MS);
    epsil_monitor_check(&n, 7 * MS + 100000);
    assert_int_equal(n.in[i].deadline_misses, 5);
    epsil_monitor_arrival(&n, i, 7, 7 * MS, 7 * MS + 100000);
    assert_int_equal(n.in[i].deadline_misses, 5);
    assert_int_equal(n.in[i].seq_gaps, 5);
}

/* a restarted source (seq far below the last one) is accepted without a gap or a miss; a repeat
 * is rejected */
static void test_restart_and_repeat(void **state)
{
    (void)state;
    epsil_monitor m;
    int i = add_input(&m);
    for (uint64_t k = 1; k <= 5000; k++)
        epsil_monitor_arrival(&m, i, k, (int64_t)k * MS, (int64_t)k * MS);
    assert_int_equal(epsil_monitor_arrival(&m, i, 5000, 5001 * MS, 5001 * MS), 0);
    assert_int_equal(m.in[i].rejected, 1);
    assert_int_equal(epsil_monitor_arrival(&m, i, 1, 5001 * MS, 5001 * MS), 1);
    assert_int_equal(m.in[i].seq_gaps, 0);
    assert_int_equal(m.in[i].deadline_misses, 0);
}

/* a sample that passed four hops, each 100 us, then waited 300 us at its last writer: its age is
 * 700 us from the cycle's stamp, its hop the 100 us of the last transport alone; the two
 * histograms stay apart, a negative hop (clocks apart) counts as 0, and the reset clears both */
static void test_hop_apart_from_age(void **state)
{
    (void)state;
    epsil_monitor m;
    int i = add_input(&m);
    for (uint64_t k = 1; k <= 100; k++) {
        int64_t stamp = (int64_t)k * MS, arrive = stamp + 700000;
        assert_int_equal(epsil_monitor_arrival(&m, i, k, stamp, arrive), 1);
        epsil_monitor_hop(&m, i, 100000);
    }
    int64_t age50 = epsil_hist_quantile(&m.in[i].latency, 0.5), hop50 = epsil_hist_quantile(&m.in[i].hop, 0.5);
    /* the histogram's buckets are a few percent wide (core/histogram.h) */
    assert_true(age50 > 650000 && age50 < 750000);
    assert_true(hop50 > 90000 && hop50 < 110000);
    assert_int_equal(m.in[i].hop.count, 100);
    epsil_monitor_hop(&m, i, -5000);
    assert_int_equal(m.in[i].hop.count, 101);
    assert_true(m.in[i].hop.min_ns == 0);
    epsil_monitor_reset_stats(&m);
    assert_int_equal(m.in[i].hop.count, 0);
    assert_int_equal(m.in[i].latency.count, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_jitter_is_no_miss),
        cmocka_unit_test(test_late_sample),
        cmocka_unit_test(test_silence),
        cmocka_unit_test(test_lost_samples),
        cmocka_unit_test(test_restart_and_repeat),
        cmocka_unit_test(test_hop_apart_from_age),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
