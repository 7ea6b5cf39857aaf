/* Path-following driver: the speed plan respects the lateral, braking and acceleration limits
 * and the top speed; on a circle the closed loop settles on the line at ay = v^2 / R; a lap of
 * Monza with the vehicle model in closed loop (ideal steering: delta = sw rp / steering_arm)
 * stays within the track width the whole lap, with the steering rate within the robot limit. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <unistd.h>

#include "model/driver.h"
#include "model/track.h"
#include "model/vehicle_model.h"

#define assert_double_equal(a, b, tol)                                                           \
    do {                                                                                         \
        const double a_ = (a), b_ = (b), t_ = (tol);                                             \
        if (!(fabs(a_ - b_) <= t_))                                                              \
            print_error("%s = %.12g, %s = %.12g, tol %.3g\n", #a, a_, #b, b_, t_);               \
        assert_true(fabs(a_ - b_) <= t_);                                                        \
    } while (0)

typedef struct run_result {
    double t_s, max_lat_m, max_excursion_m, max_rate, laps, max_ay;
} run_result;

static void closed_loop(const epsil_params *p, const epsil_track *trk, double T_max, double laps,
                        run_result *res, double *final_lat, double *final_ay, double *final_u)
{
    epsil_vehicle *v = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_vehicle_new(&p->vehicle, &v, &err), 0);
    epsil_vehicle_linear lin;
    epsil_vehicle_linear_get(v, &lin);
    const double rw = p->steering.rp_m_per_rad / p->vehicle.steering_arm_m;
    const epsil_driver_vehicle dv = { lin.L_m, lin.K_rad_per_mps2, rw };
    epsil_driver *d = NULL;
    assert_int_equal(epsil_driver_new(&p->driver, trk, &dv, &d, &err), 0);
    double x, y, yaw, u;
    epsil_driver_start(d, &x, &y, &yaw, &u);
    epsil_vehicle_reset(v, x, y, yaw, u);
    epsil_driver_out o;
    epsil_driver_step(d, x, y, yaw, 0, u, 0, &o);
    const double dt = 1e-3;
    res->t_s = res->max_lat_m = res->max_rate = res->max_ay = 0;
    res->max_excursion_m = -1e9;
    while (o.laps < laps && res->t_s < T_max) {
        /* ideal steering: rack = rp * sw, delta = rack / steering_arm */
        epsil_vehicle_step(v, o.sw_angle_rad * p->steering.rp_m_per_rad, o.speed_mps, dt);
        res->t_s += dt;
        const epsil_vehicle_state *s = epsil_vehicle_state_get(v);
        epsil_driver_step(d, s->x_m, s->y_m, s->yaw_rad, s->vy_mps, s->u_mps, dt, &o);
        epsil_track_point q;
        epsil_track_at(trk, o.s_m, &q);
        res->max_lat_m = fmax(res->max_lat_m, fabs(o.lateral_m));
        /* beyond the edge on the side of the offset (> 0: off the track) */
        const double exc = o.lateral_m > 0 ? o.lateral_m - q.w_left_m : -o.lateral_m - q.w_right_m;
        res->max_excursion_m = fmax(res->max_excursion_m, exc);
        res->max_rate = fmax(res->max_rate, fabs(o.sw_rate_rad_per_s));
        res->max_ay = fmax(res->max_ay, fabs(s->ay_mps2));
        if (final_lat)
            *final_lat = o.lateral_m;
        if (final_ay)
            *final_ay = s->ay_mps2;
        if (final_u)
            *final_u = s->u_mps;
    }
    res->laps = o.laps;
    epsil_driver_free(d);
    epsil_vehicle_free(v);
}

static void speed_plan_limits(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_track *t = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_track_load(EPSIL_SOURCE_ROOT "/data/tracks/Monza.csv", p.driver.curvature_smooth_m, &t, &err), 0);
    const epsil_driver_vehicle dv = { 2.6, 9e-4, 0.008 / 0.13 };
    epsil_driver *d = NULL;
    assert_int_equal(epsil_driver_new(&p.driver, t, &dv, &d, &err), 0);
    double T = 0;
    for (int i = 0; i < t->n; i++) {
        const int ip = (i + 1) % t->n;
        const double ds = (ip ? t->s_m[ip] : t->length_m) - t->s_m[i];
        const double v0 = epsil_driver_speed_at(d, t->s_m[i]), v1 = epsil_driver_speed_at(d, t->s_m[i] + ds);
        assert_true(v0 <= p.driver.speed_max_mps + 1e-9);
        assert_true(v0 * v0 * fabs(t->kappa_per_m[i]) <= p.driver.lat_acc_max_mps2 + 1e-9);
        assert_true(v1 * v1 - v0 * v0 <= 2 * p.driver.acc_max_mps2 * ds + 1e-6);
        assert_true(v0 * v0 - v1 * v1 <= 2 * p.driver.brake_max_mps2 * ds + 1e-6);
        T += 2 * ds / (v0 + v1);
    }
    assert_double_equal(epsil_driver_lap_time(d), T, 1e-6 * T);
    epsil_driver_free(d);
    epsil_track_free(t);
}

static void circle_steady(void **state)
{
    (void)state;
    const double R = 80;
    char path[128];
    snprintf(path, sizeof path, "/tmp/epsil_test_driver_%d.csv", (int)getpid());
    FILE *f = fopen(path, "w");
    fprintf(f, "# x_m,y_m,w_tr_right_m,w_tr_left_m\n");
    for (int i = 0; i < 100; i++)
        fprintf(f, "%.9f,%.9f,5,5\n", R * cos(2 * M_PI * i / 100), R * sin(2 * M_PI * i / 100));
    fclose(f);
    epsil_params p;
    epsil_params_defaults(&p);
    p.driver.lat_acc_max_mps2 = 4.0;
    epsil_track *t = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_track_load(path, p.driver.curvature_smooth_m, &t, &err), 0);
    run_result r;
    double lat = 0, ay = 0, u = 0;
    closed_loop(&p, t, 60, 1e9, &r, &lat, &ay, &u);
    const double u_exp = sqrt(4.0 * 1.0 / t->kappa_per_m[0]);
    assert_double_equal(u, u_exp, 1e-6 * u_exp);
    print_message("circle R=%.0f m at %.2f m/s: lateral offset %.3f m, ay %.3f (v^2/R %.3f)\n", R, u, lat, ay,
                  u * u / (R - lat));
    assert_double_equal(lat, 0, 0.3);
    assert_double_equal(ay, u * u / (R - lat), 0.02 * ay);
    epsil_track_free(t);
    unlink(path);
}

static void monza_lap(void **state)
{
    (void)state;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_track *t = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_track_load(EPSIL_SOURCE_ROOT "/data/tracks/Monza.csv", p.driver.curvature_smooth_m, &t, &err), 0);
    run_result r;
    closed_loop(&p, t, 400, 1.0, &r, NULL, NULL, NULL);
    print_message("Monza: lap %.2f s, max |lateral deviation| %.2f m, closest to an edge %.2f m "
                  "inside, max ay %.2f m/s^2, max sw rate %.2f rad/s\n",
                  r.t_s, r.max_lat_m, -r.max_excursion_m, r.max_ay, r.max_rate);
    assert_true(r.laps >= 1.0);
    assert_true(r.max_excursion_m < 0); /* within the track width the whole lap */
    assert_true(r.max_rate <= p.driver.max_sw_rate_rad_per_s + 1e-9);
    epsil_track_free(t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(speed_plan_limits),
        cmocka_unit_test(circle_steady),
        cmocka_unit_test(monza_lap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
