/* epsil up: start RouDi (shm) and every service on this host, arm, run a manoeuvre with a live
 * progress line, stop everything, summarise (misses per topic, latency per hop, force tracking,
 * recording) and optionally write the summary as JSON. Children and RouDi are always cleaned up,
 * on failure and on Ctrl-C too. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <libgen.h>
#include <limits.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/service.h"
#include "dds/status.h"
#include "analysis/analyze.h"
#include "io/progress.h"
#include "tools/epsil.h"
#include "supervise/stack.h"
#include "supervise/netns.h"
#include "tools/recording.h"
#include "vehicle-gateway/vehicle-gateway.h"

#define TAG "up"

enum { SVC_RIG, SVC_FUSION, SVC_GATEWAY, SVC_SHAPER, SVC_CTL_L, SVC_CTL_R, SVC_RECORDER, SVC_N };

typedef struct child {
    const char *service;   /* ServiceStatus.service */
    int instance;
    char label[40];        /* log file stem */
    char exe[PATH_MAX];
    pid_t pid;
    int exited, status;
    int present;           /* binary found */
    int faulted;           /* killed/stopped on purpose by --fault: its exit is not a failure */
    int host;              /* --hosts: index of its host, else -1 */
    int leader;            /* the child whose process runs this service: itself, or with --compose
                            * the first of its host's control services (an epsil-compose process) */
} child;

/* which service each child is, in the hosts file's names */
static const char *const svc_host_name[SVC_N] = { "rig-sim", "rack-fusion", "vehicle-gateway", "shaper",
                                                  "actuator-controller-left", "actuator-controller-right",
                                                  "recorder" };

enum { FAULT_NONE, FAULT_KILL, FAULT_STOP, FAULT_RESTART, FAULT_NETEM };
static const char *const fault_kind_name[] = { "none", "kill", "stop", "restart", "netem" };

typedef struct fault_spec {
    int kind;
    int svc;               /* kill/stop/restart: child index */
    char host[16];         /* netem: host name */
    double delay_ms, jitter_ms, loss_pct;
    char text[96];
    char method[96];       /* netem: how it was done */
} fault_spec;

typedef struct up_opts {
    const char *profile_name;
    const char *manoeuvre;
    double duration_s;
    const char *json;
    const char *config;
    const char *run_dir;
    int domain;
    int no_recorder;
    const char *rt_priority;
    const char *cpu;       /* --cpu N: the control services (and the bare loop) on CPU N */
    double ready_timeout_s;
    const char *hosts;     /* --hosts FILE: the layout in network namespaces */
    int cleanup;           /* --cleanup: remove leftover namespaces and exit */
    int profile_given;
    fault_spec fault;
    double fault_at_s, fault_for_s;
    int floor;             /* --floor: a bare 1 kHz loop next to the run, misses as a ratio to it;
                            * 2 (--floor-chain): and the bare chain (common/supervise/bare_chain.c) */
    int compose;           /* --compose: each host's control services in one epsil-compose process */
} up_opts;

/* the layout being run, for the atexit cleanup (one `epsil up` per process) */
static epsil_hosts *g_layout;
static void layout_atexit(void)
{
    if (g_layout)
        epsil_netns_destroy(g_layout);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil up [--profile shm|net] [--manoeuvre NAME] [--duration S] [--json FILE]\n"
               "                [--domain N] [--config FILE] [--run-dir DIR] [--no-recorder]\n"
               "Starts iox-roudi (shm) and all services on this host, arms the bench, runs the manoeuvre\n"
               "with a live progress line, stops everything and prints a summary.\n"
               "  --profile P     shm (iceoryx, default) or net (UDP)\n"
               "  --manoeuvre M   ramp_steer (default), weave60, weave120, step, sine_sweep, lap:TRACK\n"
               "  --duration S    run length (default: the manoeuvre's own)\n"
               "  --domain N      DDS domain (default: 20 + pid %% 200, printed)\n"
               "  --run-dir DIR   logs and recording (default runs/up-YYYYmmdd-HHMMSS)\n"
               "  --json FILE     summary as JSON\n"
               "  --rt-priority N run the services SCHED_FIFO at priority N (optional, needs the right)\n"
               "  --cpu N         run the control services on CPU N (the recorder, epsil up elsewhere):\n"
               "                  the chain then shares one CPU's stalls, not every CPU's (docs/timing.md)\n"
               "  --hosts FILE    run the hosts file's layout (deploy/hosts/three-hosts.ini) in network\n"
               "                  namespaces on this machine (net profile; needs root and iproute2)\n"
               "  --cleanup       remove leftover namespaces (" EPSIL_NETNS_PREFIX "*) of an earlier run and exit\n"
               "  --fault SPEC    inject one fault during the run: kill:SERVICE, stop:SERVICE (SIGSTOP, then\n"
               "                  SIGCONT), restart:SERVICE (SIGTERM + start), netem:HOST:delay=MS,jitter=MS,loss=PCT\n"
               "                  (--hosts only); SERVICE as in the hosts file (actuator-controller-left, ...)\n"
               "  --fault-at S    seconds after the arm (default a third of the run)\n"
               "  --fault-for S   how long it lasts before the restart / SIGCONT / netem removal and the\n"
               "                  re-arm through RunControl (default 2)\n"
               "  --floor         run a bare 1 kHz clock_nanosleep loop beside the armed run (same\n"
               "                  scheduling and CPU) and report each input's miss rate as a ratio to its\n"
               "                  missed periods\n"
               "  --floor-chain   --floor, and beside it a bare chain of 6 processes woken by pipes (no\n"
               "                  DDS): each input also against that chain at the input's depth. With\n"
               "                  --hosts the chain runs on the layout's hosts, woken by UDP datagrams\n"
               "                  between their namespaces (with --compose a stage per host: rig,\n"
               "                  vehicle, rig)\n"
               "  --compose       run each host's control services in one process (epsil-compose), a thread\n"
               "                  and a participant each: a hop between two of them is a call in the\n"
               "                  writer's thread, not a wake-up (docs/timing.md); the recorder stays apart.\n"
               "                  A --fault on a service hits its whole process\n");
}

static int find_exe(const char *name, char *out, size_t outlen)
{
    char self[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0)
        return -errno;
    self[n] = 0;
    char *dir = dirname(self);
    snprintf(out, outlen, "%s/../services/%s/epsil-%s", dir, name, name);
    if (access(out, X_OK) == 0)
        return 0;
    snprintf(out, outlen, "%s/epsil-%s", dir, name); /* installed side by side */
    return access(out, X_OK) == 0 ? 0 : -ENOENT;
}

static void reap(child *c, int n)
{
    for (int i = 0; i < n; i++) {
        if (c[i].pid <= 0 || c[i].exited)
            continue;
        int st;
        if (waitpid(c[i].pid, &st, WNOHANG) == c[i].pid) {
            c[i].exited = 1;
            c[i].status = st;
        }
    }
}

static int all_exited(const child *c, int n)
{
    for (int i = 0; i < n; i++)
        if (c[i].pid > 0 && !c[i].exited)
            return 0;
    return 1;
}

static void signal_all(child *c, int n, int sig)
{
    for (int i = 0; i < n; i++)
        if (c[i].pid > 0 && !c[i].exited)
            kill(c[i].pid, sig);
}

static void print_log_tail(const char *path, int lines)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return;
    char buf[64][256];
    int n = 0;
    while (fgets(buf[n % 64], sizeof buf[0], f))
        n++;
    fclose(f);
    int from = n > lines ? n - lines : 0;
    for (int i = from; i < n; i++)
        fprintf(stderr, "    | %s", buf[i % 64]);
}

static void write_rc(dds_entity_t wr, uint64_t seq, int command, const char *manoeuvre, double duration_s)
{
    epsil_RunControl rc;
    memset(&rc, 0, sizeof rc);
    rc.seq = seq;
    rc.t_source_ns = epsil_now_ns();
    rc.command = (uint8_t)command;
    snprintf(rc.manoeuvre, sizeof rc.manoeuvre, "%s", manoeuvre ? manoeuvre : "");
    rc.duration_s = duration_s;
    epsil_write(wr, &rc, sizeof rc);
}

static int drain_signals(int sigfd)
{
    struct signalfd_siginfo si;
    int got = 0;
    while (read(sigfd, &si, sizeof si) == (ssize_t)sizeof si)
        got = (int)si.ssi_signo;
    return got;
}

static uint64_t status_misses(const epsil_ServiceStatus *st)
{
    uint64_t m = 0;
    for (uint32_t i = 0; i < st->n_inputs && i < epsil_STATUS_MAX_INPUTS; i++)
        m += st->inputs[i].deadline_misses;
    return m;
}

/* Summary totals over the last status of every service. */
typedef struct totals {
    uint64_t cycles, misses, dds_misses, late, overruns, timer_late, gaps;
    uint64_t rec_samples, rec_gaps;
} totals;

static void sum_up(const epsil_status_set *set, totals *t)
{
    memset(t, 0, sizeof *t);
    const epsil_ServiceStatus *rig = epsil_status_set_find(set, "rig-sim", 0);
    if (rig) {
        t->cycles = rig->cycles;
        t->late = rig->late_cycles;
        t->timer_late = rig->timer_late;
    }
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        int is_rec = strcmp(st->service, "recorder") == 0;
        t->overruns += st->overruns;
        for (uint32_t j = 0; j < st->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
            const epsil_InputStatus *in = &st->inputs[j];
            if (is_rec) {
                t->rec_samples += in->samples;
                t->rec_gaps += in->seq_gaps;
                continue;
            }
            t->misses += in->deadline_misses;
            t->dds_misses += in->dds_deadline_misses;
            t->gaps += in->seq_gaps;
        }
    }
}

static void service_label(const epsil_ServiceStatus *st, char *out, size_t n)
{
    if (strcmp(st->service, "actuator-controller") == 0)
        snprintf(out, n, "%s/%c", st->service, st->instance ? 'R' : 'L');
    else if (st->instance)
        snprintf(out, n, "%s#%u", st->service, (unsigned)st->instance);
    else
        snprintf(out, n, "%s", st->service);
}

static void print_summary(FILE *f, const epsil_status_set *set, const totals *t, const char *profile, int domain,
                          double run_s, const char *recording, const epsil_analyze_result *ar, const char *ar_note)
{
    fprintf(f, "\nepsil up summary (profile %s, domain %d, %.1f s armed)\n", profile, domain, run_s);
    fprintf(f, "  cycles %llu   deadline misses %llu (DDS deadline %llu)   late cycles %llu   seq gaps %llu   "
               "overruns %llu   timer floor %llu wake-ups > 1 period late\n",
            (unsigned long long)t->cycles, (unsigned long long)t->misses, (unsigned long long)t->dds_misses,
            (unsigned long long)t->late, (unsigned long long)t->gaps, (unsigned long long)t->overruns,
            (unsigned long long)t->timer_late);
    fprintf(f, "  %-24s %-22s %9s %7s %7s %6s %6s %9s %9s %9s %9s %9s\n", "service", "input", "samples", "misses",
            "dds", "gaps", "rej", "p50 us", "p99 us", "max us", "hop50 us", "hop99 us");
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        char lab[48];
        service_label(st, lab, sizeof lab);
        fprintf(f, "  %-24s cycles %-15llu state %-3u cpu %.1f us/cycle  rss %.1f MB\n", lab,
                (unsigned long long)st->cycles, (unsigned)st->state, st->cpu_us_per_cycle, st->rss_MB);
        for (uint32_t j = 0; j < st->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
            const epsil_InputStatus *in = &st->inputs[j];
            fprintf(f, "  %-24s %-22s %9llu %7llu %7llu %6llu %6llu %9.1f %9.1f %9.1f %9.1f %9.1f\n", "", in->topic,
                    (unsigned long long)in->samples, (unsigned long long)in->deadline_misses,
                    (unsigned long long)in->dds_deadline_misses, (unsigned long long)in->seq_gaps,
                    (unsigned long long)in->rejected, in->latency_p50_us, in->latency_p99_us, in->latency_max_us,
                    in->hop_p50_us, in->hop_p99_us);
        }
    }
    fprintf(f, "  misses per topic:");
    {
        char seen[32][32];
        int ns = 0;
        for (int i = 0; i < set->n; i++) {
            if (strcmp(set->st[i].service, "recorder") == 0)
                continue;
            for (uint32_t j = 0; j < set->st[i].n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
                const char *tp = set->st[i].inputs[j].topic;
                int k;
                for (k = 0; k < ns; k++)
                    if (strcmp(seen[k], tp) == 0)
                        break;
                if (k < ns || ns >= 32)
                    continue;
                snprintf(seen[ns++], sizeof seen[0], "%s", tp);
                uint64_t m = 0;
                for (int a = 0; a < set->n; a++)
                    for (uint32_t b = 0; b < set->st[a].n_inputs && b < epsil_STATUS_MAX_INPUTS; b++)
                        if (strcmp(set->st[a].service, "recorder") != 0 && strcmp(set->st[a].inputs[b].topic, tp) == 0)
                            m += set->st[a].inputs[b].deadline_misses;
                fprintf(f, " %s %llu", tp, (unsigned long long)m);
            }
        }
        fprintf(f, "\n");
    }
    fprintf(f, "  latency: from the sample's t_source_ns (rig-sim's stamp of cycle k) to its arrival at the input;\n"
               "  hop: from its writer's DDS source timestamp (this hop alone)\n");
    if (ar)
        fprintf(f, "  force tracking (eq. 19): left sigma %.4f skewness %.3f   right sigma %.4f skewness %.3f  (%zu "
                   "samples)\n",
                ar->left.sigma, ar->left.skewness, ar->right.sigma, ar->right.skewness, ar->samples);
    else
        fprintf(f, "  force tracking: not computed (%s)\n", ar_note);
    if (recording)
        fprintf(f, "  recording: %s (%llu samples, %llu gaps)\n", recording, (unsigned long long)t->rec_samples,
                (unsigned long long)t->rec_gaps);
    else
        fprintf(f, "  recording: none (recorder not built or --no-recorder)\n");
}

static int write_json(const char *path, const epsil_status_set *set, const totals *t, const char *profile,
                      int domain, double run_s, const char *recording, const epsil_analyze_result *ar,
                      const char *hosts, cJSON *extra)
{
    cJSON *root = cJSON_CreateObject();
    if (hosts)
        cJSON_AddStringToObject(root, "hosts", hosts);
    if (extra) { /* fault outcome, recording range: moved into the summary */
        cJSON *it = extra->child;
        while (it) {
            cJSON *next = it->next;
            cJSON_AddItemToObject(root, it->string, cJSON_DetachItemViaPointer(extra, it));
            it = next;
        }
        cJSON_Delete(extra);
    }
    cJSON_AddStringToObject(root, "profile", profile);
    cJSON_AddNumberToObject(root, "domain", domain);
    cJSON_AddNumberToObject(root, "duration_s", run_s);
    cJSON_AddNumberToObject(root, "cycles", (double)t->cycles);
    cJSON_AddNumberToObject(root, "deadline_misses", (double)t->misses);
    cJSON_AddNumberToObject(root, "dds_deadline_misses", (double)t->dds_misses);
    cJSON_AddNumberToObject(root, "late_cycles", (double)t->late);
    cJSON_AddNumberToObject(root, "seq_gaps", (double)t->gaps);
    cJSON_AddNumberToObject(root, "overruns", (double)t->overruns);
    cJSON_AddNumberToObject(root, "timer_late", (double)t->timer_late);
    cJSON *mt = cJSON_AddObjectToObject(root, "misses_per_topic");
    cJSON *lat = cJSON_AddObjectToObject(root, "latency_us");
    cJSON *svcs = cJSON_AddObjectToObject(root, "services");
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        char lab[48];
        service_label(st, lab, sizeof lab);
        cJSON *so = cJSON_AddObjectToObject(svcs, lab);
        cJSON_AddNumberToObject(so, "cycles", (double)st->cycles);
        cJSON_AddNumberToObject(so, "state", st->state);
        cJSON_AddNumberToObject(so, "overruns", (double)st->overruns);
        cJSON_AddNumberToObject(so, "late_cycles", (double)st->late_cycles);
        cJSON_AddNumberToObject(so, "deadline_misses", (double)status_misses(st));
        cJSON_AddNumberToObject(so, "cpu_us_per_cycle", st->cpu_us_per_cycle);
        cJSON_AddNumberToObject(so, "rss_MB", st->rss_MB);
        if (strcmp(st->service, "recorder") == 0)
            continue;
        for (uint32_t j = 0; j < st->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
            const epsil_InputStatus *in = &st->inputs[j];
            char hop[96];
            snprintf(hop, sizeof hop, "%s@%s", in->topic, lab);
            cJSON *h = cJSON_AddObjectToObject(lat, hop);
            cJSON_AddNumberToObject(h, "p50", in->latency_p50_us);
            cJSON_AddNumberToObject(h, "p99", in->latency_p99_us);
            cJSON_AddNumberToObject(h, "max", in->latency_max_us);
            cJSON_AddNumberToObject(h, "hop_p50", in->hop_p50_us);
            cJSON_AddNumberToObject(h, "hop_p99", in->hop_p99_us);
            cJSON_AddNumberToObject(h, "hop_max", in->hop_max_us);
            cJSON_AddNumberToObject(h, "samples", (double)in->samples);
            cJSON_AddNumberToObject(h, "misses", (double)in->deadline_misses);
            cJSON_AddNumberToObject(h, "dds_misses", (double)in->dds_deadline_misses);
            cJSON_AddNumberToObject(h, "seq_gaps", (double)in->seq_gaps);
            cJSON *prev = cJSON_GetObjectItemCaseSensitive(mt, in->topic);
            if (prev)
                cJSON_SetNumberValue(prev, prev->valuedouble + (double)in->deadline_misses);
            else
                cJSON_AddNumberToObject(mt, in->topic, (double)in->deadline_misses);
        }
    }
    cJSON *rec = cJSON_AddObjectToObject(root, "recorder");
    cJSON_AddNumberToObject(rec, "samples", (double)t->rec_samples);
    cJSON_AddNumberToObject(rec, "gaps", (double)t->rec_gaps);
    if (ar) {
        cJSON *re = cJSON_AddObjectToObject(root, "relative_error");
        const epsil_analyze_side *sd[2] = { &ar->left, &ar->right };
        const char *nm[2] = { "left", "right" };
        for (int i = 0; i < 2; i++) {
            cJSON *o = cJSON_AddObjectToObject(re, nm[i]);
            cJSON_AddNumberToObject(o, "mean", sd[i]->mean);
            cJSON_AddNumberToObject(o, "sigma", sd[i]->sigma);
            cJSON_AddNumberToObject(o, "skewness", sd[i]->skewness);
            cJSON_AddNumberToObject(o, "rmse_N", sd[i]->rmse_N);
        }
        cJSON_AddNumberToObject(re, "samples", (double)ar->samples);
    }
    if (recording)
        cJSON_AddStringToObject(root, "recording", recording);
    else
        cJSON_AddNullToObject(root, "recording");
    char *text = cJSON_Print(root);
    cJSON_Delete(root);
    char tmp[PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    int rc = 0;
    if (!f || fputs(text, f) < 0 || fputc('\n', f) < 0) {
        rc = -errno;
    }
    if (f && fclose(f) != 0 && rc == 0)
        rc = -errno;
    if (rc == 0 && rename(tmp, path) != 0)
        rc = -errno;
    if (rc < 0) {
        unlink(tmp);
        fprintf(stderr, "epsil up: cannot write %s: %s\n", path, strerror(-rc));
    }
    free(text);
    return rc;
}

static int svc_index(const char *name)
{
    for (int i = 0; i < SVC_N; i++)
        if (strcmp(svc_host_name[i], name) == 0)
            return i;
    return -1;
}

/* kill:SERVICE  stop:SERVICE  restart:SERVICE  netem:HOST:delay=MS,jitter=MS,loss=PCT */
static int parse_fault(const char *spec, fault_spec *f)
{
    memset(f, 0, sizeof *f);
    snprintf(f->text, sizeof f->text, "%s", spec);
    char buf[160];
    snprintf(buf, sizeof buf, "%s", spec);
    char *kind = buf, *target = strchr(buf, ':');
    if (!target) {
        fprintf(stderr, "epsil up: --fault %s: expected KIND:TARGET (kill, stop, restart, netem)\n", spec);
        return -1;
    }
    *target++ = 0;
    char *args = strchr(target, ':');
    if (args)
        *args++ = 0;
    for (int k = FAULT_KILL; k <= FAULT_NETEM; k++)
        if (strcmp(kind, fault_kind_name[k]) == 0)
            f->kind = k;
    if (f->kind == FAULT_NONE) {
        fprintf(stderr, "epsil up: --fault %s: unknown kind '%s' (kill, stop, restart, netem)\n", spec, kind);
        return -1;
    }
    if (f->kind != FAULT_NETEM) {
        f->svc = svc_index(target);
        if (f->svc < 0 || args) {
            fprintf(stderr, "epsil up: --fault %s: unknown service '%s' (rig-sim, rack-fusion, vehicle-gateway, "
                            "shaper, actuator-controller-left, actuator-controller-right, recorder)\n",
                    spec, target);
            return -1;
        }
        return 0;
    }
    snprintf(f->host, sizeof f->host, "%s", target);
    char *save = NULL;
    for (char *kv = args ? strtok_r(args, ",", &save) : NULL; kv; kv = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(kv, '=');
        char *end = NULL;
        double v = eq ? strtod(eq + 1, &end) : NAN;
        if (eq)
            *eq = 0;
        if (!eq || end == eq + 1 || (*end && strcmp(end, "ms") && strcmp(end, "%")) || !(v >= 0)) {
            fprintf(stderr, "epsil up: --fault %s: '%s': expected delay=MS, jitter=MS or loss=PCT\n", spec, kv);
            return -1;
        }
        if (strcmp(kv, "delay") == 0)
            f->delay_ms = v;
        else if (strcmp(kv, "jitter") == 0)
            f->jitter_ms = v;
        else if (strcmp(kv, "loss") == 0 && v <= 100)
            f->loss_pct = v;
        else {
            fprintf(stderr, "epsil up: --fault %s: unknown netem setting '%s' (delay, jitter, loss)\n", spec, kv);
            return -1;
        }
    }
    if (f->delay_ms <= 0 && f->jitter_ms <= 0 && f->loss_pct <= 0) {
        fprintf(stderr, "epsil up: --fault %s: netem needs delay=, jitter= or loss=\n", spec);
        return -1;
    }
    return 0;
}

static int parse(int argc, char **argv, up_opts *o)
{
    memset(o, 0, sizeof *o);
    o->profile_name = "shm";
    o->manoeuvre = "ramp_steer";
    o->domain = -1;
    o->ready_timeout_s = 30.0;
    o->fault_at_s = -1.0;
    o->fault_for_s = 2.0;
    static const struct option lo[] = {
        { "profile", required_argument, 0, 'p' }, { "manoeuvre", required_argument, 0, 'm' },
        { "duration", required_argument, 0, 't' }, { "json", required_argument, 0, 'j' },
        { "domain", required_argument, 0, 'd' },   { "config", required_argument, 0, 'c' },
        { "run-dir", required_argument, 0, 'r' },  { "no-recorder", no_argument, 0, 'n' },
        { "rt-priority", required_argument, 0, 'R' }, { "help", no_argument, 0, 'h' },
        { "hosts", required_argument, 0, 'H' },    { "cleanup", no_argument, 0, 'C' },
        { "fault", required_argument, 0, 'F' },    { "fault-at", required_argument, 0, 'A' },
        { "fault-for", required_argument, 0, 'B' }, { "floor", no_argument, 0, 'L' },
        { "floor-chain", no_argument, 0, 'Q' },    { "compose", no_argument, 0, 'K' },
        { "cpu", required_argument, 0, 'U' },      { 0, 0, 0, 0 },
    };
    optind = 1;
    int c;
    char *end;
    while ((c = getopt_long(argc, argv, "p:m:t:j:d:c:r:nR:hH:CF:A:B:LU:", lo, NULL)) != -1) {
        switch (c) {
        case 'p': o->profile_name = optarg; o->profile_given = 1; break;
        case 'H': o->hosts = optarg; break;
        case 'C': o->cleanup = 1; break;
        case 'L': o->floor = 1; break;
        case 'Q': o->floor = 2; break;
        case 'K': o->compose = 1; break;
        case 'F':
            if (parse_fault(optarg, &o->fault) < 0)
                return 2;
            break;
        case 'A':
        case 'B': {
            double v = strtod(optarg, &end);
            if (*end || v < 0) {
                fprintf(stderr, "epsil up: --%s %s: expected seconds >= 0\n", c == 'A' ? "fault-at" : "fault-for",
                        optarg);
                return 2;
            }
            if (c == 'A')
                o->fault_at_s = v;
            else
                o->fault_for_s = v;
            break;
        }
        case 'm': o->manoeuvre = optarg; break;
        case 't':
            o->duration_s = strtod(optarg, &end);
            if (*end || o->duration_s <= 0) {
                fprintf(stderr, "epsil up: --duration %s: expected seconds > 0\n", optarg);
                return 2;
            }
            break;
        case 'j': o->json = optarg; break;
        case 'd':
            o->domain = (int)strtol(optarg, &end, 10);
            if (*end || o->domain < 0 || o->domain > 232) {
                fprintf(stderr, "epsil up: --domain %s: expected 0..232\n", optarg);
                return 2;
            }
            break;
        case 'c': o->config = optarg; break;
        case 'r': o->run_dir = optarg; break;
        case 'n': o->no_recorder = 1; break;
        case 'R': o->rt_priority = optarg; break;
        case 'U': {
            if (epsil_cpu_parse(optarg) < 0) {
                fprintf(stderr, "epsil up: --cpu %s: expected a CPU number 0..%ld\n", optarg,
                        sysconf(_SC_NPROCESSORS_ONLN) - 1);
                return 2;
            }
            o->cpu = optarg;
            break;
        }
        case 'h': usage(stdout); return 1;
        default: usage(stderr); return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "epsil up: unexpected argument '%s'\n", argv[optind]);
        usage(stderr);
        return 2;
    }
    return 0;
}

/* Manoeuvre duration from the gateway step (10 s for a manoeuvre without an end). */
static double manoeuvre_duration(const char *config, const char *manoeuvre)
{
    epsil_params p;
    epsil_error err = { 0 };
    epsil_params_defaults(&p);
    if (config && epsil_params_load(&p, config, &err) < 0)
        return -1.0;
    epsil_gateway *g = NULL;
    if (epsil_gateway_new(&p, manoeuvre, 0.0, &g, &err) < 0) {
        fprintf(stderr, "epsil up: manoeuvre '%s': %s\n", manoeuvre, err.msg);
        return -1.0;
    }
    double d = epsil_gateway_duration(g);
    epsil_gateway_free(g);
    return d > 0 ? d : 10.0;
}

/* ---- one run: the children, their hosts, the fault ----------------------------------------- */

typedef struct up_run {
    up_opts *o;
    child ch[SVC_N];
    char compose_exe[PATH_MAX];
    epsil_hosts hosts;
    int use_hosts, monitor_host;
    char dds_cfg[EPSIL_HOSTS_MAX][PATH_MAX + 32];
    char run_dir[PATH_MAX];
    char rec_path[PATH_MAX + 16];
    char dom[16], dur[32];
    epsil_status_set stset;
    dds_entity_t r_st, w_rc;
    int sigfd;
    uint64_t rc_seq;
} up_run;

static pid_t start_child(up_run *u, int i, int restart)
{
    child *c = &u->ch[i];
    up_opts *o = u->o;
    char *av[32];
    int n = 0;
    if (u->use_hosts) { /* the service runs in its host's namespace */
        av[n++] = "/usr/sbin/ip";
        av[n++] = "netns";
        av[n++] = "exec";
        av[n++] = u->hosts.host[c->host].ns;
    }
    char rec_prio[16];
    if (o->rt_priority && i == SVC_RECORDER && access("/usr/bin/chrt", X_OK) == 0) {
        /* the recorder has no --rt-priority: chrt, below the chain, so that it keeps up with
         * its 9 kHz of samples on a loaded machine instead of dropping them */
        int pr = atoi(o->rt_priority) > 5 ? atoi(o->rt_priority) - 5 : 1;
        snprintf(rec_prio, sizeof rec_prio, "%d", pr);
        av[n++] = "/usr/bin/chrt";
        av[n++] = "-f";
        av[n++] = rec_prio;
    }
    const int composite = o->compose && c->leader == i && i != SVC_RECORDER;
    const int control = i != SVC_RECORDER;
    const int runs_gateway = i == SVC_GATEWAY || (composite && u->ch[SVC_GATEWAY].leader == i);
    epsil_svc_cmd cmd = {
        .exe = composite ? u->compose_exe : c->exe,
        .profile = o->profile_name,
        .domain = u->dom,
        .config = o->config,
        .rt_priority = control ? o->rt_priority : NULL,
        .cpu = control ? o->cpu : NULL,
        .side = composite ? NULL : i == SVC_CTL_L ? "left" : i == SVC_CTL_R ? "right" : NULL,
        .manoeuvre = runs_gateway ? o->manoeuvre : NULL,
        .duration = runs_gateway ? u->dur : NULL,
        .out = i == SVC_RECORDER ? u->rec_path : NULL,
    };
    if (composite) /* the services it hosts (epsil-compose starts rig-sim, the clock master, last) */
        for (int j = 0; j < SVC_RECORDER; j++)
            if (u->ch[j].present && u->ch[j].leader == i)
                cmd.hosted[cmd.n_hosted++] = svc_host_name[j];
    if (epsil_svc_cmd_argv(&cmd, av, n, (int)(sizeof av / sizeof av[0])) < 0) {
        fprintf(stderr, "epsil up: %s: command line too long\n", c->label);
        errno = E2BIG;
        return -1;
    }
    char log[PATH_MAX + 64];
    snprintf(log, sizeof log, "%s/%s.log", u->run_dir, c->label);
    if (restart) {
        FILE *f = fopen(log, "a");
        if (f) {
            fprintf(f, "---- epsil up: restarting %s ----\n", c->label);
            fclose(f);
        }
    }
    c->exited = 0;
    c->status = 0;
    c->pid = epsil_stack_spawn(av, log, "EPSIL_DDS_CONFIG", u->use_hosts ? u->dds_cfg[c->host] : NULL, restart);
    if (c->pid < 0)
        fprintf(stderr, "epsil up: fork %s: %s\n", c->label, strerror(errno));
    return c->pid;
}

/* Wait for a ServiceStatus received after since_ns from every child in mask. 0, 1 (failed,
 * printed) or 130 (interrupted). */
static int wait_ready(up_run *u, unsigned mask, int64_t since_ns, const char *what)
{
    int64_t until = epsil_now_ns() + (int64_t)(u->o->ready_timeout_s * 1e9);
    for (;;) {
        epsil_status_set_poll(&u->stset, u->r_st, epsil_now_ns());
        reap(u->ch, SVC_N);
        int ready = 1;
        for (int i = 0; i < SVC_N; i++) {
            child *c = &u->ch[i];
            if (!(mask & (1u << i)) || !c->present)
                continue;
            if (c->exited) {
                fprintf(stderr, "epsil up: %s exited during start-up (status %d); its log %s/%s.log:\n", c->label,
                        WIFEXITED(c->status) ? WEXITSTATUS(c->status) : -1, u->run_dir, c->label);
                char log[PATH_MAX + 64];
                snprintf(log, sizeof log, "%s/%s.log", u->run_dir, c->label);
                print_log_tail(log, 12);
                return 1;
            }
            int k = epsil_status_set_index(&u->stset, c->service, c->instance);
            if (k < 0 || u->stset.rx_ns[k] <= since_ns)
                ready = 0;
        }
        if (ready)
            return 0;
        if (drain_signals(u->sigfd))
            return 130;
        if (epsil_now_ns() > until) {
            fprintf(stderr, "epsil up: %s not ready after %.0f s:", what, u->o->ready_timeout_s);
            for (int i = 0; i < SVC_N; i++)
                if ((mask & (1u << i)) && u->ch[i].present &&
                    !epsil_status_set_find(&u->stset, u->ch[i].service, u->ch[i].instance))
                    fprintf(stderr, " %s", u->ch[i].label);
            fprintf(stderr, " (logs in %s)\n", u->run_dir);
            return 1;
        }
        epsil_nap(20000000LL);
    }
}

static const epsil_ServiceStatus *ctl_status(up_run *u, int side, int64_t since_ns)
{
    int k = epsil_status_set_index(&u->stset, "actuator-controller", side);
    return k >= 0 && u->stset.rx_ns[k] > since_ns ? &u->stset.st[k] : NULL;
}

/* ---- the fault's outcome, from the recording and the statuses ------------------------------- */

typedef struct fault_times {
    int64_t fault_ns, undo_ns, rearm_ns, recovered_ns;
    int rearms, pre_rearms;
} fault_times;

static void add_miss_deltas(cJSON *arr, const epsil_status_set *a, const epsil_status_set *b)
{
    for (int i = 0; i < b->n; i++) {
        const epsil_ServiceStatus *sb = &b->st[i];
        if (strcmp(sb->service, "recorder") == 0)
            continue;
        const epsil_ServiceStatus *sa = epsil_status_set_find(a, sb->service, sb->instance);
        for (uint32_t j = 0; j < sb->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
            const epsil_InputStatus *ib = &sb->inputs[j];
            uint64_t ma = 0, ca = 0, sma = 0, ga = 0;
            if (sa)
                for (uint32_t q = 0; q < sa->n_inputs && q < epsil_STATUS_MAX_INPUTS; q++)
                    if (strcmp(sa->inputs[q].topic, ib->topic) == 0) {
                        ma = sa->inputs[q].deadline_misses;
                        sma = sa->inputs[q].samples;
                        ga = sa->inputs[q].seq_gaps;
                    }
            ca = sa ? sa->cycles : 0;
            if (ib->deadline_misses < ma || sb->cycles < ca)
                continue; /* restarted service: its counters started again */
            uint64_t dm = ib->deadline_misses - ma;
            if (dm == 0)
                continue;
            char lab[48];
            service_label(sb, lab, sizeof lab);
            cJSON *o = cJSON_CreateObject();
            cJSON_AddStringToObject(o, "service", lab);
            cJSON_AddStringToObject(o, "input", ib->topic);
            cJSON_AddNumberToObject(o, "misses", (double)dm);
            cJSON_AddNumberToObject(o, "samples", (double)(ib->samples - (ib->samples >= sma ? sma : 0)));
            cJSON_AddNumberToObject(o, "cycles", (double)(sb->cycles - ca));
            cJSON_AddNumberToObject(o, "seq_gaps", (double)(ib->seq_gaps >= ga ? ib->seq_gaps - ga : 0));
            cJSON_AddItemToArray(arr, o);
        }
    }
}

/* --floor: the bare loop's missed periods next to each input's miss rate (DESIGN: the VM's own
 * floor; misses / (samples + misses) against missed / (cycles + missed), the same unit). */
static void floor_report(FILE *f, cJSON *fj, const epsil_status_set *set, pid_t pid, int fd, pid_t cpid, int cfd,
                         const epsil_hosts *hosts, int compose)
{
    epsil_bare_result br;
    epsil_bare_chain_result cr;
    int crc = cpid > 0 ? epsil_bare_chain_finish(cpid, cfd, &cr) : -1;
    if (epsil_bare_loop_finish(pid, fd, &br) < 0) {
        fprintf(f, "  floor: the bare loop failed\n");
        return;
    }
    double floor = epsil_bare_floor_rate(&br);
    double worst = 0, worst_rate = 0, worst_chain = 0;
    double all_missed = 0, all_due = 0; /* every control input together: the run's misses per deadline */
    char worst_in[80] = "", worst_chain_in[80] = "";
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        if (strcmp(st->service, "recorder") == 0)
            continue;
        for (uint32_t k = 0; k < st->n_inputs && k < epsil_STATUS_MAX_INPUTS; k++) {
            const epsil_InputStatus *in = &st->inputs[k];
            double tot = (double)(in->samples + in->deadline_misses);
            double r = tot > 0 ? (double)in->deadline_misses / tot / floor : 0.0;
            all_missed += (double)in->deadline_misses;
            all_due += tot;
            if (r > worst) {
                worst = r;
                worst_rate = (double)in->deadline_misses / tot;
                char lab[48];
                service_label(st, lab, sizeof lab);
                snprintf(worst_in, sizeof worst_in, "%s@%s", in->topic, lab);
            }
            /* the bare chain at the input's depth (common/supervise/bare_chain.c) */
            char lab[48];
            service_label(st, lab, sizeof lab);
            double xc = crc == 0 && tot > 0
                            ? (double)in->deadline_misses / tot /
                                  epsil_bare_chain_floor(&cr, epsil_input_depth(hosts, compose, in->topic, lab))
                            : 0.0;
            if (xc > worst_chain) {
                worst_chain = xc;
                snprintf(worst_chain_in, sizeof worst_chain_in, "%s@%s", in->topic, lab);
            }
        }
    }
    fprintf(f, "  floor: bare 1 kHz loop %llu cycles, %llu wake-ups > 1 ms late, %llu periods missed = %.4f %% "
               "(max %.0f us); worst input %s, %.4f %% of its cycles, at %.2f x that (target <= 1.5)\n",
            (unsigned long long)br.cycles, (unsigned long long)br.late, (unsigned long long)br.missed, 100.0 * floor,
            br.max_late_us, worst_in[0] ? worst_in : "-", 100.0 * worst_rate, worst);
    double all_rate = all_due > 0 ? all_missed / all_due : 0.0, all_ratio = floor > 0 ? all_rate / floor : 0.0;
    fprintf(f, "         every control input together: %.0f misses of %.0f deadlines = %.4f %%, %.2f x the loop's "
               "(the verdict stays with the worst input)\n",
            all_missed, all_due, 100.0 * all_rate, all_ratio);
    cJSON *b = cJSON_AddObjectToObject(fj, "bare_loop");
    cJSON_AddNumberToObject(b, "all_inputs_miss_rate", all_rate);
    cJSON_AddNumberToObject(b, "all_inputs_ratio", all_ratio);
    cJSON_AddNumberToObject(b, "cycles", (double)br.cycles);
    cJSON_AddNumberToObject(b, "late", (double)br.late);
    cJSON_AddNumberToObject(b, "missed_periods", (double)br.missed);
    cJSON_AddNumberToObject(b, "missed_period_rate", floor);
    cJSON_AddNumberToObject(b, "max_late_us", br.max_late_us);
    cJSON_AddNumberToObject(b, "worst_ratio", worst);
    cJSON_AddNumberToObject(b, "worst_miss_rate", worst_rate);
    cJSON_AddStringToObject(b, "worst_input", worst_in);
    if (crc == 0) {
        cJSON *cj = epsil_bare_chain_report(f, &cr, floor);
        cJSON_AddNumberToObject(cj, "worst_ratio", worst_chain);
        cJSON_AddStringToObject(cj, "worst_input", worst_chain_in);
        cJSON_AddItemToObject(fj, "bare_chain", cj);
        fprintf(f, "  floor of a chain: worst input against the bare chain at its depth %s, %.2f x (no target: what "
                   "%d processes in a row%s cost here anyway)\n", worst_chain_in[0] ? worst_chain_in : "-", worst_chain,
                cr.stages, cr.udp ? " on the layout's hosts" : "");
    } else if (cpid > 0) {
        fprintf(f, "  floor of a chain: the bare chain failed\n");
    }
}

static cJSON *fault_analysis(up_run *u, const fault_times *ft, const epsil_status_set *s_fault,
                             const epsil_status_set *s_undo, const char *recording)
{
    const fault_spec *f = &u->o->fault;
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "spec", f->text);
    cJSON_AddStringToObject(o, "kind", fault_kind_name[f->kind]);
    if (f->kind == FAULT_NETEM) {
        cJSON_AddStringToObject(o, "host", f->host);
        cJSON_AddNumberToObject(o, "delay_ms", f->delay_ms);
        cJSON_AddNumberToObject(o, "jitter_ms", f->jitter_ms);
        cJSON_AddNumberToObject(o, "loss_pct", f->loss_pct);
        cJSON_AddStringToObject(o, "method", f->method);
    } else
        cJSON_AddStringToObject(o, "service", svc_host_name[f->svc]);
    epsil_params p;
    epsil_params_defaults(&p);
    if (u->o->config)
        epsil_params_load(&p, u->o->config, NULL);
    cJSON_AddNumberToObject(o, "ramp_time_s", p.controller.ramp_time_s);
    cJSON_AddNumberToObject(o, "stale_limit_cycles", p.controller.stale_limit_cycles);
    cJSON_AddBoolToObject(o, "applied", ft->fault_ns > 0);
    cJSON_AddNumberToObject(o, "fault_for_s", ft->undo_ns > 0 ? (double)(ft->undo_ns - ft->fault_ns) * 1e-9 : -1);
    cJSON_AddNumberToObject(o, "rearms", ft->rearms);
    cJSON_AddNumberToObject(o, "rearms_before_fault", ft->pre_rearms);
    cJSON_AddNumberToObject(o, "recovered_after_s",
                            ft->recovered_ns > 0 ? (double)(ft->recovered_ns - ft->undo_ns) * 1e-9 : -1);
    cJSON *md = cJSON_AddArrayToObject(o, "misses_during_fault");
    add_miss_deltas(md, s_fault, s_undo);
    if (!recording || ft->fault_ns <= 0)
        return o;
    epsil_recording *r = NULL;
    epsil_error e = { 0 };
    if (epsil_recording_load(recording, &r, &e) < 0) {
        cJSON_AddStringToObject(o, "recording_error", e.msg);
        return o;
    }
    /* per side: the commands' state and current against time (rig-sim's t_source_ns of cycle k) */
    cJSON *sides = cJSON_AddObjectToObject(o, "controllers");
    int64_t t_end_window = ft->undo_ns > 0 ? ft->undo_ns : INT64_MAX;
    for (int side = 0; side < 2; side++) {
        double i_before = NAN, t_leave = -1, t_zero = -1, t_back = -1;
        int state_before = -1;
        int64_t last_nonzero = 0, first_after = 0, next_after_nonzero = 0;
        uint64_t seq_first_after = 0, seq_zero = 0, seq_leave = 0, seq_before = 0;
        uint64_t n_win = 0;
        for (size_t k = 0; k < r->n[EPSIL_REC_ACTUATOR_COMMAND]; k++) {
            const epsil_ActuatorCommand *c = epsil_recording_row(r, EPSIL_REC_ACTUATOR_COMMAND, k);
            if (c->side != side)
                continue;
            int64_t t = c->t_source_ns;
            if (t < ft->fault_ns) {
                i_before = c->current_cmd_A;
                state_before = c->fsm_state;
                seq_before = c->seq;
                continue;
            }
            if (ft->rearm_ns > 0 && t > ft->rearm_ns && c->fsm_state == 10 && t_back < 0)
                t_back = (double)(t - ft->rearm_ns) * 1e-3;
            if (t > t_end_window)
                continue;
            n_win++;
            if (!first_after) {
                first_after = t;
                seq_first_after = c->seq;
            }
            if (c->fsm_state != 10 && t_leave < 0) {
                t_leave = (double)(t - ft->fault_ns) * 1e-6;
                seq_leave = c->seq;
            }
            if (fabs(c->current_cmd_A) >= 1e-3) {
                last_nonzero = t;
                next_after_nonzero = 0;
            } else if (!next_after_nonzero) {
                next_after_nonzero = t;
                seq_zero = c->seq;
            }
        }
        if (n_win && next_after_nonzero) /* zero from then on, to the end of the fault */
            t_zero = (double)(next_after_nonzero - ft->fault_ns) * 1e-6;
        (void)last_nonzero;
        cJSON *so = cJSON_AddObjectToObject(sides, side ? "right" : "left");
        cJSON_AddNumberToObject(so, "current_before_A", i_before);
        cJSON_AddNumberToObject(so, "state_before", state_before); /* 10: the fault hit an active bench */
        cJSON_AddNumberToObject(so, "commands_during_fault", (double)n_win);
        cJSON_AddNumberToObject(so, "left_state10_after_ms", t_leave);
        cJSON_AddNumberToObject(so, "zero_current_after_ms", t_zero);
        /* cycles count from the last command before the fault (a hole in the file after it does
         * not hide them); the cycles the file lacks right after the fault are reported too */
        if (seq_before && seq_first_after > seq_before)
            cJSON_AddNumberToObject(so, "unrecorded_cycles_after_fault", (double)(seq_first_after - seq_before - 1));
        if (seq_before && seq_first_after > seq_before + 1) {
            /* a hole around the fault: the fault's cycle is at most the first recorded one less the
             * periods between the fault and it, and after the last recorded one before */
            uint64_t back = (uint64_t)((double)(first_after - ft->fault_ns) / (r->period_s * 1e9));
            uint64_t est = seq_first_after > back ? seq_first_after - back : 0;
            seq_first_after = est > seq_before + 1 ? est : seq_before + 1;
        }
        /* the same in cycles (seq of the commands), which a stalled machine does not stretch */
        cJSON_AddNumberToObject(so, "left_state10_after_cycles",
                                t_leave >= 0 ? (double)(seq_leave - seq_first_after) : -1.0);
        cJSON_AddNumberToObject(so, "zero_current_after_cycles",
                                t_zero >= 0 ? (double)(seq_zero - seq_first_after) : -1.0);
        cJSON_AddNumberToObject(so, "back_to_10_after_rearm_ms", t_back * 1e-3);
    }
    /* what the recorder kept: rows, the largest seq gap per topic */
    cJSON *ro = cJSON_AddObjectToObject(o, "recording");
    size_t rows = 0;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        rows += r->n[t];
    cJSON_AddNumberToObject(ro, "rows", (double)rows);
    cJSON_AddNumberToObject(ro, "seq_gaps_total", (double)r->seq_gaps_total);
    uint64_t first_seq = 0, last_seq = 0;
    if (epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, 0, &first_seq, &last_seq) == 0)
        cJSON_AddNumberToObject(ro, "first_rig_seq", (double)first_seq);
    cJSON *gaps = cJSON_AddObjectToObject(ro, "largest_gap_cycles");
    cJSON *gap_at = cJSON_AddObjectToObject(ro, "largest_gap_end_after_fault_s");
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        if (ti->key == EPSIL_REC_KEY_SERVICE || strcmp(ti->name, "RunControl") == 0)
            continue;
        size_t side_off = 0;
        for (size_t q = 0; q < ti->n_fields; q++)
            if (strcmp(ti->fields[q].name, "side") == 0)
                side_off = ti->fields[q].offset;
        uint64_t prev[2] = { 0, 0 }, worst = 0;
        int64_t worst_t = 0;
        int have[2] = { 0, 0 };
        for (size_t k = 0; k < r->n[t]; k++) {
            const char *row = epsil_recording_row(r, (epsil_rec_topic)t, k);
            uint64_t seq;
            memcpy(&seq, row + ti->seq_offset, sizeof seq);
            int sd = ti->key == EPSIL_REC_KEY_SIDE ? (row[side_off] ? 1 : 0) : 0;
            if (have[sd] && seq > prev[sd] + 1 && seq - prev[sd] - 1 > worst) {
                worst = seq - prev[sd] - 1;
                memcpy(&worst_t, row + ti->t_source_offset, sizeof worst_t);
            }
            if (!have[sd] || seq > prev[sd])
                prev[sd] = seq;
            have[sd] = 1;
        }
        cJSON_AddNumberToObject(gaps, ti->name, (double)worst);
        if (worst) { /* where it ended, seconds after the fault (negative: before it) */
            char key[64];
            snprintf(key, sizeof key, "%s", ti->name);
            cJSON_AddNumberToObject(gap_at, key, (double)(worst_t - ft->fault_ns) * 1e-9);
        }
    }
    /* the share of each topic's cycles missing from the file, in the fault and in an equally long
     * window just before it (what the recorder received, so what crossed the links) */
    if (ft->undo_ns > ft->fault_ns) {
        int64_t len = ft->undo_ns - ft->fault_ns;
        cJSON *lr = cJSON_AddObjectToObject(ro, "missing_pct_before_during");
        for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
            const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
            if (ti->key == EPSIL_REC_KEY_SERVICE || strcmp(ti->name, "RunControl") == 0)
                continue;
            double pct[2] = { NAN, NAN };
            for (int w = 0; w < 2; w++) {
                int64_t a = w ? ft->fault_ns : ft->fault_ns - len, b = w ? ft->undo_ns : ft->fault_ns;
                uint64_t lo = UINT64_MAX, hi = 0, cnt = 0;
                for (size_t k = 0; k < r->n[t]; k++) {
                    const char *row = epsil_recording_row(r, (epsil_rec_topic)t, k);
                    int64_t ts;
                    uint64_t seq;
                    memcpy(&ts, row + ti->t_source_offset, sizeof ts);
                    memcpy(&seq, row + ti->seq_offset, sizeof seq);
                    if (ts < a || ts >= b)
                        continue;
                    cnt++;
                    if (seq < lo)
                        lo = seq;
                    if (seq > hi)
                        hi = seq;
                }
                uint64_t inst = ti->key == EPSIL_REC_KEY_SIDE ? 2 : 1;
                if (cnt > 0 && hi > lo)
                    pct[w] = 100.0 * (1.0 - (double)cnt / (double)((hi - lo + 1) * inst));
            }
            cJSON *pair = cJSON_CreateArray();
            cJSON_AddItemToArray(pair, cJSON_CreateNumber(pct[0]));
            cJSON_AddItemToArray(pair, cJSON_CreateNumber(pct[1]));
            cJSON_AddItemToObject(lr, ti->name, pair);
        }
    }
    epsil_recording_free(r);
    return o;
}

static void rearm(up_run *u)
{
    write_rc(u->w_rc, u->rc_seq++, EPSIL_RC_DISARM, u->o->manoeuvre, 0.0);
    epsil_nap(50000000LL);
    write_rc(u->w_rc, u->rc_seq++, EPSIL_RC_ARM, u->o->manoeuvre, 0.0);
}

static int fault_apply(up_run *u, int undo)
{
    fault_spec *f = &u->o->fault;
    const int fsvc = f->kind == FAULT_NETEM ? -1 : u->ch[f->svc].leader; /* --compose: its process */
    child *c = fsvc < 0 ? NULL : &u->ch[fsvc];
    epsil_error e = { 0 };
    switch (f->kind) {
    case FAULT_KILL:
        if (!undo) {
            c->faulted = 1;
            kill(c->pid, SIGKILL);
        } else {
            int st;
            if (!c->exited && waitpid(c->pid, &st, 0) == c->pid)
                c->exited = 1;
            if (start_child(u, fsvc, 1) < 0)
                return -1;
            c->faulted = 0;
        }
        break;
    case FAULT_STOP:
        c->faulted = !undo;
        kill(c->pid, undo ? SIGCONT : SIGSTOP);
        break;
    case FAULT_RESTART:
        if (!undo) {
            c->faulted = 1;
            kill(c->pid, SIGTERM);
        } else {
            if (start_child(u, fsvc, 1) < 0)
                return -1;
            c->faulted = 0;
        }
        break;
    case FAULT_NETEM: {
        int h = -1;
        for (int i = 0; i < u->hosts.n; i++)
            if (strcmp(u->hosts.host[i].name, f->host) == 0)
                h = i;
        if (h < 0 || epsil_netns_netem(&u->hosts, h, undo ? 0 : f->delay_ms, undo ? 0 : f->jitter_ms,
                                       undo ? 0 : f->loss_pct, f->method, sizeof f->method, &e) < 0) {
            fprintf(stderr, "epsil up: netem on %s: %s\n", f->host, h < 0 ? "no such host" : e.msg);
            return -1;
        }
        break;
    }
    default: break;
    }
    fprintf(stderr, "\nepsil up: fault %s %s\n", f->text, undo ? "ended" : "injected");
    return 0;
}

int epsil_cmd_up(int argc, char **argv)
{
    up_opts o;
    int prc = parse(argc, argv, &o);
    if (prc)
        return prc == 1 ? 0 : 2;
    if (o.cleanup) {
        int n = epsil_netns_cleanup_all(1);
        printf("epsil up: %d leftover namespace%s removed\n", n, n == 1 ? "" : "s");
        return 0;
    }
    up_run *u = calloc(1, sizeof *u);
    if (!u)
        return 1;
    u->o = &o;
    u->sigfd = -1;
    u->monitor_host = -1;
    epsil_error err = { 0 };
    if (o.hosts) {
        if (epsil_hosts_load(o.hosts, &u->hosts, &err) < 0) {
            fprintf(stderr, "epsil up: %s\n", err.msg);
            free(u);
            return 2;
        }
        if (o.profile_given && strcmp(o.profile_name, "shm") == 0) {
            fprintf(stderr, "epsil up: --hosts runs the net profile (UDP between the hosts), not shm\n");
            free(u);
            return 2;
        }
        if (!o.profile_given)
            o.profile_name = "net";
        u->use_hosts = 1;
    }
    if (o.fault.kind == FAULT_NETEM && !o.hosts) {
        fprintf(stderr, "epsil up: --fault netem needs --hosts (a host's link to delay or drop)\n");
        free(u);
        return 2;
    }
    if (o.fault.kind == FAULT_NETEM) {
        int found = 0;
        for (int i = 0; i < u->hosts.n; i++)
            found |= strcmp(u->hosts.host[i].name, o.fault.host) == 0;
        if (!found) {
            fprintf(stderr, "epsil up: --fault %s: no host '%s' in %s\n", o.fault.text, o.fault.host, o.hosts);
            free(u);
            return 2;
        }
    }
    epsil_profile prof;
    if (epsil_profile_parse(o.profile_name, &prof, &err) < 0) {
        fprintf(stderr, "epsil up: %s\n", err.msg);
        free(u);
        return 2;
    }
    if (o.config) {
        epsil_params p;
        epsil_params_defaults(&p);
        if (epsil_params_load(&p, o.config, &err) < 0) {
            fprintf(stderr, "epsil up: %s\n", err.msg);
            free(u);
            return 1;
        }
    }
    if (o.domain < 0)
        o.domain = 20 + (int)(getpid() % 200);
    double duration = o.duration_s > 0 ? o.duration_s : manoeuvre_duration(o.config, o.manoeuvre);
    if (duration <= 0) {
        free(u);
        return 1;
    }
    if (o.fault.kind && o.fault_at_s < 0)
        o.fault_at_s = duration / 3.0;

    /* run directory: logs + recording */
    char *run_dir = u->run_dir;
    if (o.run_dir)
        snprintf(run_dir, sizeof u->run_dir, "%s", o.run_dir);
    else {
        time_t now = time(NULL);
        struct tm tm;
        localtime_r(&now, &tm);
        char stamp[32];
        strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
        snprintf(run_dir, sizeof u->run_dir, "runs/up-%s", stamp);
    }
    if (epsil_mkdir_p(run_dir) < 0) {
        fprintf(stderr, "epsil up: cannot create %s: %s\n", run_dir, strerror(errno));
        free(u);
        return 1;
    }
    char *rec_path = u->rec_path;
    snprintf(rec_path, sizeof u->rec_path, "%s/recording.h5", run_dir);

    child *ch = u->ch;
    static const struct { const char *dir, *service; int instance; const char *label; } spec[SVC_N] = {
        { "rig-sim", "rig-sim", 0, "rig-sim" },
        { "rack-fusion", "rack-fusion", 0, "rack-fusion" },
        { "vehicle-gateway", "vehicle-gateway", 0, "vehicle-gateway" },
        { "shaper", "shaper", 0, "shaper" },
        { "actuator-controller", "actuator-controller", 0, "actuator-controller-left" },
        { "actuator-controller", "actuator-controller", 1, "actuator-controller-right" },
        { "recorder", "recorder", 0, "recorder" },
    };
    for (int i = 0; i < SVC_N; i++) {
        ch[i].service = spec[i].service;
        ch[i].instance = spec[i].instance;
        ch[i].host = u->use_hosts ? epsil_hosts_find(&u->hosts, svc_host_name[i]) : -1;
        snprintf(ch[i].label, sizeof ch[i].label, "%s", spec[i].label);
        ch[i].present = find_exe(spec[i].dir, ch[i].exe, sizeof ch[i].exe) == 0;
        if (!ch[i].present && i != SVC_RECORDER) {
            fprintf(stderr, "epsil up: epsil-%s not found next to the epsil binary (build it first)\n", spec[i].dir);
            free(u);
            return 1;
        }
    }
    for (int i = 0; i < SVC_N; i++)
        ch[i].leader = i;
    if (o.compose) {
        if (find_exe("compose", u->compose_exe, sizeof u->compose_exe) < 0) {
            fprintf(stderr, "epsil up: --compose: epsil-compose not found next to the epsil binary (build it first)\n");
            free(u);
            return 1;
        }
        /* one process per host (one host: one process), led by its first service that starts
         * with the chain (rig-sim only leads a process of its own) */
        for (int i = 0; i < SVC_RECORDER; i++) {
            int lead = -1;
            for (int j = 0; j < SVC_RECORDER && lead < 0; j++)
                if (j != SVC_RIG && ch[j].host == ch[i].host)
                    lead = j;
            ch[i].leader = lead >= 0 ? lead : SVC_RIG;
        }
        for (int i = 0; i < SVC_RECORDER; i++)
            if (ch[i].leader == i) {
                if (u->use_hosts && ch[i].host >= 0)
                    snprintf(ch[i].label, sizeof ch[i].label, "compose-%s", u->hosts.host[ch[i].host].name);
                else
                    snprintf(ch[i].label, sizeof ch[i].label, "compose");
            }
    }
    int with_recorder = ch[SVC_RECORDER].present && !o.no_recorder;
    if (!ch[SVC_RECORDER].present)
        fprintf(stderr, "epsil up: epsil-recorder not built: running without a recording\n");
    if (with_recorder && u->use_hosts && ch[SVC_RECORDER].host < 0) {
        fprintf(stderr, "epsil up: %s places no recorder: running without a recording\n", o.hosts);
        with_recorder = 0;
    }
    ch[SVC_RECORDER].present = with_recorder;
    if (o.fault.kind && o.fault.kind != FAULT_NETEM && !ch[o.fault.svc].present) {
        fprintf(stderr, "epsil up: --fault %s: that service is not running\n", o.fault.text);
        free(u);
        return 2;
    }

    /* Ctrl-C / SIGTERM: handled through a signalfd so the run is always cleaned up */
    sigset_t set, old;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGHUP);
    sigprocmask(SIG_BLOCK, &set, &old);
    int sigfd = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
    u->sigfd = sigfd;

    int rc_exit = 0;
    pid_t bare_pid = -1, chain_pid = -1;
    int bare_fd = -1, chain_fd = -1;
    pid_t roudi = 0;
    dds_entity_t pp = 0, w_rc = 0, r_st = 0;
    epsil_status_set *stset = &u->stset;
    epsil_status_set_init(stset);
    int interrupted = 0;
    double run_s = 0.0;
    int saved_ns = -1;
    fault_times ft = { 0 };
    epsil_status_set *s_fault = calloc(1, sizeof *s_fault), *s_undo = calloc(1, sizeof *s_undo);
    if (!s_fault || !s_undo) {
        rc_exit = 1;
        goto cleanup;
    }
    epsil_status_set_init(s_fault);
    epsil_status_set_init(s_undo);

    printf("epsil up: profile %s, domain %d, manoeuvre %s, %.1f s, run dir %s%s%s\n", o.profile_name, o.domain,
           o.manoeuvre, duration, run_dir, o.hosts ? ", hosts " : "", o.hosts ? o.hosts : "");
    fflush(stdout);

    if (u->use_hosts) {
        /* the namespaces, one Cyclone configuration per host, and this process (the monitor) on
         * the monitor's host; the atexit handler removes the namespaces whatever happens */
        char tag[16];
        snprintf(tag, sizeof tag, "%d", (int)getpid());
        g_layout = &u->hosts;
        atexit(layout_atexit);
        if (epsil_netns_create(&u->hosts, tag, &err) < 0) {
            fprintf(stderr, "epsil up: network namespaces: %s\n", err.msg);
            rc_exit = 1;
            goto cleanup;
        }
        for (int i = 0; i < u->hosts.n; i++) {
            snprintf(u->dds_cfg[i], sizeof u->dds_cfg[i], "%s/cyclonedds-%s.xml", run_dir, u->hosts.host[i].name);
            if (u->dds_cfg[i][0] != '/') { /* the services run elsewhere: an absolute path */
                char cwd[PATH_MAX], rel[PATH_MAX + 32];
                snprintf(rel, sizeof rel, "%s", u->dds_cfg[i]);
                if (getcwd(cwd, sizeof cwd))
                    snprintf(u->dds_cfg[i], sizeof u->dds_cfg[i], "%s/%s", cwd, rel);
            }
            if (epsil_netns_write_cyclone(&u->hosts, i, u->dds_cfg[i], &err) < 0) {
                fprintf(stderr, "epsil up: %s\n", err.msg);
                rc_exit = 1;
                goto cleanup;
            }
            printf("  host %-8s %-12s netns %-20s:", u->hosts.host[i].name, u->hosts.host[i].address,
                   u->hosts.host[i].ns);
            for (int j = 0; j < u->hosts.host[i].n_services; j++)
                printf(" %s", u->hosts.host[i].services[j]);
            printf("\n");
        }
        fflush(stdout);
        u->monitor_host = epsil_hosts_find(&u->hosts, "monitor");
        if (u->monitor_host < 0)
            u->monitor_host = ch[SVC_RECORDER].host >= 0 ? ch[SVC_RECORDER].host : 0;
        if (epsil_netns_enter(u->hosts.host[u->monitor_host].ns, &saved_ns, &err) < 0) {
            fprintf(stderr, "epsil up: %s\n", err.msg);
            rc_exit = 1;
            goto cleanup;
        }
        setenv("EPSIL_DDS_CONFIG", u->dds_cfg[u->monitor_host], 1);
    }

    if (prof == EPSIL_PROFILE_SHM) {
        if (epsil_roudi_running()) {
            fprintf(stderr, "epsil up: an iox-roudi is already running: using it (not stopped afterwards)\n");
        } else {
            char deploy[PATH_MAX], toml[PATH_MAX + 16], log[PATH_MAX + 16];
            snprintf(log, sizeof log, "%s/iox-roudi.log", run_dir);
            char *argv_r[5] = { "/usr/bin/iox-roudi", NULL, NULL, NULL, NULL };
            if (epsil_deploy_dir(deploy, sizeof deploy, NULL) == 0) {
                snprintf(toml, sizeof toml, "%s/roudi.toml", deploy);
                if (access(toml, R_OK) == 0) {
                    argv_r[1] = "-c";
                    argv_r[2] = toml;
                }
            }
            roudi = epsil_stack_spawn(argv_r, log, NULL, NULL, 0);
            int64_t until = epsil_now_ns() + 10000000000LL;
            while (!epsil_roudi_running() && epsil_now_ns() < until) {
                int st;
                if (waitpid(roudi, &st, WNOHANG) == roudi) {
                    roudi = 0;
                    break;
                }
                epsil_nap(20000000LL);
            }
            if (!epsil_roudi_running()) {
                fprintf(stderr, "epsil up: iox-roudi did not come up (log %s):\n", log);
                print_log_tail(log, 10);
                rc_exit = 1;
                goto cleanup;
            }
        }
    }

    if (o.rt_priority) { /* our DDS threads must keep up with FIFO services (statuses, acks) */
        int prio = atoi(o.rt_priority) > 1 ? atoi(o.rt_priority) - 1 : 1;
        struct sched_param sp = { .sched_priority = prio };
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
            fprintf(stderr, "epsil up: SCHED_FIFO %d for itself: %s (continuing)\n", prio, strerror(errno));
    }
    /* our own participant only carries RunControl and ServiceStatus (UDP under both profiles):
     * the net configuration keeps this process off iceoryx (no RouDi client to outlive RouDi);
     * every service applies its own profile's configuration */
    pp = epsil_participant_create(EPSIL_PROFILE_NET, o.domain, &err);
    if (pp < 0) {
        fprintf(stderr, "epsil up: %s\n", err.msg);
        pp = 0;
        rc_exit = 1;
        goto cleanup;
    }
    w_rc = epsil_writer_create(pp, prof, EPSIL_T_RUN_CONTROL, &err);
    r_st = epsil_reader_create(pp, prof, EPSIL_T_SERVICE_STATUS, &err);
    if (w_rc < 0 || r_st < 0) {
        fprintf(stderr, "epsil up: %s\n", err.msg);
        rc_exit = 1;
        goto cleanup;
    }
    u->w_rc = w_rc;
    u->r_st = r_st;
    u->rc_seq = 1;

    /* start: the recorder first and wait until it reports (its readers are up), then the chain
     * without rig-sim, then rig-sim (the clock master) last, so the recording starts with the
     * run's first cycles (the environment carries the profile's Cyclone configuration) */
    snprintf(u->dom, sizeof u->dom, "%d", o.domain);
    snprintf(u->dur, sizeof u->dur, "%g", duration);
    {
        unsigned groups[3] = { 1u << SVC_RECORDER, 0, 1u << SVC_RIG };
        for (int i = 0; i < SVC_N; i++)
            if (i != SVC_RECORDER && i != SVC_RIG)
                groups[1] |= 1u << i;
        static const char *const what[3] = { "the recorder", "the services", "rig-sim" };
        for (int g = 0; g < 3; g++) {
            int any = 0;
            for (int i = 0; i < SVC_N; i++) {
                if (!(groups[g] & (1u << i)) || !ch[i].present)
                    continue;
                any = 1;
                if (ch[i].leader != i) /* (--compose: its process starts it, or has started it) */
                    continue;
                if (start_child(u, i, 0) < 0) {
                    rc_exit = 1;
                    goto cleanup;
                }
            }
            if (!any)
                continue;
            int w = wait_ready(u, groups[g], 0, what[g]);
            if (w) {
                rc_exit = w;
                interrupted = w == 130;
                goto cleanup;
            }
        }
    }

    /* the recorder receives the chain (its readers matched every writer) before the arm */
    if (with_recorder) {
        static const char *const need[] = { "RigSensors", "ActuatorFeedback", "RackState", "TieRodTarget",
                                            "TieRodCommand", "ActuatorCommand", "DriverCommand" };
        int64_t until = epsil_now_ns() + (int64_t)(o.ready_timeout_s * 1e9);
        int ok = 0;
        while (!ok && epsil_now_ns() < until && !drain_signals(sigfd)) {
            epsil_status_set_poll(stset, r_st, epsil_now_ns());
            ok = 1;
            for (size_t q = 0; q < sizeof need / sizeof need[0]; q++) {
                int seen = 0;
                for (int part = 0; part < 2; part++) {
                    const epsil_ServiceStatus *st = epsil_status_set_find(stset, "recorder", part);
                    for (uint32_t j = 0; st && j < st->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++)
                        if (strcmp(st->inputs[j].topic, need[q]) == 0 && st->inputs[j].samples > 0)
                            seen = 1;
                }
                ok &= seen;
            }
            if (!ok)
                epsil_nap(50000000LL);
        }
        if (!ok)
            fprintf(stderr, "epsil up: the recorder does not receive every chain topic yet: arming anyway\n");
    }

    /* arm and run */
    {
        write_rc(w_rc, u->rc_seq++, EPSIL_RC_ARM, o.manoeuvre, duration);
        int64_t t_arm = epsil_now_ns();
        if (o.floor) {
            int fifo = o.rt_priority ? atoi(o.rt_priority) : 0, cpu = o.cpu ? atoi(o.cpu) : -1;
            bare_pid = epsil_bare_loop_start(duration, fifo, cpu, &bare_fd);
            /* and the floor of a chain as long as the services' (rig-sim ... controller, rig-sim): not
             * by default, its six processes add load (a three-host run here is near two CPUs) */
            if (o.floor == 2) {
                /* on a hosts layout the chain runs on the layout's route, by UDP between its
                 * namespaces (a stage per process: per host with --compose) */
                epsil_bare_route rt;
                int stages = o.hosts ? epsil_bare_route_hosts(&u->hosts, o.compose, &rt) : 6;
                if (stages < 2)
                    fprintf(stderr, "epsil up: --floor-chain: %s runs the whole chain in one process: no bare chain\n",
                            o.hosts);
                chain_pid = stages < 2 ? -EINVAL : epsil_bare_chain_start(duration, fifo, cpu, stages, o.hosts ? &rt : NULL, &chain_fd);
            }
        }
        int64_t t_end = t_arm + (int64_t)(duration * 1e9);
        int fphase = o.fault.kind ? 1 : 0; /* 1 pending, 2 on, 3 ended: wait, 4 re-armed, 5 done */
        int64_t pre_arm_ns = 0;
        epsil_progress *pg = epsil_progress_new(stderr, "up", duration);
        while (epsil_now_ns() < t_end) {
            epsil_nap(20000000LL);
            int64_t now = epsil_now_ns();
            epsil_status_set_poll(stset, r_st, now);
            reap(ch, SVC_N);
            /* the fault schedule */
            int inject = 0;
            if (fphase == 1 && now >= t_arm + (int64_t)(o.fault_at_s * 1e9)) {
                /* inject into an active bench: both controllers at 10 in their last status, else
                 * re-arm them first (a loaded machine can drop them on its own) */
                const epsil_ServiceStatus *l = ctl_status(u, 0, now - 1500000000LL);
                const epsil_ServiceStatus *r = ctl_status(u, 1, now - 1500000000LL);
                if (l && r && l->state == 10 && r->state == 10 && now - pre_arm_ns > 1500000000LL)
                    inject = 1;
                else if (now - pre_arm_ns > 4000000000LL) {
                    fprintf(stderr, "\nepsil up: controllers not at 10 before the fault: re-arming\n");
                    rearm(u);
                    pre_arm_ns = epsil_now_ns();
                    ft.pre_rearms++;
                }
            }
            if (inject) {
                *s_fault = *stset;
                if (fault_apply(u, 0) < 0) {
                    rc_exit = 1;
                    break;
                }
                ft.fault_ns = epsil_now_ns();
                fphase = 2;
            } else if (fphase == 2 && (o.fault.kind == FAULT_RESTART ? ch[o.fault.svc].exited
                                                                      : now >= ft.fault_ns + (int64_t)(o.fault_for_s * 1e9))) {
                *s_undo = *stset;
                if (fault_apply(u, 1) < 0) {
                    rc_exit = 1;
                    break;
                }
                ft.undo_ns = epsil_now_ns();
                fphase = 3;
            } else if (fphase == 3) {
                /* restarted services report first; then one status of each controller decides */
                int svc_ok = 1;
                if (o.fault.kind == FAULT_KILL || o.fault.kind == FAULT_RESTART) {
                    int k = epsil_status_set_index(stset, ch[o.fault.svc].service, ch[o.fault.svc].instance);
                    svc_ok = k >= 0 && stset->rx_ns[k] > ft.undo_ns;
                }
                const epsil_ServiceStatus *l = ctl_status(u, 0, ft.undo_ns + 100000000LL);
                const epsil_ServiceStatus *r = ctl_status(u, 1, ft.undo_ns + 100000000LL);
                if (svc_ok && l && r) {
                    /* a restart is over at once (kill, then start): its misses are the ones until the
                     * new gateway reports, which the 1 Hz statuses see, not the instant of the undo */
                    if (o.fault.kind == FAULT_RESTART)
                        *s_undo = *stset;
                    if (l->state == 10 && r->state == 10 && o.fault.kind != FAULT_KILL &&
                        o.fault.kind != FAULT_RESTART) {
                        ft.recovered_ns = now; /* rode it out: nothing to re-arm */
                        fphase = 5;
                    } else {
                        rearm(u);
                        ft.rearm_ns = epsil_now_ns();
                        ft.rearms++;
                        fphase = 4;
                    }
                }
            } else if (fphase == 4) {
                const epsil_ServiceStatus *l = ctl_status(u, 0, ft.rearm_ns), *r = ctl_status(u, 1, ft.rearm_ns);
                if (l && r && l->state == 10 && r->state == 10) {
                    ft.recovered_ns = now;
                    fphase = 5;
                    fprintf(stderr, "\nepsil up: both controllers back at 10, %.2f s after the fault ended\n",
                            (double)(now - ft.undo_ns) * 1e-9);
                } else if (now - ft.rearm_ns > 4000000000LL) {
                    rearm(u);
                    ft.rearm_ns = epsil_now_ns();
                    ft.rearms++;
                }
            }
            int died = -1;
            for (int i = 0; i < SVC_N; i++)
                if (ch[i].present && ch[i].exited && !ch[i].faulted)
                    died = i;
            if (died >= 0) {
                if (pg) {
                    epsil_progress_free(pg);
                    pg = NULL;
                    fputc('\n', stderr);
                }
                fprintf(stderr, "epsil up: %s died during the run (log %s/%s.log):\n", ch[died].label, run_dir,
                        ch[died].label);
                char log[PATH_MAX + 64];
                snprintf(log, sizeof log, "%s/%s.log", run_dir, ch[died].label);
                print_log_tail(log, 12);
                rc_exit = 1;
                break;
            }
            if (drain_signals(sigfd)) {
                interrupted = 1;
                rc_exit = 130;
                break;
            }
            totals t;
            sum_up(stset, &t);
            const epsil_ServiceStatus *l = epsil_status_set_find(stset, "actuator-controller", 0);
            const epsil_ServiceStatus *r = epsil_status_set_find(stset, "actuator-controller", 1);
            double el = (double)(now - t_arm) * 1e-9;
            if (pg)
                epsil_progress_update(pg, el, "cycles %llu  misses %llu  late %llu  FSM L%u R%u",
                                      (unsigned long long)t.cycles, (unsigned long long)t.misses,
                                      (unsigned long long)t.late, l ? (unsigned)l->state : 0u,
                                      r ? (unsigned)r->state : 0u);
        }
        if (fphase == 2) { /* the run ended inside the fault: end it (SIGCONT, netem off) */
            *s_undo = *stset;
            if (o.fault.kind == FAULT_STOP || o.fault.kind == FAULT_NETEM)
                fault_apply(u, 1);
            ft.undo_ns = epsil_now_ns();
        }
        run_s = (double)(epsil_now_ns() - t_arm) * 1e-9;
        if (pg) {
            totals t;
            sum_up(stset, &t);
            epsil_progress_finish(pg, "cycles %llu  misses %llu", (unsigned long long)t.cycles,
                                  (unsigned long long)t.misses);
        }
        /* stop: RunControl first (services publish a last status), then signals */
        write_rc(w_rc, u->rc_seq++, EPSIL_RC_STOP, o.manoeuvre, duration);
    }

cleanup:
    {
        signal_all(ch, SVC_N, SIGCONT); /* a SIGSTOPped service must see the stop */
        int64_t t0 = epsil_now_ns();
        int termed = 0, killed = 0;
        for (;;) {
            reap(ch, SVC_N);
            if (r_st > 0)
                epsil_status_set_poll(stset, r_st, epsil_now_ns());
            if (all_exited(ch, SVC_N))
                break;
            int64_t el = epsil_now_ns() - t0;
            if (!termed && (el > 3000000000LL || pp <= 0 || rc_exit)) {
                signal_all(ch, SVC_N, SIGTERM);
                termed = 1;
            }
            if (!killed && el > 8000000000LL) {
                fprintf(stderr, "epsil up: services still running after SIGTERM: SIGKILL\n");
                signal_all(ch, SVC_N, SIGKILL);
                killed = 1;
            }
            if (drain_signals(sigfd) && !termed) {
                signal_all(ch, SVC_N, SIGTERM);
                termed = 1;
            }
            epsil_nap(20000000LL);
        }
        epsil_nap(100000000LL);
        if (r_st > 0)
            epsil_status_set_poll(stset, r_st, epsil_now_ns());
        if (getenv("EPSIL_UP_DEBUG"))
            for (int i = 0; i < stset->n; i++)
                fprintf(stderr, "debug: %s/%u seq %llu state %u cycles %llu received %llu\n", stset->st[i].service,
                        stset->st[i].instance, (unsigned long long)stset->st[i].seq, stset->st[i].state,
                        (unsigned long long)stset->st[i].cycles, (unsigned long long)stset->received[i]);
        for (int i = 0; i < SVC_N; i++) {
            if (ch[i].pid > 0 && ch[i].exited && !ch[i].faulted &&
                !(WIFEXITED(ch[i].status) && WEXITSTATUS(ch[i].status) == 0)) {
                fprintf(stderr, "epsil up: %s ended with %s %d (log %s/%s.log)\n", ch[i].label,
                        WIFSIGNALED(ch[i].status) ? "signal" : "status",
                        WIFSIGNALED(ch[i].status) ? WTERMSIG(ch[i].status) : WEXITSTATUS(ch[i].status), run_dir,
                        ch[i].label);
                if (!rc_exit)
                    rc_exit = 1;
            }
        }
    }
    if (pp > 0)
        dds_delete(pp);
    if (roudi > 0)
        epsil_child_stop(roudi, SIGTERM, 5000000000LL, NULL);
    if (u->use_hosts) {
        epsil_netns_leave(&saved_ns);
        epsil_netns_destroy(&u->hosts);
        g_layout = NULL;
    }

    if (stset->n > 0 && run_s > 0) {
        totals t;
        sum_up(stset, &t);
        const char *recording = with_recorder && access(rec_path, R_OK) == 0 ? rec_path : NULL;
        epsil_analyze_result ar;
        const epsil_analyze_result *arp = NULL;
        char note[600] = "no recording";
        if (recording) {
            epsil_run_table *tab = NULL;
            epsil_error e2 = { 0 };
            if (epsil_recording_to_table(recording, &tab, &e2) == 0 && epsil_analyze_table(tab, &ar, &e2) == 0)
                arp = &ar;
            else
                snprintf(note, sizeof note, "%s", e2.msg);
            if (tab)
                epsil_run_table_free(tab);
        }
        print_summary(stdout, stset, &t, o.profile_name, o.domain, run_s, recording, arp, note);
        for (int i = 0; o.compose && i < SVC_RECORDER; i++) {
            if (ch[i].leader != i || !ch[i].present)
                continue;
            printf("  %s (one process): ", ch[i].label);
            for (int j = 0; j < SVC_RECORDER; j++)
                if (ch[j].leader == i && ch[j].present)
                    printf("%s ", svc_host_name[j]);
            printf("- their cpu and rss above are the process's\n");
        }
        cJSON *fj = cJSON_CreateObject();
        cJSON_AddBoolToObject(fj, "compose", o.compose);
        if (bare_pid > 0)
            floor_report(stdout, fj, stset, bare_pid, bare_fd, chain_pid, chain_fd, o.hosts ? &u->hosts : NULL, o.compose);
        if (recording) {
            epsil_recording *r = NULL;
            uint64_t a = 0, b = 0;
            if (epsil_recording_load(recording, &r, NULL) == 0 &&
                epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, 0, &a, &b) == 0) {
                size_t rows = 0;
                for (int q = 0; q < EPSIL_REC_NTOPICS; q++)
                    rows += r->n[q];
                printf("  recording: RigSensors seq %llu..%llu, %zu rows, %llu samples lost by seq (/gaps)\n",
                       (unsigned long long)a, (unsigned long long)b, rows, (unsigned long long)r->seq_gaps_total);
                cJSON *rs = cJSON_AddObjectToObject(fj, "recording_file");
                cJSON_AddNumberToObject(rs, "rig_seq_first", (double)a);
                cJSON_AddNumberToObject(rs, "rig_seq_last", (double)b);
                cJSON_AddNumberToObject(rs, "rows", (double)rows);
                cJSON_AddNumberToObject(rs, "seq_gaps", (double)r->seq_gaps_total);
            }
            epsil_recording_free(r);
        }
        if (o.fault.kind) {
            cJSON *f1 = fault_analysis(u, &ft, s_fault, s_undo, recording);
            char *txt = cJSON_Print(f1);
            if (txt)
                printf("  fault: %s\n", txt);
            free(txt);
            cJSON_AddItemToObject(fj, "fault", f1);
        }
        if (o.json && write_json(o.json, stset, &t, o.profile_name, o.domain, run_s, recording, arp, o.hosts, fj) < 0 &&
            !rc_exit)
            rc_exit = 1;
        else if (!o.json && fj)
            cJSON_Delete(fj);
    }
    if (interrupted)
        fprintf(stderr, "epsil up: interrupted, everything stopped\n");
    if (sigfd >= 0)
        close(sigfd);
    sigprocmask(SIG_SETMASK, &old, NULL);
    free(s_fault);
    free(s_undo);
    free(u);
    return rc_exit;
}
