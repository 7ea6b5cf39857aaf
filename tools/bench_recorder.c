/* epsil bench recorder: the recorder's throughput.
 *   epsil bench recorder [--run-s S] [--deflate N] [--dir DIR]
 *       synthetic 1 kHz traffic of every control topic through the recorder's buffers and the
 *       HDF5 writer (no DDS), against fwrite of the same bytes;
 *   epsil bench recorder --publish RATE [--duration S] [--profile shm|net] [--domain N] [--out F]
 *       the recorder service (its main, hosted in this process as epsil-compose hosts the
 *       control services) under a load generator: RigSensors at RATE samples/s from another
 *       participant of this process, reliable KEEP_ALL, a sample per datagram; then what the
 *       recording holds and what it lost. */
#include <dds/dds.h>
#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <poll.h>

#include "core/clock.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "io/recording_h5.h"
#include "recorder/recorder.h"
#include "tools/bench.h"

/* services/recorder/main.c built with -DEPSIL_SVC_MAIN=epsil_recorder_main (its meson.build) */
int epsil_recorder_main(int argc, char **argv);

/* One cycle of synthetic 1 kHz traffic (every control topic, both sides) through the recorder's
 * buffers and HDF5 writer with a checkpoint every 1000 cycles, as the live recorder does;
 * baseline: fwrite of the same bytes to a plain file in the same run. */
static int bench_file(int argc, char **argv, FILE *out)
{
    double seconds = 60.0;   /* recorded run length (1 kHz cycles) */
    int deflate = 0;
    const char *dir = "/tmp";
    for (int i = 1; i + 1 < argc; i++) {
        if (strcmp(argv[i], "--run-s") == 0)
            seconds = atof(argv[++i]);
        else if (strcmp(argv[i], "--deflate") == 0)
            deflate = atoi(argv[++i]);
        else if (strcmp(argv[i], "--dir") == 0)
            dir = argv[++i];
    }
    const long cycles = (long)(seconds * 1000.0);
    char path[512], raw[512];
    snprintf(path, sizeof path, "%s/epsil-bench-recorder-%d.h5", dir, (int)getpid());
    snprintf(raw, sizeof raw, "%s/epsil-bench-recorder-%d.bin", dir, (int)getpid());
    epsil_rec_h5_meta meta = { .config_ini = "", .build_rev = EPSIL_BUILD_REV, .source = "epsil bench recorder",
                               .period_s = 0.001, .chunk_rows = EPSIL_REC_BLOCK_ROWS, .deflate = deflate };
    epsil_rec_h5 *h = NULL;
    epsil_recorder *r = NULL;
    epsil_error err = { 0 };
    if (epsil_rec_h5_create(path, &meta, &h, &err) < 0 || epsil_recorder_new(EPSIL_REC_BLOCK_ROWS, &r, &err) < 0) {
        fprintf(stderr, "bench recorder: %s\n", err.msg);
        epsil_rec_h5_close(h, NULL);
        return -EIO;
    }
    FILE *fraw = fopen(raw, "wb");
    unsigned char buf[EPSIL_REC_NTOPICS][2][sizeof(epsil_ServiceStatus)];
    memset(buf, 0, sizeof buf);
    uint64_t samples = 0, bytes = 0, gaps = 0;
    int rc = 0;
    int64_t t_raw = 0;
    const int64_t t0 = epsil_now_ns();
    for (long k = 0; k < cycles && rc == 0; k++) {
        for (int t = 0; t < EPSIL_REC_NTOPICS && rc == 0; t++) {
            if (t == EPSIL_REC_RUN_CONTROL || t == EPSIL_REC_SERVICE_STATUS)
                continue;
            const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
            const int sides = ti->key == EPSIL_REC_KEY_SIDE ? 2 : 1;
            for (int s = 0; s < sides && rc == 0; s++) {
                unsigned char *row = buf[t][s];
                row[0] = ti->key == EPSIL_REC_KEY_SIDE ? (unsigned char)s : row[0];
                uint64_t kk = (uint64_t)k;
                memcpy(row + ti->seq_offset, &kk, sizeof kk);
                for (size_t f = 0; f < ti->n_fields; f++)
                    if (ti->fields[f].kind == EPSIL_REC_F64) {
                        double v = 1e-3 * (double)k + (double)f;   /* changing values, cheap */
                        memcpy(row + ti->fields[f].offset, &v, sizeof v);
                    }
                int full = epsil_recorder_add(r, (epsil_rec_topic)t, row);
                samples++;
                bytes += ti->size;
                if (full) {
                    size_t n;
                    const void *rows = epsil_recorder_rows(r, (epsil_rec_topic)t, &n);
                    rc = epsil_rec_h5_append(h, (epsil_rec_topic)t, rows, n, &err);
                    int64_t a = epsil_now_ns();
                    if (fraw && fwrite(rows, ti->size, n, fraw) != n)
                        rc = -EIO;
                    t_raw += epsil_now_ns() - a;
                    epsil_recorder_clear(r, (epsil_rec_topic)t);
                }
            }
        }
        if (rc == 0 && (k % 1000 == 999 || k == cycles - 1)) {
            /* the baseline writes what the checkpoint is about to drain */
            int64_t a = epsil_now_ns();
            for (int t = 0; t < EPSIL_REC_NTOPICS && fraw; t++) {
                size_t n;
                const void *rows = epsil_recorder_rows(r, (epsil_rec_topic)t, &n);
                if (n && fwrite(rows, epsil_rec_topic_get((epsil_rec_topic)t)->size, n, fraw) != n)
                    rc = -EIO;
            }
            if (fraw)
                fflush(fraw);
            t_raw += epsil_now_ns() - a;
            if (rc == 0)
                rc = epsil_recorder_checkpoint(r, h, &err);
        }
    }
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        epsil_seq_counter c;
        epsil_recorder_topic_counter(r, (epsil_rec_topic)t, &c);
        gaps += c.gaps;
    }
    int rc2 = epsil_rec_h5_close(h, rc == 0 ? &err : NULL);
    const double wall = (double)(epsil_now_ns() - t0 - t_raw) * 1e-9;
    if (fraw)
        fclose(fraw);
    struct stat st;
    double mb = stat(path, &st) == 0 ? (double)st.st_size / 1e6 : 0.0;
    unlink(path);
    unlink(raw);
    epsil_recorder_free(r);
    if (rc < 0 || rc2 < 0) {
        fprintf(stderr, "bench recorder: %s\n", err.msg);
        return rc < 0 ? rc : rc2;
    }
    const double raw_s = (double)t_raw * 1e-9;
    fprintf(out, "recorder -> HDF5 (deflate %d): %llu samples (%.0f s of 1 kHz traffic, %.1f MB of rows) in %.2f s: "
            "%.0f samples/s, %llu lost by seq\n", deflate, (unsigned long long)samples, seconds, (double)bytes / 1e6,
            wall, (double)samples / (wall > 0 ? wall : 1e-9), (unsigned long long)gaps);
    fprintf(out, "  baseline fwrite of the same rows: %.3f s (%.0f samples/s); HDF5 path / raw = %.1fx\n", raw_s,
            raw_s > 0 ? (double)samples / raw_s : 0.0, raw_s > 0 ? wall / raw_s : 0.0);
    fprintf(out, "  file %.1f MB for %.0f s: %.1f MB per minute at 1 kHz%s\n", mb, seconds, mb * 60.0 / seconds,
            deflate ? " (synthetic rows compress far better than measured ones)" : "");
    return 0;
}

/* ---- --publish: the service under load ----------------------------------------------------- */

typedef struct hosted_recorder {
    pthread_t th;
    int argc;
    char *argv[16];
    char fd_arg[2][16];
    int stop_fd, ready_fd;
    int rc;
    _Atomic int done;
} hosted_recorder;

static void *run_recorder(void *arg)
{
    hosted_recorder *h = arg;
    h->rc = epsil_recorder_main(h->argc, h->argv);
    atomic_store(&h->done, 1);
    uint64_t one = 1;   /* wakes a wait for ready that would otherwise wait for nothing */
    if (write(h->ready_fd, &one, sizeof one) < 0)
        h->rc = h->rc ? h->rc : 1;
    return NULL;
}

/* The recorder's main on a thread of this process: --stop-fd and --ready-fd as epsil-compose
 * passes them (dds/service.h). Returns 0 once it is ready, else negative errno. */
static int start_recorder(hosted_recorder *h, const char *out, const char *profile, const char *domain)
{
    memset(h, 0, sizeof *h);
    h->stop_fd = eventfd(0, EFD_CLOEXEC);
    h->ready_fd = eventfd(0, EFD_CLOEXEC);
    if (h->stop_fd < 0 || h->ready_fd < 0)
        return -errno;
    snprintf(h->fd_arg[0], sizeof h->fd_arg[0], "%d", h->stop_fd);
    snprintf(h->fd_arg[1], sizeof h->fd_arg[1], "%d", h->ready_fd);
    char *av[] = { "epsil-recorder", "--out", (char *)out, "--profile", (char *)profile, "--domain",
                   (char *)domain, "--stop-fd", h->fd_arg[0], "--ready-fd", h->fd_arg[1], NULL };
    for (h->argc = 0; av[h->argc]; h->argc++)
        h->argv[h->argc] = av[h->argc];
    if (pthread_create(&h->th, NULL, run_recorder, h) != 0)
        return -EAGAIN;
    struct pollfd pf = { .fd = h->ready_fd, .events = POLLIN };
    if (poll(&pf, 1, 60000) <= 0)
        return -ETIMEDOUT;
    uint64_t v;
    if (read(h->ready_fd, &v, sizeof v) != (ssize_t)sizeof v)
        return -EIO;
    if (atomic_load(&h->done)) { /* it ended instead: run_recorder wrote the fd */
        pthread_join(h->th, NULL);
        return -ECHILD;
    }
    return 0;
}

/* Stop the hosted recorder (its 200 ms tail, the final checkpoint) and wait for it. */
static int stop_recorder(hosted_recorder *h)
{
    uint64_t one = 1;
    if (write(h->stop_fd, &one, sizeof one) < 0)
        return -errno;
    pthread_join(h->th, NULL);
    close(h->stop_fd);
    close(h->ready_fd);
    return h->rc ? -EIO : 0;
}

/* The load generator's writer: reliable KEEP_ALL, so that any loss is the recorder's. */
static dds_entity_t load_writer(const char *profile, int domain, dds_entity_t *pp, epsil_error *err)
{
    epsil_profile prof;
    int rc = epsil_profile_parse(profile, &prof, err);
    if (rc < 0)
        return rc;
    /* the recorder's XML: the domain already exists in this process, its config unchanged */
    *pp = epsil_participant_create_xml(prof, domain, EPSIL_DDS_RECORDER_XML, err);
    if (*pp < 0)
        return *pp;
    dds_entity_t tp = epsil_topic_create(*pp, EPSIL_T_RIG_SENSORS, err);
    if (tp < 0)
        return tp;
    dds_qos_t *wq = dds_create_qos();
    dds_qset_reliability(wq, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
    dds_qset_history(wq, DDS_HISTORY_KEEP_ALL, 0);
    dds_entity_t w = dds_create_writer(*pp, tp, wq, NULL);
    dds_delete_qos(wq);
    if (w < 0)
        return epsil_fail(err, -EIO, "dds_create_writer(RigSensors): %s", dds_strretcode(w));
    return w;
}

/* RATE samples/s for duration_s, in 2 ms polls as the recorder's loop ran them. Returns the count. */
static uint64_t publish(dds_entity_t w, double rate, double duration_s)
{
    const int64_t poll_ns = 2000000, t0 = epsil_now_ns();
    epsil_period per;
    epsil_period_init(&per, poll_ns, t0);
    epsil_RigSensors s;
    memset(&s, 0, sizeof s);
    uint64_t seq = 0;
    for (int64_t now = t0; now - t0 < (int64_t)(duration_s * 1e9); now = epsil_now_ns()) {
        uint64_t due = (uint64_t)((double)(now - t0) * 1e-9 * rate);
        uint64_t budget = 20000;   /* per poll: the recorder's take and file writes get their turn */
        while (seq < due && budget-- > 0) {
            s.seq = seq;
            s.t_source_ns = epsil_now_ns();
            s.sw_angle_rad = 1e-3 * (double)(seq % 1000);
            dds_write(w, &s);
            dds_write_flush(w); /* a sample per datagram, as a service sends them */
            seq++;
        }
        epsil_period_wait(&per);
    }
    return seq;
}

/* What the recording holds of the load: RigSensors rows and their loss by seq (/gaps). */
static int recorded(const char *path, uint64_t *rows, uint64_t *gaps, epsil_error *err)
{
    epsil_rec_file *f = NULL;
    int rc = epsil_rec_file_open(path, &f, err);
    void *r = NULL;
    size_t n = 0, ng = 0;
    epsil_rec_gap_row *g = NULL;
    if (rc == 0)
        rc = epsil_rec_file_read(f, EPSIL_REC_RIG_SENSORS, &r, &n, err);
    if (rc == 0)
        rc = epsil_rec_file_gaps(f, &g, &ng, err);
    *rows = n;
    *gaps = 0;
    for (size_t i = 0; i < ng; i++)
        if (strcmp(g[i].topic, "RigSensors") == 0)
            *gaps += g[i].gaps;
    free(r);
    free(g);
    epsil_rec_file_close(f);
    return rc;
}

static int bench_publish(int argc, char **argv, FILE *out)
{
    double rate = 0, duration_s = 5.0;
    const char *profile = "shm", *domain = "0", *path = NULL;
    for (int i = 1; i + 1 < argc; i++) {
        if (strcmp(argv[i], "--publish") == 0)
            rate = atof(argv[++i]);
        else if (strcmp(argv[i], "--duration") == 0)
            duration_s = atof(argv[++i]);
        else if (strcmp(argv[i], "--profile") == 0)
            profile = argv[++i];
        else if (strcmp(argv[i], "--domain") == 0)
            domain = argv[++i];
        else if (strcmp(argv[i], "--out") == 0)
            path = argv[++i];
    }
    char tmp[512];
    snprintf(tmp, sizeof tmp, "/tmp/epsil-bench-recorder-%d.h5", (int)getpid());
    if (!(rate > 0) || !(duration_s > 0)) {
        fprintf(stderr, "bench recorder: --publish RATE (samples/s > 0) and --duration S > 0\n");
        return -EINVAL;
    }
    epsil_error err = { 0 };
    hosted_recorder h;
    int rc = start_recorder(&h, path ? path : tmp, profile, domain);
    if (rc < 0) {
        fprintf(stderr, "bench recorder: the recorder did not start: %s\n", strerror(-rc));
        return rc;
    }
    dds_entity_t pp = 0;
    dds_entity_t w = load_writer(profile, atoi(domain), &pp, &err);
    const int64_t t0 = epsil_now_ns();
    uint64_t sent = w > 0 ? publish(w, rate, duration_s) : 0;
    const double dur = (double)(epsil_now_ns() - t0) * 1e-9;   /* the rate over the publishing */
    int rc_stop = stop_recorder(&h);
    if (pp > 0)
        dds_delete(pp);
    uint64_t rows = 0, gaps = 0;
    if (w < 0 || rc_stop < 0 || recorded(path ? path : tmp, &rows, &gaps, &err) < 0) {
        fprintf(stderr, "bench recorder: %s\n", w < 0 || err.msg[0] ? err.msg : "the recorder failed");
        rc = w < 0 ? (int)w : rc_stop < 0 ? rc_stop : -EIO;
    }
    if (!path)
        unlink(tmp);
    if (rc < 0)
        return rc;
    fprintf(out, "bench: published %llu RigSensors in %.2f s, recorded %llu (%.0f samples/s), %llu lost by seq, "
            "%llu never arrived\n", (unsigned long long)sent, dur, (unsigned long long)rows,
            (double)rows / (dur > 0 ? dur : 1), (unsigned long long)gaps,
            (unsigned long long)(sent > rows ? sent - rows : 0));
    return 0;
}

int epsil_bench_recorder(int argc, char **argv, FILE *out)
{
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--publish") == 0)
            return bench_publish(argc, argv, out);
    return bench_file(argc, argv, out);
}
