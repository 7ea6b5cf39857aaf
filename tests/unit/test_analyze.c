/* Force-tracking analysis on a synthetic run whose error is known in closed form:
 * load cell = target - k M a + noise, so e = k a + noise/M (eq. 19, M = max|target|). */
#include <cjson/cJSON.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#include "analysis/analyze.h"
#include "io/runfile.h"

static uint64_t rng = 1;
static double uniform01(void)
{
    rng ^= rng >> 12;
    rng ^= rng << 25;
    rng ^= rng >> 27;
    return ((rng * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0) + 0x1p-54;
}
static double gauss(void)
{
    return sqrt(-2.0 * log(uniform01())) * cos(2.0 * M_PI * uniform01());
}

/* rack: two sines, whole periods in the run; target peaks exactly on a sample */
static const double FS = 1000.0, T = 20.0;
static const double A1 = 0.03, F1 = 0.5, A2 = 0.005, F2 = 3.0;
static const double M = 3000.0, K_REL = 0.02, NOISE_N = 15.0;

static double w1(void) { return 2 * M_PI * F1; }
static double w2(void) { return 2 * M_PI * F2; }
static double amax(void) { return A1 * w1() * w1() + A2 * w2() * w2(); }

static epsil_run_table *synthetic(double noise_N, uint64_t seed)
{
    epsil_error err = { 0 };
    epsil_run_table *t = epsil_run_table_new();
    const char *cols[] = { "t_s", "rack_pos_m", "force_target_left_N", "force_target_right_N",
                           "tierod_force_left_N", "tierod_force_right_N" };
    for (int c = 0; c < 6; c++)
        assert_true(epsil_run_table_add_column(t, cols[c], &err) >= 0);
    size_t n = (size_t)(T * FS);
    double k = K_REL / amax();
    rng = seed;
    for (size_t i = 0; i < n; i++) {
        double tt = (double)i / FS;
        double x = A1 * sin(w1() * tt) + A2 * sin(w2() * tt);
        double a = -A1 * w1() * w1() * sin(w1() * tt) - A2 * w2() * w2() * sin(w2() * tt);
        double tl = M * sin(w1() * tt), tr = -0.8 * M * sin(w1() * tt + 0.4);
        double row[6] = { tt, x, tl, tr, tl - k * M * a + noise_N * gauss(),
                          tr - 0.5 * k * (0.8 * M) * a + noise_N * gauss() };
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    return t;
}

/* eq. 19 on the raw channels: these tests check the algebra against closed forms; the default
 * 30 Hz force low-pass (thesis 5.1) is checked in test_filter_removes_noise */
static int analyze_raw(const epsil_run_table *t, epsil_analyze_result *r, epsil_error *err)
{
    epsil_analyze_options o;
    epsil_analyze_defaults(&o);
    o.force_cutoff_Hz = 0.0;
    return epsil_analyze_table_opts(t, &o, r, err);
}

static void test_filter_removes_noise(void **state)
{
    (void)state;
    /* white load-cell noise at 1 kHz and no tracking error otherwise: the 30 Hz zero-phase
     * filter (|H|^2 of a 2nd-order Butterworth: equivalent noise bandwidth below 2 fc) leaves
     * at most sqrt(2 * 30 / 500) of the raw sigma */
    epsil_run_table *t = synthetic(NOISE_N, 7);
    double *lc = epsil_run_table_column_mut(t, "tierod_force_left_N");
    const double *tg = epsil_run_table_column(t, "force_target_left_N");
    rng = 99;
    for (size_t i = 0; i < t->nrows; i++)
        lc[i] = tg[i] + NOISE_N * gauss();
    epsil_analyze_result raw, filt;
    epsil_error err = { 0 };
    assert_int_equal(analyze_raw(t, &raw, &err), 0);
    assert_int_equal(epsil_analyze_table(t, &filt, &err), 0);
    assert_true(filt.left.sigma < sqrt(2.0 * 30.0 / 500.0) * raw.left.sigma);
    assert_true(filt.left.sigma > 0.1 * raw.left.sigma);
    epsil_run_table_free(t);
}

static void test_known_inertia_error(void **state)
{
    (void)state;
    epsil_run_table *t = synthetic(NOISE_N, 2024);
    epsil_analyze_result r;
    epsil_error err = { 0 };
    assert_int_equal(analyze_raw(t, &r, &err), 0);
    double k = K_REL / amax();
    double var_a = 0.5 * (pow(A1 * w1() * w1(), 2) + pow(A2 * w2() * w2(), 2));
    double var_x = 0.5 * (A1 * A1 + A2 * A2);
    double cov_ax = -0.5 * (A1 * A1 * w1() * w1() + A2 * A2 * w2() * w2());
    double var_v = 0.5 * (pow(A1 * w1(), 2) + pow(A2 * w2(), 2));
    /* left: e = k a + n/M */
    double sig_l = sqrt(k * k * var_a + pow(NOISE_N / M, 2));
    assert_int_equal(r.samples, 20000);
    assert_true(fabs(r.duration_s - 20.0) < 1e-9);
    assert_true(fabs(r.left.max_target_N - M) < 1e-9);
    /* tolerance: 0.5 % for filtering and differencing, plus 4 standard errors of a least-squares
     * slope for noise sigma_n / M on a regressor of variance var_a (N samples) */
    double N = T * FS, se_l = (NOISE_N / M) / sqrt(N * var_a);
    assert_true(fabs(r.left.slope_vs_acc - k) < 0.005 * k + 4 * se_l);
    assert_true(fabs(r.left.inertia_kg - k * M) < (0.005 * k + 4 * se_l) * M);
    assert_true(fabs(r.left.sigma - sig_l) < 0.01 * sig_l);
    assert_true(fabs(r.left.mean) < 0.02 * sig_l);
    assert_true(fabs(r.left.skewness) < 0.05);
    assert_true(fabs(r.left.slope_vs_pos - k * cov_ax / var_x) <
                0.005 * fabs(k * cov_ax / var_x) + 4 * (NOISE_N / M) / sqrt(N * var_x));
    /* speed is orthogonal to acceleration over whole periods: no slope vs speed */
    assert_true(fabs(r.left.slope_vs_vel) * sqrt(var_v) < 0.01 * sig_l);
    /* right: half the relative inertia error, target amplitude 0.8 M (its max is sampled
     * within (2 pi F1 / FS)^2 / 2 of the peak) */
    double Mr = 0.8 * M;
    assert_true(fabs(r.right.max_target_N - Mr) < 1e-4 * Mr);
    double se_r = (NOISE_N / Mr) / sqrt(N * var_a);
    assert_true(fabs(r.right.slope_vs_acc - 0.5 * k) < 0.005 * 0.5 * k + 4 * se_r);
    double sig_r = sqrt(0.25 * k * k * var_a + pow(NOISE_N / Mr, 2));
    assert_true(fabs(r.right.sigma - sig_r) < 0.01 * sig_r);
    assert_true(fabs(r.right.inertia_kg - 0.5 * k * Mr) < (0.005 * 0.5 * k + 4 * se_r) * Mr);
    /* no delay was built in */
    assert_true(fabs(r.left.lag_s) < 1.5 / FS);
    epsil_run_table_free(t);
}

static void test_perfect_tracking(void **state)
{
    (void)state;
    epsil_run_table *t = synthetic(0.0, 1);
    /* load cell = target exactly */
    double *l = epsil_run_table_column_mut(t, "tierod_force_left_N");
    const double *tl = epsil_run_table_column(t, "force_target_left_N");
    memcpy(l, tl, t->nrows * sizeof(double));
    epsil_analyze_result r;
    epsil_error err = { 0 };
    assert_int_equal(analyze_raw(t, &r, &err), 0);
    assert_true(r.left.sigma == 0.0 && r.left.mean == 0.0);
    assert_true(r.left.slope_vs_acc == 0.0 && r.left.inertia_kg == 0.0);
    epsil_run_table_free(t);
}

static void test_outputs(void **state)
{
    (void)state;
    char dir[] = "/tmp/epsil_test_analyze_XXXXXX";
    assert_non_null(mkdtemp(dir));
    epsil_run_table *t = synthetic(NOISE_N, 7);
    epsil_analyze_result r;
    epsil_error err = { 0 };
    assert_int_equal(analyze_raw(t, &r, &err), 0);
    char plots[256], json[256];
    const char *keep = getenv("EPSIL_PLOT_DIR");
    snprintf(plots, sizeof plots, "%s", keep ? keep : dir);
    if (!keep)
        snprintf(plots, sizeof plots, "%s/plots", dir);
    assert_int_equal(epsil_analyze_plots(t, NULL, &r, plots, &err), 0);
    const char *names[] = { "forces", "error_time", "error_pdf", "error_normal_left", "error_normal_right",
                            "error_vs_pos", "error_vs_vel", "error_vs_acc" };
    for (int i = 0; i < 8; i++) {
        char p[400];
        snprintf(p, sizeof p, "%s/%s.png", plots, names[i]);
        assert_int_equal(access(p, F_OK), 0);
    }
    snprintf(json, sizeof json, "%s/a.json", dir);
    assert_int_equal(epsil_analyze_write_json(&r, json, &err), 0);
    FILE *f = fopen(json, "r");
    char buf[8192];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = 0;
    fclose(f);
    cJSON *root = cJSON_Parse(buf);
    assert_non_null(root);
    cJSON *left = cJSON_GetObjectItem(cJSON_GetObjectItem(root, "relative_error"), "left");
    const char *keys[] = { "mean", "sigma", "skewness", "slope_vs_pos", "slope_vs_vel",
                           "slope_vs_acc" };
    for (int i = 0; i < 6; i++)
        assert_true(cJSON_IsNumber(cJSON_GetObjectItem(left, keys[i])));
    assert_true(fabs(cJSON_GetObjectItem(left, "sigma")->valuedouble - r.left.sigma) <= 1e-12 * r.left.sigma);
    assert_true(cJSON_GetObjectItem(root, "samples")->valuedouble == 20000);
    assert_true(cJSON_IsObject(cJSON_GetObjectItem(cJSON_GetObjectItem(root, "relative_error"), "right")));
    assert_true(fabs(cJSON_GetObjectItem(root, "duration_s")->valuedouble - 20.0) < 1e-9);
    cJSON_Delete(root);
    /* plots into a path that is a file: error, nothing created */
    err = (epsil_error){ 0 };
    assert_true(epsil_analyze_plots(t, NULL, &r, json, &err) < 0);
    assert_non_null(strstr(err.msg, "not a directory"));
    epsil_run_table_free(t);
}

static void test_bad_input(void **state)
{
    (void)state;
    epsil_run_table *t = synthetic(0.0, 1);
    epsil_analyze_result r;
    epsil_error err = { 0 };
    /* target zero throughout: eq. 19 undefined */
    double *tr = epsil_run_table_column_mut(t, "force_target_right_N");
    memset(tr, 0, t->nrows * sizeof(double));
    assert_true(analyze_raw(t, &r, &err) < 0);
    assert_non_null(strstr(err.msg, "force_target_right_N"));
    epsil_run_table_free(t);
    /* missing column */
    t = epsil_run_table_new();
    epsil_run_table_add_column(t, "t_s", &err);
    epsil_run_table_add_column(t, "rack_pos_m", &err);
    double row[2] = { 0, 0 };
    for (int i = 0; i < 100; i++) {
        row[0] = i * 0.001;
        epsil_run_table_append_row(t, row, &err);
    }
    err = (epsil_error){ 0 };
    assert_true(analyze_raw(t, &r, &err) < 0);
    assert_non_null(strstr(err.msg, "missing required column 'force_target_left_N'"));
    epsil_run_table_free(t);
}

/* fontconfig (under cairo's text) keeps process-lifetime caches that LeakSanitizer reports */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libfontconfig.so\nleak:libcairo.so\n";
}

/* --from S: only the rows from t_s = S on. A run whose load cell is 200 N short during its first
 * 2 s (an arming transient) and then off by 10 sin(2 pi 7 t) N: from 2 s on, over 14 whole periods,
 * e has mean 0 and population sigma (10 / sqrt 2) / max|target|, with max|target| = 1500 N in the
 * window (1000 + 500 sin(2 pi t) peaks at t = 2.25 s); over the whole run the transient dominates. */
static void test_from_window(void **state)
{
    (void)state;
    epsil_error err = { 0 };
    epsil_run_table *t = epsil_run_table_new();
    const char *cols[] = { "t_s", "rack_pos_m", "force_target_left_N", "force_target_right_N",
                           "tierod_force_left_N", "tierod_force_right_N" };
    for (int c = 0; c < 6; c++)
        assert_true(epsil_run_table_add_column(t, cols[c], &err) >= 0);
    for (size_t i = 0; i < 4000; i++) {
        double tt = (double)i / 1000.0;
        double tg = 1000.0 + 500.0 * sin(2 * M_PI * tt);
        double d = tt < 2.0 - 1e-9 ? 200.0 : 10.0 * sin(2 * M_PI * 7.0 * tt);
        double row[6] = { tt, 0.01 * sin(2 * M_PI * tt), tg, tg, tg - d, tg - d };
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    epsil_analyze_options o;
    epsil_analyze_defaults(&o);
    o.force_cutoff_Hz = 0.0;
    epsil_analyze_result whole, win;
    assert_int_equal(epsil_analyze_table_opts(t, &o, &whole, &err), 0);
    o.from_s = 2.0;
    assert_int_equal(epsil_analyze_table_opts(t, &o, &win, &err), 0);
    assert_int_equal(win.samples, 2000);
    assert_true(fabs(win.from_s - 2.0) < 1e-12);
    assert_true(fabs(win.left.mean) < 1e-9);
    assert_true(fabs(win.left.sigma - 10.0 / sqrt(2.0) / 1500.0) < 1e-6);
    assert_true(fabs(win.right.sigma - win.left.sigma) < 1e-12);
    assert_true(fabs(win.left.max_target_N - 1500.0) < 1e-6);
    assert_true(whole.left.sigma > 10.0 * win.left.sigma);
    assert_int_equal(whole.samples, 4000);
    assert_true(whole.from_s == 0.0);
    /* a window with fewer than 16 rows is refused, naming where the run ends */
    o.from_s = 3.995;
    assert_int_equal(epsil_analyze_table_opts(t, &o, &win, &err), -EINVAL);
    assert_non_null(strstr(err.msg, "3.999"));
    epsil_run_table_free(t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_known_inertia_error),
        cmocka_unit_test(test_filter_removes_noise),
        cmocka_unit_test(test_perfect_tracking),
        cmocka_unit_test(test_outputs),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_from_window),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
