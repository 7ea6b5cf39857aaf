/* HDF5 run files: group /run, one double dataset per column with a `unit` attribute,
 * metadata as string attributes of /run. */
#include "io/runfile.h"
#include "io/runfile_priv.h"

#include <errno.h>
#include <hdf5.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* HDF5 prints its error stack to stderr by default; we report through epsil_error instead.
 * The handler is saved and restored around each public call. */
typedef struct {
    H5E_auto2_t fn;
    void *data;
} quiet_state;

static void quiet_on(quiet_state *q)
{
    H5Eget_auto2(H5E_DEFAULT, &q->fn, &q->data);
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
}

static void quiet_off(const quiet_state *q)
{
    H5Eset_auto2(H5E_DEFAULT, q->fn, q->data);
}

static int put_string_attr(hid_t obj, const char *name, const char *value)
{
    hid_t type = H5Tcopy(H5T_C_S1);
    size_t len = strlen(value);
    H5Tset_size(type, len + 1); /* NULLTERM: room for the terminator */
    H5Tset_strpad(type, H5T_STR_NULLTERM);
    hid_t space = H5Screate(H5S_SCALAR);
    hid_t a = H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT);
    int rc = -1;
    if (a >= 0) {
        rc = H5Awrite(a, type, value) < 0 ? -1 : 0;
        H5Aclose(a);
    }
    H5Sclose(space);
    H5Tclose(type);
    return rc;
}

int epsil_run_write_hdf5(const epsil_run_table *t, const char *path, epsil_error *err)
{
    char tmp[4096];
    int rc = epsil_atomic_tmp_path(path, tmp, sizeof tmp, err);
    if (rc < 0)
        return rc;
    if (t->ncols == 0)
        return epsil_fail(err, -EINVAL, "%s: run table has no columns", path);
    quiet_state q;
    quiet_on(&q);
    hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
    /* 1.8 format: dense attribute storage, so a long parameter set fits in an attribute */
    H5Pset_libver_bounds(fapl, H5F_LIBVER_V18, H5F_LIBVER_LATEST);
    hid_t file = H5Fcreate(tmp, H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
    H5Pclose(fapl);
    if (file < 0) {
        quiet_off(&q);
        unlink(tmp);
        return epsil_fail(err, -EACCES, "%s: cannot create HDF5 file", tmp);
    }
    hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
    H5Pset_link_creation_order(gcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
    H5Pset_attr_creation_order(gcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
    hid_t g = H5Gcreate2(file, "/run", H5P_DEFAULT, gcpl, H5P_DEFAULT);
    H5Pclose(gcpl);
    const char *what = "cannot create group /run";
    if (g < 0)
        goto fail;
    for (size_t i = 0; i < t->nmeta; i++) {
        if (put_string_attr(g, t->meta_keys[i], t->meta_vals[i]) < 0) {
            what = "cannot write a metadata attribute";
            goto fail_g;
        }
    }
    hsize_t dims[1] = { t->nrows };
    hid_t space = H5Screate_simple(1, dims, NULL);
    hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    if (t->nrows > 0) {
        hsize_t chunk[1] = { t->nrows < 16384 ? t->nrows : 16384 };
        H5Pset_chunk(dcpl, 1, chunk);
        if (H5Zfilter_avail(H5Z_FILTER_DEFLATE)) {
            H5Pset_shuffle(dcpl);
            H5Pset_deflate(dcpl, 1);
        }
    }
    for (size_t c = 0; c < t->ncols; c++) {
        hid_t d = H5Dcreate2(g, t->names[c], H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
        if (d < 0) {
            what = "cannot create a dataset";
            goto fail_s;
        }
        int bad = t->nrows > 0 &&
                  H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, t->cols[c]) < 0;
        char unit[64];
        bad = bad || put_string_attr(d, "unit", epsil_unit_of(t->names[c], unit, sizeof unit)) < 0;
        H5Dclose(d);
        if (bad) {
            what = "cannot write a dataset";
            goto fail_s;
        }
    }
    H5Pclose(dcpl);
    H5Sclose(space);
    H5Gclose(g);
    if (H5Fclose(file) < 0) {
        quiet_off(&q);
        unlink(tmp);
        return epsil_fail(err, -EIO, "%s: cannot close HDF5 file", tmp);
    }
    quiet_off(&q);
    return epsil_atomic_commit(tmp, path, err);
fail_s:
    H5Pclose(dcpl);
    H5Sclose(space);
fail_g:
    H5Gclose(g);
fail:
    H5Fclose(file);
    quiet_off(&q);
    unlink(tmp);
    return epsil_fail(err, -EIO, "%s: %s", tmp, what);
}

/* ---- reader ----------------------------------------------------------------------------- */

/* Read a string attribute (fixed or variable length) or a numeric scalar as text. */
static char *get_attr_text(hid_t a)
{
    hid_t type = H5Aget_type(a);
    hid_t space = H5Aget_space(a);
    char *out = NULL;
    if (H5Sget_simple_extent_npoints(space) != 1)
        goto done;
    if (H5Tget_class(type) == H5T_STRING) {
        if (H5Tis_variable_str(type) > 0) {
            hid_t mt = H5Tcopy(H5T_C_S1);
            H5Tset_size(mt, H5T_VARIABLE);
            char *s = NULL;
            if (H5Aread(a, mt, &s) >= 0 && s) {
                out = strdup(s);
                H5free_memory(s);
            }
            H5Tclose(mt);
        } else {
            size_t n = H5Tget_size(type);
            hid_t mt = H5Tcopy(H5T_C_S1);
            H5Tset_size(mt, n + 1);
            H5Tset_strpad(mt, H5T_STR_NULLTERM);
            out = calloc(n + 2, 1);
            if (out && H5Aread(a, mt, out) < 0) {
                free(out);
                out = NULL;
            }
            H5Tclose(mt);
        }
    } else if (H5Tget_class(type) == H5T_INTEGER || H5Tget_class(type) == H5T_FLOAT) {
        double v;
        if (H5Aread(a, H5T_NATIVE_DOUBLE, &v) >= 0 && asprintf(&out, "%.17g", v) < 0)
            out = NULL;
    }
done:
    H5Sclose(space);
    H5Tclose(type);
    return out;
}

typedef struct {
    epsil_run_table *t;
    epsil_error *err;
    const char *path;
    int rc;
} read_ctx;

static herr_t meta_cb(hid_t loc, const char *name, const H5A_info_t *info, void *op)
{
    (void)info;
    read_ctx *c = op;
    hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
    if (a < 0)
        return 0;
    char *v = get_attr_text(a);
    H5Aclose(a);
    if (v) {
        c->rc = epsil_run_table_set_meta(c->t, name, v, c->err);
        free(v);
        if (c->rc < 0)
            return -1;
    }
    return 0;
}

/* Compare spellings loosely: "N.m", "N m", "N*m", "Nm" (and the name's own suffix) agree. */
static void unit_key(const char *u, char *out, size_t len)
{
    size_t k = 0;
    for (; *u && k + 1 < len; u++) {
        unsigned char c = (unsigned char)*u;
        if (c == '.' || c == ' ' || c == '*' || c == 0xC2 || c == 0xB7) /* also U+00B7 */
            continue;
        out[k++] = (char)c;
    }
    out[k] = '\0';
}

static int unit_matches(const char *attr, const char *want, const char *name)
{
    char a[64], w[64];
    unit_key(attr, a, sizeof a);
    unit_key(want, w, sizeof w);
    const char *suffix = strrchr(name, '_');
    return strcmp(a, w) == 0 || (suffix && strcmp(attr, suffix + 1) == 0);
}

static herr_t column_cb(hid_t g, const char *name, const H5L_info_t *info, void *op)
{
    (void)info;
    read_ctx *c = op;
    hid_t o = H5Oopen(g, name, H5P_DEFAULT);
    H5I_type_t kind = o >= 0 ? H5Iget_type(o) : H5I_BADID;
    if (o >= 0)
        H5Oclose(o);
    if (kind != H5I_DATASET)
        return 0; /* sub-groups (e.g. raw topics) are not columns */
    hid_t d = H5Dopen2(g, name, H5P_DEFAULT);
    if (d < 0) {
        c->rc = epsil_fail(c->err, -EIO, "%s: /run/%s: cannot open dataset", c->path, name);
        return -1;
    }
    hid_t space = H5Dget_space(d);
    int rank = H5Sget_simple_extent_ndims(space);
    hsize_t dims[2] = { 0, 0 };
    H5Sget_simple_extent_dims(space, dims, NULL);
    H5Sclose(space);
    hid_t type = H5Dget_type(d);
    H5T_class_t cls = H5Tget_class(type);
    H5Tclose(type);
    if (rank != 1 || (cls != H5T_FLOAT && cls != H5T_INTEGER)) {
        H5Dclose(d);
        c->rc = epsil_fail(c->err, -EINVAL, "%s: /run/%s: not a 1-D numeric dataset", c->path, name);
        return -1;
    }
    int col = epsil_run_table_add_column(c->t, name, c->err);
    if (col < 0) {
        H5Dclose(d);
        c->rc = col;
        epsil_error_prefix(c->err, "%s: ", c->path);
        return -1;
    }
    if (col == 0) {
        c->rc = epsil_run_table_resize(c->t, dims[0], c->err);
    } else if (dims[0] != c->t->nrows) {
        c->rc = epsil_fail(c->err, -EINVAL, "%s: /run/%s has %llu rows, /run/%s has %zu", c->path,
                           name, (unsigned long long)dims[0], c->t->names[0], c->t->nrows);
    }
    if (c->rc == 0 && dims[0] > 0 &&
        H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, c->t->cols[col]) < 0)
        c->rc = epsil_fail(c->err, -EIO, "%s: /run/%s: read failed", c->path, name);
    if (c->rc == 0 && H5Aexists(d, "unit") > 0) {
        hid_t a = H5Aopen(d, "unit", H5P_DEFAULT);
        char *u = a >= 0 ? get_attr_text(a) : NULL;
        if (a >= 0)
            H5Aclose(a);
        char want[64];
        epsil_unit_of(name, want, sizeof want);
        if (u && strcmp(want, "1") != 0 && !unit_matches(u, want, name))
            c->rc = epsil_fail(c->err, -EINVAL, "%s: /run/%s: unit mismatch: attribute says '%s', "
                               "the name says '%s'", c->path, name, u, want);
        free(u);
    }
    H5Dclose(d);
    return c->rc < 0 ? -1 : 0;
}

int epsil_run_read_hdf5(const char *path, epsil_run_table **out, epsil_error *err)
{
    *out = NULL;
    if (access(path, R_OK) != 0)
        return epsil_fail(err, -errno, "%s: cannot open: %s", path, strerror(errno));
    quiet_state q;
    quiet_on(&q);
    int rc = 0;
    epsil_run_table *t = NULL;
    hid_t g = -1, file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (file < 0) {
        rc = epsil_fail(err, -EINVAL, "%s: unknown file format (not a readable HDF5 file)", path);
        goto out;
    }
    if (H5Lexists(file, "/run", H5P_DEFAULT) <= 0 || (g = H5Gopen2(file, "/run", H5P_DEFAULT)) < 0) {
        rc = epsil_fail(err, -EINVAL, "%s: no group /run and no root attribute format = epsil-recording/N (neither "
                        "an epsil run file nor a recording of epsil-recorder)", path);
        goto out;
    }
    t = epsil_run_table_new();
    if (!t || !(t->source = strdup(path))) {
        rc = epsil_fail(err, -ENOMEM, "%s: out of memory", path);
        goto out;
    }
    read_ctx ctx = { t, err, path, 0 };
    hsize_t idx = 0;
    /* creation order when the writer tracked it, else by name */
    herr_t h = H5Aiterate2(g, H5_INDEX_CRT_ORDER, H5_ITER_INC, &idx, meta_cb, &ctx);
    if (h < 0 && ctx.rc == 0) {
        idx = 0;
        h = H5Aiterate2(g, H5_INDEX_NAME, H5_ITER_INC, &idx, meta_cb, &ctx);
    }
    if ((rc = ctx.rc) < 0)
        goto out;
    idx = 0;
    h = H5Literate(g, H5_INDEX_CRT_ORDER, H5_ITER_INC, &idx, column_cb, &ctx);
    if (h < 0 && ctx.rc == 0 && t->ncols == 0) {
        idx = 0;
        h = H5Literate(g, H5_INDEX_NAME, H5_ITER_INC, &idx, column_cb, &ctx);
    }
    if ((rc = ctx.rc) < 0)
        goto out;
    if (h < 0) {
        rc = epsil_fail(err, -EIO, "%s: cannot list /run", path);
        goto out;
    }
    if (t->ncols == 0) {
        rc = epsil_fail(err, -EINVAL, "%s: /run has no datasets", path);
        goto out;
    }
    rc = epsil_run_check_read(t, err);
out:
    if (g >= 0)
        H5Gclose(g);
    if (file >= 0)
        H5Fclose(file);
    quiet_off(&q);
    if (rc < 0) {
        epsil_run_table_free(t);
        return rc;
    }
    *out = t;
    return 0;
}
