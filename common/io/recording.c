#include "io/recording.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>


struct epsil_rec_index {
    uint64_t first;
    size_t len;
    uint32_t *row;   /* row + 1, 0 = none */
};

int epsil_recording_load(const char *path, epsil_recording **out, epsil_error *err)
{
    *out = NULL;
    epsil_rec_file *f = NULL;
    int rc = epsil_rec_file_open(path, &f, err);
    if (rc < 0)
        return rc;
    epsil_recording *r = calloc(1, sizeof *r);
    if (!r) {
        epsil_rec_file_close(f);
        return epsil_fail(err, -ENOMEM, "%s: out of memory", path);
    }
    r->path = strdup(path);
    char *fmt = NULL;
    if (epsil_rec_file_attr_string(f, "format", &fmt, NULL) < 0 ||
        strncmp(fmt, "epsil-recording/", 16) != 0) {
        rc = epsil_fail(err, -EINVAL, "%s: not a recorder file (root attribute format is '%s', want %s)",
                        path, fmt ? fmt : "absent", EPSIL_REC_FORMAT);
    }
    free(fmt);
    for (int t = 0; t < EPSIL_REC_NTOPICS && rc == 0; t++)
        rc = epsil_rec_file_read(f, (epsil_rec_topic)t, &r->rows[t], &r->n[t], err);
    if (rc == 0) {
        if (epsil_rec_file_attr_double(f, "period_s", &r->period_s, NULL) < 0 || !(r->period_s > 0))
            r->period_s = 0.001;
        epsil_rec_file_attr_string(f, "config", &r->config_ini, NULL);
        epsil_rec_file_attr_string(f, "build_rev", &r->build_rev, NULL);
        epsil_rec_gap_row *g = NULL;
        size_t ng = 0;
        if (epsil_rec_file_gaps(f, &g, &ng, NULL) == 0)
            for (size_t i = 0; i < ng; i++) {
                r->seq_gaps_total += g[i].gaps;
                r->duplicates_total += g[i].duplicates;
                r->late_total += g[i].late;
                r->restarts_total += g[i].restarts;
            }
        free(g);
    }
    epsil_rec_file_close(f);
    if (rc < 0) {
        epsil_recording_free(r);
        return rc;
    }
    *out = r;
    return 0;
}

int epsil_recording_loss(const char *path, epsil_rec_loss *out, epsil_error *err)
{
    memset(out, 0, sizeof *out);
    epsil_rec_file *f = NULL;
    int rc = epsil_rec_file_open(path, &f, err);
    if (rc < 0)
        return rc;
    epsil_rec_gap_row *g = NULL;
    size_t ng = 0;
    rc = epsil_rec_file_gaps(f, &g, &ng, err);
    for (size_t i = 0; rc == 0 && i < ng; i++) {
        out->samples += g[i].received;
        out->gaps += g[i].gaps;
        out->gap_events += g[i].gap_events;
        out->duplicates += g[i].duplicates;
        out->late += g[i].late;
        out->restarts += g[i].restarts;
    }
    out->instances = ng;
    free(g);
    epsil_rec_file_close(f);
    return rc;
}

void epsil_recording_free(epsil_recording *r)
{
    if (!r)
        return;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        free(r->rows[t]);
        for (int s = 0; s < 2; s++) {
            if (r->index[t][s]) {
                free(r->index[t][s]->row);
                free(r->index[t][s]);
            }
        }
    }
    free(r->config_ini);
    free(r->build_rev);
    free(r->path);
    free(r);
}

static int keyed(epsil_rec_topic t)
{
    return epsil_rec_topic_get(t)->key == EPSIL_REC_KEY_SIDE;
}

static int row_side(epsil_rec_topic t, const void *row)
{
    return keyed(t) ? *(const uint8_t *)row : 0;
}

static struct epsil_rec_index *build_index(epsil_recording *r, epsil_rec_topic t, int side)
{
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    struct epsil_rec_index *ix = calloc(1, sizeof *ix);
    if (!ix)
        return NULL;
    uint64_t lo = UINT64_MAX, hi = 0;
    for (size_t i = 0; i < r->n[t]; i++) {
        const void *row = epsil_recording_row(r, t, i);
        if (row_side(t, row) != side)
            continue;
        uint64_t s = epsil_rec_seq(ti, row);
        lo = s < lo ? s : lo;
        hi = s > hi ? s : hi;
    }
    /* a dense index; refuse absurd spans (a corrupt seq) rather than allocate gigabytes */
    if (lo <= hi && hi - lo < (UINT64_C(1) << 31)) {
        ix->first = lo;
        ix->len = (size_t)(hi - lo + 1);
        ix->row = calloc(ix->len, sizeof *ix->row);
        if (!ix->row) {
            free(ix);
            return NULL;
        }
        for (size_t i = 0; i < r->n[t]; i++) {
            const void *row = epsil_recording_row(r, t, i);
            if (row_side(t, row) != side)
                continue;
            size_t k = (size_t)(epsil_rec_seq(ti, row) - lo);
            if (ix->row[k] == 0)
                ix->row[k] = (uint32_t)(i + 1);
        }
    }
    return ix;
}

const void *epsil_recording_find(epsil_recording *r, epsil_rec_topic t, int side, uint64_t seq)
{
    if (!keyed(t))
        side = 0;
    if (side < 0 || side > 1)
        return NULL;
    if (!r->index[t][side])
        r->index[t][side] = build_index(r, t, side);
    const struct epsil_rec_index *ix = r->index[t][side];
    if (!ix || !ix->row || seq < ix->first || seq - ix->first >= ix->len)
        return NULL;
    uint32_t i = ix->row[seq - ix->first];
    return i ? epsil_recording_row(r, t, i - 1) : NULL;
}

int epsil_recording_seq_range(const epsil_recording *r, epsil_rec_topic t, int side, uint64_t *first,
                              uint64_t *last)
{
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    int found = 0;
    for (size_t i = 0; i < r->n[t]; i++) {
        const void *row = epsil_recording_row(r, t, i);
        if (keyed(t) && side >= 0 && row_side(t, row) != side)
            continue;
        uint64_t s = epsil_rec_seq(ti, row);
        if (!found || s < *first)
            *first = s;
        if (!found || s > *last)
            *last = s;
        found = 1;
    }
    return found ? 0 : -ENOENT;
}

int epsil_recording_params(const epsil_recording *r, epsil_params *p, epsil_error *err)
{
    epsil_params_defaults(p);
    if (!r->config_ini || !r->config_ini[0])
        return 0;
    char tmp[] = "/tmp/epsil-recording-XXXXXX";
    int fd = mkstemp(tmp);
    if (fd < 0)
        return epsil_fail(err, -errno, "%s: cannot create a temporary file: %s", r->path, strerror(errno));
    size_t len = strlen(r->config_ini);
    ssize_t w = write(fd, r->config_ini, len);
    close(fd);
    int rc = 0;
    if (w != (ssize_t)len)
        rc = epsil_fail(err, -EIO, "%s: cannot write %s", r->path, tmp);
    else if ((rc = epsil_params_load(p, tmp, err)) < 0)
        epsil_error_prefix(err, "%s: attribute config: ", r->path);
    unlink(tmp);
    return rc;
}

int epsil_recording_manoeuvre(const epsil_recording *r, char *out, size_t outlen, double *duration_s)
{
    int found = -ENOENT;
    for (size_t i = 0; i < r->n[EPSIL_REC_RUN_CONTROL]; i++) {
        const epsil_RunControl *rc = epsil_recording_row(r, EPSIL_REC_RUN_CONTROL, i);
        if (rc->command == 1 && rc->manoeuvre[0]) {
            snprintf(out, outlen, "%s", rc->manoeuvre);
            if (duration_s)
                *duration_s = rc->duration_s;
            found = 0;
        }
    }
    return found;
}

/* ---- join --------------------------------------------------------------------------------- */

typedef enum { SRC_RIG, SRC_RACK, SRC_AFB_L, SRC_AFB_R, SRC_ACMD_L, SRC_ACMD_R, SRC_VEH, SRC_TRT, NSRC } src_id;

static const struct {
    epsil_rec_topic topic;
    int side;
} sources[NSRC] = {
    [SRC_RIG] = { EPSIL_REC_RIG_SENSORS, 0 },       [SRC_RACK] = { EPSIL_REC_RACK_STATE, 0 },
    [SRC_AFB_L] = { EPSIL_REC_ACTUATOR_FEEDBACK, 0 }, [SRC_AFB_R] = { EPSIL_REC_ACTUATOR_FEEDBACK, 1 },
    [SRC_ACMD_L] = { EPSIL_REC_ACTUATOR_COMMAND, 0 }, [SRC_ACMD_R] = { EPSIL_REC_ACTUATOR_COMMAND, 1 },
    [SRC_VEH] = { EPSIL_REC_VEHICLE_STATE, 0 },     [SRC_TRT] = { EPSIL_REC_TIEROD_TARGET, 0 },
};

/* A column of the run table: a double member of a source topic (named as in the IDL; its
 * offset comes from the generated tables). */
typedef struct column {
    const char *name;
    src_id src;
    const char *member;
    int required;
} column;

static const column columns_all[] = {
    { "sw_angle_rad", SRC_RIG, "sw_angle_rad", 1 },
    { "sw_torque_Nm", SRC_RIG, "sw_torque_Nm", 1 },
    { "rack_pos_m", SRC_RACK, "rack_pos_m", 1 },
    { "tierod_force_left_N", SRC_AFB_L, "loadcell_force_N", 1 },
    { "tierod_force_right_N", SRC_AFB_R, "loadcell_force_N", 1 },
    { "vehicle_speed_mps", SRC_RIG, "vehicle_speed_mps", 1 },
    { "tierod_perp_left_N", SRC_AFB_L, "tierod_perp_N", 0 },
    { "tierod_perp_right_N", SRC_AFB_R, "tierod_perp_N", 0 },
    { "force_target_left_N", SRC_ACMD_L, "force_target_N", 0 },
    { "force_target_right_N", SRC_ACMD_R, "force_target_N", 0 },
    { "current_left_A", SRC_AFB_L, "current_A", 0 },
    { "current_right_A", SRC_AFB_R, "current_A", 0 },
    { "act_pos_left_m", SRC_AFB_L, "rod_pos_m", 0 },
    { "act_pos_right_m", SRC_AFB_R, "rod_pos_m", 0 },
    { "lat_acc_mps2", SRC_VEH, "lat_acc_mps2", 0 },
};
#define NCOLS (sizeof columns_all / sizeof columns_all[0])

/* Offset of a column's member in its source topic's struct. */
static size_t column_offset(const column *c)
{
    const epsil_field *f = epsil_idl_field_find(epsil_rec_topic_get(sources[c->src].topic), c->member);
    return f && f->kind == EPSIL_FIELD_F64 ? f->offset : EPSIL_FIELD_NONE;
}

int epsil_recording_join(epsil_recording *r, epsil_run_table **out, epsil_error *err)
{
    *out = NULL;
    column cols[NCOLS];
    memcpy(cols, columns_all, sizeof cols);
    int have[NSRC];
    uint64_t first[NSRC] = { 0 }, last[NSRC] = { 0 };
    for (int s = 0; s < NSRC; s++)
        have[s] = epsil_recording_seq_range(r, sources[s].topic, sources[s].side, &first[s], &last[s]) == 0;
    /* rack position: the fused estimate, else the laser */
    if (!have[SRC_RACK]) {
        cols[2].src = SRC_RIG;
        cols[2].member = "rack_pos_laser_m";
    }
    if (!have[SRC_VEH] && have[SRC_TRT]) {
        cols[NCOLS - 1].src = SRC_TRT;
        cols[NCOLS - 1].member = "lat_acc_mps2";
    }
    size_t offset[NCOLS];
    for (size_t c = 0; c < NCOLS; c++)
        if ((offset[c] = column_offset(&cols[c])) == EPSIL_FIELD_NONE)
            return epsil_fail(err, -EINVAL, "recording: column %s: %s has no double member %s", cols[c].name,
                              epsil_rec_topic_get(sources[cols[c].src].topic)->name, cols[c].member);
    uint64_t k0 = 0, k1 = UINT64_MAX;
    for (size_t c = 0; c < NCOLS; c++) {
        if (!cols[c].required)
            continue;
        src_id s = cols[c].src;
        if (!have[s])
            return epsil_fail(err, -ENOENT, "%s: no %s%s samples: cannot make column %s", r->path,
                              epsil_rec_topic_get(sources[s].topic)->name,
                              keyed(sources[s].topic) ? (sources[s].side ? " (right)" : " (left)") : "",
                              cols[c].name);
        k0 = first[s] > k0 ? first[s] : k0;
        k1 = last[s] < k1 ? last[s] : k1;
    }
    if (k1 < k0 || k1 - k0 + 1 < 2)
        return epsil_fail(err, -ENODATA, "%s: the required topics overlap on fewer than 2 cycles", r->path);
    size_t nrows = (size_t)(k1 - k0 + 1);

    epsil_run_table *tab = epsil_run_table_new();
    if (!tab)
        return epsil_fail(err, -ENOMEM, "%s: out of memory", r->path);
    int rc = epsil_run_table_add_column(tab, "t_s", err);
    size_t used[NCOLS];
    size_t nused = 0;
    for (size_t c = 0; c < NCOLS && rc >= 0; c++) {
        if (!have[cols[c].src])
            continue;
        rc = epsil_run_table_add_column(tab, cols[c].name, err);
        used[nused++] = c;
    }
    if (rc >= 0)
        rc = epsil_run_table_resize(tab, nrows, err);
    if (rc < 0) {
        epsil_run_table_free(tab);
        return rc;
    }
    double *t_col = epsil_run_table_column_mut(tab, "t_s");
    double *data[NCOLS];
    uint64_t missing[NCOLS] = { 0 };
    double held[NCOLS] = { 0 };
    for (size_t j = 0; j < nused; j++)
        data[j] = epsil_run_table_column_mut(tab, cols[used[j]].name);
    for (size_t i = 0; i < nrows; i++) {
        uint64_t k = k0 + i;
        t_col[i] = (double)k * r->period_s;
        for (size_t j = 0; j < nused; j++) {
            const column *c = &cols[used[j]];
            const void *row = epsil_recording_find(r, sources[c->src].topic, sources[c->src].side, k);
            if (row)
                memcpy(&held[j], (const char *)row + offset[used[j]], sizeof(double));
            else
                missing[j]++;
            data[j][i] = held[j];
        }
    }
    epsil_run_table_set_meta(tab, "source", r->path, NULL);
    epsil_run_table_set_meta(tab, "format", "epsil recorder export (topics joined on seq)", NULL);
    epsil_run_table_set_metaf(tab, NULL, "seq0", "%llu", (unsigned long long)k0);
    epsil_run_table_set_metaf(tab, NULL, "period_s", "%.17g", r->period_s);
    epsil_run_table_set_metaf(tab, NULL, "seq_gaps_total", "%llu", (unsigned long long)r->seq_gaps_total);
    epsil_run_table_set_metaf(tab, NULL, "duplicates_total", "%llu", (unsigned long long)r->duplicates_total);
    epsil_run_table_set_metaf(tab, NULL, "late_total", "%llu", (unsigned long long)r->late_total);
    if (r->build_rev)
        epsil_run_table_set_meta(tab, "build_rev", r->build_rev, NULL);
    char man[128];
    double dur = 0;
    if (epsil_recording_manoeuvre(r, man, sizeof man, &dur) == 0)
        epsil_run_table_set_meta(tab, "manoeuvre", man, NULL);
    for (size_t j = 0; j < nused; j++) {
        char key[96];
        snprintf(key, sizeof key, "missing_cycles.%s", cols[used[j]].name);
        epsil_run_table_set_metaf(tab, NULL, key, "%llu", (unsigned long long)missing[j]);
    }
    if (r->config_ini)
        epsil_run_table_set_meta(tab, "params", r->config_ini, NULL);
    *out = tab;
    return 0;
}

int epsil_recording_to_table(const char *h5path, epsil_run_table **out, epsil_error *err)
{
    epsil_recording *r = NULL;
    int rc = epsil_recording_load(h5path, &r, err);
    if (rc < 0)
        return rc;
    rc = epsil_recording_join(r, out, err);
    epsil_recording_free(r);
    return rc;
}

int epsil_recording_is_recorder_file(const char *path)
{
    epsil_rec_file *f = NULL;
    if (epsil_rec_file_open(path, &f, NULL) < 0)
        return 0;
    char *fmt = NULL;
    int yes = epsil_rec_file_attr_string(f, "format", &fmt, NULL) == 0 && strncmp(fmt, "epsil-recording/", 16) == 0;
    free(fmt);
    epsil_rec_file_close(f);
    return yes;
}
