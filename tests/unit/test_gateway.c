/* vehicle-gateway step: seq / t_source_ns copied from the RackState, DriverCommand seq + 1;
 * straight ahead at zero rack the rack force (left + right) is zero; in a ramp steer driven in
 * closed loop with an ideal steering (rack = rp sw) both tie-rod forces are positive
 * (self-aligning), the outer (right, in a left turn) larger when the geometry has no
 * vertical-load preload (caster = kpi = 0), and the lateral acceleration is
 * u r of the vehicle; a lap command follows the planned speed; bad names are errors listing
 * the valid manoeuvres / tracks; a NaN rack position is held and reported. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <math.h>
#include <string.h>

#include "vehicle-gateway/vehicle-gateway.h"

#define assert_double_equal(a, b, tol)                                                           \
    do {                                                                                         \
        const double a_ = (a), b_ = (b), t_ = (tol);                                             \
        if (!(fabs(a_ - b_) <= t_))                                                              \
            print_error("%s = %.12g, %s = %.12g, tol %.3g\n", #a, a_, #b, b_, t_);               \
        assert_true(fabs(a_ - b_) <= t_);                                                        \
    } while (0)

static void bad_names(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_gateway *g = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_gateway_new(&p, "donut", 0, &g, &err), -EINVAL);
    assert_null(g);
    assert_non_null(strstr(err.msg, "'donut'"));
    assert_non_null(strstr(err.msg, "weave120"));
    epsil_error e2 = { 0 };
    assert_true(epsil_gateway_new(&p, "lap:Nowhere", 0, &g, &e2) < 0);
    assert_non_null(strstr(e2.msg, "'Nowhere'"));
    assert_non_null(strstr(e2.msg, "Monza"));
    assert_non_null(strstr(e2.msg, "BrandsHatch"));
    epsil_error e3 = { 0 };
    snprintf(p.vehicle.tire_file, sizeof p.vehicle.tire_file, "/nonexistent.tir");
    assert_true(epsil_gateway_new(&p, "step", 0, &g, &e3) < 0);
    assert_non_null(strstr(e3.msg, "/nonexistent.tir"));
}

static void ramp_run(int no_preload)
{
    epsil_params p;
    epsil_params_defaults(&p);
    if (no_preload)
        p.vehicle.caster_rad = p.vehicle.kingpin_incl_rad = 0;
    epsil_gateway *g = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_gateway_new(&p, "ramp_steer", 0, &g, &err), 0);
    assert_double_equal(epsil_gateway_duration(g), 22, 1e-12);
    epsil_DriverCommand drv;
    epsil_gateway_first_command(g, &drv);
    assert_double_equal(drv.vehicle_speed_mps, 100 / 3.6, 1e-12);
    const double rp = p.steering.rp_m_per_rad;
    epsil_RackState rack;
    memset(&rack, 0, sizeof rack);
    epsil_TieRodTarget tgt;
    epsil_VehicleState vs;
    int checked_turn = 0;
    for (int k = 0; k < 12000; k++) {
        rack.seq = 1000 + (uint64_t)k;
        rack.t_source_ns = 5000000000LL + k * 1000000LL;
        rack.sw_angle_rad = drv.sw_angle_rad;
        rack.rack_pos_m = rp * drv.sw_angle_rad; /* ideal steering */
        assert_int_equal(epsil_gateway_step(g, &rack, &tgt, &vs, &drv), 0);
        assert_true(tgt.seq == rack.seq && vs.seq == rack.seq && drv.seq == rack.seq + 1);
        assert_true(tgt.t_source_ns == rack.t_source_ns && vs.t_source_ns == rack.t_source_ns &&
                    drv.t_source_ns == rack.t_source_ns);
        assert_double_equal(tgt.sw_angle_rad, rack.sw_angle_rad, 0);
        assert_double_equal(tgt.vehicle_speed_mps, 100 / 3.6, 1e-12);
        assert_double_equal(vs.road_wheel_angle_rad, rack.rack_pos_m / p.vehicle.steering_arm_m, 1e-15);
        if (k < 900) {
            /* straight: only the equal-and-opposite vertical-load preload */
            assert_double_equal(tgt.force_left_N + tgt.force_right_N, 0, 1e-6);
            assert_double_equal(tgt.lat_acc_mps2, 0, 1e-9);
        }
        /* the command at the next cycle is the ramp at (k + 1) ms */
        const double t_next = (k + 1) * 1e-3;
        if (t_next > 1.0)
            assert_double_equal(drv.sw_angle_rad, 5 * M_PI / 180 * (t_next - 1.0), 1e-9);
        if (vs.lat_acc_mps2 > 3.0 && !checked_turn) {
            assert_true(tgt.force_left_N > 0);
            assert_true(tgt.force_right_N > 0);
            if (p.vehicle.caster_rad == 0 && p.vehicle.kingpin_incl_rad == 0)
                assert_true(tgt.force_right_N > tgt.force_left_N); /* no vertical-load preload */
            assert_true(tgt.perp_left_N > 0 && tgt.perp_right_N > 0);
            assert_double_equal(vs.lat_acc_mps2, vs.speed_mps * vs.yaw_rate_rad_per_s, 0.05 * vs.lat_acc_mps2);
            assert_true(vs.slip_front_rad < 0); /* ISO: left turn, negative slip, positive Fy */
            print_message("%s: ramp at ay %.2f m/s^2: tie rods %.0f / %.0f N, perp %.1f / %.1f N\n",
                          no_preload ? "caster = kpi = 0" : "default geometry", vs.lat_acc_mps2, tgt.force_left_N, tgt.force_right_N, tgt.perp_left_N, tgt.perp_right_N);
            checked_turn = 1;
        }
    }
    assert_true(checked_turn);
    /* NaN rack: held, reported */
    rack.rack_pos_m = NAN;
    rack.seq++;
    assert_int_equal(epsil_gateway_step(g, &rack, &tgt, &vs, &drv), -EINVAL);
    assert_true(isfinite(tgt.force_left_N) && isfinite(drv.sw_angle_rad));
    epsil_gateway_free(g);
}

/* with the default geometry, and without caster / kingpin inclination (then the outer rod,
 * whose tyre is more loaded, carries more; with them the toe-in preload of the vertical loads
 * adds to the inner rod and takes from the outer) */
static void chain_and_ramp(void **state)
{
    (void)state;
    ramp_run(0);
    ramp_run(1);
}

static void lap_commands(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_gateway *g = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_gateway_new(&p, "lap:Monza", 0, &g, &err), 0);
    const double T = epsil_gateway_duration(g);
    assert_true(T > 120 && T < 300);
    epsil_DriverCommand drv;
    epsil_gateway_first_command(g, &drv);
    assert_true(drv.vehicle_speed_mps > 20);
    epsil_RackState rack;
    memset(&rack, 0, sizeof rack);
    epsil_TieRodTarget tgt;
    epsil_VehicleState vs;
    double max_ay = 0;
    for (int k = 0; k < 30000; k++) { /* 30 s: the straight, the first chicane, Curva Grande */
        rack.seq = (uint64_t)k;
        rack.rack_pos_m = p.steering.rp_m_per_rad * drv.sw_angle_rad;
        assert_int_equal(epsil_gateway_step(g, &rack, &tgt, &vs, &drv), 0);
        assert_true(fabs(drv.sw_rate_rad_per_s) <= p.driver.max_sw_rate_rad_per_s + 1e-9);
        assert_true(drv.vehicle_speed_mps <= p.driver.speed_max_mps + 1e-9);
        max_ay = fmax(max_ay, fabs(vs.lat_acc_mps2));
    }
    assert_true(max_ay > 3); /* it did corner */
    assert_true(vs.speed_mps > 5);
    epsil_gateway_free(g);
    /* a path works as well */
    assert_int_equal(epsil_gateway_new(&p, "lap:" EPSIL_SOURCE_ROOT "/data/tracks/Spa.csv", 10, &g, &err), 0);
    assert_double_equal(epsil_gateway_duration(g), 10, 0);
    epsil_gateway_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(bad_names),
        cmocka_unit_test(chain_and_ramp),
        cmocka_unit_test(lap_commands),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
