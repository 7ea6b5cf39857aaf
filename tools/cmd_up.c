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
#include "io/analyze.h"
#include "io/progress.h"
#include "tools/epsil.h"
#include "tools/recording.h"
#include "vehicle-gateway/vehicle-gateway.h"

#define TAG "up"

/* optional parts built by others: the tool links without them */
#pragma weak epsil_gateway_new
#pragma weak epsil_gateway_free
#pragma weak epsil_gateway_duration

enum { SVC_RIG, SVC_FUSION, SVC_GATEWAY, SVC_SHAPER, SVC_CTL_L, SVC_CTL_R, SVC_RECORDER, SVC_N };

typedef struct child {
    const char *service;   /* ServiceStatus.service */
    int instance;
    char label[40];        /* log file stem */
    char exe[PATH_MAX];
    pid_t pid;
    int exited, status;
    int present;           /* binary found */
} child;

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
    double ready_timeout_s;
} up_opts;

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
               "  --rt-priority N run the services SCHED_FIFO at priority N (optional, needs the right)\n");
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

static int mkdir_p(const char *path)
{
    char tmp[PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s", path);
    for (char *p = tmp + 1; *p; p++) {
        if (*p == '/') {
            *p = 0;
            if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
                return -errno;
            *p = '/';
        }
    }
    if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
        return -errno;
    return 0;
}

/* fork + exec with stdout/stderr to logpath, own process group, TERM on parent death. */
static pid_t spawn(char *const argv[], const char *logpath)
{
    pid_t pid = fork();
    if (pid != 0)
        return pid;
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, NULL);
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    int fd = open(logpath, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
    }
    int nul = open("/dev/null", O_RDONLY);
    if (nul >= 0)
        dup2(nul, 0);
    execv(argv[0], argv);
    _exit(127);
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
    dds_write(wr, &rc);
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
    fprintf(f, "  %-24s %-22s %9s %7s %7s %6s %6s %9s %9s %9s\n", "service", "input", "samples", "misses", "dds",
            "gaps", "rej", "p50 us", "p99 us", "max us");
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        char lab[48];
        service_label(st, lab, sizeof lab);
        fprintf(f, "  %-24s cycles %-15llu state %-3u cpu %.1f us/cycle  rss %.1f MB\n", lab,
                (unsigned long long)st->cycles, (unsigned)st->state, st->cpu_us_per_cycle, st->rss_MB);
        for (uint32_t j = 0; j < st->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
            const epsil_InputStatus *in = &st->inputs[j];
            fprintf(f, "  %-24s %-22s %9llu %7llu %7llu %6llu %6llu %9.1f %9.1f %9.1f\n", "", in->topic,
                    (unsigned long long)in->samples, (unsigned long long)in->deadline_misses,
                    (unsigned long long)in->dds_deadline_misses, (unsigned long long)in->seq_gaps,
                    (unsigned long long)in->rejected, in->latency_p50_us, in->latency_p99_us, in->latency_max_us);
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
    fprintf(f, "  latency: from the sample's t_source_ns (rig-sim's stamp of cycle k) to its arrival at the input\n");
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
                      int domain, double run_s, const char *recording, const epsil_analyze_result *ar)
{
    cJSON *root = cJSON_CreateObject();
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

static int parse(int argc, char **argv, up_opts *o)
{
    memset(o, 0, sizeof *o);
    o->profile_name = "shm";
    o->manoeuvre = "ramp_steer";
    o->domain = -1;
    o->ready_timeout_s = 30.0;
    static const struct option lo[] = {
        { "profile", required_argument, 0, 'p' }, { "manoeuvre", required_argument, 0, 'm' },
        { "duration", required_argument, 0, 't' }, { "json", required_argument, 0, 'j' },
        { "domain", required_argument, 0, 'd' },   { "config", required_argument, 0, 'c' },
        { "run-dir", required_argument, 0, 'r' },  { "no-recorder", no_argument, 0, 'n' },
        { "rt-priority", required_argument, 0, 'R' }, { "help", no_argument, 0, 'h' },
        { 0, 0, 0, 0 },
    };
    optind = 1;
    int c;
    char *end;
    while ((c = getopt_long(argc, argv, "p:m:t:j:d:c:r:nR:h", lo, NULL)) != -1) {
        switch (c) {
        case 'p': o->profile_name = optarg; break;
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

/* Manoeuvre duration from the gateway step (weak: 10 s if the gateway code is not linked). */
static double manoeuvre_duration(const char *config, const char *manoeuvre)
{
    if (!epsil_gateway_new || !epsil_gateway_duration || !epsil_gateway_free)
        return 10.0;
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

int epsil_cmd_up(int argc, char **argv)
{
    up_opts o;
    int prc = parse(argc, argv, &o);
    if (prc)
        return prc == 1 ? 0 : 2;
    epsil_error err = { 0 };
    epsil_profile prof;
    if (epsil_profile_parse(o.profile_name, &prof, &err) < 0) {
        fprintf(stderr, "epsil up: %s\n", err.msg);
        return 2;
    }
    if (o.config) {
        epsil_params p;
        epsil_params_defaults(&p);
        if (epsil_params_load(&p, o.config, &err) < 0) {
            fprintf(stderr, "epsil up: %s\n", err.msg);
            return 1;
        }
    }
    if (o.domain < 0)
        o.domain = 20 + (int)(getpid() % 200);
    double duration = o.duration_s > 0 ? o.duration_s : manoeuvre_duration(o.config, o.manoeuvre);
    if (duration <= 0)
        return 1;

    /* run directory: logs + recording */
    char run_dir[PATH_MAX];
    if (o.run_dir)
        snprintf(run_dir, sizeof run_dir, "%s", o.run_dir);
    else {
        time_t now = time(NULL);
        struct tm tm;
        localtime_r(&now, &tm);
        char stamp[32];
        strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
        snprintf(run_dir, sizeof run_dir, "runs/up-%s", stamp);
    }
    if (mkdir_p(run_dir) < 0) {
        fprintf(stderr, "epsil up: cannot create %s: %s\n", run_dir, strerror(errno));
        return 1;
    }
    char rec_path[PATH_MAX + 16];
    snprintf(rec_path, sizeof rec_path, "%s/recording.h5", run_dir);

    child ch[SVC_N];
    memset(ch, 0, sizeof ch);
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
        snprintf(ch[i].label, sizeof ch[i].label, "%s", spec[i].label);
        ch[i].present = find_exe(spec[i].dir, ch[i].exe, sizeof ch[i].exe) == 0;
        if (!ch[i].present && i != SVC_RECORDER) {
            fprintf(stderr, "epsil up: epsil-%s not found next to the epsil binary (build it first)\n", spec[i].dir);
            return 1;
        }
    }
    int with_recorder = ch[SVC_RECORDER].present && !o.no_recorder;
    if (!ch[SVC_RECORDER].present)
        fprintf(stderr, "epsil up: epsil-recorder not built: running without a recording\n");
    ch[SVC_RECORDER].present = with_recorder;

    /* Ctrl-C / SIGTERM: handled through a signalfd so the run is always cleaned up */
    sigset_t set, old;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGHUP);
    sigprocmask(SIG_BLOCK, &set, &old);
    int sigfd = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);

    int rc_exit = 0;
    pid_t roudi = 0;
    dds_entity_t pp = 0, w_rc = 0, r_st = 0;
    epsil_status_set stset;
    epsil_status_set_init(&stset);
    int interrupted = 0;
    double run_s = 0.0;

    printf("epsil up: profile %s, domain %d, manoeuvre %s, %.1f s, run dir %s\n", o.profile_name, o.domain, o.manoeuvre,
           duration, run_dir);
    fflush(stdout);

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
            roudi = spawn(argv_r, log);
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

    /* start the services (the environment carries CYCLONEDDS_URI of the profile) */
    char dom[16], dur[32];
    snprintf(dom, sizeof dom, "%d", o.domain);
    snprintf(dur, sizeof dur, "%g", duration);
    for (int i = 0; i < SVC_N; i++) {
        if (!ch[i].present)
            continue;
        char *av[20];
        int n = 0;
        av[n++] = ch[i].exe;
        av[n++] = "--profile";
        av[n++] = (char *)o.profile_name;
        av[n++] = "--domain";
        av[n++] = dom;
        if (o.config) {
            av[n++] = "--config";
            av[n++] = (char *)o.config;
        }
        if (o.rt_priority && i != SVC_RECORDER) {
            av[n++] = "--rt-priority";
            av[n++] = (char *)o.rt_priority;
        }
        if (i == SVC_CTL_L || i == SVC_CTL_R) {
            av[n++] = "--side";
            av[n++] = i == SVC_CTL_L ? "left" : "right";
        }
        if (i == SVC_GATEWAY) {
            av[n++] = "--manoeuvre";
            av[n++] = (char *)o.manoeuvre;
            av[n++] = "--duration";
            av[n++] = dur;
        }
        if (i == SVC_RECORDER) {
            av[n++] = "--out";
            av[n++] = rec_path;
        }
        av[n] = NULL;
        char log[PATH_MAX + 64];
        snprintf(log, sizeof log, "%s/%s.log", run_dir, ch[i].label);
        ch[i].pid = spawn(av, log);
        if (ch[i].pid < 0) {
            fprintf(stderr, "epsil up: fork %s: %s\n", ch[i].label, strerror(errno));
            rc_exit = 1;
            goto cleanup;
        }
    }

    /* readiness: a ServiceStatus from each */
    {
        int64_t until = epsil_now_ns() + (int64_t)(o.ready_timeout_s * 1e9);
        for (;;) {
            epsil_status_set_poll(&stset, r_st, epsil_now_ns());
            reap(ch, SVC_N);
            int ready = 1;
            for (int i = 0; i < SVC_N; i++) {
                if (!ch[i].present)
                    continue;
                if (ch[i].exited) {
                    fprintf(stderr, "epsil up: %s exited during start-up (status %d); its log %s/%s.log:\n",
                            ch[i].label, WIFEXITED(ch[i].status) ? WEXITSTATUS(ch[i].status) : -1, run_dir,
                            ch[i].label);
                    char log[PATH_MAX + 64];
                    snprintf(log, sizeof log, "%s/%s.log", run_dir, ch[i].label);
                    print_log_tail(log, 12);
                    rc_exit = 1;
                    goto cleanup;
                }
                if (!epsil_status_set_find(&stset, ch[i].service, ch[i].instance))
                    ready = 0;
            }
            if (ready)
                break;
            if (drain_signals(sigfd)) {
                interrupted = 1;
                rc_exit = 130;
                goto cleanup;
            }
            if (epsil_now_ns() > until) {
                fprintf(stderr, "epsil up: services not ready after %.0f s:", o.ready_timeout_s);
                for (int i = 0; i < SVC_N; i++)
                    if (ch[i].present && !epsil_status_set_find(&stset, ch[i].service, ch[i].instance))
                        fprintf(stderr, " %s", ch[i].label);
                fprintf(stderr, " (logs in %s)\n", run_dir);
                rc_exit = 1;
                goto cleanup;
            }
            epsil_nap(50000000LL);
        }
    }

    /* arm and run */
    {
        uint64_t rc_seq = 1;
        write_rc(w_rc, rc_seq++, EPSIL_RC_ARM, o.manoeuvre, duration);
        int64_t t_arm = epsil_now_ns();
        int64_t t_end = t_arm + (int64_t)(duration * 1e9);
        epsil_progress *pg = epsil_progress_new(stderr, "up", duration);
        while (epsil_now_ns() < t_end) {
            epsil_nap(50000000LL);
            int64_t now = epsil_now_ns();
            epsil_status_set_poll(&stset, r_st, now);
            reap(ch, SVC_N);
            int died = -1;
            for (int i = 0; i < SVC_N; i++)
                if (ch[i].present && ch[i].exited)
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
            sum_up(&stset, &t);
            const epsil_ServiceStatus *l = epsil_status_set_find(&stset, "actuator-controller", 0);
            const epsil_ServiceStatus *r = epsil_status_set_find(&stset, "actuator-controller", 1);
            double el = (double)(now - t_arm) * 1e-9;
            if (pg)
                epsil_progress_update(pg, el, "cycles %llu  misses %llu  late %llu  FSM L%u R%u",
                                      (unsigned long long)t.cycles, (unsigned long long)t.misses,
                                      (unsigned long long)t.late, l ? (unsigned)l->state : 0u,
                                      r ? (unsigned)r->state : 0u);
        }
        run_s = (double)(epsil_now_ns() - t_arm) * 1e-9;
        if (pg) {
            totals t;
            sum_up(&stset, &t);
            epsil_progress_finish(pg, "cycles %llu  misses %llu", (unsigned long long)t.cycles,
                                  (unsigned long long)t.misses);
        }
        /* stop: RunControl first (services publish a last status), then signals */
        write_rc(w_rc, rc_seq++, EPSIL_RC_STOP, o.manoeuvre, duration);
    }

cleanup:
    {
        int64_t t0 = epsil_now_ns();
        int termed = 0, killed = 0;
        for (;;) {
            reap(ch, SVC_N);
            if (r_st > 0)
                epsil_status_set_poll(&stset, r_st, epsil_now_ns());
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
            epsil_status_set_poll(&stset, r_st, epsil_now_ns());
        if (getenv("EPSIL_UP_DEBUG"))
            for (int i = 0; i < stset.n; i++)
                fprintf(stderr, "debug: %s/%u seq %llu state %u cycles %llu received %llu\n", stset.st[i].service,
                        stset.st[i].instance, (unsigned long long)stset.st[i].seq, stset.st[i].state,
                        (unsigned long long)stset.st[i].cycles, (unsigned long long)stset.received[i]);
        for (int i = 0; i < SVC_N; i++) {
            if (ch[i].pid > 0 && ch[i].exited && !(WIFEXITED(ch[i].status) && WEXITSTATUS(ch[i].status) == 0)) {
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
    if (roudi > 0) {
        kill(roudi, SIGTERM);
        int64_t until = epsil_now_ns() + 5000000000LL;
        int st;
        while (waitpid(roudi, &st, WNOHANG) != roudi) {
            if (epsil_now_ns() > until) {
                kill(roudi, SIGKILL);
                waitpid(roudi, &st, 0);
                break;
            }
            epsil_nap(20000000LL);
        }
    }

    if (stset.n > 0 && run_s > 0) {
        totals t;
        sum_up(&stset, &t);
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
        print_summary(stdout, &stset, &t, o.profile_name, o.domain, run_s, recording, arp, note);
        if (o.json && write_json(o.json, &stset, &t, o.profile_name, o.domain, run_s, recording, arp) < 0 && !rc_exit)
            rc_exit = 1;
    }
    if (interrupted)
        fprintf(stderr, "epsil up: interrupted, everything stopped\n");
    if (sigfd >= 0)
        close(sigfd);
    sigprocmask(SIG_SETMASK, &old, NULL);
    return rc_exit;
}
