/* epsil bench latency / epsil bench deadline: the service stack on this host (supervise/stack.h)
 * measured against a baseline taken in the same run.
 *
 * latency: the stack runs for --duration; the monitors' histograms (ServiceStatus) give each
 * input two figures: its age, from t_source_ns (every hop carries rig-sim's stamp of cycle k), the
 * cumulative latency since rig-sim, and its hop, from the writer's DDS source timestamp (taken in
 * dds_write), the transport of that hop alone. The hop is compared with `ddsperf ping 1000Hz` /
 * `ddsperf pong` run at the same time on the same profile (ddsperf's printed latency, per second;
 * the median of those seconds), which measures the same thing: one write to its arrival. (Until
 * 2026-12-14 the ratio was age / hops, which charged a hop with the writer's own earlier writes and
 * its upstream services' compute: rig-sim's third sample of a cycle leaves after two others.)
 * The chain is rig-sim's
 * ActuatorCommand/L,R row: command arrival at rig-sim relative to the RigSensors t_source_ns of
 * the same cycle (rig-sim watches for the commands between publish and tick), against 1 ms.
 *
 * deadline: for each profile (shm, net) and each scheduling (default, SCHED_FIFO --fifo PRIO),
 * the stack runs for --duration next to a bare 1 kHz clock_nanosleep(CLOCK_MONOTONIC,
 * TIMER_ABSTIME) loop (a child process, same scheduling): the deadline-miss rate of every input
 * (misses / (samples + misses)) and its ratio to the bare loop's > 1 ms-late rate, rig-sim's late
 * cycles, and each service's RSS and CPU per cycle. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "core/clock.h"
#include "core/error.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/status.h"
#include "tools/bench.h"
#include "supervise/netns.h"
#include "supervise/report.h"
#include "supervise/runlock.h"
#include "supervise/spawn.h"
#include "supervise/stack.h"
#include "supervise/verdict.h"

#define DDSPERF "/usr/bin/ddsperf"

typedef struct bopts {
    const char *profile;   /* shm | net | both */
    double duration_s;
    int fifo;              /* SCHED_FIFO priority; latency: 0 = default scheduling */
    const char *cpu;       /* --cpu N: the control services, ddsperf and the bare loop on CPU N */
    int domain;
    const char *json;
    const char *config;
    const char *run_dir;
    const char *manoeuvre;
    int no_ddsperf;
    int compose;           /* --compose: the six control services in one epsil-compose process */
    int stages;            /* bench floor: processes in the bare chain */
    const char *hosts;     /* bench floor --hosts: the chain on that layout's namespaces, by UDP */
    int work_us;           /* bench floor --work-us: each later stage spins that long per token */
    int stages_given;      /* bench floor: --stages on the command line */
} bopts;

static int parse(int argc, char **argv, bopts *o, double def_duration, const char *what)
{
    memset(o, 0, sizeof *o);
    o->duration_s = def_duration;
    o->domain = 150 + (int)(getpid() % 60);
    o->manoeuvre = "weave60";
    o->stages = 6; /* rig-sim, rack-fusion, vehicle-gateway, shaper, a controller, rig-sim again */
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if ((strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) && strcmp(what, "floor") == 0) {
            printf("usage: epsil bench floor [--duration S] [--fifo PRIO] [--cpu N] [--stages N] [--json FILE]\n"
                   "                         [--hosts FILE [--compose] [--work-us N]]\n"
                   "  a bare 1 kHz clock_nanosleep loop and, at the same time, a bare chain of N processes (default\n"
                   "  6, as rig-sim -> rack-fusion -> vehicle-gateway -> shaper -> controller -> rig-sim), each\n"
                   "  woken by a pipe write of the one before: the miss rate at each depth against the loop's.\n"
                   "  Default scheduling, then SCHED_FIFO at PRIO (default 50) when permitted; --cpu N: all on CPU N\n"
                   "  --hosts FILE: the chain on that layout (deploy/hosts/three-hosts.ini), each stage in the\n"
                   "    network namespace of its service's host, woken by a UDP datagram (needs root; the\n"
                   "    namespaces are made for the run and removed after); --compose: a stage per host's\n"
                   "    process, as `epsil up --hosts FILE --compose` runs it (rig -> vehicle -> rig);\n"
                   "    --work-us N: each later stage spins N us per token before it passes it on, as a\n"
                   "    service computes and sends on the way\n");
            return 1;
        }
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            printf("usage: epsil bench %s [--profile shm|net|both] [--duration S] [--fifo PRIO] [--domain N]\n"
                   "                 [--json FILE] [--config FILE] [--run-dir DIR] [--manoeuvre NAME]\n"
                   "                 [--cpu N] [--compose]%s\n"
                   "  --cpu N: the control services (not the recorder)%s and the bare loop on CPU N\n"
                   "  --compose: the six control services in one process (epsil-compose): in-process hops\n%s",
                   what, strcmp(what, "latency") == 0 ? " [--no-ddsperf]" : " [--no-chain]",
                   strcmp(what, "latency") == 0 ? ", ddsperf" : "",
                   strcmp(what, "latency") == 0 ? ""
                                                : "  --no-chain: no bare chain of 6 processes beside the stack (the floor "
                                                  "at each depth; it adds a little load; off with --compose,\n"
                                                  "              whose hops are not process hops)\n");
            return 1;
        }
        if (strcmp(a, "--no-ddsperf") == 0) {
            o->no_ddsperf = 1;
            continue;
        }
        if (strcmp(a, "--no-chain") == 0 && strcmp(what, "deadline") == 0) {
            o->stages = 0;
            continue;
        }
        if (strcmp(a, "--compose") == 0) {
            o->compose = 1;
            continue;
        }
        if (!v) {
            fprintf(stderr, "epsil bench %s: %s needs a value\n", what, a);
            return 2;
        }
        char *end = NULL;
        if (strcmp(a, "--profile") == 0) o->profile = v;
        else if (strcmp(a, "--duration") == 0) {
            o->duration_s = strtod(v, &end);
            if (*end || o->duration_s < 2) {
                fprintf(stderr, "epsil bench %s: --duration %s: expected seconds >= 2\n", what, v);
                return 2;
            }
        } else if (strcmp(a, "--fifo") == 0) o->fifo = atoi(v);
        else if (strcmp(a, "--cpu") == 0) {
            if (epsil_cpu_parse(v) < 0) {
                fprintf(stderr, "epsil bench %s: --cpu %s: expected a CPU number 0..%ld\n", what, v,
                        sysconf(_SC_NPROCESSORS_ONLN) - 1);
                return 2;
            }
            o->cpu = v;
        }
        else if (strcmp(a, "--domain") == 0) o->domain = atoi(v);
        else if (strcmp(a, "--json") == 0) o->json = v;
        else if (strcmp(a, "--config") == 0) o->config = v;
        else if (strcmp(a, "--run-dir") == 0) o->run_dir = v;
        else if (strcmp(a, "--manoeuvre") == 0) o->manoeuvre = v;
        else if (strcmp(a, "--hosts") == 0 && strcmp(what, "floor") == 0) o->hosts = v;
        else if (strcmp(a, "--work-us") == 0 && strcmp(what, "floor") == 0) {
            o->work_us = (int)strtol(v, &end, 10);
            if (*end || o->work_us < 0 || o->work_us > 900) {
                fprintf(stderr, "epsil bench floor: --work-us %s: expected 0..900 microseconds\n", v);
                return 2;
            }
        }
        else if (strcmp(a, "--stages") == 0 && strcmp(what, "floor") == 0) {
            o->stages = (int)strtol(v, &end, 10);
            o->stages_given = 1;
            if (*end || o->stages < 2 || o->stages > EPSIL_BARE_CHAIN_MAX) {
                fprintf(stderr, "epsil bench floor: --stages %s: expected 2..%d processes\n", v, EPSIL_BARE_CHAIN_MAX);
                return 2;
            }
        } else {
            fprintf(stderr, "epsil bench %s: unknown option '%s'\n", what, a);
            return 2;
        }
        i++;
    }
    if (o->domain < 0 || o->domain > 220) {
        fprintf(stderr, "epsil bench %s: --domain must be 0..220 (N..N+12 are used)\n", what);
        return 2;
    }
    return 0;
}

static void svc_label(const epsil_ServiceStatus *st, char *out, size_t n)
{
    if (strcmp(st->service, "actuator-controller") == 0)
        snprintf(out, n, "controller-%s", st->instance ? "R" : "L");
    else
        snprintf(out, n, "%s", st->service);
}

static void run_dir_for(const bopts *o, const char *tag, char *out, size_t n)
{
    if (o->run_dir)
        snprintf(out, n, "%s/%s", o->run_dir, tag);
    else
        snprintf(out, n, "runs/bench-%ld/%s", (long)getpid(), tag);
}

/* ---- ddsperf ------------------------------------------------------------------------------ */

typedef struct ddsperf_result {
    int ok;
    int seconds;
    double p50_us, p90_us, p99_us, max_us;
} ddsperf_result;

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, int n)
{
    if (n <= 0)
        return NAN;
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* The per-second lines "... 50% Xus 90% Yus 99% Zus max Wus cnt N" of a ddsperf ping log. The
 * first second (discovery, warm-up) is skipped when there are more. */
static void ddsperf_parse(const char *log, ddsperf_result *r)
{
    memset(r, 0, sizeof *r);
    FILE *f = fopen(log, "r");
    if (!f)
        return;
    double p50[4096], p90[4096], p99[4096], mx = 0;
    int n = 0;
    char line[1024];
    while (fgets(line, sizeof line, f) && n < 4096) {
        char *a = strstr(line, " 50% "), *b = strstr(line, " 90% "), *c = strstr(line, " 99% "),
             *d = strstr(line, " max ");
        if (!a || !b || !c || !d)
            continue;
        p50[n] = atof(a + 5);
        p90[n] = atof(b + 5);
        p99[n] = atof(c + 5);
        double m = atof(d + 5);
        if (m > mx && n > 0)
            mx = m;
        n++;
    }
    fclose(f);
    int skip = n > 2 ? 1 : 0;
    if (n - skip <= 0)
        return;
    r->ok = 1;
    r->seconds = n - skip;
    r->p50_us = median(p50 + skip, n - skip);
    r->p90_us = median(p90 + skip, n - skip);
    r->p99_us = median(p99 + skip, n - skip);
    r->max_us = mx;
}

typedef struct ddsperf_run {
    epsil_proc p[2]; /* ping, pong */
    char log_ping[4200], log_pong[4200];
} ddsperf_run;

static int ddsperf_start(ddsperf_run *d, epsil_profile p, int domain, double duration_s, int fifo,
                         const char *cpu, const char *dir, epsil_error *err)
{
    memset(d, 0, sizeof *d);
    if (access(DDSPERF, X_OK) != 0)
        return epsil_fail(err, -ENOENT, "%s not installed (apt install cyclonedds-tools)", DDSPERF);
    char uri[4096];
    int rc = epsil_profile_uri(p, uri, sizeof uri, err);
    if (rc < 0)
        return rc;
    char dom[16], dur[32], prio[16];
    snprintf(dom, sizeof dom, "%d", domain);
    snprintf(dur, sizeof dur, "%.0f", duration_s);
    snprintf(prio, sizeof prio, "%d", fifo);
    snprintf(d->log_ping, sizeof d->log_ping, "%s/ddsperf-ping.log", dir);
    snprintf(d->log_pong, sizeof d->log_pong, "%s/ddsperf-pong.log", dir);
    unlink(d->log_ping);
    unlink(d->log_pong);
    char *pong[16], *ping[20];
    int n = 0, m = 0;
    if (cpu) { /* where the services run (--cpu) */
        pong[n++] = "/usr/bin/taskset";
        pong[n++] = "-c";
        pong[n++] = (char *)cpu;
        ping[m++] = "/usr/bin/taskset";
        ping[m++] = "-c";
        ping[m++] = (char *)cpu;
    }
    if (fifo > 0) {
        pong[n++] = "/usr/bin/chrt";
        pong[n++] = "-f";
        pong[n++] = prio;
        ping[m++] = "/usr/bin/chrt";
        ping[m++] = "-f";
        ping[m++] = prio;
    }
    pong[n++] = DDSPERF;
    pong[n++] = "-i";
    pong[n++] = dom;
    pong[n++] = "-D";
    pong[n++] = dur;
    pong[n++] = "pong";
    pong[n] = NULL;
    ping[m++] = DDSPERF;
    ping[m++] = "-i";
    ping[m++] = dom;
    ping[m++] = "-D";
    ping[m++] = dur;
    ping[m++] = "-Q";
    ping[m++] = "rss:1";
    ping[m++] = "ping";
    ping[m++] = "1000Hz";
    ping[m] = NULL;
    epsil_spawn_opts so = { .log = d->log_pong, .append = 1, .env_name = "CYCLONEDDS_URI", .env_value = uri };
    d->p[1].pid = epsil_spawn(pong, &so);
    epsil_nap(200000000LL);
    so.log = d->log_ping;
    d->p[0].pid = epsil_spawn(ping, &so);
    return d->p[1].pid > 0 && d->p[0].pid > 0 ? 0 : epsil_fail(err, -errno, "fork ddsperf: %s", strerror(errno));
}

/* both end by themselves after their duration; those that run over get SIGTERM */
static void ddsperf_finish(ddsperf_run *d, double timeout_s)
{
    for (int i = 0; i < 2; i++)
        if (d->p[i].pid < 0)
            d->p[i].pid = 0;
    epsil_proc_end(d->p, 2, (int64_t)(timeout_s * 1e9), (int64_t)(timeout_s * 1e9) + 5000000000LL, NULL, NULL, NULL);
}

/* ---- the stack for a while ---------------------------------------------------------------- */

/* The stack armed for o->duration_s under the run lock (supervise/runlock.h): its last statuses in
 * *final and what the run's verdict judges in *vin (refused, error, statuses, the controllers'
 * trips); the caller adds the floor and decides. */
static int run_stack(const bopts *o, const char *profile, int domain, int fifo, const char *dir,
                     epsil_status_set *final, epsil_verdict_in *vin, epsil_error *err)
{
    epsil_stack_opts so = {
        .profile = profile, .domain = domain, .config = o->config, .manoeuvre = o->manoeuvre,
        .duration_s = o->duration_s + 30.0, .rt_priority = fifo, .cpu = o->cpu, .run_dir = dir,
        .compose = o->compose, .ready_timeout_s = 90.0,
    };
    static char why[400];
    epsil_verdict_in_init(vin);
    epsil_status_set_init(final);
    epsil_runlock lk;
    if (epsil_runlock_take(NULL, profile, domain, &lk, why, sizeof why) < 0) {
        vin->refused = 1;
        vin->refused_why = why;
        return epsil_fail(err, -EBUSY, "%s", why);
    }
    epsil_stack *st = NULL;
    int rc = epsil_stack_start(&so, &st, err);
    if (rc < 0) {
        epsil_runlock_release(&lk);
        vin->error = 1;
        return rc;
    }
    epsil_stack_arm(st, o->manoeuvre, o->duration_s + 30.0);
    int64_t t_arm = epsil_now_ns();
    int64_t until = t_arm + (int64_t)(o->duration_s * 1e9);
    while (epsil_now_ns() < until && rc == 0) {
        epsil_nap(100000000LL);
        rc = epsil_stack_poll(st, err);
    }
    epsil_error e2 = { 0 };
    int rc2 = epsil_stack_stop(st, rc == 0 ? err : &e2);
    *final = *epsil_stack_statuses(st);
    vin->set = final;
    vin->n_trips = epsil_up_read_trips(st, dir, NULL, t_arm, vin->trips, EPSIL_VERDICT_MAX_TRIPS);
    vin->error = rc < 0 || rc2 < 0;
    vin->armed_s = vin->planned_s = o->duration_s;
    epsil_stack_free(st);
    epsil_runlock_release(&lk);
    return rc < 0 ? rc : rc2;
}

/* The run's verdict: printed, into j, the worst exit status so far into *ex. */
static void bench_verdict(FILE *out, cJSON *j, const epsil_verdict_in *vin, int *ex)
{
    epsil_verdict v;
    epsil_verdict_decide(vin, &v);
    fprintf(out, "  ");
    epsil_verdict_print(out, &v);
    epsil_verdict_to_json(j, &v, vin);
    if (*ex == 0)
        *ex = epsil_verdict_exit(v.kind);
}

static int fifo_allowed(int prio)
{
    struct sched_param sp = { .sched_priority = prio };
    int pol = sched_getscheduler(0);
    struct sched_param old;
    sched_getparam(0, &old);
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        return 0;
    sched_setscheduler(0, pol, &old);
    return 1;
}

/* ---- latency ------------------------------------------------------------------------------- */

static cJSON *latency_one(const bopts *o, epsil_profile p, int domain, FILE *out, int *pass, int *ex)
{
    const char *pname = epsil_profile_name(p);
    char dir[4096];
    run_dir_for(o, pname, dir, sizeof dir);
    epsil_error err = { 0 };
    epsil_status_set set;
    ddsperf_run dp;
    ddsperf_result dr = { 0 };
    int dp_started = 0;
    /* the stack needs ~1-2 s to come up: ddsperf starts with it and runs the same time */
    if (!o->no_ddsperf) {
        epsil_mkdir_p(dir); /* the stack creates it too; ddsperf's logs need it first */
        if (ddsperf_start(&dp, p, domain + 6, o->duration_s + 2.0, o->fifo, o->cpu, dir, &err) == 0)
            dp_started = 1;
        else
            fprintf(stderr, "epsil bench latency: ddsperf: %s\n", err.msg);
    }
    epsil_verdict_in vin;
    int rc = run_stack(o, pname, domain, o->fifo, dir, &set, &vin, &err);
    if (dp_started) {
        ddsperf_finish(&dp, 10.0);
        ddsperf_parse(dp.log_ping, &dr);
    }
    fprintf(out, "\nprofile %s (domain %d, %.0f s, %s scheduling%s%s, logs %s)\n", pname, domain, o->duration_s,
            o->fifo > 0 ? "SCHED_FIFO" : "default", o->cpu ? ", on CPU " : "", o->cpu ? o->cpu : "", dir);
    if (rc < 0)
        fprintf(out, "  stack: %s\n", err.msg);
    if (dr.ok)
        fprintf(out, "  ddsperf ping/pong 1 kHz (%d s): one-hop p50 %.1f us  p90 %.1f us  p99 %.1f us  max %.1f us\n",
                dr.seconds, dr.p50_us, dr.p90_us, dr.p99_us, dr.max_us);
    else
        fprintf(out, "  ddsperf: no result%s\n", o->no_ddsperf ? " (--no-ddsperf)" : "");
    fprintf(out, "  %-18s %-20s %4s %9s %9s %10s %10s %9s %9s %9s %7s %7s\n", "service", "input", "hops", "age_p50",
            "age_p99", "age50/hops", "age99/hops", "hop_p50", "hop_p99", "hop_max", "r50", "r99");
    cJSON *j = cJSON_CreateObject();
    cJSON_AddStringToObject(j, "profile", pname);
    cJSON_AddNumberToObject(j, "duration_s", o->duration_s);
    cJSON_AddBoolToObject(j, "fifo", o->fifo > 0);
    if (o->cpu)
        cJSON_AddNumberToObject(j, "cpu", atoi(o->cpu));
    if (rc < 0)
        cJSON_AddStringToObject(j, "error", err.msg);
    if (dr.ok) {
        cJSON *d = cJSON_AddObjectToObject(j, "ddsperf");
        cJSON_AddNumberToObject(d, "p50_us", dr.p50_us);
        cJSON_AddNumberToObject(d, "p90_us", dr.p90_us);
        cJSON_AddNumberToObject(d, "p99_us", dr.p99_us);
        cJSON_AddNumberToObject(d, "max_us", dr.max_us);
    }
    cJSON *hops = cJSON_AddArrayToObject(j, "hops");
    double chain_p99 = 0, chain_max = 0, chain_p50 = 0;
    double worst_r50 = 0, worst_r99 = 0;
    for (int i = 0; i < set.n; i++) {
        const epsil_ServiceStatus *st = &set.st[i];
        char lab[48];
        svc_label(st, lab, sizeof lab);
        for (uint32_t k = 0; k < st->n_inputs && k < epsil_STATUS_MAX_INPUTS; k++) {
            const epsil_InputStatus *in = &st->inputs[k];
            if (in->samples == 0)
                continue;
            int h = epsil_topic_hops(in->topic);
            /* the hop alone (DDS source timestamp to arrival) against ddsperf's one hop */
            double r50 = dr.ok ? in->hop_p50_us / dr.p50_us : NAN;
            double r99 = dr.ok ? in->hop_p99_us / dr.p99_us : NAN;
            fprintf(out, "  %-18s %-20s %4d %9.1f %9.1f %10.1f %10.1f %9.1f %9.1f %9.1f %7.2f %7.2f\n", lab, in->topic,
                    h, in->latency_p50_us, in->latency_p99_us, in->latency_p50_us / h, in->latency_p99_us / h,
                    in->hop_p50_us, in->hop_p99_us, in->hop_max_us, r50, r99);
            cJSON *e = cJSON_CreateObject();
            cJSON_AddStringToObject(e, "service", lab);
            cJSON_AddStringToObject(e, "input", in->topic);
            cJSON_AddNumberToObject(e, "hops", h);
            cJSON_AddNumberToObject(e, "samples", (double)in->samples);
            cJSON_AddNumberToObject(e, "p50_us", in->latency_p50_us);
            cJSON_AddNumberToObject(e, "p99_us", in->latency_p99_us);
            cJSON_AddNumberToObject(e, "max_us", in->latency_max_us);
            cJSON_AddNumberToObject(e, "hop_p50_us", in->hop_p50_us);
            cJSON_AddNumberToObject(e, "hop_p99_us", in->hop_p99_us);
            cJSON_AddNumberToObject(e, "hop_max_us", in->hop_max_us);
            if (dr.ok) {
                cJSON_AddNumberToObject(e, "ratio_p50", r50);
                cJSON_AddNumberToObject(e, "ratio_p99", r99);
                if (r50 > worst_r50)
                    worst_r50 = r50;
                if (r99 > worst_r99)
                    worst_r99 = r99;
            }
            cJSON_AddItemToArray(hops, e);
            if (strcmp(st->service, "rig-sim") == 0 && strncmp(in->topic, "ActuatorCommand", 15) == 0) {
                if (in->latency_p99_us > chain_p99)
                    chain_p99 = in->latency_p99_us;
                if (in->latency_p50_us > chain_p50)
                    chain_p50 = in->latency_p50_us;
                if (in->latency_max_us > chain_max)
                    chain_max = in->latency_max_us;
            }
        }
    }
    fprintf(out, "  (age = from rig-sim's stamp of cycle k, every hop since; hop = from the writer's DDS source timestamp,\n"
                 "   this hop alone; r = hop over ddsperf's one hop; target <= 1.5)\n");
    fprintf(out, "  worst ratio: p50 %.2f  p99 %.2f  %s\n", worst_r50, worst_r99,
            dr.ok ? (worst_r99 <= 1.5 && worst_r50 <= 1.5 ? "PASS" : "FAIL") : "n/a");
    fprintf(out, "  chain rig-sim -> controllers -> rig-sim (ActuatorCommand at rig-sim vs RigSensors t_source): "
                 "p50 %.1f us  p99 %.1f us  max %.1f us  vs 1000 us: %s\n",
            chain_p50, chain_p99, chain_max, chain_p99 > 0 && chain_p99 <= 1000 ? "PASS" : "FAIL");
    /* the histogram's p99 is the upper edge of its bucket, which the bucket excludes
     * (core/histogram.h): 1000.0 us means the p99 lies in [933, 1000) us, within the 1 ms */
    if (chain_p99 <= 0 || chain_p99 > 1000 || rc < 0)
        *pass = 0;
    cJSON *c = cJSON_AddObjectToObject(j, "chain");
    cJSON_AddNumberToObject(c, "p50_us", chain_p50);
    cJSON_AddNumberToObject(c, "p99_us", chain_p99);
    cJSON_AddNumberToObject(c, "max_us", chain_max);
    cJSON_AddNumberToObject(j, "worst_ratio_p50", worst_r50);
    cJSON_AddNumberToObject(j, "worst_ratio_p99", worst_r99);
    bench_verdict(out, j, &vin, ex); /* the latency targets are the bench's own: not judged here */
    return j;
}

static int write_json(const char *path, cJSON *root)
{
    char *txt = cJSON_Print(root);
    FILE *f = txt ? fopen(path, "w") : NULL;
    int rc = 0;
    if (!f || fputs(txt, f) < 0 || fputc('\n', f) < 0)
        rc = -1;
    if (f && fclose(f) != 0)
        rc = -1;
    if (rc < 0)
        fprintf(stderr, "epsil bench: cannot write %s\n", path);
    free(txt);
    return rc;
}

static int profiles_of(const char *name, epsil_profile *ps)
{
    if (!name || strcmp(name, "both") == 0) {
        ps[0] = EPSIL_PROFILE_SHM;
        ps[1] = EPSIL_PROFILE_NET;
        return 2;
    }
    epsil_error err = { 0 };
    if (epsil_profile_parse(name, &ps[0], &err) < 0) {
        fprintf(stderr, "epsil bench: %s\n", err.msg);
        return -1;
    }
    return 1;
}

int epsil_bench_latency(int argc, char **argv, FILE *out)
{
    bopts o;
    int prc = parse(argc, argv, &o, 20.0, "latency");
    if (prc)
        return prc == 1 ? 0 : 2;
    epsil_profile ps[2];
    int np = profiles_of(o.profile ? o.profile : "both", ps);
    if (np < 0)
        return 2;
    if (o.fifo > 0 && !fifo_allowed(o.fifo)) {
        fprintf(stderr, "epsil bench latency: SCHED_FIFO %d not permitted: default scheduling\n", o.fifo);
        o.fifo = 0;
    }
    fprintf(out, "epsil bench latency: %.0f s per profile, manoeuvre %s\n", o.duration_s, o.manoeuvre);
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "bench", "latency");
    cJSON *arr = cJSON_AddArrayToObject(root, "runs");
    int pass = 1, ex = 0;
    for (int i = 0; i < np; i++)
        cJSON_AddItemToArray(arr, latency_one(&o, ps[i], o.domain + 7 * i, out, &pass, &ex));
    int rc = 0;
    if (o.json && write_json(o.json, root) < 0)
        rc = 1;
    cJSON_Delete(root);
    /* the first run's verdict that did not pass (supervise/verdict.h), else the bench's own targets */
    return rc ? rc : ex ? ex : (pass ? 0 : 1);
}

/* The SCHED_FIFO priority of a bench's second class (--fifo, default 50); 0 when it is not
 * permitted here (said on stderr), 1 when it is. */
static int fifo_class(const bopts *o, const char *what, int *prio)
{
    *prio = o->fifo > 0 ? o->fifo : 50;
    if (fifo_allowed(*prio))
        return 1;
    fprintf(stderr, "epsil bench %s: SCHED_FIFO %d not permitted: only default scheduling\n", what, *prio);
    return 0;
}

/* ---- floor --------------------------------------------------------------------------------- */

static volatile sig_atomic_t floor_interrupted; /* bench floor --hosts: SIGINT/SIGTERM, then clean up */
static void floor_on_signal(int sig)
{
    (void)sig;
    floor_interrupted = 1;
}

static cJSON *floor_one(const bopts *o, int fifo, const epsil_bare_route *route, int stages, FILE *out)
{
    int cpu = o->cpu ? atoi(o->cpu) : -1;
    int lfd = -1, cfd = -1;
    pid_t loop = epsil_bare_loop_start(o->duration_s, fifo, cpu, &lfd);
    pid_t chain = epsil_bare_chain_start(o->duration_s, fifo, cpu, stages, route, &cfd);
    epsil_bare_result br;
    epsil_bare_chain_result cr;
    /* both end by themselves after duration_s; finish stops them only if they run over */
    struct timespec ts = { (time_t)o->duration_s, (long)((o->duration_s - (double)(time_t)o->duration_s) * 1e9) };
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR && !floor_interrupted) {
    }
    int lrc = loop > 0 ? epsil_bare_loop_finish(loop, lfd, &br) : -1;
    int crc = chain > 0 ? epsil_bare_chain_finish(chain, cfd, &cr) : -1;
    fprintf(out, "\n%s scheduling%s%s, %.0f s\n", fifo > 0 ? "SCHED_FIFO" : "default", cpu >= 0 ? ", on CPU " : "",
            cpu >= 0 ? o->cpu : "", o->duration_s);
    cJSON *j = cJSON_CreateObject();
    cJSON_AddStringToObject(j, "scheduling", fifo > 0 ? "fifo" : "default");
    if (cpu >= 0)
        cJSON_AddNumberToObject(j, "cpu", cpu);
    cJSON_AddNumberToObject(j, "duration_s", o->duration_s);
    if (lrc < 0 || crc < 0) {
        fprintf(out, "  the %s failed\n", lrc < 0 ? "bare loop" : "bare chain");
        cJSON_AddStringToObject(j, "error", lrc < 0 ? "bare loop failed" : "bare chain failed");
        return j;
    }
    double floor = epsil_bare_floor_rate(&br);
    fprintf(out, "  bare loop (the benches' floor): %llu cycles, %llu wake-ups > 1 ms late, %llu periods missed "
                 "= %.4f %% (max %.0f us)\n",
            (unsigned long long)br.cycles, (unsigned long long)br.late, (unsigned long long)br.missed, 100.0 * floor,
            br.max_late_us);
    cJSON *b = cJSON_AddObjectToObject(j, "bare_loop");
    cJSON_AddNumberToObject(b, "cycles", (double)br.cycles);
    cJSON_AddNumberToObject(b, "late", (double)br.late);
    cJSON_AddNumberToObject(b, "missed_periods", (double)br.missed);
    cJSON_AddNumberToObject(b, "missed_period_rate", floor);
    cJSON_AddItemToObject(j, "bare_chain", epsil_bare_chain_report(out, &cr, floor));
    return j;
}

int epsil_bench_floor(int argc, char **argv, FILE *out)
{
    bopts o;
    int prc = parse(argc, argv, &o, 60.0, "floor");
    if (prc)
        return prc == 1 ? 0 : 2;
    if (o.hosts && o.stages_given) {
        fprintf(stderr, "epsil bench floor: --stages with --hosts: the layout gives the stages (a service or, with "
                        "--compose, a host's process each)\n");
        return 2;
    }
    if ((o.compose || o.work_us) && !o.hosts) {
        fprintf(stderr, "epsil bench floor: %s needs --hosts\n", o.compose ? "--compose" : "--work-us");
        return 2;
    }
    /* --hosts: the layout's namespaces for the run, removed after it, also on SIGINT/SIGTERM */
    static epsil_hosts h;
    epsil_bare_route route;
    int stages = o.stages;
    if (o.hosts) {
        epsil_error err = { 0 };
        if (epsil_hosts_load(o.hosts, &h, &err) < 0) {
            fprintf(stderr, "epsil bench floor: %s\n", err.msg);
            return 2;
        }
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = floor_on_signal;
        sigaction(SIGINT, &sa, NULL);
        sigaction(SIGTERM, &sa, NULL);
        char tag[16];
        snprintf(tag, sizeof tag, "bf%d", (int)getpid());
        if (epsil_netns_create(&h, tag, &err) < 0) {
            fprintf(stderr, "epsil bench floor: network namespaces: %s\n", err.msg);
            return 1;
        }
        stages = epsil_bare_route_hosts(&h, o.compose, &route);
        route.work_us = o.work_us;
        if (stages < 2) {
            fprintf(stderr, "epsil bench floor: %s: the chain stays on one host, no route to measure\n", o.hosts);
            epsil_netns_destroy(&h);
            return 2;
        }
    }
    int prio;
    int fifo_ok = fifo_class(&o, "floor", &prio);
    fprintf(out, "epsil bench floor: a bare 1 kHz loop and a bare chain of %d processes at once, %.0f s per class\n",
            stages, o.duration_s);
    if (o.hosts) {
        fprintf(out, "  the chain's stages by UDP on %s%s:", o.hosts, o.compose ? ", a stage per host's process" : "");
        for (int i = 0; i < stages; i++)
            fprintf(out, "%s %s", i ? " ->" : "", route.addr[i]);
        if (o.work_us)
            fprintf(out, "; each later stage spins %d us per token", o.work_us);
        fprintf(out, "\n");
    }
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "bench", "floor");
    if (o.hosts) {
        cJSON_AddStringToObject(root, "hosts", o.hosts);
        cJSON_AddBoolToObject(root, "compose", o.compose);
        cJSON_AddNumberToObject(root, "work_us", o.work_us);
    }
    cJSON *arr = cJSON_AddArrayToObject(root, "runs");
    for (int f = 0; f < (fifo_ok ? 2 : 1) && !floor_interrupted; f++)
        cJSON_AddItemToArray(arr, floor_one(&o, f ? prio : 0, o.hosts ? &route : NULL, stages, out));
    if (o.hosts)
        epsil_netns_destroy(&h);
    int rc = o.json && write_json(o.json, root) < 0 ? 1 : 0;
    cJSON_Delete(root);
    return floor_interrupted ? 130 : rc;
}

/* ---- deadline ------------------------------------------------------------------------------ */

static cJSON *deadline_one(const bopts *o, epsil_profile p, int fifo, int domain, FILE *out, int *pass, int *ex)
{
    const char *pname = epsil_profile_name(p);
    char tag[64], dir[4096];
    snprintf(tag, sizeof tag, "%s-%s", pname, fifo > 0 ? "fifo" : "default");
    run_dir_for(o, tag, dir, sizeof dir);
    epsil_error err = { 0 };
    epsil_status_set set;
    int rfd = -1;
    /* the bare loop runs the stack's whole measured span (arm to stop) plus the start-up */
    pid_t bare = epsil_bare_loop_start(o->duration_s + 1.0, fifo, o->cpu ? atoi(o->cpu) : -1, &rfd);
    /* and a bare chain as long as the services' (o->stages processes): the floor at each depth */
    int cfd = -1;
    pid_t chain = o->stages && !o->compose ? epsil_bare_chain_start(o->duration_s + 1.0, fifo, o->cpu ? atoi(o->cpu) : -1, o->stages, NULL, &cfd)
                            : -1;
    epsil_verdict_in vin;
    int rc = run_stack(o, pname, domain, fifo, dir, &set, &vin, &err);
    epsil_bare_result br;
    int brc = bare > 0 ? epsil_bare_loop_finish(bare, rfd, &br) : -1;
    epsil_bare_chain_result cr;
    int crc = chain > 0 ? epsil_bare_chain_finish(chain, cfd, &cr) : -1;
    /* Two floors. The issue's literal one: late wake-ups per wake-up. The monitor (like the DDS
     * deadline status) counts every period without a sample, so a 13 ms stall is 13 misses for
     * an input but one late wake-up for the bare loop, which skips ahead; the like-for-like
     * floor counts the bare loop's missed periods the same way: misses / (cycles + misses). The
     * verdict uses the like-for-like one; both ratios are printed. */
    double bare_rate = brc == 0 && br.cycles ? (double)br.late / (double)br.cycles : NAN;
    double bare_miss_rate = brc == 0 && br.cycles ? (double)br.missed / (double)(br.cycles + br.missed) : NAN;
    /* a ratio against a zero floor: the floor is taken as one late wake-up in the run */
    double floor_rate = brc == 0 ? epsil_bare_floor_rate(&br) : NAN;
    double floor_wake = brc == 0 && br.cycles ? fmax((double)br.late, 1.0) / (double)br.cycles : NAN;
    fprintf(out, "\n%s, %s scheduling%s%s%s (domain %d, %.0f s, logs %s)\n", pname, fifo > 0 ? "SCHED_FIFO" : "default",
            o->cpu ? ", services and bare loop on CPU " : "", o->cpu ? o->cpu : "",
            o->compose ? ", control services in one process" : "", domain, o->duration_s, dir);
    if (rc < 0)
        fprintf(out, "  stack: %s\n", err.msg);
    fprintf(out, "  bare 1 kHz clock_nanosleep loop: %llu cycles, %llu wake-ups > 1 ms late = %.4f %% (max %.0f us);\n"
                 "    periods missed by them %llu = %.4f %% (the floor the ratio uses: misses counted per period)\n",
            (unsigned long long)br.cycles, (unsigned long long)br.late, 100.0 * bare_rate, br.max_late_us,
            (unsigned long long)br.missed, 100.0 * bare_miss_rate);
    cJSON *chain_j = crc == 0 ? epsil_bare_chain_report(out, &cr, floor_rate) : NULL;
    if (crc < 0 && o->stages && !o->compose)
        fprintf(out, "  bare chain: failed\n");
    fprintf(out, "  %-18s %-20s %10s %8s %9s %7s %8s\n", "service", "input", "samples", "misses", "rate_%", "ratio",
            "x_chain");
    cJSON *j = cJSON_CreateObject();
    cJSON_AddStringToObject(j, "profile", pname);
    cJSON_AddStringToObject(j, "scheduling", fifo > 0 ? "fifo" : "default");
    if (o->cpu)
        cJSON_AddNumberToObject(j, "cpu", atoi(o->cpu));
    cJSON_AddBoolToObject(j, "compose", o->compose);
    cJSON_AddNumberToObject(j, "duration_s", o->duration_s);
    if (rc < 0)
        cJSON_AddStringToObject(j, "error", err.msg);
    cJSON *b = cJSON_AddObjectToObject(j, "bare_loop");
    cJSON_AddNumberToObject(b, "cycles", (double)br.cycles);
    cJSON_AddNumberToObject(b, "late", (double)br.late);
    cJSON_AddNumberToObject(b, "late_rate", bare_rate);
    cJSON_AddNumberToObject(b, "missed_periods", (double)br.missed);
    cJSON_AddNumberToObject(b, "missed_period_rate", bare_miss_rate);
    cJSON_AddNumberToObject(b, "max_late_us", br.max_late_us);
    if (chain_j)
        cJSON_AddItemToObject(j, "bare_chain", chain_j);
    cJSON *topics = cJSON_AddArrayToObject(j, "topics");
    cJSON *svcs = cJSON_AddArrayToObject(j, "services");
    double worst = 0, worst_wake = 0, worst_chain = 0;
    for (int i = 0; i < set.n; i++) {
        const epsil_ServiceStatus *st = &set.st[i];
        char lab[48];
        svc_label(st, lab, sizeof lab);
        for (uint32_t k = 0; k < st->n_inputs && k < epsil_STATUS_MAX_INPUTS; k++) {
            const epsil_InputStatus *in = &st->inputs[k];
            if (strcmp(in->topic, "DriverCommand") == 0 && in->samples == 0)
                continue;
            double tot = (double)(in->samples + in->deadline_misses);
            double rate = tot > 0 ? (double)in->deadline_misses / tot : 0.0;
            double ratio = rate / floor_rate;
            if (ratio > worst)
                worst = ratio;
            if (rate / floor_wake > worst_wake)
                worst_wake = rate / floor_wake;
            /* against the bare chain at the input's depth: what this many processes cost here anyway */
            int hops = epsil_topic_hops(in->topic);
            double xc = crc == 0 ? rate / epsil_bare_chain_floor(&cr, hops) : NAN;
            if (xc > worst_chain)
                worst_chain = xc;
            fprintf(out, "  %-18s %-20s %10llu %8llu %9.4f %7.2f %8.2f\n", lab, in->topic,
                    (unsigned long long)in->samples, (unsigned long long)in->deadline_misses, 100.0 * rate, ratio, xc);
            cJSON *e = cJSON_CreateObject();
            cJSON_AddStringToObject(e, "service", lab);
            cJSON_AddStringToObject(e, "input", in->topic);
            cJSON_AddNumberToObject(e, "samples", (double)in->samples);
            cJSON_AddNumberToObject(e, "deadline_misses", (double)in->deadline_misses);
            cJSON_AddNumberToObject(e, "dds_deadline_misses", (double)in->dds_deadline_misses);
            cJSON_AddNumberToObject(e, "miss_rate", rate);
            cJSON_AddNumberToObject(e, "ratio_to_bare", ratio);
            cJSON_AddNumberToObject(e, "hops", hops);
            if (crc == 0)
                cJSON_AddNumberToObject(e, "ratio_to_chain", xc);
            cJSON_AddItemToArray(topics, e);
        }
    }
    fprintf(out, "  %-18s %10s %8s %8s %9s %10s %6s %6s\n", "service", "cycles", "late", "overrun", "rss_MB",
            "cpu_us/cyc", "state", "rss");
    int rss_ok = 1;
    for (int i = 0; i < set.n; i++) {
        const epsil_ServiceStatus *st = &set.st[i];
        char lab[48];
        svc_label(st, lab, sizeof lab);
        int ok = st->rss_MB < 20.0;
        rss_ok &= ok;
        fprintf(out, "  %-18s %10llu %8llu %8llu %9.1f %10.1f %6u %6s\n", lab, (unsigned long long)st->cycles,
                (unsigned long long)st->late_cycles, (unsigned long long)st->overruns, st->rss_MB,
                st->cpu_us_per_cycle, (unsigned)st->state, ok ? "ok" : ">20MB");
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "service", lab);
        cJSON_AddNumberToObject(e, "cycles", (double)st->cycles);
        cJSON_AddNumberToObject(e, "late_cycles", (double)st->late_cycles);
        cJSON_AddNumberToObject(e, "overruns", (double)st->overruns);
        cJSON_AddNumberToObject(e, "timer_late", (double)st->timer_late);
        cJSON_AddNumberToObject(e, "rss_MB", st->rss_MB);
        cJSON_AddNumberToObject(e, "cpu_us_per_cycle", st->cpu_us_per_cycle);
        cJSON_AddNumberToObject(e, "state", st->state);
        cJSON_AddItemToArray(svcs, e);
    }
    fprintf(out, "  worst miss-rate ratio to the bare loop's missed periods %.2f (target <= 1.5): %s; "
                 "to its late wake-ups %.2f; RSS < 20 MB: %s\n", worst, worst <= 1.5 ? "PASS" : "FAIL", worst_wake,
            rss_ok ? "PASS" : "FAIL");
    if (crc == 0)
        fprintf(out, "  worst ratio to the bare chain at the input's depth %.2f (no target: what %d processes in a row "
                     "cost on this machine anyway)\n", worst_chain, o->stages);
    cJSON_AddNumberToObject(j, "worst_ratio", worst);
    cJSON_AddNumberToObject(j, "worst_ratio_to_late_wakeups", worst_wake);
    if (crc == 0)
        cJSON_AddNumberToObject(j, "worst_ratio_to_chain", worst_chain);
    if (rc < 0 || worst > 1.5 || !rss_ok)
        *pass = 0;
    vin.floor_measured = brc == 0;
    vin.worst_ratio = worst;
    vin.worst_input = "the worst input (above)";
    vin.max_miss_ratio = 1.5;
    bench_verdict(out, j, &vin, ex);
    return j;
}

int epsil_bench_deadline(int argc, char **argv, FILE *out)
{
    bopts o;
    int prc = parse(argc, argv, &o, 600.0, "deadline");
    if (prc)
        return prc == 1 ? 0 : 2;
    epsil_profile ps[2];
    int np = profiles_of(o.profile ? o.profile : "both", ps);
    if (np < 0)
        return 2;
    int prio;
    int fifo_ok = fifo_class(&o, "deadline", &prio);
    fprintf(out, "epsil bench deadline: %.0f s per run, manoeuvre %s, SCHED_FIFO priority %d\n", o.duration_s,
            o.manoeuvre, prio);
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "bench", "deadline");
    cJSON *arr = cJSON_AddArrayToObject(root, "runs");
    int pass = 1, run = 0, ex = 0;
    for (int i = 0; i < np; i++)
        for (int f = 0; f < (fifo_ok ? 2 : 1); f++, run++)
            cJSON_AddItemToArray(arr, deadline_one(&o, ps[i], f ? prio : 0, o.domain + 7 * run, out, &pass, &ex));
    int rc = 0;
    if (o.json && write_json(o.json, root) < 0)
        rc = 1;
    cJSON_Delete(root);
    /* the first run's verdict that did not pass (supervise/verdict.h), else the bench's own targets */
    return rc ? rc : ex ? ex : (pass ? 0 : 1);
}
