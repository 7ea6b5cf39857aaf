/* Rocker kinematics (eq. 1, figs 27-29): inverse, lever ratio, torque factor, eta. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "core/params.h"
#include "model/rig.h"

static epsil_rig_geom geom(void)
{
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_rig_geom g;
    epsil_error err = {0};
    assert_int_equal(epsil_rig_geom_from_params(&g, &p.rig, &err), 0);
    return g;
}

static void test_rest_position(void **st)
{
    (void)st;
    epsil_rig_geom g = geom();
    assert_true(fabs(epsil_rig_xact(&g, 0.0)) < 1e-15);
    assert_true(fabs(epsil_rig_theta(&g, 0.0)) < 1e-12);
    /* gamma = acos(R/OA): the rod AC0 is perpendicular to the arm OC0, R^2 + L^2 = OA^2 */
    assert_true(fabs(g.R_m * g.R_m + g.L_m * g.L_m - g.OA_m * g.OA_m) < 1e-15);
}

static void test_inverse_whole_stroke(void **st)
{
    (void)st;
    epsil_rig_geom g = geom();
    double worst = 0.0;
    for (int k = -2000; k <= 2000; k++) {
        double s = g.stroke_max_m * k / 2000.0;
        double th = epsil_rig_theta(&g, s);
        double e = fabs(epsil_rig_xact(&g, th) - s);
        if (e > worst)
            worst = e;
        /* the other way: theta -> X -> theta */
        double e2 = fabs(epsil_rig_theta(&g, epsil_rig_xact(&g, th)) - th);
        assert_true(e2 < 1e-9);
        /* rod <-> tie-rod side */
        double pp = epsil_rig_rod_to_tierod(&g, s);
        assert_true(fabs(epsil_rig_tierod_to_rod(&g, pp) - s) < 1e-9);
    }
    assert_true(worst < 1e-9);
    /* monotonic, strictly increasing over the stroke */
    double prev = -1e9;
    for (int k = -100; k <= 100; k++) {
        double th = epsil_rig_theta(&g, g.stroke_max_m * k / 100.0);
        assert_true(th > prev);
        prev = th;
    }
}

static void test_ratio_is_derivative(void **st)
{
    (void)st;
    epsil_rig_geom g = geom();
    double th_lo = epsil_rig_theta(&g, -g.stroke_max_m), th_hi = epsil_rig_theta(&g, g.stroke_max_m);
    for (int k = 0; k <= 200; k++) {
        double th = th_lo + (th_hi - th_lo) * k / 200.0;
        double h = 1e-6;
        double num = (epsil_rig_xact(&g, th + h) - epsil_rig_xact(&g, th - h)) / (2 * h);
        assert_true(fabs(epsil_rig_ratio(&g, th) - num) < 1e-8 * fabs(num) + 1e-12);
    }
    /* linearisation at rest: dX/dtheta = R (the rod is tangent) */
    assert_true(fabs(epsil_rig_ratio(&g, 0.0) - g.R_m) < 1e-12);
}

/* fig. 29 independently: cos of the angle between the rod A->C1 and the arm tangent at C1 */
static double factor_vector(const epsil_rig_geom *g, double th)
{
    double a = g->gamma_rad + th;
    double cx = g->R_m * cos(a), cy = g->R_m * sin(a); /* O at origin, A on the x axis */
    double ux = cx - g->OA_m, uy = cy;
    double n = hypot(ux, uy);
    double tx = -sin(a), ty = cos(a);
    return fabs(ux * tx + uy * ty) / n;
}

static void test_torque_factor(void **st)
{
    (void)st;
    epsil_rig_geom g = geom();
    assert_true(fabs(epsil_rig_torque_factor(&g, 0.0) - 1.0) < 1e-12);
    double th_max = epsil_rig_theta(&g, g.stroke_max_m);
    double th_min = -epsil_rig_theta(&g, -g.stroke_max_m);
    double lim = th_max < th_min ? th_max : th_min;
    double prev_p = 1.0, prev_m = 1.0;
    for (int k = 1; k <= 100; k++) {
        double th = lim * k / 100.0;
        double fp = epsil_rig_torque_factor(&g, th), fm = epsil_rig_torque_factor(&g, -th);
        assert_true(fabs(fp - factor_vector(&g, th)) < 1e-12);
        assert_true(fabs(fm - factor_vector(&g, -th)) < 1e-12);
        /* falls off monotonically both ways */
        assert_true(fp < prev_p && fm < prev_m);
        prev_p = fp;
        prev_m = fm;
        /* symmetric-ish: the asymmetry is small against the drop itself */
        double drop = 0.5 * ((1.0 - fp) + (1.0 - fm));
        assert_true(fabs(fp - fm) < 0.5 * drop);
    }
    /* near the tangent position the loss is second order: 1 - f ~ c theta^2 */
    double f1 = 1.0 - epsil_rig_torque_factor(&g, 0.01), f2 = 1.0 - epsil_rig_torque_factor(&g, 0.02);
    assert_true(fabs(f2 / f1 - 4.0) < 0.2);
}

static void test_eta_virtual_work(void **st)
{
    (void)st;
    epsil_rig_geom g = geom();
    /* eta = tie-rod force / rod force = dX/dp by virtual work; check by finite differences */
    for (int k = -90; k <= 90; k++) {
        double s = g.stroke_max_m * k / 100.0;
        double pp = epsil_rig_rod_to_tierod(&g, s);
        double h = 1e-7;
        double num = (epsil_rig_tierod_to_rod(&g, pp + h) - epsil_rig_tierod_to_rod(&g, pp - h)) / (2 * h);
        assert_true(fabs(epsil_rig_eta(&g, pp) - num) < 1e-6 * num);
        assert_true(fabs(epsil_rig_eta_of_rod(&g, s) - num) < 1e-6 * num);
    }
    /* at the centre eta = R / r_out */
    assert_true(fabs(epsil_rig_eta(&g, 0.0) - g.R_m / g.r_out_m) < 1e-12);
    /* tie-rod end at r_out sin(theta) and back */
    assert_true(fabs(epsil_rig_tierod_pos(&g, 0.3) - g.r_out_m * sin(0.3)) < 1e-15);
    assert_true(fabs(epsil_rig_theta_of_tierod(&g, epsil_rig_tierod_pos(&g, -0.4)) + 0.4) < 1e-12);
    /* misalignment: phi0 at centre, smaller when the rocker turns (the arm tip comes closer) */
    epsil_params p;
    epsil_params_defaults(&p);
    assert_true(fabs(epsil_rig_tierod_angle(&g, 0.0) - p.rig.tierod_angle0_rad) < 1e-12);
    assert_true(epsil_rig_tierod_angle(&g, 0.3) < p.rig.tierod_angle0_rad);
}

static void test_bad_geometry(void **st)
{
    (void)st;
    epsil_params p;
    epsil_params_defaults(&p);
    p.rig.pivot_x_m = 0.01;
    p.rig.pivot_y_m = 0.05; /* OA < R */
    epsil_rig_geom g;
    epsil_error err = {0};
    assert_int_equal(epsil_rig_geom_from_params(&g, &p.rig, &err), -EINVAL);
    assert_non_null(strstr(err.msg, "pivot_x_m"));
    epsil_params_defaults(&p);
    p.rig.stroke_max_m = 0.5;
    epsil_error err2 = {0};
    assert_int_equal(epsil_rig_geom_from_params(&g, &p.rig, &err2), -EINVAL);
    assert_non_null(strstr(err2.msg, "stroke_max_m"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rest_position),
        cmocka_unit_test(test_inverse_whole_stroke),
        cmocka_unit_test(test_ratio_is_derivative),
        cmocka_unit_test(test_torque_factor),
        cmocka_unit_test(test_eta_virtual_work),
        cmocka_unit_test(test_bad_geometry),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
