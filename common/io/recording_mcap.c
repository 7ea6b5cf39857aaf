/* A recording as MCAP (io/mcap.h epsil_recording_to_mcap): JSON schemas and JSON messages from
 * the generated field tables. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/mcap.h"
#include "io/recording_h5.h"

static cJSON *field_schema(const epsil_field *f);

static cJSON *struct_schema(const char *title, const epsil_field *fields, size_t n)
{
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "type", "object");
    if (title)
        cJSON_AddStringToObject(o, "title", title);
    cJSON *props = cJSON_AddObjectToObject(o, "properties");
    for (size_t i = 0; i < n; i++)
        cJSON_AddItemToObject(props, fields[i].name, field_schema(&fields[i]));
    return o;
}

static cJSON *field_schema(const epsil_field *f)
{
    if (f->kind == EPSIL_FIELD_STRUCT) {
        cJSON *a = cJSON_CreateObject();
        cJSON_AddStringToObject(a, "type", "array");
        cJSON_AddNumberToObject(a, "maxItems", (double)f->count);
        cJSON_AddItemToObject(a, "items", struct_schema(NULL, f->sub, f->n_sub));
        return a;
    }
    cJSON *o = cJSON_CreateObject();
    const char *type = f->kind == EPSIL_FIELD_STR ? "string" : f->kind == EPSIL_FIELD_F64 ? "number" : "integer";
    cJSON_AddStringToObject(o, "type", type);
    if (f->unit && *f->unit) {
        char d[64];
        snprintf(d, sizeof d, "unit: %s", f->unit);
        cJSON_AddStringToObject(o, "description", d);
    }
    return o;
}

static cJSON *struct_json(const unsigned char *p, const epsil_field *fields, size_t n);

static cJSON *field_json(const unsigned char *p, const epsil_field *f)
{
    const unsigned char *q = p + f->offset;
    switch (f->kind) {
    case EPSIL_FIELD_U8: return cJSON_CreateNumber(*q);
    case EPSIL_FIELD_U32: {
        uint32_t v;
        memcpy(&v, q, sizeof v);
        return cJSON_CreateNumber(v);
    }
    case EPSIL_FIELD_U64: {
        uint64_t v;
        memcpy(&v, q, sizeof v);
        return cJSON_CreateNumber((double)v);
    }
    case EPSIL_FIELD_I64: {
        int64_t v;
        memcpy(&v, q, sizeof v);
        return cJSON_CreateNumber((double)v);
    }
    case EPSIL_FIELD_F64: {
        double v;
        memcpy(&v, q, sizeof v);
        return isfinite(v) ? cJSON_CreateNumber(v) : cJSON_CreateNull();
    }
    case EPSIL_FIELD_STR: {
        char s[256];
        size_t n = f->size < sizeof s ? f->size : sizeof s - 1;
        memcpy(s, q, n);
        s[n] = 0;
        return cJSON_CreateString(s);
    }
    case EPSIL_FIELD_STRUCT: {
        cJSON *a = cJSON_CreateArray();
        for (size_t i = 0; i < f->count; i++)
            cJSON_AddItemToArray(a, struct_json(q + i * f->size, f->sub, f->n_sub));
        return a;
    }
    }
    return cJSON_CreateNull();
}

static cJSON *struct_json(const unsigned char *p, const epsil_field *fields, size_t n)
{
    cJSON *o = cJSON_CreateObject();
    for (size_t i = 0; i < n; i++)
        cJSON_AddItemToObject(o, fields[i].name, field_json(p, &fields[i]));
    return o;
}

typedef struct topic_data {
    void *rows;
    int64_t *rx;
    size_t n, n_rx, next;
    int channel;
} topic_data;

static int64_t t_source(const epsil_type_info *ti, const void *row)
{
    int64_t v = 0;
    if (ti->t_source_offset != EPSIL_FIELD_NONE)
        memcpy(&v, (const char *)row + ti->t_source_offset, sizeof v);
    return v;
}

/* Declare a schema and a channel per topic with rows. */
static int declare(epsil_mcap *m, topic_data *td, epsil_error *err)
{
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        td[t].channel = -1;
        if (td[t].n == 0)
            continue;
        const epsil_type_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        cJSON *s = struct_schema(ti->name, ti->fields, ti->n_fields);
        cJSON_AddStringToObject(s, "$schema", "https://json-schema.org/draft/2020-12/schema");
        char *text = cJSON_PrintUnformatted(s);
        cJSON_Delete(s);
        if (!text)
            return epsil_fail(err, -ENOMEM, "mcap: out of memory");
        char name[96];
        snprintf(name, sizeof name, "epsil.%s", ti->name);
        int sid = epsil_mcap_schema(m, name, "jsonschema", text, strlen(text), err);
        free(text);
        if (sid < 0)
            return sid;
        char topic[96];
        snprintf(topic, sizeof topic, "/%s", ti->name);
        td[t].channel = epsil_mcap_channel(m, (uint16_t)sid, topic, "json", err);
        if (td[t].channel < 0)
            return td[t].channel;
    }
    return 0;
}

typedef struct clock_map {
    int have;
    int64_t rt, mono;
} clock_map;

static uint64_t to_utc(const clock_map *c, int64_t mono)
{
    int64_t v = c->have ? c->rt + (mono - c->mono) : mono;
    return v > 0 ? (uint64_t)v : 0;
}

/* The messages of every topic, merged in receive-time order. */
static int write_messages(epsil_mcap *m, topic_data *td, const clock_map *cm, uint64_t *counts, epsil_error *err)
{
    int rc = 0;
    for (;;) {
        int best = -1;
        int64_t best_t = 0;
        for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
            if (td[t].channel < 0 || td[t].next >= td[t].n)
                continue;
            const epsil_type_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
            const void *row = (const char *)td[t].rows + td[t].next * ti->size;
            int64_t lt = td[t].next < td[t].n_rx && td[t].rx[td[t].next] ? td[t].rx[td[t].next] : t_source(ti, row);
            if (best < 0 || lt < best_t) {
                best = t;
                best_t = lt;
            }
        }
        if (best < 0 || rc < 0)
            break;
        topic_data *d = &td[best];
        const epsil_type_info *ti = epsil_rec_topic_get((epsil_rec_topic)best);
        const unsigned char *row = (const unsigned char *)d->rows + d->next * ti->size;
        cJSON *j = struct_json(row, ti->fields, ti->n_fields);
        char *text = cJSON_PrintUnformatted(j);
        cJSON_Delete(j);
        if (!text)
            return epsil_fail(err, -ENOMEM, "mcap: out of memory");
        rc = epsil_mcap_message(m, (uint16_t)d->channel, (uint32_t)d->next, to_utc(cm, best_t),
                                to_utc(cm, t_source(ti, row)), text, strlen(text), err);
        free(text);
        if (counts)
            counts[best]++;
        d->next++;
    }
    return rc;
}

static int metadata(epsil_mcap *m, epsil_rec_file *f, epsil_error *err)
{
    static const char *const keys[] = { "format", "build_rev", "created_utc", "source", "profile", "manoeuvre",
                                        "command_line", "anchor_utc" };
    const char *k[8], *v[8];
    char *vals[8] = { 0 };
    size_t n = 0;
    for (size_t i = 0; i < 8; i++)
        if (epsil_rec_file_attr_string(f, keys[i], &vals[n], NULL) == 0) {
            k[n] = keys[i];
            v[n] = vals[n];
            n++;
        }
    int rc = epsil_mcap_metadata(m, "recording", k, v, n, err);
    for (size_t i = 0; i < n; i++)
        free(vals[i]);
    return rc;
}

int epsil_recording_to_mcap(const char *in_h5, const char *out_mcap, uint64_t *counts, epsil_error *err)
{
    epsil_rec_file *f = NULL;
    int rc = epsil_rec_file_open(in_h5, &f, err);
    if (rc < 0)
        return rc;
    topic_data td[EPSIL_REC_NTOPICS];
    memset(td, 0, sizeof td);
    if (counts)
        memset(counts, 0, EPSIL_REC_NTOPICS * sizeof *counts);
    for (int t = 0; t < EPSIL_REC_NTOPICS && rc == 0; t++) {
        rc = epsil_rec_file_read(f, (epsil_rec_topic)t, &td[t].rows, &td[t].n, err);
        if (rc == 0)
            rc = epsil_rec_file_read_rx(f, (epsil_rec_topic)t, &td[t].rx, &td[t].n_rx, err);
    }
    clock_map cm = { 0 };
    cm.have = rc == 0 && epsil_rec_file_attr_i64(f, "anchor_realtime_ns", &cm.rt, NULL) == 0 &&
              epsil_rec_file_attr_i64(f, "anchor_monotonic_ns", &cm.mono, NULL) == 0;
    epsil_mcap *m = NULL;
    if (rc == 0)
        rc = epsil_mcap_open(out_mcap, "", 0, &m, err);
    if (rc == 0)
        rc = declare(m, td, err);
    if (rc == 0)
        rc = write_messages(m, td, &cm, counts, err);
    if (rc == 0)
        rc = metadata(m, f, err);
    if (m)
        rc = rc == 0 ? epsil_mcap_close(m, err) : (epsil_mcap_abort(m), rc);
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        free(td[t].rows);
        free(td[t].rx);
    }
    epsil_rec_file_close(f);
    return rc;
}
