/* Latency histogram: quantiles of known distributions within the bucket resolution (7.5 %). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>

#include "core/histogram.h"

static void uniform_quantiles(void **state)
{
    (void)state;
    epsil_histogram h;
    epsil_hist_reset(&h);
    for (int i = 1; i <= 100000; i++) /* 1 us .. 100 ms uniformly */
        epsil_hist_add(&h, (int64_t)i * 1000);
    assert_int_equal(h.count, 100000);
    assert_int_equal(h.max_ns, 100000000);
    double p50 = (double)epsil_hist_quantile(&h, 0.5), p99 = (double)epsil_hist_quantile(&h, 0.99);
    assert_true(fabs(p50 / 50e6 - 1.0) < 0.08);
    assert_true(fabs(p99 / 99e6 - 1.0) < 0.08);
    assert_true(epsil_hist_quantile(&h, 1.0) == h.max_ns);
}

static void merge_and_empty(void **state)
{
    (void)state;
    epsil_histogram a, b;
    epsil_hist_reset(&a);
    epsil_hist_reset(&b);
    assert_int_equal(epsil_hist_quantile(&a, 0.5), 0);
    for (int i = 0; i < 1000; i++) {
        epsil_hist_add(&a, 100000);   /* 100 us */
        epsil_hist_add(&b, 10000000); /* 10 ms */
    }
    epsil_hist_merge(&a, &b);
    assert_int_equal(a.count, 2000);
    assert_true(fabs(epsil_hist_quantile(&a, 0.25) / 1e5 - 1.0) < 0.08);
    assert_true(fabs(epsil_hist_quantile(&a, 0.75) / 1e7 - 1.0) < 0.08);
}

/* a quantile is the upper edge of its bucket, which the bucket excludes: samples just under
 * 1 ms report 1000 us (the bench's "within 1 ms" test is <= 1000), one at 1 ms reports more */
static void upper_edge_excluded(void **state)
{
    (void)state;
    epsil_histogram h;
    epsil_hist_reset(&h);
    for (int i = 0; i < 100; i++)
        epsil_hist_add(&h, 990000); /* 990 us */
    epsil_hist_add(&h, 2000000);    /* the max stays apart */
    assert_int_equal(epsil_hist_quantile(&h, 0.99), 1000000);
    epsil_hist_reset(&h);
    for (int i = 0; i < 100; i++)
        epsil_hist_add(&h, 1000000); /* exactly 1 ms */
    epsil_hist_add(&h, 2000000);
    assert_true(epsil_hist_quantile(&h, 0.99) > 1000000);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(uniform_quantiles),
        cmocka_unit_test(merge_and_empty),
        cmocka_unit_test(upper_edge_excluded),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
