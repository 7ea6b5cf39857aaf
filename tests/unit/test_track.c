/* Track centre lines: the four shipped circuits load, are closed, and their polyline lengths
 * match the published circuit lengths (Monza 5793 m, Spa 7004 m, Nuerburgring GP 5148 m,
 * Brands Hatch GP 3908 m) within 1 %; the total turning of a closed simple curve is 2 pi; a
 * synthetic circle gives curvature 1/R and length 2 pi R; nearest-point queries return the arc
 * length and the signed lateral offset; a bad row is an error naming file:line. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "model/track.h"

#define assert_double_equal(a, b, tol)                                                           \
    do {                                                                                         \
        const double a_ = (a), b_ = (b), t_ = (tol);                                             \
        if (!(fabs(a_ - b_) <= t_))                                                              \
            print_error("%s = %.12g, %s = %.12g, tol %.3g\n", #a, a_, #b, b_, t_);               \
        assert_true(fabs(a_ - b_) <= t_);                                                        \
    } while (0)

static double turning(const epsil_track *t)
{
    double sum = 0;
    for (int i = 0; i < t->n; i++) {
        const int ip = (i + 1) % t->n, im = (i + t->n - 1) % t->n;
        const double sp = ip == 0 ? t->length_m : t->s_m[ip];
        const double sm = im == t->n - 1 && i == 0 ? t->s_m[im] - t->length_m : t->s_m[im];
        sum += t->kappa_per_m[i] * 0.5 * (sp - sm);
    }
    return sum;
}

static void circuits(void **state)
{
    (void)state;
    const struct { const char *name; double len; } c[] = {
        { "Monza", 5793 }, { "Spa", 7004 }, { "Nuerburgring", 5148 }, { "BrandsHatch", 3908 } };
    for (int k = 0; k < 4; k++) {
        char path[512];
        snprintf(path, sizeof path, "%s/data/tracks/%s.csv", EPSIL_SOURCE_ROOT, c[k].name);
        epsil_track *t = NULL;
        epsil_error err = { 0 };
        int rc = epsil_track_load(path, 0, &t, &err);
        if (rc < 0)
            print_error("%s\n", err.msg);
        assert_int_equal(rc, 0);
        assert_string_equal(t->name, c[k].name);
        print_message("%s: %d points, length %.1f m (published %.0f m, %+.2f %%)\n", c[k].name, t->n,
                      t->length_m, c[k].len, 100 * (t->length_m / c[k].len - 1));
        assert_double_equal(t->length_m, c[k].len, 0.01 * c[k].len);
        /* closed: the closing gap is an ordinary spacing */
        const double gap = hypot(t->x_m[0] - t->x_m[t->n - 1], t->y_m[0] - t->y_m[t->n - 1]);
        assert_true(gap < 1.5 * t->length_m / t->n);
        /* total turning of a simple closed curve: +-2 pi (exact for the raw curvature) */
        assert_double_equal(fabs(turning(t)), 2 * M_PI, 1e-9);
        epsil_track_free(t);
        assert_int_equal(epsil_track_load(path, 5.0, &t, &err), 0);
        assert_double_equal(fabs(turning(t)), 2 * M_PI, 0.01 * 2 * M_PI);
        /* widths positive */
        for (int i = 0; i < t->n; i++)
            assert_true(t->w_left_m[i] > 1 && t->w_right_m[i] > 1);
        epsil_track_free(t);
    }
}

static const char *write_circle(double R, int n, double w)
{
    static char path[128];
    snprintf(path, sizeof path, "/tmp/epsil_test_track_%d.csv", (int)getpid());
    FILE *f = fopen(path, "w");
    fprintf(f, "# x_m,y_m,w_tr_right_m,w_tr_left_m\n");
    for (int i = 0; i < n; i++) {
        const double th = 2 * M_PI * i / n;
        fprintf(f, "%.9f,%.9f,%.3f,%.3f\n", R * cos(th), R * sin(th), w, w);
    }
    fclose(f);
    return path;
}

static void circle(void **state)
{
    (void)state;
    const double R = 50;
    const int n = 400;
    const char *p = write_circle(R, n, 4);
    epsil_track *t = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_track_load(p, 5.0, &t, &err), 0);
    assert_double_equal(t->length_m, 2 * M_PI * R, 1e-4 * R); /* chord sum: 2 n R sin(pi/n) */
    for (int i = 0; i < n; i++)
        assert_double_equal(t->kappa_per_m[i], 1 / R, 1e-4 / R);
    /* nearest point: 3 m inside (left of a counter-clockwise circle) at angle 1 rad */
    epsil_track_point q;
    const double th = 1.0, d = 3.0;
    epsil_track_nearest(t, (R - d) * cos(th), (R - d) * sin(th), -1, &q);
    assert_double_equal(q.lateral_m, d, 0.01);
    assert_double_equal(q.s_m, th * R, 0.05);
    /* with a hint, and outside (right) */
    epsil_track_nearest(t, (R + d) * cos(th), (R + d) * sin(th), q.seg, &q);
    assert_double_equal(q.lateral_m, -d, 0.01);
    /* arc-length interpolation wraps */
    epsil_track_point a, b;
    epsil_track_at(t, 10.0, &a);
    epsil_track_at(t, 10.0 + 3 * t->length_m, &b);
    assert_double_equal(a.x_m, b.x_m, 1e-9);
    epsil_track_at(t, 10.0 - t->length_m, &b);
    assert_double_equal(a.y_m, b.y_m, 1e-9);
    assert_double_equal(a.heading_rad, 10.0 / R + M_PI / 2, 0.01);
    epsil_track_free(t);
    unlink(p);
}

static void bad_files(void **state)
{
    (void)state;
    const char *rows[] = { "1.0,2.0,3.0\n", "a,b,c,d\n", "1,2,3,4,5\n", "1,2,-3,4\n" };
    for (int k = 0; k < 4; k++) {
        char path[128];
        snprintf(path, sizeof path, "/tmp/epsil_test_track_bad_%d.csv", (int)getpid());
        FILE *f = fopen(path, "w");
        fprintf(f, "# x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,5,5\n10,0,5,5\n%s20,5,5,5\n", rows[k]);
        fclose(f);
        epsil_track *t = NULL;
        epsil_error err = { 0 };
        assert_int_equal(epsil_track_load(path, 0, &t, &err), -EINVAL);
        char want[160];
        snprintf(want, sizeof want, "%s:4:", path);
        if (!strstr(err.msg, want))
            print_error("got '%s'\n", err.msg);
        assert_non_null(strstr(err.msg, want));
        unlink(path);
    }
    epsil_track *t = NULL;
    epsil_error err = { 0 };
    assert_true(epsil_track_load("/nonexistent/Nowhere.csv", 0, &t, &err) < 0);
    assert_non_null(strstr(err.msg, "/nonexistent/Nowhere.csv"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(circuits),
        cmocka_unit_test(circle),
        cmocka_unit_test(bad_files),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
