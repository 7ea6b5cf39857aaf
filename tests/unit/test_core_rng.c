/* core/rng.h: splitmix64 against the reference sequence of its author's C code (seed 0), the
 * uniform draws' range and moments (seeded, 3 standard errors), the same seed the same stream. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "core/rng.h"

static void test_splitmix64_reference(void **state)
{
    (void)state;
    uint64_t x = 0;
    assert_true(epsil_splitmix64(&x) == 0xe220a8397b1dcdafULL);
    assert_true(epsil_splitmix64(&x) == 0x6e789e6aa1b965f4ULL);
    assert_true(epsil_splitmix64(&x) == 0x06c45d188009454fULL);
}

static void test_uniform_moments(void **state)
{
    (void)state;
    epsil_rng r;
    epsil_rng_seed(&r, 12345);
    const int n = 200000;
    double sum = 0, sum2 = 0, mn = 1, mx = 0;
    for (int i = 0; i < n; i++) {
        double u = epsil_rng_unit(&r);
        assert_true(u >= 0.0 && u < 1.0);
        double v = epsil_rng_unit_open0(&r);
        assert_true(v > 0.0 && v <= 1.0);
        sum += u;
        sum2 += u * u;
        mn = fmin(mn, u);
        mx = fmax(mx, u);
    }
    double mean = sum / n, var = sum2 / n - mean * mean;
    assert_true(fabs(mean - 0.5) < 3.0 * sqrt(1.0 / 12.0 / n));
    assert_true(fabs(var - 1.0 / 12.0) < 3.0 * sqrt(1.0 / 180.0 / n)); /* var of u^2 about its mean: 1/180 */
    assert_true(mn < 1e-3 && mx > 1.0 - 1e-3);
}

static void test_same_seed_same_stream(void **state)
{
    (void)state;
    epsil_rng a, b, c;
    epsil_rng_seed(&a, 7);
    epsil_rng_seed(&b, 7);
    epsil_rng_seed(&c, 8);
    int differ = 0;
    for (int i = 0; i < 1000; i++) {
        uint64_t x = epsil_rng_u64(&a), y = epsil_rng_u64(&b), z = epsil_rng_u64(&c);
        assert_true(x == y);
        differ += x != z;
    }
    assert_true(differ > 990);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_splitmix64_reference),
        cmocka_unit_test(test_uniform_moments),
        cmocka_unit_test(test_same_seed_same_stream),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
