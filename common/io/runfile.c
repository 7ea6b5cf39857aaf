/* Run table in memory, units from names, checks shared by the readers, atomic commit. */
#include "io/runfile.h"
#include "io/recording.h"
#include "io/runfile_priv.h"
#include "signal/stats.h"
#include "core/params.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

const char *const epsil_run_required_columns[] = {
    "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m", "tierod_force_left_N",
    "tierod_force_right_N", "vehicle_speed_mps", NULL,
};

epsil_run_table *epsil_run_table_new(void)
{
    return calloc(1, sizeof(epsil_run_table));
}

void epsil_run_table_free(epsil_run_table *t)
{
    if (!t)
        return;
    for (size_t c = 0; c < t->ncols; c++) {
        free(t->names[c]);
        free(t->cols[c]);
    }
    for (size_t i = 0; i < t->nmeta; i++) {
        free(t->meta_keys[i]);
        free(t->meta_vals[i]);
    }
    free(t->names);
    free(t->cols);
    free(t->meta_keys);
    free(t->meta_vals);
    free(t->source);
    free(t->row_line);
    free(t);
}

int epsil_run_table_find(const epsil_run_table *t, const char *name)
{
    for (size_t c = 0; c < t->ncols; c++)
        if (strcmp(t->names[c], name) == 0)
            return (int)c;
    return -1;
}

const double *epsil_run_table_column(const epsil_run_table *t, const char *name)
{
    int c = epsil_run_table_find(t, name);
    return c < 0 ? NULL : t->cols[c];
}

double *epsil_run_table_column_mut(epsil_run_table *t, const char *name)
{
    int c = epsil_run_table_find(t, name);
    return c < 0 ? NULL : t->cols[c];
}

/* Make room for `rows` rows in every column (and row_line if present). */
static int reserve_rows(epsil_run_table *t, size_t rows, epsil_error *err)
{
    if (rows <= t->cap_rows)
        return 0;
    size_t cap = t->cap_rows ? t->cap_rows : 1024;
    while (cap < rows)
        cap *= 2;
    for (size_t c = 0; c < t->ncols; c++) {
        double *p = realloc(t->cols[c], cap * sizeof(double));
        if (!p)
            return epsil_fail(err, -ENOMEM, "run table: out of memory for %zu rows", rows);
        t->cols[c] = p;
    }
    if (t->row_line) {
        size_t *p = realloc(t->row_line, cap * sizeof(size_t));
        if (!p)
            return epsil_fail(err, -ENOMEM, "run table: out of memory for %zu rows", rows);
        t->row_line = p;
    }
    t->cap_rows = cap;
    return 0;
}

int epsil_run_table_add_column(epsil_run_table *t, const char *name, epsil_error *err)
{
    if (!name || !*name)
        return epsil_fail(err, -EINVAL, "run table: empty column name");
    for (const char *p = name; *p; p++)
        if (*p == ',' || isspace((unsigned char)*p) || *p == '#' || *p == '/')
            return epsil_fail(err, -EINVAL, "run table: column name '%s' contains '%c'", name, *p);
    if (epsil_run_table_find(t, name) >= 0)
        return epsil_fail(err, -EEXIST, "run table: duplicate column '%s'", name);
    if (t->ncols == t->cap_cols) {
        size_t cap = t->cap_cols ? 2 * t->cap_cols : 16;
        char **n = realloc(t->names, cap * sizeof(char *));
        if (!n)
            return epsil_fail(err, -ENOMEM, "run table: out of memory");
        t->names = n;
        double **c = realloc(t->cols, cap * sizeof(double *));
        if (!c)
            return epsil_fail(err, -ENOMEM, "run table: out of memory");
        t->cols = c;
        t->cap_cols = cap;
    }
    double *col = calloc(t->cap_rows ? t->cap_rows : 1, sizeof(double));
    char *nm = strdup(name);
    if (!col || !nm) {
        free(col);
        free(nm);
        return epsil_fail(err, -ENOMEM, "run table: out of memory");
    }
    t->names[t->ncols] = nm;
    t->cols[t->ncols] = col;
    return (int)t->ncols++;
}

int epsil_run_table_append_row(epsil_run_table *t, const double *values, epsil_error *err)
{
    int rc = reserve_rows(t, t->nrows + 1, err);
    if (rc < 0)
        return rc;
    for (size_t c = 0; c < t->ncols; c++)
        t->cols[c][t->nrows] = values[c];
    if (t->row_line)
        t->row_line[t->nrows] = 0;
    t->nrows++;
    return 0;
}

int epsil_run_table_resize(epsil_run_table *t, size_t nrows, epsil_error *err)
{
    int rc = reserve_rows(t, nrows, err);
    if (rc < 0)
        return rc;
    for (size_t c = 0; c < t->ncols; c++)
        for (size_t r = t->nrows; r < nrows; r++)
            t->cols[c][r] = 0.0;
    if (t->row_line)
        for (size_t r = t->nrows; r < nrows; r++)
            t->row_line[r] = 0;
    t->nrows = nrows;
    return 0;
}

int epsil_run_table_set_meta(epsil_run_table *t, const char *key, const char *value, epsil_error *err)
{
    if (!key || !*key || strchr(key, '=') || strchr(key, '\n'))
        return epsil_fail(err, -EINVAL, "run table: bad metadata key '%s'", key ? key : "(null)");
    char *v = strdup(value ? value : "");
    if (!v)
        return epsil_fail(err, -ENOMEM, "run table: out of memory");
    for (size_t i = 0; i < t->nmeta; i++) {
        if (strcmp(t->meta_keys[i], key) == 0) {
            free(t->meta_vals[i]);
            t->meta_vals[i] = v;
            return 0;
        }
    }
    if (t->nmeta == t->cap_meta) {
        size_t cap = t->cap_meta ? 2 * t->cap_meta : 8;
        char **k = realloc(t->meta_keys, cap * sizeof(char *));
        if (!k) {
            free(v);
            return epsil_fail(err, -ENOMEM, "run table: out of memory");
        }
        t->meta_keys = k;
        char **vv = realloc(t->meta_vals, cap * sizeof(char *));
        if (!vv) {
            free(v);
            return epsil_fail(err, -ENOMEM, "run table: out of memory");
        }
        t->meta_vals = vv;
        t->cap_meta = cap;
    }
    char *k = strdup(key);
    if (!k) {
        free(v);
        return epsil_fail(err, -ENOMEM, "run table: out of memory");
    }
    t->meta_keys[t->nmeta] = k;
    t->meta_vals[t->nmeta] = v;
    t->nmeta++;
    return 0;
}

int epsil_run_table_set_metaf(epsil_run_table *t, epsil_error *err, const char *key,
                              const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    char *s = NULL;
    int n = vasprintf(&s, fmt, ap);
    va_end(ap);
    if (n < 0)
        return epsil_fail(err, -ENOMEM, "run table: out of memory");
    int rc = epsil_run_table_set_meta(t, key, s, err);
    free(s);
    return rc;
}

const char *epsil_run_table_meta(const epsil_run_table *t, const char *key)
{
    for (size_t i = 0; i < t->nmeta; i++)
        if (strcmp(t->meta_keys[i], key) == 0)
            return t->meta_vals[i];
    return NULL;
}

/* ---- parameter set as metadata ------------------------------------------------------ */

int epsil_run_table_set_params(epsil_run_table *t, const epsil_params *p, epsil_error *err)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    if (!f)
        return epsil_fail(err, -ENOMEM, "run table: out of memory");
    int rc = epsil_params_write(p, f);
    if (fclose(f) != 0 || rc < 0) {
        free(buf);
        return epsil_fail(err, rc < 0 ? rc : -EIO, "run table: cannot format the parameter set");
    }
    rc = epsil_run_table_set_meta(t, "params", buf, err);
    free(buf);
    return rc;
}

int epsil_run_table_get_params(const epsil_run_table *t, epsil_params *p, epsil_error *err)
{
    const char *src = t->source ? t->source : "run";
    const char *text = epsil_run_table_meta(t, "params");
    if (!text)
        return epsil_fail(err, -ENOENT, "%s: no 'params' metadata (parameter set)", src);
    /* the INI loader reads files: hand it the text through a private temporary file */
    char tmp[] = "/tmp/epsil_params_XXXXXX";
    int fd = mkstemp(tmp);
    if (fd < 0)
        return epsil_fail(err, -errno, "%s: cannot create a temporary file: %s", src,
                          strerror(errno));
    size_t len = strlen(text), off = 0;
    while (off < len) {
        ssize_t n = write(fd, text + off, len - off);
        if (n <= 0) {
            close(fd);
            unlink(tmp);
            return epsil_fail(err, -EIO, "%s: cannot write a temporary file", src);
        }
        off += (size_t)n;
    }
    close(fd);
    epsil_error e2 = { 0 };
    int rc = epsil_params_load(p, tmp, &e2);
    unlink(tmp);
    if (rc < 0) {
        /* name the run's metadata instead of the temporary file */
        char *at = strstr(e2.msg, tmp);
        char msg[sizeof e2.msg];
        if (at)
            snprintf(msg, sizeof msg, "%.*s%s#params%s", (int)(at - e2.msg), e2.msg, src,
                     at + strlen(tmp));
        else
            snprintf(msg, sizeof msg, "%s#params: %s", src, e2.msg);
        return epsil_fail(err, rc, "%s", msg);
    }
    return 0;
}

int epsil_run_table_stamp(epsil_run_table *t, epsil_error *err)
{
#ifdef EPSIL_BUILD_REV
    return epsil_run_table_set_meta(t, "build_rev", EPSIL_BUILD_REV, err);
#else
    return epsil_run_table_set_meta(t, "build_rev", "unknown", err);
#endif
}

/* ---- units ------------------------------------------------------------------------------ */

static const char *unit_token(const char *tok, size_t len)
{
    static const struct { const char *suffix, *unit; } map[] = {
        { "s", "s" }, { "ms", "ms" }, { "us", "us" }, { "ns", "ns" }, { "rad", "rad" },
        { "deg", "deg" }, { "Nm", "N.m" }, { "m", "m" }, { "mm", "mm" }, { "N", "N" },
        { "mps", "m/s" }, { "mps2", "m/s^2" }, { "A", "A" }, { "V", "V" }, { "W", "W" },
        { "Hz", "Hz" }, { "kg", "kg" }, { "kgm2", "kg.m^2" }, { "radps", "rad/s" },
        { "radps2", "rad/s^2" }, { "rps", "rad/s" }, { "rad_s", "rad/s" }, { "Nms", "N.m.s" },
        { "Ns", "N.s" }, { "Pa", "Pa" }, { "K", "K" }, { "degC", "degC" }, { "pct", "%" },
        { "g", "g" }, { "J", "J" }, { "mps3", "m/s^3" }, { "Nps", "N/s" },
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++)
        if (strlen(map[i].suffix) == len && strncmp(map[i].suffix, tok, len) == 0)
            return map[i].unit;
    return NULL;
}

const char *epsil_unit_of(const char *column, char *buf, size_t buflen)
{
    snprintf(buf, buflen, "1");
    const char *per = strstr(column, "_per_");
    if (per && per > column) {
        /* X_per_Y: numerator is the token before _per_, denominator the rest */
        const char *num_end = per, *num = per;
        while (num > column && num[-1] != '_')
            num--;
        const char *den = per + 5;
        const char *un = unit_token(num, (size_t)(num_end - num));
        const char *ud = unit_token(den, strlen(den));
        if (un && ud)
            snprintf(buf, buflen, "%s/%s", un, ud);
        return buf;
    }
    const char *us = strrchr(column, '_');
    if (!us)
        return buf;
    const char *u = unit_token(us + 1, strlen(us + 1));
    if (u)
        snprintf(buf, buflen, "%s", u);
    return buf;
}

/* ---- checks ----------------------------------------------------------------------------- */

/* "file:line:col: " for CSV-read tables, "file: row R: " otherwise. */
void epsil_run_loc(const epsil_run_table *t, size_t row, int col, char *buf, size_t len)
{
    const char *src = t->source ? t->source : "run";
    if (t->row_line && row < t->nrows && t->row_line[row] > 0) {
        if (col >= 0)
            snprintf(buf, len, "%s:%zu:%d: ", src, t->row_line[row], col + 1);
        else
            snprintf(buf, len, "%s:%zu: ", src, t->row_line[row]);
    } else {
        snprintf(buf, len, "%s: row %zu: ", src, row + 1);
    }
}

int epsil_run_check(const epsil_run_table *t, epsil_error *err)
{
    char loc[300];
    const char *src = t->source ? t->source : "run";
    if (t->ncols == 0)
        return epsil_fail(err, -EINVAL, "%s: no columns", src);
    if (t->nrows < 2)
        return epsil_fail(err, -EINVAL, "%s: too short: %zu data row%s, at least 2 needed", src,
                          t->nrows, t->nrows == 1 ? "" : "s");
    for (size_t c = 0; c < t->ncols; c++) {
        for (size_t r = 0; r < t->nrows; r++) {
            double v = t->cols[c][r];
            if (!isfinite(v)) {
                epsil_run_loc(t, r, (int)c, loc, sizeof loc);
                return epsil_fail(err, -EINVAL, "%scolumn '%s' is %s", loc, t->names[c],
                                  isnan(v) ? "NaN" : "infinite");
            }
        }
    }
    return epsil_run_check_time(t, err);
}

int epsil_run_validate(const epsil_run_table *t, const char *const *required, epsil_error *err)
{
    const char *src = t->source ? t->source : "run";
    if (!required)
        required = epsil_run_required_columns;
    if (t->ncols == 0)
        return epsil_fail(err, -EINVAL, "%s: no columns", src);
    int rc = epsil_run_check_columns(t, required, err);
    if (rc < 0)
        return rc;
    if (t->nrows < 2)
        return epsil_fail(err, -EINVAL, "%s: too short: %zu data row%s, at least 2 needed", src, t->nrows,
                          t->nrows == 1 ? "" : "s");
    return epsil_run_check_time(t, err);
}

double epsil_run_table_dt(const epsil_run_table *t)
{
    const double *ts = epsil_run_table_column(t, "t_s");
    if (!ts || t->nrows < 2)
        return 0.0;
    return (ts[t->nrows - 1] - ts[0]) / (double)(t->nrows - 1);
}

/* ---- atomic files ----------------------------------------------------------------------- */

int epsil_atomic_tmp_path(const char *path, char *tmp, size_t tmplen, epsil_error *err)
{
    if (!path || !*path)
        return epsil_fail(err, -EINVAL, "empty output path");
    int n = snprintf(tmp, tmplen, "%s.tmp", path);
    if (n < 0 || (size_t)n >= tmplen)
        return epsil_fail(err, -ENAMETOOLONG, "%s: path too long", path);
    return 0;
}

int epsil_atomic_commit(const char *tmp, const char *path, epsil_error *err)
{
    if (rename(tmp, path) != 0) {
        int e = errno;
        unlink(tmp);
        return epsil_fail(err, -e, "%s: cannot rename %s into place: %s", path, tmp, strerror(e));
    }
    return 0;
}

/* ---- format dispatch -------------------------------------------------------------------- */

static int ends_with(const char *s, const char *suf)
{
    size_t a = strlen(s), b = strlen(suf);
    return a >= b && strcasecmp(s + a - b, suf) == 0;
}

int epsil_run_write(const epsil_run_table *t, const char *path, epsil_error *err)
{
    if (ends_with(path, ".h5") || ends_with(path, ".hdf5") || ends_with(path, ".hdf"))
        return epsil_run_write_hdf5(t, path, err);
    return epsil_run_write_csv(t, path, err);
}

/* A recorder file (io/recording.h): its topics joined on seq into the run table (what `epsil
 * export` writes), then the readers' checks. */
static int read_recording(const char *path, epsil_run_table **out, epsil_error *err)
{
    epsil_run_table *t = NULL;
    int rc = epsil_recording_to_table(path, &t, err);
    if (rc == 0 && !t->source && !(t->source = strdup(path)))
        rc = epsil_fail(err, -ENOMEM, "%s: out of memory", path);
    if (rc == 0)
        rc = epsil_run_check_read(t, err);
    if (rc < 0) {
        epsil_run_table_free(t);
        return rc;
    }
    *out = t;
    return 0;
}

int epsil_run_read(const char *path, epsil_run_table **out, epsil_error *err)
{
    *out = NULL;
    struct stat st;
    if (stat(path, &st) != 0)
        return epsil_fail(err, -errno, "%s: cannot open: %s", path, strerror(errno));
    if (S_ISDIR(st.st_mode))
        return epsil_fail(err, -EISDIR, "%s: is a directory, not a run file", path);
    FILE *f = fopen(path, "rb");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot open: %s", path, strerror(errno));
    unsigned char head[4096];
    size_t n = fread(head, 1, sizeof head, f);
    fclose(f);
    static const unsigned char h5sig[8] = { 0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n' };
    if (n >= 8 && memcmp(head, h5sig, 8) == 0)
        return epsil_recording_is_recorder_file(path) ? read_recording(path, out, err)
                                                      : epsil_run_read_hdf5(path, out, err);
    if (n == 0)
        return epsil_fail(err, -EINVAL, "%s: empty file (no header line)", path);
    for (size_t i = 0; i < n; i++)
        if (head[i] == 0 || (head[i] < 0x20 && head[i] != '\n' && head[i] != '\r' && head[i] != '\t'))
            return epsil_fail(err, -EINVAL,
                              "%s: unknown file format (binary, not HDF5; expected CSV or HDF5 run)",
                              path);
    return epsil_run_read_csv(path, out, err);
}
