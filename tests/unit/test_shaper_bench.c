/* Thesis fig. 83 through the whole simulated bench: with the shaper's direct model stiffer in
 * the torsion bar (+20 %), the bench's steering-wheel torque matches that of a bench carrying
 * the modified unit itself within 2 % RMS of its peak; with the shaper off it does not. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>

#include "sim/lockstep.h"

static epsil_run_table *run(const epsil_params *p, double dur)
{
    epsil_run_table *t = epsil_run_table_new();
    epsil_lockstep_result res;
    epsil_error err = { 0 };
    int rc = epsil_lockstep_run(p, "weave60", dur, t, &res, NULL, NULL, &err);
    if (rc < 0)
        print_error("%s\n", err.msg);
    assert_int_equal(rc, 0);
    return t;
}

/* RMS of a - b over the second half (after the start transient), relative to max |b| */
static double rel_rms(const epsil_run_table *ta, const epsil_run_table *tb, const char *col)
{
    const double *a = epsil_run_table_column(ta, col), *b = epsil_run_table_column(tb, col);
    assert_non_null(a);
    assert_non_null(b);
    assert_int_equal(ta->nrows, tb->nrows);
    double se = 0, peak = 0;
    size_t n = 0;
    for (size_t i = ta->nrows / 2; i < ta->nrows; i++) {
        se += (a[i] - b[i]) * (a[i] - b[i]);
        peak = fmax(peak, fabs(b[i]));
        n++;
    }
    assert_true(peak > 0.5); /* the weave loads the steering wheel */
    return sqrt(se / (double)n) / peak;
}

static void shaper_makes_bench_feel_modified(void **state)
{
    (void)state;
    const double dur = 12.0;
    epsil_params base;
    epsil_params_defaults(&base);

    epsil_params modified = base; /* the bench carries the modified unit itself */
    modified.steering.k1_Nm_per_rad *= 1.2;
    epsil_run_table *ref = run(&modified, dur);

    epsil_params shaped = base;   /* the real unit, shaper's direct model with k1 +20 % */
    shaped.shaper.enabled = 1;
    shaped.shaper.k1_scale = 1.2;
    epsil_run_table *on = run(&shaped, dur);

    epsil_run_table *off = run(&base, dur); /* the real unit, no shaper */

    const double e_on = rel_rms(on, ref, "true_sw_torque_Nm");
    const double e_off = rel_rms(off, ref, "true_sw_torque_Nm");
    print_message("steering-wheel torque vs the modified unit, RMS / peak: shaper on %.2f %%, off %.2f %%\n",
                  100 * e_on, 100 * e_off);
    assert_true(e_on < 0.02);
    assert_true(e_off > 0.02);
    epsil_run_table_free(ref);
    epsil_run_table_free(on);
    epsil_run_table_free(off);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(shaper_makes_bench_feel_modified),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
