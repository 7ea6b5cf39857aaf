/* recorder: loss counting by seq (keyed sides, wrap, duplicates, late, restart), row buffers,
 * and the HDF5 round trip of a synthetic recording written by the recorder's writer. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include <hdf5.h>

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "core/params.h"
#include "recorder/recorder.h"
#include "io/recording_h5.h"

static void test_seq_counter_basic(void **state)
{
    (void)state;
    epsil_seq_counter c = { 0 };
    assert_int_equal(epsil_seq_counter_add(&c, 10), EPSIL_SEQ_FIRST);
    assert_int_equal(epsil_seq_counter_add(&c, 11), EPSIL_SEQ_NEXT);
    assert_int_equal(epsil_seq_counter_add(&c, 15), EPSIL_SEQ_GAP);   /* 12, 13, 14 lost */
    assert_int_equal(epsil_seq_counter_add(&c, 15), EPSIL_SEQ_DUPLICATE);
    assert_int_equal(epsil_seq_counter_add(&c, 13), EPSIL_SEQ_LATE);  /* arrives late: not lost twice */
    assert_int_equal(epsil_seq_counter_add(&c, 16), EPSIL_SEQ_NEXT);
    assert_int_equal(c.received, 6);
    assert_int_equal(c.gaps, 3);
    assert_int_equal(c.gap_events, 1);
    assert_int_equal(c.duplicates, 1);
    assert_int_equal(c.late, 1);
    assert_int_equal(c.first_seq, 10);
    assert_int_equal(c.last_seq, 16);
}

/* control topics: a publisher's seq-0 initial sample, then the cycle it joins at (the gateway's
 * pre-arm driver command, then cycle k + 1): no cycles lost; a gap after that still counts, and
 * a restarted publisher (seq 0 again) joins the count the same way */
static void test_seq_counter_initial_sample(void **state)
{
    (void)state;
    epsil_seq_counter c = { .zero_is_initial = 1 };
    assert_int_equal(epsil_seq_counter_add(&c, 0), EPSIL_SEQ_FIRST);
    assert_int_equal(epsil_seq_counter_add(&c, 4), EPSIL_SEQ_NEXT);
    assert_int_equal(epsil_seq_counter_add(&c, 5), EPSIL_SEQ_NEXT);
    assert_int_equal(epsil_seq_counter_add(&c, 8), EPSIL_SEQ_GAP);
    for (uint64_t s = 9; s < 3000; s++)
        epsil_seq_counter_add(&c, s);
    assert_int_equal(epsil_seq_counter_add(&c, 0), EPSIL_SEQ_RESTART);
    assert_int_equal(epsil_seq_counter_add(&c, 3100), EPSIL_SEQ_NEXT);
    assert_int_equal(c.gaps, 2);
    assert_int_equal(c.restarts, 1);
    /* status topics count from 0 as any other sample: 0 then 3 is two lost */
    epsil_seq_counter d = { 0 };
    epsil_seq_counter_add(&d, 0);
    assert_int_equal(epsil_seq_counter_add(&d, 3), EPSIL_SEQ_GAP);
    assert_int_equal(d.gaps, 2);
}

static void test_seq_counter_wrap_restart(void **state)
{
    (void)state;
    epsil_seq_counter c = { 0 };
    epsil_seq_counter_add(&c, UINT64_MAX - 1);
    assert_int_equal(epsil_seq_counter_add(&c, UINT64_MAX), EPSIL_SEQ_NEXT);
    assert_int_equal(epsil_seq_counter_add(&c, 0), EPSIL_SEQ_NEXT);      /* wrap is not a gap */
    assert_int_equal(epsil_seq_counter_add(&c, 2), EPSIL_SEQ_GAP);       /* 1 lost across 0 */
    assert_int_equal(c.gaps, 1);

    epsil_seq_counter d = { 0 };
    for (uint64_t s = 0; s < 5000; s++)
        epsil_seq_counter_add(&d, s);
    /* the publisher restarts: back to 0, not 5000 samples late, not a huge gap */
    assert_int_equal(epsil_seq_counter_add(&d, 0), EPSIL_SEQ_RESTART);
    assert_int_equal(epsil_seq_counter_add(&d, 1), EPSIL_SEQ_NEXT);
    assert_int_equal(d.gaps, 0);
    assert_int_equal(d.restarts, 1);
    /* far behind without reaching 0: also a restart */
    assert_int_equal(epsil_seq_counter_add(&d, 2), EPSIL_SEQ_NEXT);
    for (uint64_t s = 3; s < 3000; s++)
        epsil_seq_counter_add(&d, s);
    assert_int_equal(epsil_seq_counter_add(&d, 100), EPSIL_SEQ_RESTART);
    assert_int_equal(d.gaps, 0);
}

/* Keyed topics: each side counts its own seq; interleaving the sides is not a gap. */
static void test_keyed_sides(void **state)
{
    (void)state;
    epsil_recorder *r = NULL;
    assert_int_equal(epsil_recorder_new(8, &r, NULL), 0);
    epsil_ActuatorFeedback fb;
    memset(&fb, 0, sizeof fb);
    uint64_t lost_right = 0;
    for (uint64_t k = 0; k < 100; k++) {
        fb.side = 0;
        fb.seq = k;
        assert_true(epsil_recorder_add(r, EPSIL_REC_ACTUATOR_FEEDBACK, &fb) >= 0);
        if (k % 10 == 3) { /* right side loses cycles 3, 13, 23, ... */
            lost_right++;
            continue;
        }
        fb.side = 1;
        assert_true(epsil_recorder_add(r, EPSIL_REC_ACTUATOR_FEEDBACK, &fb) >= 0);
    }
    epsil_rec_instance inst[4];
    size_t n = epsil_recorder_instances(r, inst, 4);
    assert_int_equal(n, 2);
    assert_string_equal(inst[0].instance, "left");
    assert_string_equal(inst[1].instance, "right");
    assert_int_equal(inst[0].c.gaps, 0);
    assert_int_equal(inst[0].c.received, 100);
    assert_int_equal(inst[1].c.gaps, lost_right);
    assert_int_equal(inst[1].c.gap_events, lost_right);

    /* ServiceStatus: one counter per (service, instance) */
    epsil_ServiceStatus st;
    memset(&st, 0, sizeof st);
    for (uint64_t s = 0; s < 10; s++) {
        snprintf(st.service, sizeof st.service, "actuator-controller");
        st.seq = s;
        st.instance = 0;
        epsil_recorder_add(r, EPSIL_REC_SERVICE_STATUS, &st);
        st.instance = 1;
        if (s != 5)
            epsil_recorder_add(r, EPSIL_REC_SERVICE_STATUS, &st);
        snprintf(st.service, sizeof st.service, "shaper");
        st.instance = 0;
        epsil_recorder_add(r, EPSIL_REC_SERVICE_STATUS, &st);
    }
    epsil_seq_counter sum;
    epsil_recorder_topic_counter(r, EPSIL_REC_SERVICE_STATUS, &sum);
    assert_int_equal(sum.gaps, 1);
    assert_int_equal(sum.received, 29);
    assert_int_equal(epsil_recorder_instances(r, NULL, 0), 5);

    /* status fill: two parts cover the ten topics */
    epsil_ServiceStatus out0, out1;
    memset(&out0, 0, sizeof out0);
    memset(&out1, 0, sizeof out1);
    epsil_recorder_fill_status(r, 0, &out0);
    epsil_recorder_fill_status(r, 1, &out1);
    assert_int_equal(out0.n_inputs + out1.n_inputs, EPSIL_REC_NTOPICS);
    assert_string_equal(out0.inputs[1].topic, "ActuatorFeedback");
    assert_int_equal(out0.inputs[1].seq_gaps, lost_right);
    assert_int_equal(out0.inputs[1].samples, 200 - lost_right);
    assert_string_equal(out1.inputs[3].topic, "ServiceStatus");
    assert_int_equal(out1.inputs[3].seq_gaps, 1);
    epsil_recorder_free(r);
}

static void test_buffer_grows(void **state)
{
    (void)state;
    epsil_recorder *r = NULL;
    assert_int_equal(epsil_recorder_new(4, &r, NULL), 0);
    epsil_RigSensors s;
    memset(&s, 0, sizeof s);
    int full_at = -1;
    for (int i = 0; i < 50; i++) {
        s.seq = (uint64_t)i;
        s.sw_angle_rad = i * 0.5;
        int rc = epsil_recorder_add(r, EPSIL_REC_RIG_SENSORS, &s);
        assert_true(rc >= 0);
        if (rc == 1 && full_at < 0)
            full_at = i;
    }
    assert_int_equal(full_at, 3); /* block of 4 reached at the 4th row */
    size_t n;
    const epsil_RigSensors *rows = epsil_recorder_rows(r, EPSIL_REC_RIG_SENSORS, &n);
    assert_int_equal(n, 50);   /* nothing dropped when the writer lags */
    for (int i = 0; i < 50; i++)
        assert_true(rows[i].sw_angle_rad == i * 0.5);
    assert_int_equal(epsil_recorder_buffered(r), 50);
    epsil_recorder_clear(r, EPSIL_REC_RIG_SENSORS);
    assert_int_equal(epsil_recorder_buffered(r), 0);
    epsil_recorder_free(r);
}

static size_t kind_align(const epsil_rec_field *f)
{
    switch (f->kind) {
    case EPSIL_REC_U8:
    case EPSIL_REC_STR: return 1;
    case EPSIL_REC_U32: return 4;
    default: return 8;
    }
}

static void check_layout(const char *what, const epsil_rec_field *f, size_t n, size_t size)
{
    size_t end = 0;
    for (size_t i = 0; i < n; i++) {
        size_t a = kind_align(&f[i]);
        size_t expect = (end + a - 1) / a * a;
        if (f[i].offset != expect)
            fail_msg("%s.%s at offset %zu, expected %zu: a member is missing from the table", what, f[i].name,
                     f[i].offset, expect);
        end = f[i].offset + f[i].size * f[i].count;
    }
    if ((end + 7) / 8 * 8 != size)
        fail_msg("%s: table ends at %zu, struct size %zu: a member is missing from the table", what, end, size);
}

/* The unit of a member name in the generated tables (every member of that name, in any topic or
 * in ServiceStatus.inputs, has the same one). */
static const char *unit_of(const char *member)
{
    const char *unit = NULL;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        for (size_t i = 0; i < ti->n_fields; i++) {
            const epsil_rec_field *f = &ti->fields[i];
            for (size_t j = 0; j < (f->kind == EPSIL_REC_SUB ? f->n_sub : 1); j++) {
                const epsil_rec_field *g = f->kind == EPSIL_REC_SUB ? &f->sub[j] : f;
                if (strcmp(g->name, member) != 0)
                    continue;
                if (unit && strcmp(unit, g->unit) != 0)
                    fail_msg("%s: units %s and %s", member, unit, g->unit);
                unit = g->unit;
            }
        }
    }
    if (!unit)
        fail_msg("no member %s in any topic", member);
    return unit;
}

static void test_units(void **state)
{
    (void)state;
    assert_string_equal(unit_of("sw_angle_rad"), "rad");
    assert_string_equal(unit_of("sw_torque_Nm"), "N.m");   /* as io/runfile.h */
    assert_string_equal(unit_of("rack_pos_m"), "m");
    assert_string_equal(unit_of("loadcell_force_N"), "N");
    assert_string_equal(unit_of("rod_vel_mps"), "m/s");
    assert_string_equal(unit_of("rack_acc_mps2"), "m/s^2");
    assert_string_equal(unit_of("current_cmd_A"), "A");
    assert_string_equal(unit_of("yaw_rate_rad_per_s"), "rad/s");
    assert_string_equal(unit_of("sw_acc_rad_per_s2"), "rad/s^2");
    assert_string_equal(unit_of("t_source_ns"), "ns");
    assert_string_equal(unit_of("duration_s"), "s");
    assert_string_equal(unit_of("latency_p99_us"), "us");
    assert_string_equal(unit_of("seq"), "1");
    assert_string_equal(unit_of("fsm_state"), "1");
    assert_string_equal(unit_of("rss_MB"), "MB");
    assert_string_equal(unit_of("uptime_s"), "s");
    assert_string_equal(unit_of("cpu_us_per_cycle"), "1");   /* no unit suffix at the end */
    assert_string_equal(unit_of("manoeuvre"), "");           /* strings */
    assert_string_equal(unit_of("service"), "");
    /* the field tables cover the generated structs member by member (no member missing: each
     * one starts where the previous ends, after alignment, and the last ends the struct) */
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        assert_int_equal(epsil_rec_topic_find(ti->name), t);
        check_layout(ti->name, ti->fields, ti->n_fields, ti->size);
        for (size_t i = 0; i < ti->n_fields; i++)
            if (ti->fields[i].kind == EPSIL_REC_SUB)
                check_layout(ti->fields[i].name, ti->fields[i].sub, ti->fields[i].n_sub, ti->fields[i].size);
    }
}

/* ---- HDF5 round trip ---------------------------------------------------------------------- */

/* A deterministic synthetic sample of topic t for cycle k (padding zero). */
static void synth(epsil_rec_topic t, uint64_t k, int side, void *buf)
{
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    memset(buf, 0, ti->size);
    for (size_t i = 0; i < ti->n_fields; i++) {
        const epsil_rec_field *f = &ti->fields[i];
        char *p = (char *)buf + f->offset;
        double x = (double)k * 0.001 + (double)i * 0.37 + side * 11.0;
        switch (f->kind) {
        case EPSIL_REC_U8: *(uint8_t *)p = (uint8_t)((k + i) % 11); break;
        case EPSIL_REC_U32: { uint32_t v = (uint32_t)(k * 3 + i); memcpy(p, &v, sizeof v); break; }
        case EPSIL_REC_U64: { uint64_t v = k; memcpy(p, &v, sizeof v); break; }
        case EPSIL_REC_I64: { int64_t v = (int64_t)k * 1000000 + 17; memcpy(p, &v, sizeof v); break; }
        case EPSIL_REC_F64: { double v = sin(x) * 1e3; memcpy(p, &v, sizeof v); break; }
        case EPSIL_REC_STR: snprintf(p, f->size, "s%llu_%zu", (unsigned long long)(k % 97), i); break;
        case EPSIL_REC_SUB:
            for (size_t e = 0; e < f->count; e++) {
                epsil_InputStatus *in = (epsil_InputStatus *)(p + e * f->size);
                snprintf(in->topic, sizeof in->topic, "T%zu", e);
                in->samples = k + e;
                in->seq_gaps = e;
                in->latency_p99_us = 1.5 * (double)e;
            }
            break;
        }
    }
    if (ti->key == EPSIL_REC_KEY_SIDE)
        *(uint8_t *)buf = (uint8_t)side;
    memcpy((char *)buf + ti->seq_offset, &k, sizeof k);
}

static char *default_ini(void)
{
    epsil_params p;
    epsil_params_defaults(&p);
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    epsil_params_write(&p, f);
    fclose(f);
    return buf;
}

static void round_trip(int pack, int deflate)
{
    char path[] = "/tmp/test_recorder_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    char *ini = default_ini();
    epsil_rec_h5_meta meta = { .config_ini = ini, .build_rev = EPSIL_BUILD_REV, .created_utc = "2026-01-01T00:00:00Z",
                               .source = "test", .profile = "net", .domain = 3, .period_s = 0.001,
                               .chunk_rows = 64, .pack = pack, .deflate = deflate };
    epsil_rec_h5 *h = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_rec_h5_create(path, &meta, &h, &err), 0);
    epsil_recorder *r = NULL;
    assert_int_equal(epsil_recorder_new(100, &r, NULL), 0);
    const uint64_t N = 1000;
    unsigned char buf[sizeof(epsil_ServiceStatus)];
    size_t expected[EPSIL_REC_NTOPICS] = { 0 };
    for (uint64_t k = 0; k < N; k++) {
        for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
            const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
            int sides = ti->key == EPSIL_REC_KEY_SIDE ? 2 : 1;
            if ((t == EPSIL_REC_SERVICE_STATUS || t == EPSIL_REC_RUN_CONTROL) && k % 100 != 0)
                continue;
            for (int s = 0; s < sides; s++) {
                if (t == EPSIL_REC_RACK_STATE && k == 500)
                    continue;   /* one lost sample */
                synth((epsil_rec_topic)t, k, s, buf);
                int full = epsil_recorder_add(r, (epsil_rec_topic)t, buf);
                assert_true(full >= 0);
                expected[t]++;
                if (full) {
                    size_t n;
                    const void *rows = epsil_recorder_rows(r, (epsil_rec_topic)t, &n);
                    assert_int_equal(epsil_rec_h5_append(h, (epsil_rec_topic)t, rows, n, &err), 0);
                    epsil_recorder_clear(r, (epsil_rec_topic)t);
                }
            }
        }
        if (k % 300 == 299)
            assert_int_equal(epsil_recorder_checkpoint(r, h, &err), 0);
    }
    assert_int_equal(epsil_recorder_checkpoint(r, h, &err), 0);
    assert_int_equal(epsil_rec_h5_close(h, &err), 0);
    epsil_recorder_free(r);

    epsil_rec_file *f = NULL;
    assert_int_equal(epsil_rec_file_open(path, &f, &err), 0);
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        void *rows = NULL;
        size_t n = 0;
        assert_int_equal(epsil_rec_file_read(f, (epsil_rec_topic)t, &rows, &n, &err), 0);
        assert_int_equal(n, expected[t]);
        /* every row back, byte for byte, in order */
        size_t i = 0;
        for (uint64_t k = 0; k < N; k++) {
            if ((t == EPSIL_REC_SERVICE_STATUS || t == EPSIL_REC_RUN_CONTROL) && k % 100 != 0)
                continue;
            int sides = ti->key == EPSIL_REC_KEY_SIDE ? 2 : 1;
            for (int s = 0; s < sides; s++) {
                if (t == EPSIL_REC_RACK_STATE && k == 500)
                    continue;
                synth((epsil_rec_topic)t, k, s, buf);
                assert_memory_equal((char *)rows + i * ti->size, buf, ti->size);
                i++;
            }
        }
        free(rows);
        /* a unit attribute per member */
        for (size_t m = 0; m < ti->n_fields; m++) {
            if (ti->fields[m].kind == EPSIL_REC_SUB)
                continue;
            char name[96], *u = NULL;
            snprintf(name, sizeof name, "units.%s", ti->fields[m].name);
            assert_int_equal(epsil_rec_file_dataset_attr(f, (epsil_rec_topic)t, name, &u, &err), 0);
            assert_string_equal(u, ti->fields[m].unit);
            free(u);
        }
    }
    char *u = NULL;
    assert_int_equal(epsil_rec_file_dataset_attr(f, EPSIL_REC_RIG_SENSORS, "units.sw_angle_rad", &u, &err), 0);
    assert_string_equal(u, "rad");
    free(u);
    assert_int_equal(epsil_rec_file_dataset_attr(f, EPSIL_REC_SERVICE_STATUS, "units.inputs.latency_p50_us", &u, &err), 0);
    assert_string_equal(u, "us");
    free(u);
    /* root attributes: the full configuration and the build revision */
    char *cfg = NULL, *rev = NULL, *fmt = NULL;
    assert_int_equal(epsil_rec_file_attr_string(f, "config", &cfg, &err), 0);
    assert_string_equal(cfg, ini);
    assert_int_equal(epsil_rec_file_attr_string(f, "build_rev", &rev, &err), 0);
    assert_string_equal(rev, EPSIL_BUILD_REV);
    assert_int_equal(epsil_rec_file_attr_string(f, "format", &fmt, &err), 0);
    assert_string_equal(fmt, EPSIL_REC_FORMAT);
    double period = 0;
    assert_int_equal(epsil_rec_file_attr_double(f, "period_s", &period, &err), 0);
    assert_true(period == 0.001);
    free(cfg);
    free(rev);
    free(fmt);
    /* /gaps: the one lost RackState sample, per instance */
    epsil_rec_gap_row *g = NULL;
    size_t ng = 0;
    assert_int_equal(epsil_rec_file_gaps(f, &g, &ng, &err), 0);
    uint64_t lost = 0;
    int found_rack = 0;
    for (size_t i = 0; i < ng; i++) {
        lost += g[i].gaps;
        if (strcmp(g[i].topic, "RackState") == 0) {
            found_rack = 1;
            assert_int_equal(g[i].gaps, 1);
            assert_int_equal(g[i].received, N - 1);
            assert_int_equal(g[i].first_seq, 0);
            assert_int_equal(g[i].last_seq, N - 1);
        }
        if (strcmp(g[i].topic, "RunControl") == 0)
            assert_int_equal(g[i].gaps, 99 * 9); /* seq 0,100,..: counted as lost by seq */
    }
    assert_true(found_rack);
    /* RackState + RunControl (each synthetic status names another service: no gaps there) */
    assert_int_equal(lost, 1 + 99 * 9);
    free(g);
    epsil_rec_file_close(f);

    /* h5dump (hdf5-tools) reads the file, if installed */
    if (access("/usr/bin/h5dump", X_OK) == 0) {
        char cmd[256];
        snprintf(cmd, sizeof cmd, "/usr/bin/h5dump -A %s > /dev/null 2>&1", path);
        assert_int_equal(system(cmd), 0);
    }
    /* the chunks of every dataset are indexed by an extensible array (the 1.10 format), not a
     * v1 B-tree: the B-tree's nodes stay in the writer's memory, ~9 KB per 64 chunks, so the
     * recorder's heap grew with the run (7 KB/s at 11 k samples/s) */
    hid_t file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(file >= 0);
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        hid_t ds = H5Dopen2(file, epsil_rec_topic_get((epsil_rec_topic)t)->name, H5P_DEFAULT);
        assert_true(ds >= 0);
        H5D_chunk_index_t idx = H5D_CHUNK_IDX_BTREE;
        assert_true(H5Dget_chunk_index_type(ds, &idx) >= 0);
        assert_int_equal(idx, H5D_CHUNK_IDX_EARRAY);
        H5Dclose(ds);
    }
    H5Fclose(file);
    free(ini);
    unlink(path);
}

/* the C layout as file type (default), packed, and packed + deflate */
static void test_h5_round_trip(void **state)
{
    (void)state;
    round_trip(0, 0);
    round_trip(1, 0);
    round_trip(1, 1);
}

static void test_h5_errors(void **state)
{
    (void)state;
    epsil_error err = { 0 };
    epsil_rec_file *f = NULL;
    assert_true(epsil_rec_file_open("/nonexistent/x.h5", &f, &err) < 0);
    assert_non_null(strstr(err.msg, "/nonexistent/x.h5"));
    epsil_rec_h5 *h = NULL;
    epsil_error err2 = { 0 };
    epsil_rec_h5_meta meta = { .config_ini = "" };
    assert_true(epsil_rec_h5_create("/nonexistent/dir/x.h5", &meta, &h, &err2) < 0);
    assert_non_null(strstr(err2.msg, "/nonexistent/dir/x.h5"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_seq_counter_basic),
        cmocka_unit_test(test_seq_counter_wrap_restart),
        cmocka_unit_test(test_seq_counter_initial_sample),
        cmocka_unit_test(test_keyed_sides),
        cmocka_unit_test(test_buffer_grows),
        cmocka_unit_test(test_units),
        cmocka_unit_test(test_h5_round_trip),
        cmocka_unit_test(test_h5_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
