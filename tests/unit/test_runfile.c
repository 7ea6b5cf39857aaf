/* Run files: CSV and HDF5 round trips, metadata, units, bad inputs named by line/column,
 * atomic writes, streaming writer, progress line. */
#include <errno.h>
#include <hdf5.h>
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

#include "core/clock.h"
#include "core/params.h"
#include "io/progress.h"
#include "io/runfile.h"

static char dir[256];

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof dir, "/tmp/epsil_test_runfile_XXXXXX");
    return mkdtemp(dir) ? 0 : -1;
}

static const char *path_in(const char *name)
{
    static char p[4][512];
    static int k;
    k = (k + 1) % 4;
    snprintf(p[k], sizeof p[k], "%s/%s", dir, name);
    return p[k];
}

static int exists(const char *p)
{
    return access(p, F_OK) == 0;
}

static const char *params_text = "[steering]\nI1_kgm2 = 0.03\nrp_m_per_rad = 0.0075\n"
                                 "# a comment with = and \\ backslash\n[assist]\nTmax_Nm = 60\n";

/* A run with every required column, values that need all their digits. */
static epsil_run_table *make_run(size_t n)
{
    epsil_error err = { 0 };
    epsil_run_table *t = epsil_run_table_new();
    for (size_t i = 0; epsil_run_required_columns[i]; i++)
        assert_true(epsil_run_table_add_column(t, epsil_run_required_columns[i], &err) >= 0);
    assert_true(epsil_run_table_add_column(t, "lat_acc_mps2", &err) >= 0);
    assert_true(epsil_run_table_add_column(t, "current_left_A", &err) >= 0);
    assert_true(epsil_run_table_add_column(t, "fsm_state", &err) >= 0);
    double row[10];
    for (size_t r = 0; r < n; r++) {
        double tt = 1000.0 + 0.001 * (double)r; /* a late start: t_s needs > 9 digits */
        row[0] = tt;
        for (int c = 1; c < 10; c++)
            row[c] = sin(0.37 * c + 1.234567891234 * tt) * pow(10.0, c - 4) / 3.0;
        row[9] = (double)(r % 11);
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    epsil_run_table_set_meta(t, "manoeuvre", "weave", &err);
    epsil_run_table_set_meta(t, "seed", "42", &err);
    epsil_run_table_set_meta(t, "build_rev", "abc123-dirty", &err);
    epsil_run_table_set_meta(t, "params", params_text, &err);
    return t;
}

/* value after printing with the writer's precision */
static double printed(const char *name, double v)
{
    char b[64];
    snprintf(b, sizeof b, strcmp(name, "t_s") == 0 ? "%.15g" : "%.9g", v);
    return strtod(b, NULL);
}

static void check_same(const epsil_run_table *a, const epsil_run_table *b, int exact)
{
    assert_int_equal(a->ncols, b->ncols);
    assert_int_equal(a->nrows, b->nrows);
    for (size_t c = 0; c < a->ncols; c++) {
        assert_string_equal(a->names[c], b->names[c]);
        for (size_t r = 0; r < a->nrows; r++) {
            double want = exact ? a->cols[c][r] : printed(a->names[c], a->cols[c][r]);
            if (b->cols[c][r] != want)
                fail_msg("column %s row %zu: %.17g != %.17g", a->names[c], r, b->cols[c][r], want);
        }
    }
    assert_string_equal(epsil_run_table_meta(b, "manoeuvre"), "weave");
    assert_string_equal(epsil_run_table_meta(b, "seed"), "42");
    assert_string_equal(epsil_run_table_meta(b, "build_rev"), "abc123-dirty");
    assert_string_equal(epsil_run_table_meta(b, "params"), params_text);
}

static void test_csv_round_trip(void **state)
{
    (void)state;
    epsil_run_table *t = make_run(3000), *u = NULL;
    epsil_error err = { 0 };
    const char *p = path_in("run.csv");
    assert_int_equal(epsil_run_write(t, p, &err), 0);
    assert_false(exists(path_in("run.csv.tmp")));
    assert_int_equal(epsil_run_read(p, &u, &err), 0);
    check_same(t, u, 0);
    assert_int_equal(epsil_run_validate(u, NULL, &err), 0);
    assert_true(fabs(epsil_run_table_dt(u) - 0.001) < 1e-12);
    /* the file format itself: metadata lines, then the header */
    FILE *f = fopen(p, "r");
    char line[256];
    assert_non_null(fgets(line, sizeof line, f));
    assert_string_equal(line, "# manoeuvre=weave\n");
    while (fgets(line, sizeof line, f) && line[0] == '#')
        ;
    assert_memory_equal(line, "t_s,sw_angle_rad,", 17);
    fclose(f);
    epsil_run_table_free(t);
    epsil_run_table_free(u);
}

static void read_attr(hid_t obj, const char *name, char *out, size_t len)
{
    hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
    assert_true(a >= 0);
    hid_t ft = H5Aget_type(a);
    size_t n = H5Tget_size(ft);
    assert_true(n < len);
    hid_t mt = H5Tcopy(H5T_C_S1);
    H5Tset_size(mt, n + 1);
    memset(out, 0, len);
    assert_true(H5Aread(a, mt, out) >= 0);
    H5Tclose(mt);
    H5Tclose(ft);
    H5Aclose(a);
}

static void test_hdf5_round_trip_and_units(void **state)
{
    (void)state;
    epsil_run_table *t = make_run(20000), *u = NULL;
    epsil_error err = { 0 };
    const char *p = path_in("run.h5");
    assert_int_equal(epsil_run_write(t, p, &err), 0);
    assert_false(exists(path_in("run.h5.tmp")));
    assert_int_equal(epsil_run_read(p, &u, &err), 0);
    check_same(t, u, 1); /* binary doubles: exact */
    /* read back with the HDF5 API itself */
    hid_t f = H5Fopen(p, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);
    static const struct { const char *col, *unit; } want[] = {
        { "t_s", "s" }, { "sw_angle_rad", "rad" }, { "sw_torque_Nm", "N.m" },
        { "rack_pos_m", "m" }, { "tierod_force_left_N", "N" }, { "vehicle_speed_mps", "m/s" },
        { "lat_acc_mps2", "m/s^2" }, { "current_left_A", "A" }, { "fsm_state", "1" },
    };
    char buf[512];
    for (size_t i = 0; i < sizeof want / sizeof want[0]; i++) {
        snprintf(buf, sizeof buf, "/run/%s", want[i].col);
        hid_t d = H5Dopen2(f, buf, H5P_DEFAULT);
        assert_true(d >= 0);
        read_attr(d, "unit", buf, sizeof buf);
        assert_string_equal(buf, want[i].unit);
        hid_t sp = H5Dget_space(d);
        assert_int_equal(H5Sget_simple_extent_npoints(sp), 20000);
        H5Sclose(sp);
        H5Dclose(d);
    }
    hid_t g = H5Gopen2(f, "/run", H5P_DEFAULT);
    read_attr(g, "manoeuvre", buf, sizeof buf);
    assert_string_equal(buf, "weave");
    read_attr(g, "params", buf, sizeof buf);
    assert_string_equal(buf, params_text);
    H5Gclose(g);
    H5Fclose(f);
    char ub[32];
    assert_string_equal(epsil_unit_of("k_stop_N_per_m", ub, sizeof ub), "N/m");
    assert_string_equal(epsil_unit_of("seq", ub, sizeof ub), "1");
    epsil_run_table_free(t);
    epsil_run_table_free(u);
}

/* Write text as a file, read it, expect failure with all `needles` in the message. */
static void expect_bad(const char *name, const char *text, const char *n1, const char *n2)
{
    const char *p = path_in(name);
    FILE *f = fopen(p, "w");
    fputs(text, f);
    fclose(f);
    epsil_run_table *t = NULL;
    epsil_error err = { 0 };
    int rc = epsil_run_read(p, &t, &err);
    if (rc == 0) {
        rc = epsil_run_validate(t, NULL, &err);
        epsil_run_table_free(t);
    } else {
        assert_null(t);
    }
    assert_true(rc < 0);
    if ((n1 && !strstr(err.msg, n1)) || (n2 && !strstr(err.msg, n2)))
        fail_msg("%s: message '%s' lacks '%s' / '%s'", name, err.msg, n1, n2 ? n2 : "");
    assert_non_null(strstr(err.msg, p)); /* names the file */
}

#define HDR "t_s,sw_angle_rad,sw_torque_Nm,rack_pos_m,tierod_force_left_N,tierod_force_right_N,vehicle_speed_mps\n"

static void test_bad_inputs(void **state)
{
    (void)state;
    expect_bad("missing.csv",
               "t_s,sw_angle_rad,sw_torque_Nm,rack_pos_m,tierod_force_left_N,vehicle_speed_mps\n"
               "0,0,0,0,0,0\n0.001,0,0,0,0,0\n0.002,0,0,0,0,0\n",
               "missing required column 'tierod_force_right_N'", NULL);
    expect_bad("nan.csv", "# seed=1\n" HDR "0,0,0,0,0,0,0\n0.001,0,0,nan,0,0,0\n0.002,0,0,0,0,0,0\n",
               ":4:4:", "'rack_pos_m' is NaN");
    expect_bad("inf.csv", HDR "0,0,0,0,0,0,0\n0.001,0,0,0,0,0,inf\n", ":3:7:",
               "'vehicle_speed_mps' is infinite");
    expect_bad("nonuniform.csv", HDR "0,0,0,0,0,0,0\n0.001,0,0,0,0,0,0\n0.002,0,0,0,0,0,0\n"
               "0.0045,0,0,0,0,0,0\n0.005,0,0,0,0,0,0\n0.006,0,0,0,0,0,0\n",
               ":5:1:", "not uniform");
    expect_bad("nonmono.csv", HDR "0,0,0,0,0,0,0\n0.001,0,0,0,0,0,0\n0.003,0,0,0,0,0,0\n"
               "0.002,0,0,0,0,0,0\n0.004,0,0,0,0,0,0\n",
               ":5:1:", "not increasing");
    expect_bad("empty.csv", "", "empty file", NULL);
    expect_bad("onlymeta.csv", "# seed=3\n\n", "empty file", NULL);
    expect_bad("noheaderdata.csv", HDR, "no data rows", NULL);
    expect_bad("short.csv", HDR "0,0,0,0,0,0,0\n", "too short", NULL);
    expect_bad("fields.csv", HDR "0,0,0,0,0,0,0\n0.001,0,0,0,0,0\n", ":3:", "6 fields");
    expect_bad("text.csv", HDR "0,0,0,0,0,0,0\n0.001,0,abc,0,0,0,0\n", ":3:3:",
               "'sw_torque_Nm': not a number");
    expect_bad("noheader.csv", "0,1,2\n0.001,1,2\n", ":1:1:", "header line expected");
    expect_bad("dup.csv", "t_s,a_m,a_m\n0,1,2\n0.001,1,2\n", ":1:3:", "duplicate column 'a_m'");
    expect_bad("binary.dat", "\x01\x02\x03garbage\x7f", "unknown file format", NULL);
    epsil_error err = { 0 };
    epsil_run_table *t = NULL;
    assert_true(epsil_run_read(path_in("does-not-exist.csv"), &t, &err) < 0);
    assert_non_null(strstr(err.msg, "does-not-exist.csv"));
    mkdir(path_in("isdir.csv"), 0755);
    err = (epsil_error){ 0 };
    assert_true(epsil_run_read(path_in("isdir.csv"), &t, &err) < 0);
    assert_non_null(strstr(err.msg, "is a directory"));
}

static void test_hdf5_bad_inputs(void **state)
{
    (void)state;
    epsil_error err = { 0 };
    /* an HDF5 file without /run */
    const char *p = path_in("norun.h5");
    hid_t f = H5Fcreate(p, H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    H5Fclose(f);
    epsil_run_table *t = NULL;
    assert_true(epsil_run_read(p, &t, &err) < 0);
    assert_non_null(strstr(err.msg, "/run"));
    /* NaN in a dataset: named by column and row */
    epsil_run_table *r = make_run(100);
    (void)f;
    r->cols[3][57] = NAN;
    p = path_in("nan.h5");
    assert_int_equal(epsil_run_write(r, p, &err), 0);
    err = (epsil_error){ 0 };
    /* read (the reader checks only the time axis), refused by the command that needs the column */
    assert_int_equal(epsil_run_read(p, &t, &err), 0);
    assert_true(epsil_run_validate(t, NULL, &err) < 0);
    assert_non_null(strstr(err.msg, "rack_pos_m"));
    assert_non_null(strstr(err.msg, "row 58"));
    epsil_run_table_free(t);
    t = NULL;
    /* unit attributes: another spelling of the same unit is fine, another unit is an error */
    r->cols[3][57] = 0.0;
    p = path_in("units.h5");
    assert_int_equal(epsil_run_write(r, p, &err), 0);
    f = H5Fopen(p, H5F_ACC_RDWR, H5P_DEFAULT);
    const struct { const char *ds, *unit; } set[] = { { "/run/sw_torque_Nm", "N m" },
                                                       { "/run/rack_pos_m", "mm" } };
    for (int i = 0; i < 2; i++) {
        hid_t d = H5Dopen2(f, set[i].ds, H5P_DEFAULT);
        H5Adelete(d, "unit");
        hid_t ty = H5Tcopy(H5T_C_S1);
        H5Tset_size(ty, strlen(set[i].unit));
        hid_t sp = H5Screate(H5S_SCALAR);
        hid_t a = H5Acreate2(d, "unit", ty, sp, H5P_DEFAULT, H5P_DEFAULT);
        H5Awrite(a, ty, set[i].unit);
        H5Aclose(a);
        H5Sclose(sp);
        H5Tclose(ty);
        H5Dclose(d);
    }
    H5Fclose(f);
    err = (epsil_error){ 0 };
    assert_true(epsil_run_read(p, &t, &err) < 0);
    assert_non_null(strstr(err.msg, "/run/rack_pos_m: unit mismatch"));
    assert_null(strstr(err.msg, "sw_torque"));
    epsil_run_table_free(r);
}

static void test_csv_tolerant_syntax(void **state)
{
    (void)state;
    /* CRLF, spaces around fields, a comment without '=', metadata after the header */
    const char *p = path_in("crlf.csv");
    FILE *f = fopen(p, "w");
    fputs("# written by hand\r\n# seed = 9\r\n t_s , x_m \r\n0, 1.5\r\n# note=mid\r\n"
          "0.01 ,2.5e-3\r\n\r\n0.02,-7\r\n", f);
    fclose(f);
    epsil_run_table *t = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_run_read(p, &t, &err), 0);
    assert_int_equal(t->nrows, 3);
    assert_string_equal(t->names[1], "x_m");
    assert_true(t->cols[1][1] == 2.5e-3 && t->cols[1][2] == -7.0);
    assert_string_equal(epsil_run_table_meta(t, "seed"), " 9");
    assert_string_equal(epsil_run_table_meta(t, "note"), "mid");
    assert_int_equal(t->row_line[2], 8);
    epsil_run_table_free(t);
}

static void test_params_metadata(void **state)
{
    (void)state;
    epsil_params p, q;
    epsil_params_defaults(&p);
    epsil_error err = { 0 };
    /* change one value to a non-default one inside its range */
    const epsil_param_desc *d = NULL;
    size_t n;
    const epsil_param_desc *tab = epsil_params_table(&n);
    for (size_t i = 0; i < n && !d; i++)
        if (tab[i].type == EPSIL_PARAM_DOUBLE && tab[i].hi > tab[i].lo)
            d = &tab[i];
    assert_non_null(d);
    char v[64];
    snprintf(v, sizeof v, "%.17g", d->lo + 0.37 * (d->hi - d->lo));
    assert_int_equal(epsil_params_set(&p, d->section, d->key, v, &err), 0);
    epsil_run_table *t = make_run(50);
    assert_int_equal(epsil_run_table_set_params(t, &p, &err), 0);
    assert_int_equal(epsil_run_table_stamp(t, &err), 0);
    const char *path = path_in("params.h5");
    assert_int_equal(epsil_run_write(t, path, &err), 0);
    epsil_run_table *u = NULL;
    assert_int_equal(epsil_run_read(path, &u, &err), 0);
    epsil_params_defaults(&q);
    assert_int_equal(epsil_run_table_get_params(u, &q, &err), 0);
    double a, b;
    assert_int_equal(epsil_params_get_double(&p, d->section, d->key, &a), 0);
    assert_int_equal(epsil_params_get_double(&q, d->section, d->key, &b), 0);
    assert_true(a == b);
    assert_string_equal(epsil_run_table_meta(u, "build_rev"), EPSIL_BUILD_REV);
    /* a broken parameter text names the run, not a temporary file */
    epsil_run_table_set_meta(u, "params", "[nosuchsection]\nx = 1\n", &err);
    err = (epsil_error){ 0 };
    assert_true(epsil_run_table_get_params(u, &q, &err) < 0);
    assert_non_null(strstr(err.msg, "params.h5#params"));
    epsil_run_table_free(t);
    epsil_run_table_free(u);
}

static void test_atomic_failure_leaves_nothing(void **state)
{
    (void)state;
    epsil_run_table *t = make_run(10);
    epsil_error err = { 0 };
    /* unwritable: a directory that does not exist, and a target that is a directory (the tmp
     * is written, the rename fails: the tmp must be removed) */
    assert_true(epsil_run_write(t, "/nonexistent-epsil-dir/run.csv", &err) < 0);
    assert_false(exists("/nonexistent-epsil-dir/run.csv.tmp"));
    const char *d = path_in("adir.csv");
    mkdir(d, 0755);
    err = (epsil_error){ 0 };
    assert_true(epsil_run_write_csv(t, d, &err) < 0);
    assert_non_null(strstr(err.msg, "adir.csv"));
    assert_false(exists(path_in("adir.csv.tmp")));
    const char *dh = path_in("adir.h5");
    mkdir(dh, 0755);
    err = (epsil_error){ 0 };
    assert_true(epsil_run_write_hdf5(t, dh, &err) < 0);
    assert_false(exists(path_in("adir.h5.tmp")));
    /* a read-only directory (effective only when not root) */
    const char *ro = path_in("ro");
    mkdir(ro, 0555);
    char pro[600];
    snprintf(pro, sizeof pro, "%s/run.csv", ro);
    if (geteuid() != 0) {
        err = (epsil_error){ 0 };
        assert_true(epsil_run_write(t, pro, &err) < 0);
        snprintf(pro, sizeof pro, "%s/run.csv.tmp", ro);
        assert_false(exists(pro));
    }
    epsil_run_table_free(t);
}

static void test_streaming_writer(void **state)
{
    (void)state;
    epsil_run_table *h = make_run(0);
    epsil_error err = { 0 };
    const char *p = path_in("stream.csv");
    epsil_run_csv_writer *w = epsil_run_csv_open(p, h, &err);
    assert_non_null(w);
    double row[10];
    for (int r = 0; r < 5000; r++) {
        row[0] = 0.001 * r;
        for (int c = 1; c < 10; c++)
            row[c] = c * 0.5 + r;
        assert_int_equal(epsil_run_csv_append(w, row, &err), 0);
    }
    assert_false(exists(p)); /* not visible until closed */
    assert_int_equal(epsil_run_csv_meta(w, "late_cycles", "3", &err), 0);
    assert_int_equal(epsil_run_csv_rows(w), 5000);
    assert_int_equal(epsil_run_csv_close(w, &err), 0);
    assert_false(exists(path_in("stream.csv.tmp")));
    epsil_run_table *u = NULL;
    assert_int_equal(epsil_run_read(p, &u, &err), 0);
    assert_int_equal(u->nrows, 5000);
    assert_int_equal(u->ncols, 10);
    assert_string_equal(epsil_run_table_meta(u, "late_cycles"), "3");
    assert_string_equal(epsil_run_table_meta(u, "params"), params_text);
    assert_true(u->cols[4][4999] == 4.0 * 0.5 + 4999);
    epsil_run_table_free(u);
    /* abort leaves nothing */
    const char *q = path_in("aborted.csv");
    w = epsil_run_csv_open(q, h, &err);
    epsil_run_csv_append(w, row, &err);
    epsil_run_csv_abort(w);
    assert_false(exists(q));
    assert_false(exists(path_in("aborted.csv.tmp")));
    epsil_run_table_free(h);
}

static void test_progress_rate_limit(void **state)
{
    (void)state;
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    /* not a terminal: plain lines, at most one a second (synthetic clock) */
    epsil_progress *p = epsil_progress_new_ex(f, "sim", 100.0, 0);
    int64_t t0 = epsil_now_ns();
    int printed = 0;
    for (int k = 1; k <= 50; k++) /* 5 s in 0.1 s steps */
        printed += epsil_progress_update_at(p, t0 + k * 100000000LL, 2.0 * k, "detail");
    assert_true(printed >= 4 && printed <= 5);
    epsil_progress_finish(p, "done %d", 7);
    fflush(f);
    int lines = 0;
    for (size_t i = 0; i < len; i++)
        lines += buf[i] == '\n';
    assert_int_equal(lines, printed + 1);
    assert_null(strchr(buf, '\r'));
    assert_non_null(strstr(buf, "100.0 %  done 7"));
    assert_non_null(strstr(buf, "sim  "));
    fclose(f);
    free(buf);
    /* a terminal: redrawn in place, about 4 Hz */
    buf = NULL;
    f = open_memstream(&buf, &len);
    p = epsil_progress_new_ex(f, "sim", 0.0, 1);
    t0 = epsil_now_ns();
    printed = 0;
    for (int k = 1; k <= 200; k++) /* 2 s in 10 ms steps */
        printed += epsil_progress_update_at(p, t0 + k * 10000000LL, k, "x");
    assert_true(printed >= 7 && printed <= 8);
    epsil_progress_finish(p, NULL);
    fflush(f);
    assert_non_null(strchr(buf, '\r'));
    assert_null(strstr(buf, "%")); /* no total, no percentage */
    fclose(f);
    free(buf);
}

/* A run of n rows at dt = 1 ms whose columns are linear in t (interpolation is then exact):
 * col a_m = 2 t + 1, b_N = -3 t. */
static epsil_run_table *linear_run(size_t n)
{
    epsil_error err = { 0 };
    epsil_run_table *t = epsil_run_table_new();
    assert_int_equal(epsil_run_table_add_column(t, "t_s", &err), 0);
    assert_int_equal(epsil_run_table_add_column(t, "a_m", &err), 1);
    assert_int_equal(epsil_run_table_add_column(t, "b_N", &err), 2);
    for (size_t r = 0; r < n; r++) {
        double ts = 0.001 * (double)r;
        double row[3] = { ts, 2.0 * ts + 1.0, -3.0 * ts };
        assert_int_equal(epsil_run_table_append_row(t, row, &err), 0);
    }
    return t;
}

/* Delete row r (a dropped sample). */
static void drop_row(epsil_run_table *t, size_t r)
{
    for (size_t c = 0; c < t->ncols; c++)
        memmove(t->cols[c] + r, t->cols[c] + r + 1, (t->nrows - r - 1) * sizeof(double));
    t->nrows--;
}

static void test_mask_time_faults(void **state)
{
    (void)state;
    epsil_error err = { 0 };
    /* 1000 rows, 3 dropped samples (rows 100, 500, 501) and one repeated time stamp: 5 faults,
     * 0.5 % -> masked: back to 1000 uniform rows, the filled rows on the lines (exact), counted */
    epsil_run_table *t = linear_run(1000);
    drop_row(t, 501);
    drop_row(t, 500);
    drop_row(t, 100);
    double rep[3] = { t->cols[0][700], 123.0, 456.0 };   /* a second sample with row 700's stamp */
    assert_int_equal(epsil_run_table_append_row(t, rep, &err), 0);
    for (size_t c = 0; c < 3; c++) {   /* move it to sit right after row 700 */
        double v = t->cols[c][t->nrows - 1];
        memmove(t->cols[c] + 702, t->cols[c] + 701, (t->nrows - 702) * sizeof(double));
        t->cols[c][701] = v;
    }
    assert_true(epsil_run_check_time(t, &err) < 0);   /* as it stands: refused */
    assert_int_equal(epsil_run_mask_time(t, EPSIL_RUN_MASK_MAX_SHARE, &err), 0);
    assert_int_equal(t->nrows, 1000);
    assert_int_equal(epsil_run_check_time(t, &err), 0);
    for (size_t r = 0; r < 1000; r++) {
        double ts = 0.001 * (double)r;
        assert_true(fabs(t->cols[0][r] - ts) < 1e-12);
        assert_true(fabs(t->cols[1][r] - (2.0 * ts + 1.0)) < 1e-12);
        assert_true(fabs(t->cols[2][r] + 3.0 * ts) < 1e-12);
    }
    assert_string_equal(epsil_run_table_meta(t, "masked_missing_rows"), "3");
    assert_string_equal(epsil_run_table_meta(t, "masked_repeated_rows"), "1");
    epsil_run_table_free(t);

    /* 20 dropped of 1000: 2 % > 1 %: refused, with the counts */
    t = linear_run(1000);
    for (size_t k = 0; k < 20; k++)
        drop_row(t, 10 + 40 * k);
    err = (epsil_error){ 0 };
    assert_true(epsil_run_mask_time(t, EPSIL_RUN_MASK_MAX_SHARE, &err) < 0);
    assert_non_null(strstr(err.msg, "not uniform"));
    assert_non_null(strstr(err.msg, "20 missing samples"));
    assert_non_null(strstr(err.msg, "more than the 1.00 %"));
    epsil_run_table_free(t);

    /* a clean run is left alone (no metadata added) */
    t = linear_run(100);
    assert_int_equal(epsil_run_mask_time(t, EPSIL_RUN_MASK_MAX_SHARE, &err), 0);
    assert_null(epsil_run_table_meta(t, "masked_missing_rows"));
    epsil_run_table_free(t);
}

static void test_read_masks_and_ignores_unused(void **state)
{
    (void)state;
    /* CSV: 300 rows, row 150 missing, a NaN in current_left_A (no command below uses it) */
    const char *p = path_in("gap.csv");
    FILE *f = fopen(p, "w");
    fputs("t_s,sw_angle_rad,sw_torque_Nm,rack_pos_m,tierod_force_left_N,tierod_force_right_N,"
          "vehicle_speed_mps,current_left_A\n", f);
    for (int r = 0; r < 300; r++) {
        if (r == 150)
            continue;
        fprintf(f, "%.15g,%g,0,0,0,0,20,%s\n", 0.001 * r, 0.5 * r, r == 30 ? "nan" : "1");
    }
    fclose(f);
    epsil_run_table *t = NULL;
    epsil_error err = { 0 };
    if (epsil_run_read(p, &t, &err) < 0)
        fail_msg("%s", err.msg);
    assert_int_equal(t->nrows, 300);
    assert_true(fabs(epsil_run_table_column(t, "sw_angle_rad")[150] - 75.0) < 1e-9);   /* (74.5 + 75.5) / 2 */
    assert_string_equal(epsil_run_table_meta(t, "masked_missing_rows"), "1");
    assert_int_equal(epsil_run_validate(t, NULL, &err), 0);   /* the required columns: clean */
    static const char *const uses_current[] = { "t_s", "current_left_A", NULL };
    assert_true(epsil_run_validate(t, uses_current, &err) < 0);
    assert_non_null(strstr(err.msg, "'current_left_A' is NaN"));
    assert_non_null(strstr(err.msg, ":32:8:"));   /* file line 32 (header + row 30), column 8 */
    epsil_run_table_free(t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_csv_round_trip),
        cmocka_unit_test(test_hdf5_round_trip_and_units),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_hdf5_bad_inputs),
        cmocka_unit_test(test_mask_time_faults),
        cmocka_unit_test(test_read_masks_and_ignores_unused),
        cmocka_unit_test(test_csv_tolerant_syntax),
        cmocka_unit_test(test_params_metadata),
        cmocka_unit_test(test_atomic_failure_leaves_nothing),
        cmocka_unit_test(test_streaming_writer),
        cmocka_unit_test(test_progress_rate_limit),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
