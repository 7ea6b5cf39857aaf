/* One row per sample in the recording: `epsil up --profile P` for a few seconds, then the
 * recorder's HDF5 file read back topic by topic. For every topic the number of rows must equal
 * the number of distinct keys (seq; (side, seq) for the actuator topics; (service, instance, seq)
 * for ServiceStatus), and the file's loss table (/gaps) must agree: received = rows per topic,
 * duplicates = rows - distinct keys (0). On shm a recorder with one reader per side partition
 * recorded every ActuatorFeedback twice (Cyclone 0.10's iceoryx path ignores partitions).
 *   test_recording_rows --epsil PATH --profile shm|net --domain N [--duration S] */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "io/recording.h"
#include "io/recording_h5.h"

static int failures;

static void check(int ok, const char *what, const char *detail)
{
    printf("%s: %s%s%s\n", ok ? "ok" : "FAIL", what, detail ? " - " : "", detail ? detail : "");
    if (!ok)
        failures++;
}

typedef struct key {
    uint64_t inst, seq;
} key;

static int key_cmp(const void *a, const void *b)
{
    const key *x = a, *y = b;
    if (x->inst != y->inst)
        return x->inst < y->inst ? -1 : 1;
    return x->seq < y->seq ? -1 : x->seq > y->seq;
}

static uint64_t inst_of(epsil_rec_topic t, const void *row)
{
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    if (ti->key == EPSIL_REC_KEY_SIDE)
        return *(const uint8_t *)row;
    if (ti->key == EPSIL_REC_KEY_SERVICE) {
        const epsil_ServiceStatus *st = row;
        uint64_t h = 14695981039346656037ull;
        for (size_t i = 0; i < sizeof st->service && st->service[i]; i++)
            h = (h ^ (unsigned char)st->service[i]) * 1099511628211ull;
        return h * 31 + st->instance;
    }
    return 0;
}

static size_t distinct(epsil_rec_topic t, const void *rows, size_t n)
{
    if (n == 0)
        return 0;
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    key *k = malloc(n * sizeof *k);
    if (!k)
        return 0;
    for (size_t i = 0; i < n; i++) {
        const void *row = (const char *)rows + i * ti->size;
        k[i] = (key){ inst_of(t, row), epsil_rec_seq(ti, row) };
    }
    qsort(k, n, sizeof *k, key_cmp);
    size_t d = 1;
    for (size_t i = 1; i < n; i++)
        d += key_cmp(&k[i], &k[i - 1]) != 0;
    free(k);
    return d;
}

static int run_up(const char *epsil, const char *profile, const char *domain, const char *duration,
                  const char *rundir)
{
    char *av[] = { (char *)epsil, "up", "--profile", (char *)profile, "--domain", (char *)domain, "--duration",
                   (char *)duration, "--run-dir", (char *)rundir, NULL };
    printf("running: %s up --profile %s --domain %s --duration %s --run-dir %s\n", epsil, profile, domain, duration,
           rundir);
    fflush(stdout);
    pid_t pid = fork();
    if (pid == 0) {
        execv(av[0], av);
        _exit(127);
    }
    int st = 0;
    waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static void check_topics(const char *path)
{
    epsil_error err = { 0 };
    epsil_rec_file *f = NULL;
    if (epsil_rec_file_open(path, &f, &err) < 0) {
        check(0, "recording opens", err.msg);
        return;
    }
    epsil_rec_gap_row *g = NULL;
    size_t ng = 0;
    check(epsil_rec_file_gaps(f, &g, &ng, &err) == 0 && ng > 0, "the loss table /gaps is there", err.msg);
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        void *rows = NULL;
        size_t n = 0;
        if (epsil_rec_file_read(f, (epsil_rec_topic)t, &rows, &n, &err) < 0) {
            check(0, ti->name, err.msg);
            continue;
        }
        size_t d = distinct((epsil_rec_topic)t, rows, n);
        uint64_t received = 0, dups = 0;
        for (size_t i = 0; i < ng; i++)
            if (strcmp(g[i].topic, ti->name) == 0) {
                received += g[i].received;
                dups += g[i].duplicates;
            }
        char msg[256];
        snprintf(msg, sizeof msg, "%zu rows, %zu distinct keys; /gaps: %llu received, %llu duplicates", n, d,
                 (unsigned long long)received, (unsigned long long)dups);
        char what[96];
        snprintf(what, sizeof what, "%s: one row per sample", ti->name);
        check(n == d && received == n && dups == 0, what, msg);
        int64_t *rx = NULL;
        size_t n_rx = 0;
        int rx_ok = epsil_rec_file_read_rx(f, (epsil_rec_topic)t, &rx, &n_rx, &err) == 0 && n_rx == n;
        for (size_t i = 0; rx_ok && i < n_rx; i++)
            rx_ok = rx[i] > 0;
        free(rx);
        snprintf(what, sizeof what, "%s: a receive time per row (/t_receive_ns)", ti->name);
        snprintf(msg, sizeof msg, "%zu receive times for %zu rows", n_rx, n);
        check(rx_ok, what, msg);
        if (t == EPSIL_REC_ACTUATOR_FEEDBACK || t == EPSIL_REC_RIG_SENSORS) {
            snprintf(what, sizeof what, "%s recorded (both sides where keyed)", ti->name);
            check(n > 1000, what, msg);
        }
        free(rows);
    }
    free(g);
    char *man = NULL, *utc = NULL;
    int64_t anchor = 0;
    check(epsil_rec_file_attr_string(f, "manoeuvre", &man, &err) == 0 && man[0], "root attribute manoeuvre", man);
    check(epsil_rec_file_attr_i64(f, "anchor_realtime_ns", &anchor, &err) == 0 && anchor > 1600000000000000000LL &&
              epsil_rec_file_attr_string(f, "anchor_utc", &utc, &err) == 0,
          "UTC anchor", utc);
    free(man);
    free(utc);
    epsil_rec_file_close(f);
}

/* The recording taken as it is by the analysis commands (no export step). */
static void check_analyze(const char *epsil, const char *path)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd, "'%s' analyze '%s' > /dev/null", epsil, path);
    int rc = system(cmd);
    check(rc == 0, "epsil analyze RUN.h5 (the recording directly)", NULL);
    snprintf(cmd, sizeof cmd, "h5dump -d /events '%s' 2>/dev/null | grep -q '\"arm\"'", path);
    if (access("/usr/bin/h5dump", X_OK) == 0)
        check(system(cmd) == 0, "/events holds the arm", NULL);
}

int main(int argc, char **argv)
{
    const char *epsil = NULL, *profile = "net", *domain = "170", *duration = "5";
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--epsil") == 0)
            epsil = argv[i + 1];
        else if (strcmp(argv[i], "--profile") == 0)
            profile = argv[i + 1];
        else if (strcmp(argv[i], "--domain") == 0)
            domain = argv[i + 1];
        else if (strcmp(argv[i], "--duration") == 0)
            duration = argv[i + 1];
    }
    if (!epsil || access(epsil, X_OK) != 0) {
        printf("skip: epsil binary %s not built\n", epsil ? epsil : "(none)");
        return 77;
    }
    char dir[] = "/tmp/epsil-it-rows-XXXXXX";
    if (!mkdtemp(dir))
        return 1;
    char rundir[300], path[340];
    snprintf(rundir, sizeof rundir, "%s/run", dir);
    snprintf(path, sizeof path, "%s/recording.h5", rundir);
    int rc = run_up(epsil, profile, domain, duration, rundir);
    char msg[64];
    snprintf(msg, sizeof msg, "exit status %d", rc);
    check(rc == 0, "epsil up", msg);
    check_topics(path);
    check_analyze(epsil, path);
    epsil_rec_loss loss;
    epsil_error err = { 0 };
    if (epsil_recording_loss(path, &loss, &err) == 0) {
        printf("loss totals: %llu samples, %llu gaps, %llu duplicates, %llu late, %llu restarts\n",
               (unsigned long long)loss.samples, (unsigned long long)loss.gaps, (unsigned long long)loss.duplicates,
               (unsigned long long)loss.late, (unsigned long long)loss.restarts);
        check(loss.duplicates == 0, "no duplicate in the loss totals", NULL);
    } else {
        check(0, "epsil_recording_loss", err.msg);
    }
    if (failures == 0) {
        char cmd[400];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
        if (system(cmd) != 0)
            printf("note: could not remove %s\n", dir);
    } else {
        printf("kept %s\n", dir);
    }
    printf("%d failure(s)\n", failures);
    return failures ? 1 : 0;
}
