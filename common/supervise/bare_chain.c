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
 * wake-ups are the bare loop's figures, measured in the same process group.
 *
 * With a route (epsil_bare_route) the stages sit in the hosts' network namespaces and a token goes
 * from stage to stage as a UDP datagram to the next stage's address: the path of a DDS sample
 * between those hosts (send, veth and bridge, the receiver's socket wake-up), still with no DDS.
 * That is the floor of a multi-host layout's round trip (docs/timing.md). */
#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"
#include "dds/monitor.h"
#include "supervise/netns.h"
#include "supervise/floor.h"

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

/* The end of the stream on out: an empty datagram on a UDP link (a pipe's end is its close, and
 * an empty write to a pipe is none). Sent a few times, as UDP may lose one; a stage reads only
 * the first, a later one finds its socket closed. */
static void end_of_stream(int out)
{
    for (int i = 0; out >= 0 && i < 3; i++)
        if (write(out, &(char){ 0 }, 0) < 0)
            break;
}

/* UDP link i → i+1 of a route: stage i+1's socket bound to its address (an ephemeral port; it
 * gives up after EPSIL_BARE_UDP_SILENCE_S without a datagram, so a lost end never hangs a stage)
 * and stage i's socket connected to it, each made in its stage's namespace. 0 or -errno. */
#define EPSIL_BARE_UDP_SILENCE_S 5
static int udp_link(const epsil_bare_route *r, int i, int fd[2])
{
    fd[0] = fd[1] = -1;
    struct sockaddr_in a[2];
    for (int k = 0; k < 2; k++) {
        memset(&a[k], 0, sizeof a[k]);
        a[k].sin_family = AF_INET;
        if (inet_pton(AF_INET, r->addr[i + k] ? r->addr[i + k] : "", &a[k].sin_addr) != 1) {
            fprintf(stderr, "bare chain: stage %d: bad address '%s'\n", i + k, r->addr[i + k] ? r->addr[i + k] : "");
            return -EINVAL;
        }
    }
    for (int k = 1; k >= 0; k--) { /* the receiver first: the sender connects to its port */
        const char *ns = r->ns[i + k];
        int saved = -1;
        epsil_error err = { 0 };
        if (ns && *ns && epsil_netns_enter(ns, &saved, &err) < 0) {
            fprintf(stderr, "bare chain: stage %d: %s\n", i + k, err.msg);
            epsil_netns_leave(&saved);
            if (fd[0] >= 0)
                close(fd[0]);
            return err.code;
        }
        int s = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
        int e = s < 0 ? errno : 0;
        if (s >= 0 && bind(s, (struct sockaddr *)&a[k], sizeof a[k]) != 0)
            e = errno;
        socklen_t len = sizeof a[k];
        if (!e && k == 1) {
            struct timeval tv = { EPSIL_BARE_UDP_SILENCE_S, 0 };
            if (getsockname(s, (struct sockaddr *)&a[1], &len) != 0 ||
                setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) != 0)
                e = errno;
        }
        if (!e && k == 0 && connect(s, (struct sockaddr *)&a[1], sizeof a[1]) != 0)
            e = errno;
        epsil_netns_leave(&saved);
        if (e) {
            fprintf(stderr, "bare chain: stage %d at %s%s%s: %s\n", i + k, r->addr[i + k], ns && *ns ? " in " : "",
                    ns && *ns ? ns : "", strerror(e));
            if (s >= 0)
                close(s);
            if (fd[0] >= 0)
                close(fd[0]);
            return -e;
        }
        fd[k == 1 ? 0 : 1] = s;
    }
    return 0;
}

/* Stage i >= 1: read from in until the stream ends, count, forward to out (-1: the last stage). */
static void stage_run(int in, int out, int work_us, epsil_bare_stage *res)
{
    epsil_monitor m;
    epsil_monitor_init(&m);
    epsil_monitor_add(&m, "token", 1000000LL, -1);
    token t;
    while (read_full(in, &t, sizeof t) == 1) {
        int64_t now = epsil_now_ns();
        epsil_monitor_arrival(&m, 0, t.seq, t.t_ns, now);
        for (int64_t until = now + 1000LL * work_us; work_us > 0 && epsil_now_ns() < until;) {
        }
        if (out >= 0 && write(out, &t, sizeof t) != (ssize_t)sizeof t)
            break;
    }
    end_of_stream(out);
    res->samples = m.in[0].samples;
    res->misses = m.in[0].deadline_misses;
    res->age = m.in[0].latency;
}

pid_t epsil_bare_chain_start(double duration_s, int fifo, int cpu, int stages, const epsil_bare_route *route, int *rfd)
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
    res->udp = route != NULL;
    int p[EPSIL_BARE_CHAIN_MAX][2]; /* p[i]: stage i → stage i+1 (read end, write end) */
    for (int i = 0; i < stages - 1; i++)
        if (route ? udp_link(route, i, p[i]) < 0 : pipe(p[i]) != 0)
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
            stage_run(p[i - 1][0], i < stages - 1 ? p[i][1] : -1, route ? route->work_us : 0, &res->stage[i]);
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
    end_of_stream(p[0][1]);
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
    if (hops == 0) /* within stage 0's process: the bare loop's own missed periods */
        return epsil_bare_floor_rate(&c->loop);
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
                 "  through %s, counted by the services' input monitor); stage 0 missed %.4f %% of its periods:\n",
            c->stages, c->udp ? "a UDP datagram between the hosts' namespaces" : "a pipe", 100.0 * l_rate);
    fprintf(out, "    %4s %10s %8s %9s %8s %9s %9s\n", "hops", "samples", "misses", "rate_%", "x_loop", "age_p50", "age_p99");
    cJSON *j = cJSON_CreateObject();
    cJSON_AddNumberToObject(j, "stages", c->stages);
    cJSON_AddStringToObject(j, "transport", c->udp ? "udp" : "pipe");
    cJSON_AddNumberToObject(j, "stage0_cycles", (double)l->cycles);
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

/* The chain's services in order, as the hosts file names them; the last is rig-sim again. */
static const char *const chain_svc[] = { "rig-sim", "rack-fusion", "vehicle-gateway", "shaper",
                                         "actuator-controller-left", "rig-sim" };
#define CHAIN_SVC_N ((int)(sizeof chain_svc / sizeof chain_svc[0]))

int epsil_bare_route_hosts(const epsil_hosts *h, int compose, epsil_bare_route *r)
{
    memset(r, 0, sizeof *r);
    int n = 0, last = -1;
    for (int i = 0; i < CHAIN_SVC_N; i++) {
        int hi = epsil_hosts_find(h, chain_svc[i]);
        if (hi < 0)
            return -ENOENT; /* epsil_hosts_load places every chain service */
        if (compose && hi == last)
            continue;
        r->ns[n] = h->host[hi].ns;
        r->addr[n] = h->host[hi].address;
        n++;
        last = hi;
    }
    return n;
}

/* The chain position of a topic's writer (chain_svc), by the topic's name. */
static int writer_pos(const char *topic)
{
    static const struct { const char *prefix; int pos; } t[] = {
        { "RigSensors", 0 },    { "ActuatorFeedback", 0 }, { "RackState", 1 },       { "TieRodTarget", 2 },
        { "DriverCommand", 2 }, { "VehicleState", 2 },     { "TieRodCommand", 3 },   { "ActuatorCommand", 4 },
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++)
        if (strncmp(topic, t[i].prefix, strlen(t[i].prefix)) == 0)
            return t[i].pos;
    return 0;
}

/* Hops from rig-sim's publish to the arrival of a topic (t_source_ns is carried along): one past
 * its writer, a process of its own. */
int epsil_topic_hops(const char *topic)
{
    return writer_pos(topic) + 1;
}

int epsil_input_depth(const epsil_hosts *h, int compose, const char *topic, const char *service)
{
    if (!h || !compose)
        return epsil_topic_hops(topic);
    char name[48];
    /* the status names a controller "actuator-controller/L", the hosts file "actuator-controller-left" */
    if (strncmp(service, "actuator-controller/", 20) == 0)
        snprintf(name, sizeof name, "actuator-controller-%s", service[20] == 'R' ? "right" : "left");
    else
        snprintf(name, sizeof name, "%s", service);
    int w = writer_pos(topic), crossings = 0;
    for (int i = 1; i <= w; i++) /* the cycle's path from rig-sim's tick to the writer */
        crossings += epsil_hosts_find(h, chain_svc[i]) != epsil_hosts_find(h, chain_svc[i - 1]);
    int hr = epsil_hosts_find(h, name);
    return crossings + (hr >= 0 && hr != epsil_hosts_find(h, chain_svc[w]));
}
