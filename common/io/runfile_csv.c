/* CSV run files: `# key=value` metadata, a header of column names, rows of numbers. */
#include "io/runfile.h"
#include "io/runfile_priv.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* Time needs more digits than the data: at t = 1000 s, %.9g resolves only 10 us. */
static const char *col_format(const char *name)
{
    return strcmp(name, "t_s") == 0 ? "%.15g" : "%.9g";
}

static int write_meta_line(FILE *f, const char *key, const char *value)
{
    if (fprintf(f, "# %s=", key) < 0)
        return -1;
    for (const char *p = value; *p; p++) {
        int rc;
        switch (*p) {
        case '\\': rc = fputs("\\\\", f); break;
        case '\n': rc = fputs("\\n", f); break;
        case '\r': rc = fputs("\\r", f); break;
        default: rc = fputc(*p, f); break;
        }
        if (rc == EOF)
            return -1;
    }
    return fputc('\n', f) == EOF ? -1 : 0;
}

static void unescape(char *s)
{
    char *w = s;
    for (char *r = s; *r; r++) {
        if (*r == '\\' && r[1]) {
            r++;
            *w++ = *r == 'n' ? '\n' : *r == 'r' ? '\r' : *r;
        } else {
            *w++ = *r;
        }
    }
    *w = '\0';
}

static int write_header(FILE *f, const epsil_run_table *t)
{
    for (size_t i = 0; i < t->nmeta; i++)
        if (write_meta_line(f, t->meta_keys[i], t->meta_vals[i]) < 0)
            return -1;
    for (size_t c = 0; c < t->ncols; c++)
        if (fprintf(f, c ? ",%s" : "%s", t->names[c]) < 0)
            return -1;
    return fputc('\n', f) == EOF ? -1 : 0;
}

static int write_row(FILE *f, const epsil_run_table *t, const double *const *cols, size_t r,
                     const double *values)
{
    for (size_t c = 0; c < t->ncols; c++) {
        if (c && fputc(',', f) == EOF)
            return -1;
        double v = values ? values[c] : cols[c][r];
        if (fprintf(f, col_format(t->names[c]), v) < 0)
            return -1;
    }
    return fputc('\n', f) == EOF ? -1 : 0;
}

/* flush + fsync + close; returns 0 or -errno (file closed either way) */
static int finish_file(FILE *f)
{
    int rc = 0;
    if (fflush(f) != 0 || ferror(f))
        rc = -(errno ? errno : EIO);
    else if (fsync(fileno(f)) != 0 && errno != EINVAL && errno != EROFS)
        rc = -errno;
    if (fclose(f) != 0 && rc == 0)
        rc = -(errno ? errno : EIO);
    return rc;
}

int epsil_run_write_csv(const epsil_run_table *t, const char *path, epsil_error *err)
{
    char tmp[4096];
    int rc = epsil_atomic_tmp_path(path, tmp, sizeof tmp, err);
    if (rc < 0)
        return rc;
    if (t->ncols == 0)
        return epsil_fail(err, -EINVAL, "%s: run table has no columns", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot create: %s", tmp, strerror(errno));
    errno = 0;
    int bad = write_header(f, t) < 0;
    for (size_t r = 0; !bad && r < t->nrows; r++)
        bad = write_row(f, t, (const double *const *)t->cols, r, NULL) < 0;
    int e = bad ? (errno ? errno : EIO) : 0;
    rc = finish_file(f);
    if (bad || rc < 0) {
        unlink(tmp);
        e = bad ? e : -rc;
        return epsil_fail(err, -e, "%s: write failed: %s", tmp, strerror(e));
    }
    return epsil_atomic_commit(tmp, path, err);
}

/* ---- reader ----------------------------------------------------------------------------- */

static char *trim(char *s)
{
    while (isspace((unsigned char)*s))
        s++;
    char *e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = '\0';
    return s;
}

static int is_number(const char *s)
{
    char *end;
    errno = 0;
    strtod(s, &end);
    return end != s && *trim(end) == '\0';
}

/* Split line at commas in place; returns the count (fields beyond max are counted, not kept). */
static size_t split(char *line, char **fields, size_t max)
{
    size_t n = 0;
    char *p = line;
    for (;;) {
        char *comma = strchr(p, ',');
        if (comma)
            *comma = '\0';
        if (n < max)
            fields[n] = p;
        n++;
        if (!comma)
            break;
        p = comma + 1;
    }
    return n;
}

static int parse_meta(epsil_run_table *t, char *line, epsil_error *err)
{
    char *s = line + 1;
    if (*s == ' ')
        s++;
    char *eq = strchr(s, '=');
    if (!eq)
        return 0; /* a plain comment */
    *eq = '\0';
    char *key = trim(s);
    if (!*key || strchr(key, ' '))
        return 0;
    char *val = eq + 1;
    size_t n = strlen(val);
    while (n && (val[n - 1] == '\n' || val[n - 1] == '\r'))
        val[--n] = '\0';
    unescape(val);
    return epsil_run_table_set_meta(t, key, val, err);
}

int epsil_run_read_csv(const char *path, epsil_run_table **out, epsil_error *err)
{
    *out = NULL;
    struct stat st;
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode))
        return epsil_fail(err, -EISDIR, "%s: is a directory, not a run file", path);
    FILE *f = fopen(path, "r");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot open: %s", path, strerror(errno));
    epsil_run_table *t = epsil_run_table_new();
    char *line = NULL, **fields = NULL;
    size_t cap = 0;
    ssize_t len;
    size_t lineno = 0;
    int rc = 0, have_header = 0;
    double *row = NULL;
    /* row_line non-NULL from the start: reserve_rows then grows it with the columns */
    if (!t || !(t->source = strdup(path)) || !(t->row_line = calloc(1, sizeof(size_t)))) {
        rc = epsil_fail(err, -ENOMEM, "%s: out of memory", path);
        goto out;
    }
    while ((len = getline(&line, &cap, f)) >= 0) {
        lineno++;
        if (memchr(line, '\0', (size_t)len)) {
            rc = epsil_fail(err, -EINVAL, "%s:%zu: unknown file format (NUL byte in text)", path,
                            lineno);
            goto out;
        }
        char *s = trim(line);
        if (*s == '#') {
            if ((rc = parse_meta(t, s, err)) < 0)
                goto out;
            continue;
        }
        if (!*s)
            continue;
        if (!have_header) {
            size_t n = 1;
            for (const char *q = s; *q; q++)
                n += *q == ',';
            fields = calloc(n, sizeof(char *));
            row = calloc(n, sizeof(double));
            if (!fields || !row) {
                rc = epsil_fail(err, -ENOMEM, "%s: out of memory", path);
                goto out;
            }
            split(s, fields, n);
            for (size_t c = 0; c < n; c++) {
                char *name = trim(fields[c]);
                if (is_number(name)) {
                    rc = epsil_fail(err, -EINVAL,
                                    "%s:%zu:%zu: header line expected (column names), got number '%s'",
                                    path, lineno, c + 1, name);
                    goto out;
                }
                if ((rc = epsil_run_table_add_column(t, name, err)) < 0) {
                    epsil_error_prefix(err, "%s:%zu:%zu: ", path, lineno, c + 1);
                    goto out;
                }
            }
            have_header = 1;
            continue;
        }
        size_t n = split(s, fields, t->ncols);
        if (n != t->ncols) {
            rc = epsil_fail(err, -EINVAL, "%s:%zu: %zu fields, the header has %zu columns", path,
                            lineno, n, t->ncols);
            goto out;
        }
        for (size_t c = 0; c < n; c++) {
            char *v = trim(fields[c]), *end;
            row[c] = strtod(v, &end);
            if (end == v || *end) {
                rc = epsil_fail(err, -EINVAL, "%s:%zu:%zu: column '%s': not a number: '%s'", path,
                                lineno, c + 1, t->names[c], v);
                goto out;
            }
            /* NaN / inf are kept: the command that uses the column refuses them (epsil_run_validate) */
        }
        if ((rc = epsil_run_table_append_row(t, row, err)) < 0)
            goto out;
        t->row_line[t->nrows - 1] = lineno;
    }
    if (ferror(f)) {
        rc = epsil_fail(err, -EIO, "%s: read error", path);
        goto out;
    }
    if (!have_header) {
        rc = epsil_fail(err, -EINVAL, "%s: empty file (no header line)", path);
        goto out;
    }
    if (t->nrows == 0) {
        rc = epsil_fail(err, -EINVAL, "%s: no data rows after the header", path);
        goto out;
    }
    if ((rc = epsil_run_read_sidecar(t, path, err)) == 0)
        rc = epsil_run_check_read(t, err);
out:
    free(line);
    free(fields);
    free(row);
    fclose(f);
    if (rc < 0) {
        epsil_run_table_free(t);
        return rc;
    }
    *out = t;
    return 0;
}

/* ---- streaming writer ------------------------------------------------------------------- */

struct epsil_run_csv_writer {
    FILE *f;
    char *path, *tmp;
    epsil_run_table *names; /* column names only (for formats) */
    size_t rows;
    int failed;
};

epsil_run_csv_writer *epsil_run_csv_open(const char *path, const epsil_run_table *header,
                                         epsil_error *err)
{
    char tmp[4096];
    if (epsil_atomic_tmp_path(path, tmp, sizeof tmp, err) < 0)
        return NULL;
    if (!header || header->ncols == 0) {
        epsil_fail(err, -EINVAL, "%s: streaming writer needs at least one column", path);
        return NULL;
    }
    epsil_run_csv_writer *w = calloc(1, sizeof *w);
    if (!w || !(w->path = strdup(path)) || !(w->tmp = strdup(tmp)) ||
        !(w->names = epsil_run_table_new())) {
        epsil_fail(err, -ENOMEM, "%s: out of memory", path);
        goto fail;
    }
    for (size_t c = 0; c < header->ncols; c++)
        if (epsil_run_table_add_column(w->names, header->names[c], err) < 0)
            goto fail;
    w->f = fopen(tmp, "w");
    if (!w->f) {
        epsil_fail(err, -errno, "%s: cannot create: %s", tmp, strerror(errno));
        goto fail;
    }
    /* the header table's metadata, without copying its rows */
    epsil_run_table hdr = *w->names;
    hdr.nmeta = header->nmeta;
    hdr.meta_keys = header->meta_keys;
    hdr.meta_vals = header->meta_vals;
    if (write_header(w->f, &hdr) < 0) {
        epsil_fail(err, -EIO, "%s: write failed: %s", tmp, strerror(errno));
        goto fail;
    }
    return w;
fail:
    epsil_run_csv_abort(w);
    return NULL;
}

int epsil_run_csv_append(epsil_run_csv_writer *w, const double *values, epsil_error *err)
{
    if (w->failed)
        return epsil_fail(err, -EIO, "%s: writer already failed", w->tmp);
    if (write_row(w->f, w->names, NULL, 0, values) < 0) {
        w->failed = 1;
        return epsil_fail(err, -EIO, "%s: write failed: %s", w->tmp, strerror(errno));
    }
    w->rows++;
    return 0;
}

int epsil_run_csv_meta(epsil_run_csv_writer *w, const char *key, const char *value,
                       epsil_error *err)
{
    if (!key || !*key || strchr(key, '=') || strchr(key, '\n'))
        return epsil_fail(err, -EINVAL, "%s: bad metadata key", w->tmp);
    if (write_meta_line(w->f, key, value ? value : "") < 0) {
        w->failed = 1;
        return epsil_fail(err, -EIO, "%s: write failed: %s", w->tmp, strerror(errno));
    }
    return 0;
}

size_t epsil_run_csv_rows(const epsil_run_csv_writer *w)
{
    return w->rows;
}

static void writer_free(epsil_run_csv_writer *w)
{
    free(w->path);
    free(w->tmp);
    epsil_run_table_free(w->names);
    free(w);
}

int epsil_run_csv_close(epsil_run_csv_writer *w, epsil_error *err)
{
    if (!w)
        return epsil_fail(err, -EINVAL, "streaming writer: NULL");
    int rc = finish_file(w->f);
    w->f = NULL;
    if (w->failed || rc < 0) {
        unlink(w->tmp);
        rc = epsil_fail(err, rc < 0 ? rc : -EIO, "%s: write failed: %s", w->tmp,
                        strerror(rc < 0 ? -rc : EIO));
    } else {
        rc = epsil_atomic_commit(w->tmp, w->path, err);
    }
    writer_free(w);
    return rc;
}

void epsil_run_csv_abort(epsil_run_csv_writer *w)
{
    if (!w)
        return;
    if (w->f) {
        fclose(w->f);
        if (w->tmp)
            unlink(w->tmp);
    }
    writer_free(w);
}
