/* Plain CSV (header first, no '#' lines: what pandas.read_csv reads as it is) with the metadata in
 * a sidecar JSON file, and the reading of that sidecar back (see runfile.h). */
#include <cjson/cJSON.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include "io/runfile.h"
#include "io/runfile_priv.h"

int epsil_run_sidecar_path(const char *csv, char *out, size_t len, epsil_error *err)
{
    size_t n = strlen(csv);
    int w = n >= 4 && strcasecmp(csv + n - 4, ".csv") == 0 ? snprintf(out, len, "%.*s.json", (int)(n - 4), csv)
                                                           : snprintf(out, len, "%s.json", csv);
    if (w < 0 || (size_t)w >= len)
        return epsil_fail(err, -ENAMETOOLONG, "%s: path too long for its sidecar", csv);
    return 0;
}

static char *sidecar_text(const epsil_run_table *t, const char *csv)
{
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "format", EPSIL_RUN_SIDECAR_FORMAT);
    const char *base = strrchr(csv, '/');
    cJSON_AddStringToObject(root, "csv", base ? base + 1 : csv);
    cJSON_AddNumberToObject(root, "rows", (double)t->nrows);
    cJSON *cols = cJSON_AddArrayToObject(root, "columns");
    for (size_t c = 0; c < t->ncols; c++) {
        char u[32];
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "name", t->names[c]);
        cJSON_AddStringToObject(o, "unit", epsil_unit_of(t->names[c], u, sizeof u));
        cJSON_AddItemToArray(cols, o);
    }
    cJSON *meta = cJSON_AddObjectToObject(root, "meta");
    for (size_t i = 0; i < t->nmeta; i++)
        cJSON_AddStringToObject(meta, t->meta_keys[i], t->meta_vals[i]);
    char *s = cJSON_Print(root);
    cJSON_Delete(root);
    return s;
}

static int write_text_atomic(const char *path, const char *text, epsil_error *err)
{
    char tmp[4096];
    int rc = epsil_atomic_tmp_path(path, tmp, sizeof tmp, err);
    if (rc < 0)
        return rc;
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot create: %s", tmp, strerror(errno));
    int bad = fputs(text, f) == EOF || fputc('\n', f) == EOF;
    bad |= fclose(f) != 0;
    if (bad) {
        unlink(tmp);
        return epsil_fail(err, -EIO, "%s: write failed", tmp);
    }
    return epsil_atomic_commit(tmp, path, err);
}

int epsil_run_write_csv_plain(const epsil_run_table *t, const char *path, epsil_error *err)
{
    char side[4096];
    int rc = epsil_run_sidecar_path(path, side, sizeof side, err);
    if (rc < 0)
        return rc;
    epsil_run_table bare = *t;   /* the same columns, no metadata lines */
    bare.nmeta = 0;
    if ((rc = epsil_run_write_csv(&bare, path, err)) < 0)
        return rc;
    char *text = sidecar_text(t, path);
    if (!text) {
        unlink(path);
        return epsil_fail(err, -ENOMEM, "%s: out of memory", side);
    }
    rc = write_text_atomic(side, text, err);
    free(text);
    if (rc < 0)
        unlink(path); /* both or neither */
    return rc;
}

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    char *buf = NULL;
    size_t len = 0, cap = 0;
    for (;;) {
        if (len + 4096 + 1 > cap) {
            cap = cap ? 2 * cap : 8192;
            char *p = realloc(buf, cap);
            if (!p) {
                free(buf);
                fclose(f);
                return NULL;
            }
            buf = p;
        }
        size_t n = fread(buf + len, 1, 4096, f);
        len += n;
        if (n < 4096)
            break;
    }
    fclose(f);
    buf[len] = 0;
    return buf;
}

int epsil_run_read_sidecar(epsil_run_table *t, const char *csv, epsil_error *err)
{
    char side[4096];
    if (epsil_run_sidecar_path(csv, side, sizeof side, NULL) < 0 || access(side, R_OK) != 0)
        return 0;
    char *text = slurp(side);
    cJSON *root = text ? cJSON_Parse(text) : NULL;
    free(text);
    const cJSON *fmt = cJSON_GetObjectItemCaseSensitive(root, "format");
    if (!cJSON_IsString(fmt) || strcmp(fmt->valuestring, EPSIL_RUN_SIDECAR_FORMAT) != 0) {
        cJSON_Delete(root);
        return 0; /* some other JSON of the same name (an analysis output): not ours */
    }
    int rc = 0;
    const cJSON *meta = cJSON_GetObjectItemCaseSensitive(root, "meta"), *m;
    cJSON_ArrayForEach(m, meta)
    {
        if (rc == 0 && cJSON_IsString(m) && m->string && !epsil_run_table_meta(t, m->string))
            rc = epsil_run_table_set_meta(t, m->string, m->valuestring, err);
    }
    cJSON_Delete(root);
    return rc;
}
