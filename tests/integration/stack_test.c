/* Integration driver: real services over real DDS on one host.
 *
 *   stack_test up --epsil PATH --profile shm|net --domain N [--duration S]
 *       runs `epsil up` for S seconds (default 5) and checks its JSON: every service reports about
 *       S*1000 cycles and every hop of the chain carried data (the chain is intact). With
 *       --cpu N: every control service ran on CPU N alone, and the recorder not.
 *   stack_test kill-gateway --services DIR --profile shm|net --domain N
 *       starts the services and the recorder, arms them, SIGKILLs vehicle-gateway mid-run: both
 *       controllers must leave state 10 and reach zero current within the configured stale
 *       limit + ramp (counted in cycles) while nothing else dies; restarting the gateway and
 *       re-arming through RunControl brings both controllers back to 10, and the recorder
 *       counts the silence as a TieRodTarget gap.
 * Exit status 0 pass, 1 fail, 77 skip (binaries missing). */
#include <cjson/cJSON.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"
#include "core/params.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/service.h"
#include "dds/status.h"
#include "epsil_rig.h"
#include "supervise/spawn.h"
#include "supervise/stack.h"

static int failures;

static void check(int ok, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void check(int ok, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    printf("%s: ", ok ? "ok  " : "FAIL");
    vprintf(fmt, ap);
    printf("\n");
    fflush(stdout);
    va_end(ap);
    if (!ok)
        failures++;
}

static const char *arg(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 1; i + 1 < argc; i++)
        if (strcmp(argv[i], name) == 0)
            return argv[i + 1];
    return def;
}

/* Print the threads of the processes that `pids` (a shell word list, e.g. "$(pgrep -x
 * iox-roudi)") names, where each waits and, with gdb, their stacks, so that a hang explains
 * itself: RouDi when a restarted service cannot register (docs/faults.md), a service that never
 * became ready. */
static void dump_threads(const char *what, const char *pids)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd,
             "for p in %s; do echo \"%s $p:\"; "
             "for t in /proc/$p/task/*; do echo \"  $(cat $t/comm) state $(cut -d' ' -f3 $t/stat) wchan $(cat $t/wchan)\"; done; "
             "[ -x /usr/bin/gdb ] && timeout 20 /usr/bin/gdb -p $p -batch -ex 'thread apply all bt 20' 2>/dev/null "
             "| grep -E '^(Thread|#)' | head -80; done",
             pids, what);
    printf("%s at the failure:\n", what);
    fflush(stdout);
    FILE *f = popen(cmd, "r");
    if (!f)
        return;
    char line[512];
    while (fgets(line, sizeof line, f))
        fputs(line, stdout);
    pclose(f);
    fflush(stdout);
}

static void dump_roudi(void)
{
    dump_threads("iox-roudi", "$(pgrep -x iox-roudi)");
}

/* the supervisor's spawn (supervise/spawn.h), the log continued; SIGKILL when this driver dies:
 * the test runner gave up, no graceful path left */
static pid_t spawn(char *const av[], const char *log)
{
    return epsil_spawn(av, &(epsil_spawn_opts){ .log = log, .append = 1, .death_signal = SIGKILL });
}

/* SCHED_FIFO for the services when this process may use it (EPSIL_IT_NO_RT=1: never). A shared
 * 2-core VM under a build load wakes a bare 1 kHz loop late often enough to trip the chain; the
 * priority is an option of every service, the tests take it when it is there. */
static const char *rt_priority(void)
{
    const char *no = getenv("EPSIL_IT_NO_RT");
    if (no && no[0] && strcmp(no, "0") != 0)
        return NULL;
    struct sched_param sp = { .sched_priority = 1 };
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        return NULL;
    sp.sched_priority = 0;
    sched_setscheduler(0, SCHED_OTHER, &sp);
    return "10";
}

/* ---- scenario 1: epsil up for S seconds, check the JSON ---- */

static double num(const cJSON *o, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

/* The children of `parent` named epsil-*, each with its CPU affinity when last seen (a service
 * sets it after exec, so a first look may come before it) */
typedef struct pin_seen {
    int n;
    struct {
        pid_t pid;
        int recorder, pinned, compose;
    } p[64];
} pin_seen;

static void scan_pins(pid_t parent, const char *cpu, pin_seen *ps)
{
    char path[300], buf[4096];
    DIR *proc = opendir("/proc");
    if (!proc)
        return;
    for (struct dirent *de; (de = readdir(proc));) {
        char *end;
        pid_t p = (pid_t)strtol(de->d_name, &end, 10);
        if (*end || p <= 0)
            continue;
        snprintf(path, sizeof path, "/proc/%s/status", de->d_name);
        FILE *f = fopen(path, "r");
        if (!f)
            continue;
        char name[32] = "", allowed[64] = "";
        int ppid = -1;
        while (fgets(buf, sizeof buf, f)) { /* (/proc lists processes, not their threads) */
            sscanf(buf, "Name:\t%31s", name);
            sscanf(buf, "PPid:\t%d", &ppid);
            sscanf(buf, "Cpus_allowed_list:\t%63s", allowed);
        }
        fclose(f);
        if (ppid != parent || strncmp(name, "epsil-", 6) != 0)
            continue;
        int k = 0;
        while (k < ps->n && ps->p[k].pid != p)
            k++;
        if (k == ps->n) {
            if (ps->n == 64)
                continue;
            ps->n++;
        }
        ps->p[k].pid = p;
        ps->p[k].recorder = strcmp(name, "epsil-recorder") == 0;
        ps->p[k].compose = strcmp(name, "epsil-compose") == 0;
        ps->p[k].pinned = cpu && strcmp(allowed, cpu) == 0;
    }
    closedir(proc);
}


/* The JSON's verdict agrees with the exit status: its name, exit_status, reasons (one at least
 * unless it passed), the trip (side, input, time after the arm) exactly when one tripped. */
static void check_verdict(const cJSON *root, int ex)
{
    static const char *const by_exit[] = { [0] = "pass", [3] = "tripped", [5] = "misses-over-target" };
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(root, "verdict");
    const char *want = ex >= 0 && ex <= 5 ? by_exit[ex] : NULL;
    check(cJSON_IsString(v) && want && strcmp(v->valuestring, want) == 0, "verdict \"%s\" for exit status %d",
          cJSON_IsString(v) ? v->valuestring : "(none)", ex);
    check(num(root, "exit_status") == ex, "exit_status %.0f in the JSON is the exit status %d", num(root, "exit_status"),
          ex);
    const cJSON *rs = cJSON_GetObjectItemCaseSensitive(root, "reasons");
    check(cJSON_IsArray(rs) && (ex == 0 || cJSON_GetArraySize(rs) >= 1), "reasons[] given (%d)",
          cJSON_IsArray(rs) ? cJSON_GetArraySize(rs) : -1);
    const cJSON *tr = cJSON_GetObjectItemCaseSensitive(root, "trip");
    if (ex == 3) {
        const cJSON *side = cJSON_GetObjectItemCaseSensitive(tr, "side");
        check(cJSON_IsString(side) && cJSON_IsString(cJSON_GetObjectItemCaseSensitive(tr, "input")) &&
                  num(tr, "t_s") >= 0,
              "the trip's side %s, input and time %.3f s after the arm", cJSON_IsString(side) ? side->valuestring : "?",
              num(tr, "t_s"));
    }
    if (ex == 0)
        check(!tr || cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(tr, "allowed")), "a passing run did not trip");
}

static int scenario_up(int argc, char **argv)
{
    const char *epsil = arg(argc, argv, "--epsil", NULL);
    const char *profile = arg(argc, argv, "--profile", "shm");
    const char *domain = arg(argc, argv, "--domain", "61");
    const char *duration = arg(argc, argv, "--duration", "5");
    const char *cpu = arg(argc, argv, "--cpu", NULL);
    int compose = 0; /* --compose: the six control services in one epsil-compose process */
    int floor_loop = 0; /* --floor: the bare loop beside the run, and its report */
    for (int i = 2; i < argc; i++) {
        compose |= strcmp(argv[i], "--compose") == 0;
        floor_loop |= strcmp(argv[i], "--floor") == 0;
    }
    if (cpu && strcmp(cpu, "last") == 0) { /* the last CPU: never the only one on a 1-CPU box */
        static char last[16];
        snprintf(last, sizeof last, "%ld", sysconf(_SC_NPROCESSORS_ONLN) - 1);
        cpu = last;
    }
    if (!epsil || access(epsil, X_OK) != 0) {
        printf("skip: epsil binary %s not built\n", epsil ? epsil : "(none)");
        return 77;
    }
    char dir[] = "/tmp/epsil-it-up-XXXXXX";
    if (!mkdtemp(dir))
        return 1;
    char json[256], rundir[256];
    snprintf(json, sizeof json, "%s/up.json", dir);
    snprintf(rundir, sizeof rundir, "%s/run", dir);
    const char *rt = rt_priority();
    char *av[] = { (char *)epsil, "up", "--profile", (char *)profile, "--domain", (char *)domain, "--duration",
                   (char *)duration, "--json", json, "--run-dir", rundir, NULL, NULL, NULL, NULL, NULL, NULL, NULL };
    int an = 12;
    if (compose)
        av[an++] = "--compose";
    if (floor_loop)
        av[an++] = "--floor";
    if (cpu) {
        av[an++] = "--cpu";
        av[an++] = (char *)cpu;
    }
    if (rt) {
        av[an++] = "--rt-priority";
        av[an++] = (char *)rt;
    }
    printf("running: %s up --profile %s --domain %s --duration %s --json %s --run-dir %s%s%s%s%s%s%s\n", epsil,
           profile, domain, duration, json, rundir, compose ? " --compose" : "", floor_loop ? " --floor" : "",
           cpu ? " --cpu " : "", cpu ? cpu : "", rt ? " --rt-priority " : "", rt ? rt : "");
    fflush(stdout);
    pid_t pid = epsil_spawn(av, NULL); /* (SIGTERM when this driver dies: epsil up cleans up) */
    int st = 0;
    pin_seen ps = { 0 };
    if (cpu || compose) /* look at the services' processes (and affinity) while they run */
        while (waitpid(pid, &st, WNOHANG) == 0) {
            scan_pins(pid, cpu, &ps);
            epsil_nap(200000000LL);
        }
    else
        waitpid(pid, &st, 0);
    if (cpu) {
        int ctl = 0, ctl_pinned = 0, rec = 0, rec_pinned = 0;
        for (int k = 0; k < ps.n; k++) {
            rec += ps.p[k].recorder;
            rec_pinned += ps.p[k].recorder && ps.p[k].pinned;
            ctl += !ps.p[k].recorder;
            ctl_pinned += !ps.p[k].recorder && ps.p[k].pinned;
        }
        check(ctl >= 6 && ctl_pinned == ctl, "--cpu %s: the control services ran on CPU %s alone (%d of %d)", cpu,
              cpu, ctl_pinned, ctl);
        if (sysconf(_SC_NPROCESSORS_ONLN) > 1)
            check(rec == 1 && rec_pinned == 0, "--cpu %s: the recorder is not pinned (%d recorder, %d pinned)", cpu,
                  rec, rec_pinned);
    }
    if (compose) {
        int comp = 0, rec = 0, other = 0;
        for (int k = 0; k < ps.n; k++) {
            comp += ps.p[k].compose;
            rec += ps.p[k].recorder;
            other += !ps.p[k].compose && !ps.p[k].recorder;
        }
        check(comp == 1 && rec == 1 && other == 0,
              "--compose: one epsil-compose process hosts the control services, the recorder apart (%d compose, %d "
              "recorder, %d other service processes)", comp, rec, other);
    }
    /* the run's verdict is its exit status: pass (0), or on this loaded VM tripped (3, a stall of
     * stale_limit_cycles) or misses-over-target (5, --floor); never no-cycles, refused, error */
    int ex = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    check(ex == 0 || ex == 3 || ex == 5, "epsil up exited with status %d (0 pass, 3 tripped, 5 misses-over-target)",
          ex);
    FILE *f = fopen(json, "r");
    check(f != NULL, "summary JSON %s written", json);
    if (!f)
        return 1;
    static char text[1 << 20];
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = 0;
    cJSON *root = cJSON_Parse(text);
    check(root != NULL, "summary JSON parses");
    if (!root)
        return 1;
    check_verdict(root, ex);
    double expect = atof(duration) * 1000.0;
    double cycles = num(root, "cycles");
    /* ~expect: rig-sim skips the periods it wakes up too late for; a loaded VM loses some */
    check(cycles > 0.7 * expect && cycles < 1.2 * expect, "rig-sim cycles %.0f ~ %.0f", cycles, expect);
    check(cJSON_IsNumber(cJSON_GetObjectItemCaseSensitive(root, "deadline_misses")), "deadline_misses reported (%.0f)",
          num(root, "deadline_misses"));
    const cJSON *lat = cJSON_GetObjectItemCaseSensitive(root, "latency_us");
    check(cJSON_IsObject(lat) && cJSON_GetArraySize(lat) >= 10, "latency per hop reported (%d hops)",
          lat ? cJSON_GetArraySize(lat) : 0);
    const cJSON *svcs = cJSON_GetObjectItemCaseSensitive(root, "services");
    static const char *const names[] = { "rig-sim", "rack-fusion", "vehicle-gateway", "shaper",
                                         "actuator-controller/L", "actuator-controller/R" };
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        const cJSON *s = cJSON_GetObjectItemCaseSensitive(svcs, names[i]);
        double c = s ? num(s, "cycles") : NAN;
        check(s && c > 0.7 * expect && c < 1.2 * expect, "%s reports %.0f cycles (~%.0f)", names[i], c, expect);
    }
    /* the chain is intact: every hop carried most cycles' samples */
    const cJSON *h;
    cJSON_ArrayForEach(h, lat)
    {
        double samples = num(h, "samples");
        check(samples > 0.5 * expect, "hop %s carried %.0f samples (p50 %.0f us, p99 %.0f us)", h->string, samples,
              num(h, "p50"), num(h, "p99"));
        /* the hop alone (from its writer's DDS source timestamp) is part of the sample's age
         * (from rig-sim's stamp of the cycle, taken before any write of it): 0 < hop <= age */
        double hop50 = num(h, "hop_p50"), age50 = num(h, "p50");
        check(hop50 > 0 && hop50 <= age50, "hop %s: one-hop p50 %.0f us within its age p50 %.0f us", h->string,
              hop50, age50);
    }
    /* the recording has every cycle of every topic: the services hand their inputs out in order
     * (no skipped cycle, dds/endpoint.h) and the recorder is reliable, so a gap by seq is a cycle
     * lost. Allowed: a ring overflow after a stall of more than EPSIL_CONTROL_READER_DEPTH (32) ms on this shared VM, at most
     * 1 in 10^4 samples; the count is printed either way. */
    const cJSON *rec = cJSON_GetObjectItemCaseSensitive(root, "recorder");
    double rs = rec ? num(rec, "samples") : 0, rg = rec ? num(rec, "gaps") : -1;
    check(rec && rs > 8 * 0.7 * expect && rg >= 0 && rg <= 1e-4 * rs,
          "recording holds every cycle of every topic (%.0f samples, %.0f lost by seq)", rs, rg);
    if (floor_loop) {
        /* the bare loop ran the whole run beside it; every input together cannot miss more often
         * than the worst one, nor by more against the same loop */
        const cJSON *b = cJSON_GetObjectItemCaseSensitive(root, "bare_loop");
        double bc = b ? num(b, "cycles") : 0, fr = b ? num(b, "missed_period_rate") : -1;
        check(b && bc > 0.7 * expect && fr >= 0 && fr < 1, "bare loop beside the run: %.0f cycles, %.4f %% periods missed",
              bc, 100.0 * fr);
        double ar = b ? num(b, "all_inputs_miss_rate") : -1, wr = b ? num(b, "worst_miss_rate") : -1;
        double ax = b ? num(b, "all_inputs_ratio") : -1, wx = b ? num(b, "worst_ratio") : -1;
        check(ar >= 0 && ar <= wr + 1e-12 && ax >= 0 && ax <= wx + 1e-9,
              "every input together %.4f %% (%.2f x the loop) within the worst input's %.4f %% (%.2f x)", 100.0 * ar, ax,
              100.0 * wr, wx);
    }
    cJSON_Delete(root);
    return failures ? 1 : 0;
}

/* ---- scenario 2: kill vehicle-gateway mid-run ---- */

enum { RIG, FUSION, GATEWAY, SHAPER, CTL_L, CTL_R, RECORDER, NSVC };
static const char *const svc_dir[NSVC] = { "rig-sim", "rack-fusion", "vehicle-gateway", "shaper", "actuator-controller",
                                           "actuator-controller", "recorder" };

typedef struct stack {
    char exe[NSVC][512];
    epsil_proc proc[NSVC];
    char log[NSVC][300];
    const char *profile, *domain, *rt;
    char config[300];
    dds_entity_t pp, w_rc, r_st;
    epsil_input cmd;
    epsil_monitor mon;
    epsil_status_set st;
    uint64_t rc_seq;
    char rec_out[300];
    int watch;                  /* after the kill: note each side's first zero-current command */
    uint64_t seq_at_kill[2], seq_zero[2];
    int64_t t_kill_ns;          /* the kill, on rig-sim's clock (CLOCK_MONOTONIC, same host) */
    uint64_t kill_cycle[2];     /* rig-sim's cycle at the kill, from the stamps (0: not yet) */
} stack;

/* service i's command line, as the supervisor builds it (supervise/spawn.h) */
static pid_t start_one(stack *s, int i)
{
    epsil_svc_cmd c = {
        .exe = s->exe[i], .profile = s->profile, .domain = s->domain, .config = s->config,
        /* the recorder is no real-time task: it runs at normal priority */
        .rt_priority = i != RECORDER ? s->rt : NULL,
        .side = i == CTL_L ? "left" : i == CTL_R ? "right" : NULL,
        .out = i == RECORDER ? s->rec_out : NULL,
    };
    char *av[16];
    s->proc[i] = (epsil_proc){ 0 };
    if (epsil_svc_cmd_argv(&c, av, 0, 16) < 0)
        return -1;
    return s->proc[i].pid = spawn(av, s->log[i]);
}

static void pump(stack *s, int64_t ms)
{
    int64_t until = epsil_now_ns() + ms * 1000000LL;
    do {
        int64_t now = epsil_now_ns();
        epsil_status_set_poll(&s->st, s->r_st, now);
        epsil_input_poll(&s->cmd, now);
        for (int side = 0; s->watch && side < 2; side++) {
            const epsil_ActuatorCommand *c = epsil_input_latest(&s->cmd, side);
            if (c && !s->seq_zero[side] && c->seq > s->seq_at_kill[side] && c->current_cmd_A == 0.0 && c->fsm_state != 10)
                s->seq_zero[side] = c->seq;
            /* the kill's cycle from the first command stamped after it: its seq less the periods
             * between the kill and its stamp (independent of how late this driver sees it) */
            if (c && !s->kill_cycle[side] && c->t_source_ns >= s->t_kill_ns)
                s->kill_cycle[side] = c->seq - (uint64_t)((c->t_source_ns - s->t_kill_ns) / 1000000LL);
        }
        epsil_nap(5000000LL);
    } while (epsil_now_ns() < until);
}

static const epsil_ServiceStatus *status(stack *s, int i)
{
    static const char *const svc[NSVC] = { "rig-sim", "rack-fusion", "vehicle-gateway", "shaper",
                                           "actuator-controller", "actuator-controller", "recorder" };
    return epsil_status_set_find(&s->st, svc[i], i == CTL_R ? 1 : 0);
}

static int64_t status_rx(stack *s, int i)
{
    const epsil_ServiceStatus *p = status(s, i);
    return p ? s->st.rx_ns[p - s->st.st] : 0;
}

static void run_control(stack *s, int command)
{
    epsil_RunControl rc;
    memset(&rc, 0, sizeof rc);
    rc.seq = ++s->rc_seq;
    rc.t_source_ns = epsil_now_ns();
    rc.command = (uint8_t)command;
    snprintf(rc.manoeuvre, sizeof rc.manoeuvre, "weave60");
    epsil_write(s->w_rc, &rc, sizeof rc);
}

static int alive(stack *s, int i)
{
    epsil_proc_reap(&s->proc[i], 1);
    return s->proc[i].pid > 0 && !s->proc[i].exited;
}

/* Arm and wait until both controllers report 10 in a status received after the arm; re-arm
 * (disarm + arm) when they fall back, as an operator would. */
static int arm_until_active(stack *s, double timeout_s)
{
    int64_t until = epsil_now_ns() + (int64_t)(timeout_s * 1e9);
    int64_t t_arm = 0;
    while (epsil_now_ns() < until) {
        if (t_arm == 0 || epsil_now_ns() - t_arm > 4000000000LL) {
            run_control(s, EPSIL_RC_DISARM);
            pump(s, 50);
            run_control(s, EPSIL_RC_ARM);
            t_arm = epsil_now_ns();
        }
        pump(s, 100);
        const epsil_ServiceStatus *l = status(s, CTL_L), *r = status(s, CTL_R);
        if (l && r && l->state == 10 && r->state == 10 && status_rx(s, CTL_L) > t_arm && status_rx(s, CTL_R) > t_arm)
            return 1;
    }
    return 0;
}

/* this test's own RouDi (the supervisor's start of it), its log in tmp */
static pid_t start_roudi(const char *tmp)
{
    epsil_error e = { 0 };
    pid_t pid = epsil_roudi_start(tmp, 1, &e);
    check(pid > 0, "iox-roudi started%s%s", pid > 0 ? "" : ": ", pid > 0 ? "" : pid == 0 ? "another one runs" : e.msg);
    return pid > 0 ? pid : 0;
}

/* Wait up to timeout_s for a status from every service received after t_ns; name the missing. */
static int all_ready(stack *s, int64_t t_ns, double timeout_s)
{
    int ready = 0;
    for (int64_t until = epsil_now_ns() + (int64_t)(timeout_s * 1e9); !ready && epsil_now_ns() < until;) {
        pump(s, 100);
        ready = 1;
        for (int i = 0; i < NSVC; i++)
            if (!status(s, i) || status_rx(s, i) <= t_ns)
                ready = 0;
    }
    for (int i = 0; i < NSVC && !ready; i++)
        if (!status(s, i) || status_rx(s, i) <= t_ns) {
            printf("not ready: %s%s\n", svc_dir[i], i == CTL_L ? " left" : i == CTL_R ? " right" : "");
            char pid[24];
            snprintf(pid, sizeof pid, "%d", (int)s->proc[i].pid);
            if (alive(s, i))
                dump_threads(svc_dir[i], pid);
        }
    if (!ready && strcmp(s->profile, "shm") == 0)
        dump_roudi();
    return ready;
}

static long file_size(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (long)st.st_size : 0;
}

/* 1 if the log, from offset `from` on, has a line with `needle`. */
static int log_has(const char *log, long from, const char *needle)
{
    FILE *f = fopen(log, "r");
    if (!f)
        return 0;
    char line[1024];
    int hit = 0;
    if (fseek(f, from, SEEK_SET) == 0)
        while (!hit && fgets(line, sizeof line, f))
            hit = strstr(line, needle) != NULL;
    fclose(f);
    return hit;
}

/* RouDi no longer takes registrations: the restarted service's log, from offset `from` (where
 * the restart began), has our watcher's warning (dds/profile.c) or iceoryx's own failed sends to
 * RouDi's socket (timedSend ... EAGAIN). */
static int roudi_refuses(const char *log, long from)
{
    return log_has(log, from, "RouDi has not taken") || log_has(log, from, "UnixDomainSocket::timedSend");
}

/* End every service, also one that hangs on a RouDi that does not answer: SIGTERM, then
 * SIGKILL what still runs after 5 s (the supervisor's end of a set of processes). */
static void end_services(stack *s)
{
    epsil_proc_end(s->proc, NSVC, 0, 5000000000LL, NULL, NULL, NULL);
    for (int i = 0; i < NSVC; i++)
        s->proc[i].pid = 0;
}

static int scenario_kill(int argc, char **argv)
{
    stack S;
    memset(&S, 0, sizeof S);
    stack *s = &S;
    const char *dir = arg(argc, argv, "--services", NULL);
    s->profile = arg(argc, argv, "--profile", "net");
    s->domain = arg(argc, argv, "--domain", "63");
    if (!dir)
        return 77;
    char tmp[] = "/tmp/epsil-it-kill-XXXXXX";
    if (!mkdtemp(tmp))
        return 1;
    for (int i = 0; i < NSVC; i++) {
        snprintf(s->exe[i], sizeof s->exe[i], "%s/%s/epsil-%s", dir, svc_dir[i], svc_dir[i]);
        snprintf(s->log[i], sizeof s->log[i], "%s/%s%s.log", tmp, svc_dir[i],
                 i == CTL_L ? "-left" : i == CTL_R ? "-right" : "");
        if (access(s->exe[i], X_OK) != 0) {
            printf("skip: %s not built\n", s->exe[i]);
            return 77;
        }
    }
    s->rt = rt_priority();
    printf("logs in %s%s\n", tmp, s->rt ? "; services at SCHED_FIFO 10 (EPSIL_IT_NO_RT=1 to run without)" : "");
    if (s->rt) { /* and the driver just below them, or its DDS threads starve and statuses stall */
        struct sched_param sp = { .sched_priority = 5 };
        sched_setscheduler(0, SCHED_FIFO, &sp);
    }
    /* the fault under test is a dead gateway, not the VM's jitter: tolerate 50 ms of stale
     * inputs (default 5 cycles) so a loaded 2-core machine keeps the controllers at 10 */
    snprintf(s->rec_out, sizeof s->rec_out, "%s/recording.h5", tmp);
    const int stale_limit = 50;
    int ramp_cycles = 0;
    {
        epsil_params p;
        epsil_error e = { 0 };
        epsil_params_defaults(&p);
        p.controller.stale_limit_cycles = stale_limit;
        ramp_cycles = (int)ceil(p.controller.ramp_time_s / p.sim.dt_s - 1e-9);
        snprintf(s->config, sizeof s->config, "%s/params.ini", tmp);
        if (epsil_params_write_file(&p, s->config, &e) < 0) {
            printf("FAIL: %s\n", e.msg);
            return 1;
        }
    }
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigprocmask(SIG_BLOCK, &set, NULL);

    epsil_error err = { 0 };
    epsil_profile prof;
    if (epsil_profile_parse(s->profile, &prof, &err) < 0)
        return 2;
    pid_t roudi = 0;
    if (prof == EPSIL_PROFILE_SHM && !epsil_roudi_running())
        roudi = start_roudi(tmp);
    /* the driver talks over UDP (as epsil up does): not a RouDi client, whatever the profile */
    s->pp = epsil_participant_create(EPSIL_PROFILE_NET, atoi(s->domain), &err);
    check(s->pp > 0, "participant (%s)", s->pp > 0 ? "ok" : err.msg);
    if (s->pp <= 0)
        goto out;
    s->w_rc = epsil_writer_create(s->pp, prof, EPSIL_T_RUN_CONTROL, &err);
    s->r_st = epsil_reader_create(s->pp, prof, EPSIL_T_SERVICE_STATUS, &err);
    epsil_monitor_init(&s->mon);
    epsil_input_open(&s->cmd, s->pp, prof, EPSIL_T_ACTUATOR_COMMAND, -1, &s->mon, 1000000, NULL, &err);
    epsil_status_set_init(&s->st);

    /* up to 90 s: an iceoryx client registering while six others do has been seen to take more
     * than 30 s once (the recorder, RouDi just started) */
    for (int i = 0; i < NSVC; i++)
        start_one(s, i);
    int ready = all_ready(s, 0, 90.0);
    check(ready, "all seven services ready (recorder included)");
    if (!ready)
        goto stop;
    check(arm_until_active(s, 30.0), "both controllers armed to state 10");
    pump(s, 1500);

    /* kill the gateway: targets stop, the controllers must ramp to zero and leave 10 */
    for (int side = 0; side < 2; side++) {
        const epsil_ActuatorCommand *c = epsil_input_latest(&s->cmd, side);
        s->seq_at_kill[side] = c ? c->seq : 0;
    }
    const epsil_ServiceStatus *rec0 = epsil_status_set_find(&s->st, "recorder", 0);
    uint64_t gaps_before = 0;
    for (uint32_t k = 0; rec0 && k < rec0->n_inputs; k++)
        if (strcmp(rec0->inputs[k].topic, "TieRodTarget") == 0)
            gaps_before = rec0->inputs[k].seq_gaps;
    s->t_kill_ns = epsil_now_ns();
    s->watch = 1;
    kill(s->proc[GATEWAY].pid, SIGKILL);
    epsil_proc_end(&s->proc[GATEWAY], 1, 5000000000LL, 5000000000LL, NULL, NULL, NULL); /* reaped */
    s->proc[GATEWAY].pid = 0;
    int64_t t_kill = epsil_now_ns();
    printf("vehicle-gateway killed\n");
    int left10 = 0;
    for (int t = 0; t < 60 && !left10; t++) {
        pump(s, 100);
        const epsil_ServiceStatus *l = status(s, CTL_L), *r = status(s, CTL_R);
        left10 = l && r && l->state != 10 && r->state != 10 && status_rx(s, CTL_L) > t_kill && status_rx(s, CTL_R) > t_kill;
    }
    check(left10, "both controllers left state 10 after the gateway died (L %d, R %d)",
          status(s, CTL_L) ? status(s, CTL_L)->state : -1, status(s, CTL_R) ? status(s, CTL_R)->state : -1);
    pump(s, 1500);
    /* in cycles, from the kill's cycle (rig-sim's stamps) to the first zero-current command seen
     * (an upper bound of the true one, sampled every 5 ms); configured: stale limit + ramp + a
     * cycle or two of pipeline, plus the 5 ms sampling of this driver. (The last command seen
     * before the kill is no measure of the kill's cycle: a driver below the services' priority
     * can see it tens of cycles late.) */
    for (int side = 0; side < 2; side++) {
        long long dk = s->seq_zero[side] && s->kill_cycle[side]
                           ? (long long)s->seq_zero[side] - (long long)s->kill_cycle[side] : -1;
        long long bound = stale_limit + ramp_cycles + 2 + 10;
        check(dk > 0 && dk <= bound,
              "%s controller at zero current %lld cycles after the kill (configured: stale %d + ramp %d cycles; bound %lld)",
              side ? "right" : "left", dk, stale_limit, ramp_cycles, bound);
    }
    for (int side = 0; side < 2; side++) {
        const epsil_ActuatorCommand *c = epsil_input_latest(&s->cmd, side);
        check(c && fabs(c->current_cmd_A) < 1e-2 && c->fsm_state != 10,
              "%s controller commands zero current while the gateway is down (%.4f A, state %d)",
              side ? "right" : "left", c ? c->current_cmd_A : NAN, c ? c->fsm_state : -1);
    }
    uint64_t rig_cycles = status(s, RIG) ? status(s, RIG)->cycles : 0;
    /* a second witness of rig-sim's cycles: the controllers answer every ActuatorFeedback[k]
     * with an ActuatorCommand of seq k, also in state 0 */
    const epsil_ActuatorCommand *c0 = epsil_input_latest(&s->cmd, 0);
    uint64_t cmd_seq = c0 ? c0->seq : 0;
    pump(s, 2500); /* statuses come at 1 Hz: a window of 2.5 s sees at least two */
    for (int i = 0; i < NSVC; i++)
        if (i != GATEWAY)
            check(alive(s, i), "%s still running", s->exe[i]);
    const epsil_ActuatorCommand *c1 = epsil_input_latest(&s->cmd, 0);
    uint64_t rig_now = status(s, RIG) ? status(s, RIG)->cycles : 0, cmd_now = c1 ? c1->seq : 0;
    check(rig_now > rig_cycles + 750 || cmd_now > cmd_seq + 750,
          "rig-sim keeps cycling (status cycles %llu -> %llu, feedback seq answered %llu -> %llu)",
          (unsigned long long)rig_cycles, (unsigned long long)rig_now, (unsigned long long)cmd_seq,
          (unsigned long long)cmd_now);

    /* restart it, re-arm: both back to 10 */
    const epsil_ActuatorCommand *c_restart = epsil_input_latest(&s->cmd, 0);
    uint64_t seq_restart = c_restart ? c_restart->seq : 0; /* rig-sim's cycle at the restart */
    int64_t t_restart = epsil_now_ns();
    long log_from = file_size(s->log[GATEWAY]);
    start_one(s, GATEWAY);
    if (getenv("EPSIL_IT_STOP_ROUDI") && roudi > 0) /* the test of the recovery below */
        kill(roudi, SIGSTOP);
    int back = 0, refused = 0;
    for (int t = 0; t < 150 && !back && !refused; t++) {
        pump(s, 100);
        back = status(s, GATEWAY) && status_rx(s, GATEWAY) > t_restart && status(s, GATEWAY)->uptime_s < 100;
        refused = !back && prof == EPSIL_PROFILE_SHM && roudi_refuses(s->log[GATEWAY], log_from);
    }
    if (refused) {
        /* RouDi stuck removing the killed gateway (iceoryx #1546, #1711; docs/faults.md): the
         * recovery is a restart of RouDi and of every service on it, as a bench operator would */
        printf("RouDi does not take the restarted gateway's registration; restarting RouDi and every service\n");
        int named = 0; /* the service itself says what is wrong, 5 s into its registration */
        for (int t = 0; t < 70 && !(named = log_has(s->log[GATEWAY], log_from, "RouDi has not taken")); t++)
            pump(s, 100);
        check(named, "the restarted gateway names the RouDi that does not take its registration");
        dump_roudi();
        check(roudi > 0, "RouDi is this test's own, so the test may restart it");
        if (roudi <= 0)
            goto stop;
        end_services(s);
        kill(roudi, SIGKILL);
        waitpid(roudi, NULL, 0);
        roudi = start_roudi(tmp);
        t_restart = epsil_now_ns();
        for (int i = 0; i < NSVC; i++)
            start_one(s, i);
        back = all_ready(s, t_restart, 90.0);
        check(back, "every service restarted on a new RouDi and reporting");
    } else {
        check(back, "vehicle-gateway restarted and reporting");
        if (!back && prof == EPSIL_PROFILE_SHM)
            dump_roudi();
    }
    check(arm_until_active(s, 30.0), "both controllers re-armed to state 10 after the restart");
    /* the recorder noted the gateway's silence as a gap in TieRodTarget's seq (the gateway
     * numbers its samples by the rig's cycle, so a restart continues at the cycle it joins): at
     * least the cycles rig-sim ran from the kill to the restart, counted in rig-sim's own cycles
     * (the commands' seq), not in wall time, which a loaded VM runs behind (3565 cycles in 4.5 s
     * once) */
    double down_s = (double)(t_restart - t_kill) * 1e-9;
    double down_cycles = seq_restart > s->seq_at_kill[0] ? (double)(seq_restart - s->seq_at_kill[0]) : 0.0;
    pump(s, 1500);
    rec0 = epsil_status_set_find(&s->st, "recorder", 0);
    uint64_t gaps_after = 0;
    for (uint32_t k = 0; rec0 && k < rec0->n_inputs; k++)
        if (strcmp(rec0->inputs[k].topic, "TieRodTarget") == 0)
            gaps_after = rec0->inputs[k].seq_gaps;
    if (refused) /* (the recorder that saw the silence was restarted with RouDi before the gap's end) */
        printf("recorder gap: not checked, the recorder was restarted with RouDi\n");
    else
        check(rec0 && down_cycles > 1000.0 && (double)(gaps_after - gaps_before) >= 0.9 * down_cycles,
              "recorder counted the gateway's silence as a TieRodTarget gap (%llu samples for %.0f rig cycles, %.1f s down)",
              (unsigned long long)(gaps_after - gaps_before), down_cycles, down_s);
    for (int i = 0; i < NSVC; i++)
        check(alive(s, i), "%s running at the end", s->exe[i]);

stop:
    run_control(s, EPSIL_RC_STOP);
    /* 5 s to end by themselves, then SIGTERM (and SIGKILL 5 s later): a clean stop is one before it */
    epsil_proc_end(s->proc, NSVC, 5000000000LL, 10000000000LL, NULL, NULL, NULL);
    for (int i = 0; i < NSVC; i++) {
        const epsil_proc *p = &s->proc[i];
        if (p->pid > 0)
            check(!p->termed && WIFEXITED(p->status) && WEXITSTATUS(p->status) == 0,
                  "%s stopped cleanly by RunControl stop", s->exe[i]);
    }
out:
    if (s->pp > 0)
        dds_delete(s->pp);
    if (roudi > 0)
        epsil_child_stop(roudi, SIGTERM, 10000000000LL, NULL);
    if (failures) {
        printf("service logs (tails):\n");
        for (int i = 0; i < NSVC; i++) {
            printf("  %s:\n", s->log[i]);
            epsil_log_tail(stdout, s->log[i], 5);
        }
    }
    return failures ? 1 : 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: stack_test up|kill-gateway ...\n");
        return 2;
    }
    if (strcmp(argv[1], "up") == 0)
        return scenario_up(argc, argv);
    if (strcmp(argv[1], "kill-gateway") == 0)
        return scenario_kill(argc, argv);
    fprintf(stderr, "stack_test: unknown scenario %s\n", argv[1]);
    return 2;
}
