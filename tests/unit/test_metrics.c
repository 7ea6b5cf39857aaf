/* On-centre metrics: a synthetic weave generated from known linear relations (torque = T0 + gT ay,
 * angle = ay / sens, plus a known direction hysteresis) gives those numbers back. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "io/runfile.h"
#include "tools/epsil.h"
#include "analysis/metrics.h"

#define G 9.80665
#define D2R (M_PI / 180.0)

static uint64_t rng = 0x2545F4914F6CDD1Dull;
static double uniform01(void)
{
    rng ^= rng >> 12;
    rng ^= rng << 25;
    rng ^= rng >> 27;
    return ((rng * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0) + 0x1p-54;
}
static double gauss(void) { return sqrt(-2.0 * log(uniform01())) * cos(2.0 * M_PI * uniform01()); }

static void near(double got, double want, double tol)
{
    if (!(fabs(got - want) <= tol)) {
        fprintf(stderr, "got %.9g want %.9g (tol %.3g)\n", got, want, tol);
        fail();
    }
}

typedef struct weave { size_t n; double *t, *a, *T, *ay, *v; } weave;

/* sinusoidal weave at 0.2 Hz; ay = sens * angle; torque = T0 + gT ay + h sign(angle rate) + noise */
static void make(weave *w, double T0, double gT, double sens, double h, double noise_T, double noise_ay)
{
    w->n = 20000;
    w->t = malloc(w->n * sizeof(double));
    w->a = malloc(w->n * sizeof(double));
    w->T = malloc(w->n * sizeof(double));
    w->ay = malloc(w->n * sizeof(double));
    w->v = malloc(w->n * sizeof(double));
    double A = 3.0 / sens; /* peak ay 3 m/s^2 (0.31 g) */
    for (size_t i = 0; i < w->n; i++) {
        double t = (double)i * 1e-3, ph = 2.0 * M_PI * 0.2 * t;
        w->t[i] = t;
        w->a[i] = A * sin(ph);
        double ay = sens * w->a[i];
        w->ay[i] = ay + noise_ay * gauss();
        w->T[i] = T0 + gT * ay + h * (cos(ph) > 0 ? 1.0 : -1.0) + noise_T * gauss();
        w->v[i] = 27.8;
    }
}

static void drop(weave *w)
{
    free(w->t);
    free(w->a);
    free(w->T);
    free(w->ay);
    free(w->v);
}

static void test_linear_weave(void **state)
{
    (void)state;
    const double T0 = 0.3, gT = 1.5, sens = 20.0; /* N m, N m per m/s^2, m/s^2 per rad */
    weave w;
    make(&w, T0, gT, sens, 0.0, 0.0, 0.0);
    epsil_metrics_options o;
    epsil_metrics_defaults(&o);
    epsil_metrics m;
    epsil_error err = {0};
    assert_int_equal(epsil_metrics_compute(w.t, w.a, w.T, w.ay, w.v, w.n, &o, &m, &err), 0);
    near(m.torque_at_0g_Nm, T0, 1e-9);
    near(m.torque_hysteresis_0g_Nm, 0.0, 1e-9);
    near(m.on_centre_gradient_Nm_per_g, gT * G, 1e-8);
    near(m.gradient_015g_Nm_per_g, gT * G, 1e-8);
    near(m.torque_linearity, 1.0, 1e-9);
    near(m.returnability_ay_mps2, -T0 / gT, 1e-9);
    near(m.angle_at_0T_deg, -T0 / gT / sens / D2R, 1e-8);
    near(m.deadband_deg, 0.0, 1e-8);
    near(m.torque_stiffness_Nm_per_deg, gT * sens * D2R, 1e-9);
    near(m.sensitivity_g_per_100deg, sens * D2R * 100.0 / G, 1e-9);
    near(m.sens_angle_02g_deg, 0.4 * G / sens / D2R, 1e-8);
    near(m.angle_hysteresis_0g_deg, 0.0, 1e-8);
    drop(&w);
}

/* a direction hysteresis h in torque: loop width 2h at 0 g, deadband 2h / (gT sens) */
static void test_hysteresis_and_noise(void **state)
{
    (void)state;
    const double T0 = -0.2, gT = 2.0, sens = 15.0, h = 0.4;
    weave w;
    make(&w, T0, gT, sens, h, 0.02, 0.01);
    epsil_metrics_options o;
    epsil_metrics_defaults(&o);
    epsil_metrics m;
    epsil_error err = {0};
    assert_int_equal(epsil_metrics_compute(w.t, w.a, w.T, w.ay, w.v, w.n, &o, &m, &err), 0);
    near(m.torque_at_0g_Nm, T0, 0.01);
    near(m.torque_hysteresis_0g_Nm, 2.0 * h, 0.02);
    near(m.on_centre_gradient_Nm_per_g, gT * G, 0.05 * gT * G);
    near(m.torque_linearity, 1.0, 0.05);
    near(m.deadband_deg, 2.0 * h / (gT * sens) / D2R, 0.05 * 2.0 * h / (gT * sens) / D2R);
    near(m.returnability_ay_mps2, -T0 / gT, 0.01);
    near(m.returnability_ay_hysteresis_mps2, 2.0 * h / gT, 0.02);
    near(m.sensitivity_g_per_100deg, sens * D2R * 100.0 / G, 0.005);
    drop(&w);
}

static void test_bad_input(void **state)
{
    (void)state;
    weave w;
    make(&w, 0.0, 1.0, 10.0, 0.0, 0.0, 0.0);
    epsil_metrics_options o;
    epsil_metrics_defaults(&o);
    epsil_metrics m;
    epsil_error err = {0};
    w.T[1234] = NAN;
    assert_true(epsil_metrics_compute(w.t, w.a, w.T, w.ay, w.v, w.n, &o, &m, &err) < 0);
    assert_non_null(strstr(err.msg, "sw_torque_Nm"));
    w.T[1234] = 0.0;
    for (size_t i = 0; i < w.n; i++)
        w.a[i] = fabs(w.a[i]) + 0.01;
    err = (epsil_error){0};
    assert_true(epsil_metrics_compute(w.t, w.a, w.T, w.ay, w.v, w.n, &o, &m, &err) < 0);
    assert_non_null(strstr(err.msg, "one side"));
    drop(&w);
}

/* a 0.5 s piece of the weave through centre (t = 2.25 .. 2.75 s, the angle falling through 0 at
 * 2.5 s): only one branch, no rising one to fit: refused naming the manoeuvre and the counts,
 * not printed as an enclosed angle and a NaN stiffness */
static void test_short_run_refused(void **state)
{
    (void)state;
    weave w;
    make(&w, 0.0, 1.0, 10.0, 0.0, 0.0, 0.0);
    epsil_metrics_options o;
    epsil_metrics_defaults(&o);
    epsil_metrics m;
    epsil_error err = {0};
    const size_t i0 = 2250, n = 500;
    assert_true(epsil_metrics_compute(w.t + i0, w.a + i0, w.T + i0, w.ay + i0, w.v + i0, n, &o, &m, &err) < 0);
    assert_non_null(strstr(err.msg, "does not contain the manoeuvre"));
    assert_non_null(strstr(err.msg, "has 0 samples on the rising"));
    /* the whole weave (4 periods) still passes */
    err = (epsil_error){0};
    assert_int_equal(epsil_metrics_compute(w.t, w.a, w.T, w.ay, w.v, w.n, &o, &m, &err), 0);
    drop(&w);
}

/* the command on a CSV run: table, JSON, a missing column is a clear failure */
static void test_command(void **state)
{
    (void)state;
    weave w;
    make(&w, 0.1, 1.2, 18.0, 0.1, 0.0, 0.0);
    epsil_run_table *t = epsil_run_table_new();
    epsil_error err = {0};
    const char *names[4] = {"t_s", "sw_angle_rad", "sw_torque_Nm", "vehicle_speed_mps"};
    for (int c = 0; c < 4; c++)
        assert_true(epsil_run_table_add_column(t, names[c], &err) >= 0);
    for (size_t i = 0; i < w.n; i += 5) {
        double row[4] = {w.t[i], w.a[i], w.T[i], w.v[i]};
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    char dir[] = "/tmp/epsil_metrics_XXXXXX";
    assert_non_null(mkdtemp(dir));
    char run[256], js[256];
    snprintf(run, sizeof run, "%s/weave.csv", dir);
    snprintf(js, sizeof js, "%s/m.json", dir);
    assert_int_equal(epsil_run_write(t, run, &err), 0);
    char *a1[] = {"metrics", run, "--json", js};
    assert_int_equal(epsil_cmd_metrics(4, a1), 1); /* no lat_acc_mps2 */
    assert_true(access(js, F_OK) != 0);
    assert_true(epsil_run_table_add_column(t, "lat_acc_mps2", &err) >= 0);
    double *ay = epsil_run_table_column_mut(t, "lat_acc_mps2");
    for (size_t r = 0; r < t->nrows; r++)
        ay[r] = w.ay[5 * r];
    assert_int_equal(epsil_run_write(t, run, &err), 0);
    assert_int_equal(epsil_cmd_metrics(4, a1), 0);
    assert_true(access(js, F_OK) == 0);
    char *a2[] = {"metrics"};
    assert_int_equal(epsil_cmd_metrics(1, a2), 2);
    unlink(js);
    unlink(run);
    rmdir(dir);
    epsil_run_table_free(t);
    drop(&w);
}

/* on a run table: the first skip_s seconds (here a transient with a 100 N m torque offset) are
 * left out; what remains gives the closed-form values and the same numbers as the arrays */
static void test_table_skip(void **state)
{
    (void)state;
    const double T0 = 0.25, gT = 1.4, sens = 16.0;
    const size_t P = 1500; /* 1.5 s of prefix before t = 0 */
    weave w;
    make(&w, T0, gT, sens, 0.0, 0.0, 0.0);
    epsil_run_table *t = epsil_run_table_new();
    epsil_error err = {0};
    const char *names[5] = {"t_s", "sw_angle_rad", "sw_torque_Nm", "lat_acc_mps2", "vehicle_speed_mps"};
    for (int c = 0; c < 5; c++)
        assert_true(epsil_run_table_add_column(t, names[c], &err) >= 0);
    for (size_t k = 0; k < P; k++) {
        double row[5] = {-(double)(P - k) * 1e-3, 0.01, 100.0, 0.1, 5.0};
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    for (size_t i = 0; i < w.n; i++) {
        double row[5] = {w.t[i], w.a[i], w.T[i], w.ay[i], w.v[i]};
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    epsil_metrics_options o;
    epsil_metrics_defaults(&o);
    epsil_metrics m, ref;
    assert_int_equal(epsil_metrics_table(t, ((double)P - 0.5) * 1e-3, &o, &m, &err), 0);
    assert_int_equal(t->nrows, w.n);
    near(m.torque_at_0g_Nm, T0, 1e-9);
    near(m.on_centre_gradient_Nm_per_g, gT * G, 1e-8);
    near(m.speed_mean_mps, 27.8, 1e-9);
    assert_int_equal(epsil_metrics_compute(w.t, w.a, w.T, w.ay, w.v, w.n, &o, &ref, &err), 0);
    assert_true(m.torque_at_0g_Nm == ref.torque_at_0g_Nm && m.deadband_deg == ref.deadband_deg &&
                m.sensitivity_g_per_100deg == ref.sensitivity_g_per_100deg && m.n_branch[0] == ref.n_branch[0]);
    /* a run without the lateral acceleration is refused, naming the column */
    epsil_run_table *u = epsil_run_table_new();
    for (int c = 0; c < 3; c++)
        assert_true(epsil_run_table_add_column(u, names[c], &err) >= 0);
    err = (epsil_error){0};
    assert_true(epsil_metrics_table(u, 0.0, &o, &m, &err) < 0);
    assert_non_null(strstr(err.msg, "lat_acc_mps2"));
    epsil_run_table_free(u);
    epsil_run_table_free(t);
    drop(&w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_linear_weave),
        cmocka_unit_test(test_hysteresis_and_noise),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_short_run_refused),
        cmocka_unit_test(test_command),
        cmocka_unit_test(test_table_skip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
