/* The bare chain: the floor of a pipeline, as the bare loop is the floor of one timer.
 *
 * The services hand cycle k down a chain of processes (rig-sim → rack-fusion → vehicle-gateway →
 * shaper → controllers → rig-sim), each woken by the one before it. A bare loop measures how
 * often one process on this machine wakes more than 1 ms late; a chain's end is late whenever
 * any process on the way was, and on this VM the two vCPUs stall almost independently
 * (docs/timing.md), so the end of a chain sees more than one loop's stalls whatever its
 * transport does. This measures that directly, with no DDS, no compute and no copy: stage 0 is a
 * bare 1 kHz clock_nanosleep loop that writes (seq, t_ns) into a pipe; stage i blocks in read(),
 * counts the token with the same input monitor the services use (dds/monitor.h: period 1 ms,
 * tolerance 1 ms, a miss per period of silence, seq gaps), and passes it on. Every stage runs in
 * the services' scheduling class and on their CPU (epsil_rt_setup). Stage 0's own late
 * wake-ups are the bare loop's figures, measured in the same process group. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"
#include "dds/monitor.h"
#include "tools/stack.h"

typedef struct token {
    uint64_t seq;
    int64_t t_ns; /* stage 0's wake-up: the cycle's origin, as rig-sim's t_source_ns */
} token;

static int read_full(int fd, void *buf, size_t n)
{
    size_t got = 0;
    while (got < n) {
        ssize_t r = read(fd, (char *)buf + got, n - got);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            return got ? -1 : 0; /* 0: end of stream before anything */
        got += (size_t)r;
    }
    return 1;
}

/* Stage i >= 1: read from in until the stream ends, count, forward to out (-1: the last stage). */
static void stage_run(int in, int out, epsil_bare_stage *res)
{
    epsil_monitor m;
    epsil_monitor_init(&m);
    epsil_monitor_add(&m, "token", 1000000LL, -1);
    token t;
    while (read_full(in, &t, sizeof t) == 1) {
        epsil_monitor_arrival(&m, 0, t.seq, t.t_ns, epsil_now_ns());
        if (out >= 0 && write(out, &t, sizeof t) != (ssize_t)sizeof t)
            break;
    }
    res->samples = m.in[0].samples;
    res->misses = m.in[0].deadline_misses;
    res->age = m.in[0].latency;
}

pid_t epsil_bare_chain_start(double duration_s, int fifo, int cpu, int stages, int *rfd)
{
    if (stages < 2 || stages > EPSIL_BARE_CHAIN_MAX)
        return -EINVAL;
    int wfd = -1;
    pid_t pid = epsil_floor_fork(rfd, &wfd);
    if (pid != 0)
        return pid;
    /* the leader: stage 0; the later stages are its children */
    epsil_bare_chain_result *res = mmap(NULL, sizeof *res, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (res == MAP_FAILED)
        _exit(1);
    memset(res, 0, sizeof *res);
    res->stages = stages;
    int p[EPSIL_BARE_CHAIN_MAX][2]; /* p[i]: stage i → stage i+1 */
    for (int i = 0; i < stages - 1; i++)
        if (pipe(p[i]) != 0)
            _exit(1);
    pid_t kids[EPSIL_BARE_CHAIN_MAX] = { 0 };
    for (int i = 1; i < stages; i++) {
        kids[i] = fork();
        if (kids[i] < 0)
            _exit(1);
        if (kids[i] == 0) {
            prctl(PR_SET_PDEATHSIG, SIGKILL);
            signal(SIGTERM, SIG_IGN); /* a stage ends when its input ends, after the leader's last cycle */
            for (int j = 0; j < stages - 1; j++) {
                if (j != i - 1)
                    close(p[j][0]);
                if (j != i)
                    close(p[j][1]);
            }
            close(wfd);
            epsil_rt_setup(fifo, cpu);
            stage_run(p[i - 1][0], i < stages - 1 ? p[i][1] : -1, &res->stage[i]);
            _exit(0);
        }
    }
    for (int j = 0; j < stages - 1; j++) {
        close(p[j][0]);
        if (j != 0)
            close(p[j][1]);
    }
    epsil_rt_setup(fifo, cpu);
    epsil_period per;
    int64_t t0 = epsil_now_ns();
    epsil_period_init(&per, 1000000LL, t0);
    int64_t end = t0 + (int64_t)(duration_s * 1e9);
    token t = { 0, 0 };
    while (!epsil_floor_stopped() && epsil_now_ns() < end) {
        epsil_period_wait(&per);
        t.seq++;
        t.t_ns = epsil_now_ns();
        if (write(p[0][1], &t, sizeof t) != (ssize_t)sizeof t && errno != EINTR)
            break;
    }
    close(p[0][1]); /* the end of the stream: each stage finishes and exits in turn */
    res->loop = (epsil_bare_result){ per.cycles, per.late, per.missed, (double)per.max_late_ns * 1e-3 };
    int ok = 1;
    for (int i = 1; i < stages; i++) {
        int st;
        while (waitpid(kids[i], &st, 0) < 0 && errno == EINTR) {
        }
        ok &= WIFEXITED(st) && WEXITSTATUS(st) == 0;
    }
    const char *b = (const char *)res;
    size_t left = sizeof *res;
    while (ok && left) {
        ssize_t w = write(wfd, b, left);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            ok = 0;
        else {
            b += w;
            left -= (size_t)w;
        }
    }
    _exit(ok ? 0 : 1);
}

int epsil_bare_chain_finish(pid_t pid, int rfd, epsil_bare_chain_result *r)
{
    memset(r, 0, sizeof *r);
    kill(pid, SIGTERM); /* the run has ended: so has the chain's measurement */
    /* the leader writes its result before it exits: read first, or a full pipe would block it */
    int got = read_full(rfd, r, sizeof *r);
    int st;
    waitpid(pid, &st, 0);
    close(rfd);
    return got == 1 && WIFEXITED(st) && WEXITSTATUS(st) == 0 ? 0 : -1;
}

/* The chain's miss rate at a depth, floored at one miss (a ratio against 0), NAN without one. */
double epsil_bare_chain_floor(const epsil_bare_chain_result *c, int hops)
{
    if (hops < 1 || hops >= c->stages)
        return NAN;
    const epsil_bare_stage *s = &c->stage[hops];
    double tot = (double)(s->samples + s->misses);
    return tot > 0 ? fmax((double)s->misses, 1.0) / tot : NAN;
}

/* The chain's table: per depth its misses, their ratio to loop_floor (the bare loop of the same
 * run) and the token's age; and its JSON. */
cJSON *epsil_bare_chain_report(FILE *out, const epsil_bare_chain_result *c, double loop_floor)
{
    const epsil_bare_result *l = &c->loop;
    double l_rate = l->cycles ? (double)l->missed / (double)(l->cycles + l->missed) : NAN;
    fprintf(out, "  bare chain of %d processes (stage 0 a bare loop, each later stage woken by the one before\n"
                 "  through a pipe, counted by the services' input monitor); stage 0 missed %.4f %% of its periods:\n",
            c->stages, 100.0 * l_rate);
    fprintf(out, "    %4s %10s %8s %9s %8s %9s %9s\n", "hops", "samples", "misses", "rate_%", "x_loop", "age_p50", "age_p99");
    cJSON *j = cJSON_CreateObject();
    cJSON_AddNumberToObject(j, "stages", c->stages);
    cJSON_AddNumberToObject(j, "stage0_missed_period_rate", l_rate);
    cJSON *d = cJSON_AddArrayToObject(j, "depths");
    for (int h = 1; h < c->stages; h++) {
        const epsil_bare_stage *s = &c->stage[h];
        double tot = (double)(s->samples + s->misses);
        double rate = tot > 0 ? (double)s->misses / tot : NAN;
        double p50 = 1e-3 * (double)epsil_hist_quantile(&s->age, 0.5), p99 = 1e-3 * (double)epsil_hist_quantile(&s->age, 0.99);
        fprintf(out, "    %4d %10llu %8llu %9.4f %8.2f %9.0f %9.0f\n", h, (unsigned long long)s->samples,
                (unsigned long long)s->misses, 100.0 * rate, rate / loop_floor, p50, p99);
        cJSON *e = cJSON_CreateObject();
        cJSON_AddNumberToObject(e, "hops", h);
        cJSON_AddNumberToObject(e, "samples", (double)s->samples);
        cJSON_AddNumberToObject(e, "misses", (double)s->misses);
        cJSON_AddNumberToObject(e, "miss_rate", rate);
        cJSON_AddNumberToObject(e, "ratio_to_loop", rate / loop_floor);
        cJSON_AddNumberToObject(e, "age_p50_us", p50);
        cJSON_AddNumberToObject(e, "age_p99_us", p99);
        cJSON_AddItemToArray(d, e);
    }
    return j;
}

/* Hops from rig-sim's publish to the arrival of a topic (t_source_ns is carried along). */
int epsil_topic_hops(const char *topic)
{
    static const struct { const char *prefix; int hops; } t[] = {
        { "RigSensors", 1 },   { "ActuatorFeedback", 1 }, { "RackState", 2 }, { "TieRodTarget", 3 },
        { "DriverCommand", 3 }, { "VehicleState", 3 },     { "TieRodCommand", 4 }, { "ActuatorCommand", 5 },
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++)
        if (strncmp(topic, t[i].prefix, strlen(t[i].prefix)) == 0)
            return t[i].hops;
    return 1;
}
