/* epsil-recorder: subscribes to every topic (reliable, KEEP_ALL), buffers rows per topic and
 * appends them to one HDF5 file per run in blocks, checkpointing (drain + /gaps + H5Fflush)
 * every second, so a crash loses at most a second. Loss is counted by seq per instance and
 * published in ServiceStatus (two of them: the ten topics do not fit one). SIGTERM/SIGINT,
 * --duration or RunControl stop end the run with a complete file (a second signal skips the
 * 200 ms tail). On the shared shell (dds/service.h): participant, signals, RunControl, status.
 *   epsil-recorder --out FILE.h5 [--config FILE] [--profile shm|net] [--domain N]
 *                  [--duration S] [--block ROWS] [--deflate 0..9] [--pack]
 * (`epsil bench recorder --publish RATE` hosts this main to measure it under load.) */
#include <dds/dds.h>
#include <errno.h>
#include <malloc.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "core/clock.h"
#include "core/histogram.h"
#include "core/log.h"
#include "core/notify.h"
#include "core/params.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/qos.h"
#include "dds/service.h"
#include "dds/status.h"
#include "io/recording_h5.h"
#include "recorder/recorder.h"

#define TAG "recorder"
/* samples per dds_take: the 2 ms poll finds a few per topic; take_topic loops until the reader
 * is empty, so this bounds only the buffer (32 rows of each topic, 50 KB; 256 held 400 KB) */
#define TAKE_MAX 32
#define MAX_ARGS 64

typedef struct rec_opts {
    double duration_s;
    size_t block_rows;
    int deflate;
    int pack;
} rec_opts;

static void usage_extra(FILE *f)
{
    fprintf(f, "  --out FILE.h5    the recording (required)\n"
               "  --duration S     stop after S seconds (else on SIGTERM or a RunControl stop)\n"
               "  --block ROWS     rows buffered per topic and per HDF5 chunk (default %d)\n"
               "  --deflate 0..9   gzip level of the datasets (default 0)\n"
               "  --pack           no padding in the file (~8 %% smaller, HDF5 converts: ~5x slower writes)\n"
               "Records every epsil topic (reliable, KEEP_ALL) into one HDF5 file; flushes every second.\n",
            EPSIL_REC_BLOCK_ROWS);
}

/* Take the recorder's own options out of argv; the rest (rest[0] = argv[0]) goes to the shell's
 * parser. Returns 0, or 2 on a usage error. */
static int parse_own(int argc, char **argv, rec_opts *o, char **rest, int *n_rest)
{
    *o = (rec_opts){ .block_rows = EPSIL_REC_BLOCK_ROWS };
    int n = 0;
    for (int i = 0; i < argc && n < MAX_ARGS - 1; i++) {
        const char *a = argv[i];
        const int own = strcmp(a, "--duration") == 0 || strcmp(a, "--block") == 0 || strcmp(a, "--deflate") == 0;
        if (strcmp(a, "--pack") == 0) {
            o->pack = 1;
        } else if (own && i + 1 >= argc) {
            fprintf(stderr, "epsil-recorder: %s needs a value\n", a);
            return 2;
        } else if (own) {
            const char *v = argv[++i];
            if (strcmp(a, "--duration") == 0)
                o->duration_s = atof(v);
            else if (strcmp(a, "--block") == 0)
                o->block_rows = (size_t)atol(v);
            else
                o->deflate = atoi(v);
        } else {
            rest[n++] = argv[i];
        }
    }
    rest[n] = NULL;
    *n_rest = n;
    if (o->block_rows == 0 || o->deflate < 0 || o->deflate > 9) {
        fprintf(stderr, "epsil-recorder: --block must be > 0 and --deflate in 0..9\n");
        return 2;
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
    dds_entity_t topic[EPSIL_REC_NTOPICS];
    dds_entity_t reader[EPSIL_REC_NTOPICS];
    unsigned char *take_buf[EPSIL_REC_NTOPICS];
    epsil_histogram lat[EPSIL_REC_NTOPICS];   /* from t_source_ns */
    epsil_histogram hop[EPSIL_REC_NTOPICS];   /* from the writer's DDS source timestamp */
} recorder_io;

/* A side-routed topic (ActuatorFeedback: each side in a partition of its own, dds/endpoint.h):
 * ONE reader on a subscriber in both side partitions. One reader per side recorded every sample
 * twice on shm: Cyclone 0.10's iceoryx path ignores the partition QoS (eclipse-cyclonedds #1589,
 * fixed after 0.10 by keeping multi-partition readers off iceoryx and naming the partition in the
 * iceoryx service), so each side's reader also got the other side's samples. One reader in both
 * partitions gets each sample once on either path: through iceoryx (one subscription of the
 * topic) and over the network (it matches both sides' writers once each). */
static int open_both_sides(recorder_io *io, const epsil_svc *s, int t, const epsil_topic_info *di, epsil_error *err)
{
    dds_qos_t *pq = dds_create_qos();
    const char *parts[2] = { EPSIL_SIDE_PARTITION_L, EPSIL_SIDE_PARTITION_R };
    dds_qset_partition(pq, 2, parts);
    dds_entity_t sub = dds_create_subscriber(s->pp, pq, NULL);
    dds_delete_qos(pq);
    if (sub < 0)
        return epsil_fail(err, -EIO, "dds_create_subscriber(%s, both sides): %s", di->name, dds_strretcode(sub));
    dds_qos_t *q = epsil_qos_new(s->profile, EPSIL_QOS_RECORDER_READER);
    io->reader[t] = dds_create_reader(sub, io->topic[t], q, NULL);
    dds_delete_qos(q);
    if (io->reader[t] < 0)
        return epsil_fail(err, -EIO, "dds_create_reader(%s): %s", di->name, dds_strretcode(io->reader[t]));
    return 0;
}

/* The reader of topic t on the shell's participant. */
static int open_reader(recorder_io *io, const epsil_svc *s, int t, const epsil_topic_info *di, epsil_error *err)
{
    if (t == EPSIL_REC_RUN_CONTROL) {
        /* transient local: a recorder started after the arm still gets the last command
         * (its manoeuvre is what `epsil replay --service vehicle-gateway` needs) */
        dds_qos_t *q = epsil_qos_new(s->profile, EPSIL_QOS_RECORDER_READER);
        dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
        io->reader[t] = dds_create_reader(s->pp, io->topic[t], q, NULL);
        dds_delete_qos(q);
        if (io->reader[t] < 0)
            return epsil_fail(err, -EIO, "dds_create_reader(%s): %s", di->name, dds_strretcode(io->reader[t]));
        return 0;
    }
    if (di->side_routed)
        return open_both_sides(io, s, t, di, err);
    /* reliable, KEEP_ALL, volatile (dds/qos.h, EPSIL_QOS_RECORDER_READER) */
    io->reader[t] = epsil_recorder_reader_create(s->pp, s->profile, di->id, err);
    return io->reader[t] < 0 ? (int)io->reader[t] : 0;
}

static int io_open(recorder_io *io, const epsil_svc *s, epsil_error *err)
{
    memset(io, 0, sizeof *io);
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        const epsil_topic_info *di = epsil_topic_find(ti->name);
        if (!di || di->size != ti->size)
            return epsil_fail(err, -EINVAL, "recorder: topic %s not in the dds topic table", ti->name);
        io->topic[t] = epsil_topic_create(s->pp, di->id, err);
        if (io->topic[t] < 0)
            return (int)io->topic[t];
        int rc = open_reader(io, s, t, di, err);
        if (rc < 0)
            return rc;
        io->take_buf[t] = calloc(TAKE_MAX, ti->size);
        if (!io->take_buf[t])
            return epsil_fail(err, -ENOMEM, "out of memory");
        epsil_hist_reset(&io->lat[t]);
        epsil_hist_reset(&io->hop[t]);
    }
    return 0;
}

static void io_close(recorder_io *io)
{
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        free(io->take_buf[t]);
}

typedef struct run_state {
    recorder_io *io;
    epsil_recorder *rec;
    epsil_rec_h5 *h5;
    int stop_requested;     /* RunControl command 3 recorded */
    epsil_period per;       /* the 2 ms poll: its cycles are the status's */
    uint64_t overruns;      /* polls that took longer than the poll period */
    uint64_t samples;
    int anchored;           /* the UTC anchor is written */
} run_state;

/* Take everything available from reader rd of topic t without blocking. Returns samples taken or < 0. */
static int take_reader(run_state *rs, epsil_rec_topic t, dds_entity_t rd, int64_t now_ns, epsil_error *err)
{
    recorder_io *io = rs->io;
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
        const int64_t rx_ns = n > 0 ? epsil_now_ns() : 0; /* this take's receive time, per row */
        if (n > 0 && !rs->anchored) {
            /* the UTC anchor: both clocks read together at the first sample */
            struct timespec rt, mono;
            clock_gettime(CLOCK_REALTIME, &rt);
            clock_gettime(CLOCK_MONOTONIC, &mono);
            int arc = epsil_rec_h5_anchor(rs->h5, (int64_t)rt.tv_sec * 1000000000LL + rt.tv_nsec,
                                          (int64_t)mono.tv_sec * 1000000000LL + mono.tv_nsec, err);
            if (arc < 0)
                return arc;
            rs->anchored = 1;
        }
        for (int i = 0; i < n; i++) {
            if (!info[i].valid_data)
                continue;
            int64_t t_src;
            memcpy(&t_src, (const char *)ptrs[i] + ti->t_source_offset, sizeof t_src);
            if (t_src > 0 && now_ns >= t_src)
                epsil_hist_add(&io->lat[t], now_ns - t_src);
            if (info[i].source_timestamp != DDS_TIME_INVALID)
                epsil_hist_add(&io->hop[t], now_rt > info[i].source_timestamp ? now_rt - info[i].source_timestamp : 0);
            if (t == EPSIL_REC_RUN_CONTROL && ((const epsil_RunControl *)ptrs[i])->command == EPSIL_RC_STOP)
                rs->stop_requested = 1;
            int full = epsil_recorder_add_rx(rs->rec, t, ptrs[i], rx_ns);
            if (full < 0)
                return epsil_fail(err, full, "recorder: out of memory buffering %s", ti->name);
            if (full) {
                int rc = epsil_recorder_flush_topic(rs->rec, rs->h5, t, err);
                if (rc < 0)
                    return rc;
            }
            total++;
        }
        if (n < TAKE_MAX)
            break;
    }
    return total;
}

/* Everything available on every topic. */
static int take_all(run_state *rs, int64_t now_ns, epsil_error *err)
{
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        int n = take_reader(rs, (epsil_rec_topic)t, rs->io->reader[t], now_ns, err);
        if (n < 0)
            return n;
        rs->samples += (uint64_t)n;
    }
    return 0;
}

/* The shell's status hook (epsil_svc.status_fn): the recorder's two ServiceStatus. */
static void publish_status(epsil_svc *s, void *arg)
{
    const run_state *rs = arg;
    const recorder_io *io = rs->io;
    const uint64_t seq = s->status_seq++, cycles = rs->per.cycles;
    for (int part = 0; part < 2; part++) {
        epsil_ServiceStatus st;
        memset(&st, 0, sizeof st);
        snprintf(st.service, sizeof st.service, "recorder");
        st.instance = (uint8_t)part;
        st.seq = seq;
        st.t_source_ns = epsil_now_ns();
        st.cycles = cycles;
        st.overruns = rs->overruns;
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
        epsil_write(s->status_writer, &st, sizeof st);
    }
}

static int open_file(run_state *rs, const epsil_svc *s, const epsil_svc_args *a, const rec_opts *o,
                     const char *ini, const char *cmdline, epsil_error *err)
{
    char created[64];
    time_t now = time(NULL);
    struct tm tm;
    gmtime_r(&now, &tm);
    strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%SZ", &tm);
    epsil_rec_h5_meta meta = { .config_ini = ini ? ini : "", .build_rev = EPSIL_BUILD_REV,
                               .created_utc = created, .source = "epsil-recorder",
                               .profile = a->profile, .domain = s->domain, .period_s = s->params.sim.dt_s,
                               .chunk_rows = o->block_rows, .deflate = o->deflate, .pack = o->pack,
                               .command_line = cmdline };
    return epsil_rec_h5_create(a->out, &meta, &rs->h5, err);
}

/* The 2 ms poll until a stop: take, checkpoint once a second, the shell's poll (signals,
 * RunControl, the 1 Hz status and watchdog); then 200 ms more for the tail in flight. */
static int record(epsil_svc *s, run_state *rs, const rec_opts *o, epsil_error *err)
{
    /* a reliable KEEP_ALL reader queues in between, nothing is lost by waiting */
    const int64_t poll_ns = 2000000;
    const int64_t t0 = epsil_now_ns();
    epsil_period_init(&rs->per, poll_ns, t0);
    int64_t next_checkpoint = t0 + 1000000000LL, stop_at = 0;
    int rc = 0;
    while (rc == 0) {
        int64_t now = epsil_now_ns();
        if ((rc = take_all(rs, now, err)) < 0)
            break;
        int64_t after = epsil_now_ns();
        if (after - now > poll_ns)
            rs->overruns++;
        if (after >= next_checkpoint) {
            rc = epsil_recorder_checkpoint(rs->rec, rs->h5, err);
            next_checkpoint += 1000000000LL;
            if (next_checkpoint < after)
                next_checkpoint = after + 1000000000LL;
        }
        epsil_svc_poll(s);
        int want_stop = s->stop || rs->stop_requested ||
                        (o->duration_s > 0 && after - t0 >= (int64_t)(o->duration_s * 1e9));
        if (want_stop && stop_at == 0)
            stop_at = after + 200000000LL; /* keep taking 200 ms: the tail still in flight */
        if (stop_at && (after >= stop_at || s->signals > 1))
            break;
        epsil_period_wait(&rs->per);
    }
    return rc;
}

/* The last take, the final checkpoint, the file closed, the run's line in the log. */
static int finish(run_state *rs, const char *path, int64_t t0, int rc, epsil_error *err)
{
    if (rc == 0)
        rc = take_all(rs, epsil_now_ns(), err);
    int rc2 = epsil_recorder_checkpoint(rs->rec, rs->h5, rc == 0 ? err : NULL);
    if (rc == 0)
        rc = rc2;
    epsil_seq_counter tot = { 0 };
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        epsil_seq_counter c;
        epsil_recorder_topic_counter(rs->rec, (epsil_rec_topic)t, &c);
        tot.received += c.received;
        tot.gaps += c.gaps;
        tot.duplicates += c.duplicates + c.late + c.restarts;
    }
    double dur = (double)(epsil_now_ns() - t0) * 1e-9;
    if (rc < 0)
        epsil_errorf(TAG, "%s", err->msg);
    int rc3 = epsil_rec_h5_close(rs->h5, rc == 0 ? err : NULL);
    rs->h5 = NULL;
    if (rc == 0 && rc3 < 0) {
        rc = rc3;
        epsil_errorf(TAG, "%s", err->msg);
    }
    epsil_info(TAG, "%s: %llu samples in %.1f s (%.0f/s), %llu lost by seq, %llu duplicate/late", path,
               (unsigned long long)tot.received, dur, (double)tot.received / (dur > 0 ? dur : 1),
               (unsigned long long)tot.gaps, (unsigned long long)tot.duplicates);
    return rc;
}

int EPSIL_SVC_MAIN(int argc, char **argv) /* dds/service.h */
{
    rec_opts o;
    char *rest[MAX_ARGS];
    int n_rest = 0;
    if (parse_own(argc, argv, &o, rest, &n_rest))
        return 2;
    epsil_svc_args args;
    int prc = epsil_svc_parse(n_rest, rest, TAG, EPSIL_SVC_OPT_OUT, &args);
    if (prc) {
        usage_extra(prc == 1 ? stdout : stderr);
        return prc == 1 ? 0 : 2;
    }
    args.dds_xml = EPSIL_DDS_RECORDER_XML;
    /* Cyclone's threads would each get a malloc arena of their own (a few hundred KB touched
     * apiece); two are enough for a process that allocates little once it runs */
    mallopt(M_ARENA_MAX, 2);
    epsil_error err = { 0 };
    epsil_svc s;
    recorder_io io;
    run_state rs = { .io = &io };
    memset(&io, 0, sizeof io);
    char *ini = NULL;
    int rc = epsil_svc_init(&s, TAG, 0, &args, &err);
    if (rc == 0) {
        ini = params_ini(&s.params);
        rc = io_open(&io, &s, &err);
    }
    if (rc == 0)
        rc = epsil_recorder_new(o.block_rows, &rs.rec, &err);
    char cmdline[2048] = "";
    for (int i = 0, len = 0; i < argc && len < (int)sizeof cmdline; i++)
        len += snprintf(cmdline + len, sizeof cmdline - (size_t)len, "%s%s", i ? " " : "", argv[i]);
    if (rc == 0)
        rc = open_file(&rs, &s, &args, &o, ini, cmdline, &err);
    if (rc == 0) {
        s.status_fn = publish_status;
        s.status_arg = &rs;
        s.counters.state = 10;
        epsil_info(TAG, "recording domain %d (%s) to %s", s.domain, args.profile, args.out);
        epsil_svc_ready(&s);
        const int64_t t0 = epsil_now_ns();
        rc = record(&s, &rs, &o, &err);
        epsil_notify_stopping();
        rc = finish(&rs, args.out, t0, rc, &err);
        s.counters.cycles = rs.per.cycles;   /* for the shell's exit line */
        s.counters.overruns = rs.overruns;
    } else {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_rec_h5_close(rs.h5, NULL);
    }
    epsil_svc_fini(&s);
    epsil_recorder_free(rs.rec);
    io_close(&io);
    free(ini);
    return rc < 0 ? 1 : 0;
}
