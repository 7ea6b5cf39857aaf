/* Plots: PNG signature and size, atomic writes, large series. */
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

#include "io/plot.h"
#include "signal/stats.h"

static char dir[256];

static int setup(void **state)
{
    (void)state;
    const char *keep = getenv("EPSIL_PLOT_DIR"); /* set it to look at the pictures */
    if (keep) {
        snprintf(dir, sizeof dir, "%s", keep);
        mkdir(dir, 0755);
        return 0;
    }
    snprintf(dir, sizeof dir, "/tmp/epsil_test_plot_XXXXXX");
    return mkdtemp(dir) ? 0 : -1;
}

static void read_png_header(const char *path, uint32_t *w, uint32_t *h)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    unsigned char b[24];
    assert_int_equal(fread(b, 1, 24, f), 24);
    fclose(f);
    static const unsigned char sig[8] = { 0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n' };
    assert_memory_equal(b, sig, 8);
    assert_memory_equal(b + 12, "IHDR", 4);
    *w = (uint32_t)b[16] << 24 | (uint32_t)b[17] << 16 | (uint32_t)b[18] << 8 | b[19];
    *h = (uint32_t)b[20] << 24 | (uint32_t)b[21] << 16 | (uint32_t)b[22] << 8 | b[23];
}

static void test_line_png_size(void **state)
{
    (void)state;
    enum { N = 200000 };
    double *t = malloc(N * sizeof(double)), *a = malloc(N * sizeof(double)),
           *b = malloc(N * sizeof(double));
    srand(1);
    for (int i = 0; i < N; i++) {
        t[i] = i * 1e-3;
        a[i] = 800.0 * sin(2 * M_PI * 0.5 * t[i]);
        b[i] = a[i] + 40.0 * ((double)rand() / RAND_MAX - 0.5);
    }
    epsil_plot *p = epsil_plot_new(900, 500);
    assert_non_null(p);
    epsil_plot_title(p, "Tie-rod force, 200k points");
    epsil_plot_labels(p, "time [s]", "force [N]");
    assert_true(epsil_plot_line(p, t, a, N, "target") >= 0);
    assert_true(epsil_plot_line(p, t, b, N, "load cell") >= 0);
    char path[512];
    snprintf(path, sizeof path, "%s/line.png", dir);
    epsil_error err = { 0 };
    assert_int_equal(epsil_plot_write(p, path, &err), 0);
    epsil_plot_free(p);
    uint32_t w, h;
    read_png_header(path, &w, &h);
    assert_int_equal(w, 900);
    assert_int_equal(h, 500);
    char tmp[600];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    assert_int_not_equal(access(tmp, F_OK), 0);
    free(t);
    free(a);
    free(b);
}

static double gauss(unsigned *s)
{
    double u1 = (rand_r(s) + 1.0) / (RAND_MAX + 2.0), u2 = (rand_r(s) + 1.0) / (RAND_MAX + 2.0);
    return sqrt(-2 * log(u1)) * cos(2 * M_PI * u2);
}

static void test_scatter_and_histogram(void **state)
{
    (void)state;
    enum { N = 50000 };
    unsigned seed = 7;
    double *x = malloc(N * sizeof(double)), *y = malloc(N * sizeof(double));
    for (int i = 0; i < N; i++) {
        x[i] = 3.0 * gauss(&seed);
        y[i] = 0.01 * x[i] + 0.02 * gauss(&seed);
    }
    epsil_plot *p = epsil_plot_new(640, 480);
    epsil_plot_title(p, "Scatter with fit");
    epsil_plot_labels(p, "rack acceleration [m/s^2]", "relative error [-]");
    assert_true(epsil_plot_scatter(p, x, y, N, "left") >= 0);
    assert_true(epsil_plot_fit_line(p, 0.01, 0.0, "fit: 0.01 s^2/m") >= 0);
    char path[512];
    snprintf(path, sizeof path, "%s/scatter.png", dir);
    epsil_error err = { 0 };
    assert_int_equal(epsil_plot_write(p, path, &err), 0);
    epsil_plot_free(p);
    uint32_t w, h;
    read_png_header(path, &w, &h);
    assert_int_equal(w, 640);
    assert_int_equal(h, 480);

    double dens[40];
    epsil_histogram_pdf(y, N, -0.1, 0.1, 40, dens, NULL);
    epsil_moments m;
    epsil_moments_compute(y, N, &m);
    double xs[200], ys[200];
    for (int i = 0; i < 200; i++) {
        xs[i] = -0.1 + 0.2 * i / 199.0;
        ys[i] = epsil_normal_pdf(xs[i], m.mean, m.sigma);
    }
    p = epsil_plot_new(700, 450);
    epsil_plot_title(p, "PDF of the relative error");
    epsil_plot_labels(p, "relative error [-]", "probability density [1/-]");
    assert_true(epsil_plot_histogram(p, -0.1, 0.1, dens, 40, "PDF (eq. 20)") >= 0);
    int s = epsil_plot_line(p, xs, ys, 200, "normal fit (eq. 21)");
    epsil_plot_style(p, s, 3, 0, 2.0);
    snprintf(path, sizeof path, "%s/hist.svg", dir);
    assert_int_equal(epsil_plot_write(p, path, &err), 0);
    snprintf(path, sizeof path, "%s/hist.png", dir);
    assert_int_equal(epsil_plot_write(p, path, &err), 0);
    epsil_plot_free(p);
    read_png_header(path, &w, &h);
    assert_int_equal(w, 700);
    assert_int_equal(h, 450);
    free(x);
    free(y);
}

static void test_bad_path_leaves_nothing(void **state)
{
    (void)state;
    double y[3] = { 1, 2, 3 };
    epsil_plot *p = epsil_plot_new(300, 200);
    epsil_plot_line(p, NULL, y, 3, NULL);
    epsil_error err = { 0 };
    /* the target is a directory: rename fails, the tmp must go */
    assert_true(epsil_plot_write(p, dir, &err) < 0);
    assert_true(strlen(err.msg) > 0);
    char tmp[600];
    snprintf(tmp, sizeof tmp, "%s.tmp", dir);
    assert_int_not_equal(access(tmp, F_OK), 0);
    err = (epsil_error){ 0 };
    assert_true(epsil_plot_write(p, "/nonexistent-dir/x.png", &err) < 0);
    epsil_plot_free(p);
    assert_null(epsil_plot_new(10, 10));
}

/* fontconfig (under cairo's text) keeps process-lifetime caches that LeakSanitizer reports */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libfontconfig.so\nleak:libcairo.so\n";
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_line_png_size),
        cmocka_unit_test(test_scatter_and_histogram),
        cmocka_unit_test(test_bad_path_leaves_nothing),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
