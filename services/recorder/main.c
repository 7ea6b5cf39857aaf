/* epsil-recorder: subscribes to every topic (reliable, KEEP_ALL), buffers rows per topic and
 * appends them to one HDF5 file per run in blocks, checkpointing (drain + /gaps + H5Fflush)
 * every second, so a crash loses at most a second. Loss is counted by seq per instance and
 * published in ServiceStatus. SIGTERM/SIGINT, --duration or RunControl stop end the run with a
 * complete file.
 *   epsil-recorder --out FILE.h5 [--config FILE] [--profile shm|net] [--domain N]
 *                  [--duration S] [--block ROWS] [--deflate 0..9] [--bench-publish RATE] */
#include <dds/dds.h>
#include <errno.h>
#include <malloc.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "core/clock.h"
#include "core/histogram.h"
#include "core/log.h"
#include "core/notify.h"
#include "core/params.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/qos.h"
#include "dds/status.h"
#include "recorder/recorder.h"
#include "recorder/recorder_h5.h"

#define TAG "recorder"
/* samples per dds_take: the 2 ms poll finds a few per topic; take_topic loops until the reader
 * is empty, so this bounds only the buffer (32 rows of each topic, 50 KB; 256 held 400 KB) */
#define TAKE_MAX 32

static volatile sig_atomic_t g_stop;   /* signals received; set by the handler only */

static void on_signal(int sig)
{
    (void)sig;
    g_stop = g_stop + 1;   /* the second one skips the 200 ms tail */
}

typedef struct opts {
    const char *config, *out, *profile;
    int domain;
    double duration_s;
    size_t block_rows;
    int deflate;
    int pack;
    double bench_rate;   /* > 0: also publish synthetic RigSensors at this rate (benchmark) */
} opts;

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil-recorder --out FILE.h5 [--config FILE] [--profile shm|net] [--domain N]\n"
               "                      [--duration S] [--block ROWS] [--deflate 0..9] [--pack]\n"
               "                      [--bench-publish SAMPLES_PER_S]\n"
               "  records every epsil topic (reliable, KEEP_ALL) into one HDF5 file; flushes every second;\n"
               "  SIGTERM, --duration or RunControl stop end the run with a complete file.\n"
               "  --pack: no padding in the file (~8 %% smaller, HDF5 converts: ~5x slower writes).\n"
               "  --bench-publish: a writer in this process publishes RigSensors at that rate (benchmark).\n");
}

static int parse_args(int argc, char **argv, opts *o)
{
    *o = (opts){ .profile = "shm", .domain = 0, .block_rows = EPSIL_REC_BLOCK_ROWS };
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            exit(0);
        }
        if (strcmp(a, "--pack") == 0) {
            o->pack = 1;
            continue;
        }
        if (!v) {
            fprintf(stderr, "epsil-recorder: %s needs a value\n", a);
            return -EINVAL;
        }
        if (strcmp(a, "--config") == 0) o->config = v;
        else if (strcmp(a, "--out") == 0) o->out = v;
        else if (strcmp(a, "--profile") == 0) o->profile = v;
        else if (strcmp(a, "--domain") == 0) o->domain = atoi(v);
        else if (strcmp(a, "--duration") == 0) o->duration_s = atof(v);
        else if (strcmp(a, "--block") == 0) o->block_rows = (size_t)atol(v);
        else if (strcmp(a, "--deflate") == 0) o->deflate = atoi(v);
        else if (strcmp(a, "--bench-publish") == 0) o->bench_rate = atof(v);
        else {
            fprintf(stderr, "epsil-recorder: unknown option '%s'\n", a);
            return -EINVAL;
        }
        i++;
    }
    if (!o->out) {
        fprintf(stderr, "epsil-recorder: --out FILE.h5 is required\n");
        return -EINVAL;
    }
    if (o->block_rows == 0 || o->deflate < 0 || o->deflate > 9) {
        fprintf(stderr, "epsil-recorder: --block must be > 0 and --deflate in 0..9\n");
        return -EINVAL;
    }
    return 0;
}

static char *params_ini(const epsil_params *p)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    if (!f)
        return NULL;
    epsil_params_write(p, f);
    fclose(f);
    return buf;
}

typedef struct recorder_io {
    dds_entity_t pp;
    dds_entity_t topic[EPSIL_REC_NTOPICS];
    dds_entity_t reader[EPSIL_REC_NTOPICS];
    dds_entity_t reader_r[EPSIL_REC_NTOPICS]; /* a side-routed topic's right-side reader (else 0) */
    dds_entity_t status_writer;
    dds_entity_t bench_writer;
    unsigned char *take_buf[EPSIL_REC_NTOPICS];
    epsil_histogram lat[EPSIL_REC_NTOPICS];   /* from t_source_ns */
    epsil_histogram hop[EPSIL_REC_NTOPICS];   /* from the writer's DDS source timestamp */
} recorder_io;

static int io_open(recorder_io *io, const opts *o, epsil_error *err)
{
    memset(io, 0, sizeof *io);
    epsil_profile prof;
    int rc = epsil_profile_parse(o->profile, &prof, err);
    if (rc < 0)
        return rc;
    io->pp = epsil_participant_create_xml(prof, o->domain, EPSIL_DDS_RECORDER_XML, err);
    if (io->pp < 0)
        return (int)io->pp;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        const epsil_topic_info *di = epsil_topic_find(ti->name);
        if (!di || di->size != ti->size)
            return epsil_fail(err, -EINVAL, "recorder: topic %s not in the dds topic table", ti->name);
        io->topic[t] = epsil_topic_create(io->pp, di->id, err);
        if (io->topic[t] < 0)
            return (int)io->topic[t];
        if (t == EPSIL_REC_RUN_CONTROL) {
            /* transient local: a recorder started after the arm still gets the last command
             * (its manoeuvre is what `epsil replay --service vehicle-gateway` needs) */
            dds_qos_t *q = epsil_qos_new(prof, EPSIL_QOS_RECORDER_READER);
            dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
            io->reader[t] = dds_create_reader(io->pp, io->topic[t], q, NULL);
            dds_delete_qos(q);
            if (io->reader[t] < 0)
                return epsil_fail(err, -EIO, "dds_create_reader(%s): %s", ti->name, dds_strretcode(io->reader[t]));
        } else if (di->side_routed) {
            /* one reader per side's partition (dds/endpoint.h), same QoS */
            io->reader[t] = epsil_side_reader_create(io->pp, prof, di->id, 0, 1, err);
            if (io->reader[t] < 0)
                return (int)io->reader[t];
            io->reader_r[t] = epsil_side_reader_create(io->pp, prof, di->id, 1, 1, err);
            if (io->reader_r[t] < 0)
                return (int)io->reader_r[t];
        } else {
            /* reliable, KEEP_ALL, volatile (dds/qos.h, EPSIL_QOS_RECORDER_READER) */
            io->reader[t] = epsil_recorder_reader_create(io->pp, prof, di->id, err);
            if (io->reader[t] < 0)
                return (int)io->reader[t];
        }
        io->take_buf[t] = calloc(TAKE_MAX, ti->size);
        if (!io->take_buf[t])
            return epsil_fail(err, -ENOMEM, "out of memory");
        epsil_hist_reset(&io->lat[t]);
        epsil_hist_reset(&io->hop[t]);
    }
    io->status_writer = epsil_writer_create(io->pp, prof, EPSIL_T_SERVICE_STATUS, err);
    if (io->status_writer < 0)
        return (int)io->status_writer;
    if (o->bench_rate > 0) {
        /* the benchmark's publisher: reliable KEEP_ALL so that any loss is the recorder's */
        dds_qos_t *wq = dds_create_qos();
        dds_qset_reliability(wq, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
        dds_qset_history(wq, DDS_HISTORY_KEEP_ALL, 0);
        io->bench_writer = dds_create_writer(io->pp, io->topic[EPSIL_REC_RIG_SENSORS], wq, NULL);
        dds_delete_qos(wq);
        if (io->bench_writer < 0)
            return epsil_fail(err, -EIO, "dds_create_writer(RigSensors): %s", dds_strretcode(io->bench_writer));
    }
    return 0;
}

static void io_close(recorder_io *io)
{
    if (io->pp > 0)
        dds_delete(io->pp);
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        free(io->take_buf[t]);
}

typedef struct run_state {
    epsil_recorder *rec;
    epsil_rec_h5 *h5;
    int stop_requested;     /* RunControl command 3 seen */
} run_state;

/* Take everything available from reader rd of topic t without blocking. Returns samples taken or < 0. */
static int take_reader(recorder_io *io, run_state *rs, epsil_rec_topic t, dds_entity_t rd, int64_t now_ns,
                       epsil_error *err)
{
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    void *ptrs[TAKE_MAX];
    dds_sample_info_t info[TAKE_MAX];
    for (int i = 0; i < TAKE_MAX; i++)
        ptrs[i] = io->take_buf[t] + (size_t)i * ti->size;
    int total = 0;
    const dds_time_t now_rt = dds_time();
    for (;;) {
        dds_return_t n = dds_take(rd, ptrs, info, TAKE_MAX, TAKE_MAX);
        if (n < 0)
            return epsil_fail(err, -EIO, "dds_take(%s): %s", ti->name, dds_strretcode(n));
        for (int i = 0; i < n; i++) {
            if (!info[i].valid_data)
                continue;
            int64_t t_src;
            memcpy(&t_src, (const char *)ptrs[i] + ti->t_source_offset, sizeof t_src);
            if (t_src > 0 && now_ns >= t_src)
                epsil_hist_add(&io->lat[t], now_ns - t_src);
            if (info[i].source_timestamp != DDS_TIME_INVALID)
                epsil_hist_add(&io->hop[t], now_rt > info[i].source_timestamp ? now_rt - info[i].source_timestamp : 0);
            if (t == EPSIL_REC_RUN_CONTROL && ((const epsil_RunControl *)ptrs[i])->command == 3)
                rs->stop_requested = 1;
            int full = epsil_recorder_add(rs->rec, t, ptrs[i]);
            if (full < 0)
                return epsil_fail(err, full, "recorder: out of memory buffering %s", ti->name);
            if (full) {
                size_t nrows;
                const void *rows = epsil_recorder_rows(rs->rec, t, &nrows);
                int rc = epsil_rec_h5_append(rs->h5, t, rows, nrows, err);
                if (rc < 0)
                    return rc;
                epsil_recorder_clear(rs->rec, t);
            }
            total++;
        }
        if (n < TAKE_MAX)
            break;
    }
    return total;
}

/* Everything available on topic t (both of a side-routed topic's readers). */
static int take_topic(recorder_io *io, run_state *rs, epsil_rec_topic t, int64_t now_ns, epsil_error *err)
{
    int n = take_reader(io, rs, t, io->reader[t], now_ns, err);
    if (n >= 0 && io->reader_r[t] > 0) {
        int m = take_reader(io, rs, t, io->reader_r[t], now_ns, err);
        n = m < 0 ? m : n + m;
    }
    return n;
}

static void publish_status(recorder_io *io, const run_state *rs, uint64_t seq, uint64_t cycles,
                           uint64_t overruns)
{
    for (int part = 0; part < 2; part++) {
        epsil_ServiceStatus st;
        memset(&st, 0, sizeof st);
        snprintf(st.service, sizeof st.service, "recorder");
        st.instance = (uint8_t)part;
        st.seq = seq;
        st.t_source_ns = epsil_now_ns();
        st.cycles = cycles;
        st.overruns = overruns;
        st.state = 10;
        st.cpu_us_per_cycle = cycles ? epsil_cpu_time_s() * 1e6 / (double)cycles : 0.0;
        st.rss_MB = epsil_rss_MB();
        epsil_recorder_fill_status(rs->rec, part, &st);
        for (uint32_t i = 0; i < st.n_inputs; i++) {
            int t = epsil_rec_topic_find(st.inputs[i].topic);
            if (t < 0)
                continue;
            st.inputs[i].latency_p50_us = (double)epsil_hist_quantile(&io->lat[t], 0.5) / 1e3;
            st.inputs[i].latency_p99_us = (double)epsil_hist_quantile(&io->lat[t], 0.99) / 1e3;
            st.inputs[i].latency_max_us = (double)io->lat[t].max_ns / 1e3;
            st.inputs[i].hop_p50_us = (double)epsil_hist_quantile(&io->hop[t], 0.5) / 1e3;
            st.inputs[i].hop_p99_us = (double)epsil_hist_quantile(&io->hop[t], 0.99) / 1e3;
            st.inputs[i].hop_max_us = (double)io->hop[t].max_ns / 1e3;
        }
        epsil_write(io->status_writer, &st, sizeof st);
    }
}

static void bench_publish(recorder_io *io, uint64_t *seq, int64_t t0_ns, double rate, int64_t now_ns)
{
    uint64_t due = (uint64_t)((double)(now_ns - t0_ns) * 1e-9 * rate);
    epsil_RigSensors s;
    memset(&s, 0, sizeof s);
    uint64_t budget = 20000;   /* per poll: the take and the file writes must get their turn */
    while (*seq < due && budget-- > 0) {
        s.seq = *seq;
        s.t_source_ns = epsil_now_ns();
        s.sw_angle_rad = 1e-3 * (double)(*seq % 1000);
        dds_write(io->bench_writer, &s);
        dds_write_flush(io->bench_writer); /* a sample per datagram, as a service sends them */
        (*seq)++;
    }
}

int main(int argc, char **argv)
{
    opts o;
    if (parse_args(argc, argv, &o) < 0) {
        usage(stderr);
        return 2;
    }
    /* Cyclone's threads would each get a malloc arena of their own (a few hundred KB touched
     * apiece); two are enough for a process that allocates little once it runs */
    mallopt(M_ARENA_MAX, 2);
    epsil_error err = { 0 };
    epsil_params p;
    epsil_params_defaults(&p);
    if (o.config && epsil_params_load(&p, o.config, &err) < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        return 1;
    }
    char *ini = params_ini(&p);
    struct sigaction sa = { 0 };
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);

    recorder_io io;
    run_state rs = { 0 };
    int rc = io_open(&io, &o, &err);
    if (rc == 0)
        rc = epsil_recorder_new(o.block_rows, &rs.rec, &err);
    if (rc == 0) {
        char created[64];
        time_t now = time(NULL);
        struct tm tm;
        gmtime_r(&now, &tm);
        strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%SZ", &tm);
        epsil_rec_h5_meta meta = { .config_ini = ini ? ini : "", .build_rev = EPSIL_BUILD_REV,
                                   .created_utc = created, .source = "epsil-recorder",
                                   .profile = o.profile, .domain = o.domain, .period_s = p.sim.dt_s,
                                   .chunk_rows = o.block_rows, .deflate = o.deflate, .pack = o.pack };
        rc = epsil_rec_h5_create(o.out, &meta, &rs.h5, &err);
    }
    if (rc < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_rec_h5_close(rs.h5, NULL);
        epsil_recorder_free(rs.rec);
        io_close(&io);
        free(ini);
        return 1;
    }
    epsil_info(TAG, "recording domain %d (%s) to %s", o.domain, o.profile, o.out);
    epsil_notify_ready();

    /* 2 ms poll: a reliable KEEP_ALL reader queues in between, nothing is lost by waiting */
    const int64_t poll_ns = 2000000;
    epsil_period per;
    const int64_t t0 = epsil_now_ns();
    epsil_period_init(&per, poll_ns, t0);
    int64_t next_checkpoint = t0 + 1000000000LL;
    uint64_t status_seq = 0, overruns = 0, bench_seq = 0, samples = 0;
    int64_t stop_at = 0;
    while (rc == 0) {
        int64_t now = epsil_now_ns();
        if (o.bench_rate > 0 && !g_stop)
            bench_publish(&io, &bench_seq, t0, o.bench_rate, now);
        for (int t = 0; t < EPSIL_REC_NTOPICS && rc >= 0; t++) {
            int n = take_topic(&io, &rs, (epsil_rec_topic)t, now, &err);
            if (n < 0)
                rc = n;
            else
                samples += (uint64_t)n;
        }
        if (rc < 0)
            break;
        int64_t after = epsil_now_ns();
        if (after - now > poll_ns)
            overruns++;
        if (after >= next_checkpoint) {
            rc = epsil_rec_h5_checkpoint(rs.h5, rs.rec, &err);
            publish_status(&io, &rs, status_seq++, per.cycles, overruns);
            epsil_notify_watchdog();
            next_checkpoint += 1000000000LL;
            if (next_checkpoint < after)
                next_checkpoint = after + 1000000000LL;
        }
        int want_stop = g_stop || rs.stop_requested ||
                        (o.duration_s > 0 && after - t0 >= (int64_t)(o.duration_s * 1e9));
        if (want_stop && stop_at == 0)
            stop_at = after + 200000000LL; /* keep taking 200 ms: the tail still in flight */
        if (stop_at && (after >= stop_at || g_stop > 1))
            break;
        epsil_period_wait(&per);
    }
    epsil_notify_stopping();
    if (rc == 0) {
        /* last take, then the final checkpoint */
        for (int t = 0; t < EPSIL_REC_NTOPICS && rc >= 0; t++) {
            int n = take_topic(&io, &rs, (epsil_rec_topic)t, epsil_now_ns(), &err);
            if (n < 0)
                rc = n;
            else
                samples += (uint64_t)n;
        }
    }
    int rc2 = epsil_rec_h5_checkpoint(rs.h5, rs.rec, rc == 0 ? &err : NULL);
    if (rc == 0)
        rc = rc2;
    epsil_seq_counter tot = { 0 };
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        epsil_seq_counter c;
        epsil_recorder_topic_counter(rs.rec, (epsil_rec_topic)t, &c);
        tot.received += c.received;
        tot.gaps += c.gaps;
        tot.duplicates += c.duplicates + c.late + c.restarts;
    }
    double dur = (double)(epsil_now_ns() - t0) * 1e-9;
    if (rc < 0)
        epsil_errorf(TAG, "%s", err.msg);
    int rc3 = epsil_rec_h5_close(rs.h5, rc == 0 ? &err : NULL);
    if (rc == 0 && rc3 < 0) {
        rc = rc3;
        epsil_errorf(TAG, "%s", err.msg);
    }
    epsil_info(TAG, "%s: %llu samples in %.1f s (%.0f/s), %llu lost by seq, %llu duplicate/late",
               o.out, (unsigned long long)tot.received, dur, (double)tot.received / (dur > 0 ? dur : 1),
               (unsigned long long)tot.gaps, (unsigned long long)tot.duplicates);
    if (o.bench_rate > 0) {
        epsil_seq_counter rig;
        epsil_recorder_topic_counter(rs.rec, EPSIL_REC_RIG_SENSORS, &rig);
        printf("bench: published %llu RigSensors in %.2f s, recorded %llu (%.0f samples/s), %llu lost by seq, "
               "%llu never arrived\n",
               (unsigned long long)bench_seq, dur, (unsigned long long)rig.received,
               (double)rig.received / (dur > 0 ? dur : 1), (unsigned long long)rig.gaps,
               (unsigned long long)(bench_seq > rig.received ? bench_seq - rig.received : 0));
    }
    epsil_recorder_free(rs.rec);
    io_close(&io);
    free(ini);
    return rc < 0 ? 1 : 0;
}
