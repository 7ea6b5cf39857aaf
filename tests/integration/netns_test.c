/* Integration driver: the three-host layout in network namespaces (epsil up --hosts) and its faults.
 *
 *   netns_test layout --epsil PATH --hosts FILE --domain N [--duration S]
 *       S seconds (default 30) on three namespaces: every service reports ~S*1000 cycles, the
 *       recording covers the run (RigSensors from the first cycles to the last) and its losses
 *       are counted, the monitor reports misses per topic, the per-host Cyclone files bind the
 *       hosts' addresses, and no namespace is left behind.
 *   netns_test fault --epsil PATH --hosts FILE --domain N --fault SPEC [--for S] [--duration S]
 *       one fault (epsil up --fault): for a dead or stopped service the controllers leave 10 and
 *       ramp the current to zero, the monitor counts the misses, the recorder keeps what it got
 *       and records the gap, the stack recovers (re-arm); for netem loss the bench stays at 10
 *       while the monitor counts the lost samples.
 *   netns_test floor --epsil PATH --hosts FILE [--duration S]
 *       epsil bench floor on the layout's route (composed: rig -> vehicle -> rig by UDP, the vehicle
 *       stage spinning 200 us a token): every token at every stage, ages growing down the route by
 *       at least the spin, no namespace left behind.
 * The bench runs with stale_limit_cycles = 50 and the fixed-step integrator (a shared 2-core VM
 * stalls the 1 kHz chain for tens of ms by itself; the fault under test is the injected one).
 * Exit status 0 pass, 1 fail, 77 skip (not root, no iproute2, binaries missing). */
#include <cjson/cJSON.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "core/params.h"
#include "supervise/netns.h"
#include "supervise/spawn.h"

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
    for (int i = 2; i + 1 < argc; i++)
        if (strcmp(argv[i], name) == 0)
            return argv[i + 1];
    return def;
}

static double num(const cJSON *o, const char *key)
{
    const cJSON *v = o ? cJSON_GetObjectItemCaseSensitive(o, key) : NULL;
    return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

static const cJSON *obj(const cJSON *o, const char *key)
{
    return o ? cJSON_GetObjectItemCaseSensitive(o, key) : NULL;
}

static int can_netns(void)
{
    if (geteuid() != 0 || access("/usr/sbin/ip", X_OK) != 0)
        return 0;
    char name[64];
    snprintf(name, sizeof name, "epsil-probe-%d", (int)getpid());
    char *const add[] = { "/usr/sbin/ip", "netns", "add", name, NULL };
    char *const del[] = { "/usr/sbin/ip", "netns", "del", name, NULL };
    if (epsil_netns_exec(add, 0, NULL) < 0)
        return 0;
    epsil_netns_exec(del, 0, NULL);
    return 1;
}

/* epsil-netdelay (tools/netdelay.c, built with libnetfilter-queue-dev) next to the epsil binary:
 * epsil up's delay on a kernel without netem */
static int have_netdelay(const char *epsil)
{
    char path[4096];
    snprintf(path, sizeof path, "%s", epsil);
    char *slash = strrchr(path, '/');
    if (!slash)
        return 0;
    snprintf(slash + 1, sizeof path - (size_t)(slash + 1 - path), "epsil-netdelay");
    return access(path, X_OK) == 0;
}

/* the kernel has the netem qdisc (a VM kernel may not: CONFIG_NET_SCH_NETEM) */
static int have_netem(void)
{
    char name[64];
    snprintf(name, sizeof name, "epsil-probe-%d", (int)getpid());
    char *const steps[3][12] = {
        { "/usr/sbin/ip", "netns", "add", name, NULL },
        { "/usr/sbin/ip", "netns", "exec", name, "/usr/sbin/tc", "qdisc", "add", "dev", "lo", "root", "netem", NULL },
        { "/usr/sbin/ip", "netns", "del", name, NULL },
    };
    int ok = 1;
    for (int i = 0; i < 3; i++) {
        int rc = epsil_netns_exec(steps[i], 0, NULL);
        if (i == 1)
            ok = rc == 0;
    }
    return ok;
}

static int rt_ok(void)
{
    const char *no = getenv("EPSIL_IT_NO_RT");
    if (no && no[0] && strcmp(no, "0") != 0)
        return 0;
    struct sched_param sp = { .sched_priority = 1 };
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        return 0;
    sp.sched_priority = 0;
    sched_setscheduler(0, SCHED_OTHER, &sp);
    return 1;
}

/* the namespaces' tag before the pid: "" for epsil up, "bf" for epsil bench floor */
static const char *ns_tag = "";

static int leftovers(pid_t up_pid)
{
    char pfx[32];
    snprintf(pfx, sizeof pfx, EPSIL_NETNS_PREFIX "%s%d-", ns_tag, (int)up_pid);
    return epsil_netns_count(pfx);
}

/* bridge-nf-call-iptables in the run's bridge namespace, as run_up last read it (-1: not read) */
static int bridge_nf = -1;

static cJSON *run_up(char *const av[], pid_t *pid_out)
{
    printf("running:");
    for (int i = 0; av[i]; i++)
        printf(" %s", av[i]);
    printf("\n");
    fflush(stdout);
    /* a killed test (meson's timeout) takes its epsil up with it: SIGTERM (the supervisor's spawn),
     * so that it still removes its namespaces */
    pid_t pid = epsil_spawn(av, &(epsil_spawn_opts){ .death_signal = SIGTERM });
    int st = 0;
    /* while it runs: the bridge's namespace filters nothing, so bridge netfilter is off there
     * (where this kernel has br_netfilter at all). Read until the end: the namespace exists a
     * moment before its set-up turns the switch off, so the last reading is the run's */
    bridge_nf = -1;
    while (waitpid(pid, &st, WNOHANG) == 0) {
        if (access("/proc/sys/net/bridge/bridge-nf-call-iptables", F_OK) == 0) {
            char cmd[160];
            snprintf(cmd, sizeof cmd,
                     "/usr/sbin/ip netns exec epsil-%s%d-br cat /proc/sys/net/bridge/bridge-nf-call-iptables 2>/dev/null",
                     ns_tag, (int)pid);
            FILE *pf = popen(cmd, "r");
            int v = -1;
            if (pf) {
                if (fscanf(pf, "%d", &v) != 1)
                    v = -1;
                pclose(pf);
            }
            if (v >= 0)
                bridge_nf = v;
        }
        nanosleep(&(struct timespec){ 0, 200000000L }, NULL);
    }
    *pid_out = pid;
    check(WIFEXITED(st) && WEXITSTATUS(st) == 0, "%s exited with status %d", av[1], WIFEXITED(st) ? WEXITSTATUS(st) : -1);
    check(leftovers(pid) == 0, "no namespace epsil-%s%d-* left behind", ns_tag, (int)pid);
    const char *json = NULL;
    for (int i = 0; av[i]; i++)
        if (strcmp(av[i], "--json") == 0)
            json = av[i + 1];
    FILE *f = json ? fopen(json, "r") : NULL;
    check(f != NULL, "summary JSON %s written", json ? json : "?");
    if (!f)
        return NULL;
    static char text[1 << 20];
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = 0;
    cJSON *root = cJSON_Parse(text);
    check(root != NULL, "summary JSON parses");
    return root;
}

static int write_config(const char *dir, char *out, size_t n)
{
    epsil_params p;
    epsil_error e = { 0 };
    epsil_params_defaults(&p);
    p.controller.stale_limit_cycles = 50;
    snprintf(p.sim.integrator, sizeof p.sim.integrator, "fixed");
    snprintf(out, n, "%s/params.ini", dir);
    if (epsil_params_write_file(&p, out, &e) < 0) {
        printf("FAIL: %s\n", e.msg);
        return -1;
    }
    return 0;
}

/* The options after av[n] (three free slots and the NULL): --rt-priority 10 when permitted, and
 * --compose when this test was given it (each host's control services in one process). */
static void extra_opts(char **av, int n, int argc, char **argv, int rt)
{
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--compose") == 0)
            av[n++] = "--compose";
    if (rt) {
        av[n++] = "--rt-priority";
        av[n++] = "10";
    }
    av[n] = NULL;
}

static int scenario_layout(int argc, char **argv)
{
    const char *epsil = arg(argc, argv, "--epsil", NULL), *hosts = arg(argc, argv, "--hosts", NULL);
    const char *domain = arg(argc, argv, "--domain", "81"), *duration = arg(argc, argv, "--duration", "30");
    char dir[] = "/tmp/epsil-it-netns-XXXXXX";
    if (!mkdtemp(dir))
        return 1;
    char json[256], rundir[256], cfg[300];
    snprintf(json, sizeof json, "%s/up.json", dir);
    snprintf(rundir, sizeof rundir, "%s/run", dir);
    if (write_config(dir, cfg, sizeof cfg) < 0)
        return 1;
    int rt = rt_ok();
    char *av[] = { (char *)epsil, "up", "--hosts", (char *)hosts, "--domain", (char *)domain, "--duration",
                   (char *)duration, "--config", cfg, "--json", json, "--run-dir", rundir, NULL, NULL, NULL, NULL };
    extra_opts(av, 14, argc, argv, rt);
    pid_t pid;
    cJSON *root = run_up(av, &pid);
    if (!root)
        return 1;
    double expect = atof(duration) * 1000.0;
    double cycles = num(root, "cycles");
    check(cycles > 0.7 * expect && cycles < 1.2 * expect, "rig-sim cycles %.0f ~ %.0f", cycles, expect);
    const cJSON *svcs = obj(root, "services");
    static const char *const names[] = { "rig-sim", "rack-fusion", "vehicle-gateway", "shaper",
                                         "actuator-controller/L", "actuator-controller/R", "recorder" };
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        check(obj(svcs, names[i]) != NULL, "%s reported from its namespace (%.0f cycles)", names[i],
              num(obj(svcs, names[i]), "cycles"));
    const cJSON *mt = obj(root, "misses_per_topic");
    check(cJSON_IsObject(mt) && cJSON_GetArraySize(mt) >= 8, "misses counted per topic (%d topics, %.0f in all)",
          mt ? cJSON_GetArraySize(mt) : 0, num(root, "deadline_misses"));
    const cJSON *rf = obj(root, "recording_file");
    double first = num(rf, "rig_seq_first"), last = num(rf, "rig_seq_last"), rows = num(rf, "rows");
    /* rig-sim cycles from its start, the run's counters from the arm: the file must hold the whole
     * armed run (up waits for the recorder to receive every chain topic before it arms) */
    check(rf && last - first >= 0.97 * cycles, "recording covers the armed run (RigSensors seq %.0f..%.0f, %.0f "
                                               "cycles armed)", first, last, cycles);
    /* 9 samples a cycle (RigSensors, 2 feedback, 2 commands, RackState, TieRodTarget/Command,
     * DriverCommand) + VehicleState: what the chain produced, less what the file says was lost */
    check(rows > 5.0 * (last - first), "recording holds %.0f rows over %.0f cycles", rows, last - first);
    check(!isnan(num(rf, "seq_gaps")), "losses counted in the recording (%.0f samples by seq)", num(rf, "seq_gaps"));
    if (access("/proc/sys/net/bridge/bridge-nf-call-iptables", F_OK) == 0)
        check(bridge_nf == 0, "bridge netfilter off in the bridge's namespace (bridge-nf-call-iptables %d)",
              bridge_nf);
    /* the per-host Cyclone configurations bind the hosts' addresses */
    static const char *const hostn[3] = { "rig", "vehicle", "logging" };
    static const char *const addr[3] = { "10.203.0.1", "10.203.0.2", "10.203.0.3" };
    for (int i = 0; i < 3; i++) {
        char path[400], buf[4096];
        snprintf(path, sizeof path, "%s/cyclonedds-%s.xml", rundir, hostn[i]);
        FILE *f = fopen(path, "r");
        size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
        if (f)
            fclose(f);
        buf[n] = 0;
        char want[80];
        snprintf(want, sizeof want, "<NetworkInterface address=\"%s\"/>", addr[i]);
        check(strstr(buf, want) && strstr(buf, "<AllowMulticast>false") && strstr(buf, "10.203.0.1") &&
                  strstr(buf, "10.203.0.2") && strstr(buf, "10.203.0.3"),
              "%s binds %s, peers the three hosts, unicast", path, addr[i]);
    }
    cJSON_Delete(root);
    return failures ? 1 : 0;
}

static int scenario_fault(int argc, char **argv)
{
    const char *epsil = arg(argc, argv, "--epsil", NULL), *hosts = arg(argc, argv, "--hosts", NULL);
    const char *domain = arg(argc, argv, "--domain", "82"), *duration = arg(argc, argv, "--duration", "20");
    const char *spec = arg(argc, argv, "--fault", NULL), *for_s = arg(argc, argv, "--for", "2");
    if (!spec)
        return 2;
    int delay_fault = strstr(spec, "delay") != NULL || strstr(spec, "jitter") != NULL;
    if (delay_fault && !have_netem() && !have_netdelay(epsil)) {
        printf("skip: this kernel has no netem qdisc (CONFIG_NET_SCH_NETEM) and epsil-netdelay, the NFQUEUE "
               "fallback, is not built next to %s (libnetfilter-queue-dev): delay cannot be emulated\n", epsil);
        return 77;
    }
    char dir[] = "/tmp/epsil-it-fault-XXXXXX";
    if (!mkdtemp(dir))
        return 1;
    char json[256], rundir[256], cfg[300];
    snprintf(json, sizeof json, "%s/up.json", dir);
    snprintf(rundir, sizeof rundir, "%s/run", dir);
    if (write_config(dir, cfg, sizeof cfg) < 0)
        return 1;
    int rt = rt_ok();
    char *av[] = { (char *)epsil, "up", "--hosts", (char *)hosts, "--domain", (char *)domain, "--duration",
                   (char *)duration, "--config", cfg, "--fault", (char *)spec, "--fault-at", "3", "--fault-for",
                   (char *)for_s, "--json", json, "--run-dir", rundir, NULL, NULL, NULL, NULL };
    extra_opts(av, 20, argc, argv, rt);
    pid_t pid;
    cJSON *root = run_up(av, &pid);
    if (!root)
        return 1;
    const cJSON *f = obj(root, "fault");
    check(f && cJSON_IsTrue(obj(f, "applied")), "fault %s applied", spec);
    const cJSON *ctl = obj(f, "controllers");
    const cJSON *side[2] = { obj(ctl, "left"), obj(ctl, "right") };
    int netem_loss = strncmp(spec, "netem:", 6) == 0 && strstr(spec, "loss") && !strstr(spec, "delay");
    int netem = strncmp(spec, "netem:", 6) == 0;
    double stale_s = num(f, "stale_limit_cycles") * 1e-3, ramp_s = num(f, "ramp_time_s");
    /* the monitor saw it: misses during the fault at the controllers' or the chain's inputs */
    const cJSON *md = obj(f, "misses_during_fault"), *e;
    double misses = 0, tc_misses = 0, tc_cycles = 0;
    cJSON_ArrayForEach(e, md)
    {
        misses += num(e, "misses");
        const char *svc = cJSON_GetStringValue(obj(e, "service"));
        const char *in = cJSON_GetStringValue(obj(e, "input"));
        if (svc && in && strncmp(svc, "actuator-controller", 19) == 0 && strcmp(in, "TieRodCommand") == 0) {
            tc_misses += num(e, "misses");
            tc_cycles += num(e, "cycles");
        }
    }
    check(misses > 0, "the monitor counted %.0f misses during the fault (controllers' TieRodCommand %.0f in %.0f "
                      "cycles)", misses, tc_misses, tc_cycles);
    for (int s = 0; s < 2; s++) /* otherwise the run shows nothing: the machine tripped them before */
        check(num(side[s], "state_before") == 10, "%s controller at 10 when the fault came (state %.0f)",
              s ? "right" : "left", num(side[s], "state_before"));
    if (netem_loss) {
        for (int s = 0; s < 2; s++)
            check(side[s] && num(side[s], "left_state10_after_ms") < 0, "%s controller stayed at 10 under loss",
                  s ? "right" : "left");
        double loss = num(f, "loss_pct") / 100.0;
        /* one sample in two directions: the command is lost on the way back (p) or its RackState
         * on the way out (p): up to ~2p; and the VM's own misses come on top */
        check(tc_cycles > 0 && tc_misses / tc_cycles > 0.3 * loss,
              "TieRodCommand misses at the controllers %.2f %% >= 0.3 x the %.1f %% loss", 100 * tc_misses / tc_cycles,
              100 * loss);
    } else if (!netem) {
        for (int s = 0; s < 2; s++) {
            double tl = num(side[s], "left_state10_after_ms"), tz = num(side[s], "zero_current_after_ms");
            double cl = num(side[s], "left_state10_after_cycles"), cz = num(side[s], "zero_current_after_cycles");
            check(tl >= 0, "%s controller left state 10 %.1f ms (%.0f cycles) after the fault", s ? "right" : "left",
                  tl, cl);
            /* in cycles, not wall-clock: stale limit + ramp steps, plus the cycles between the last
             * target that left the dead service and the injection as seen by rig-sim's clock */
            double bound = 1e3 * (stale_s + ramp_s) + 100.0;
            /* a starved recorder may hold nothing of the ramp: then the first command it did record
             * after the hole must already be the safe one (zero current, not 10) */
            double hole = num(side[s], "unrecorded_cycles_after_fault");
            int in_hole = tz >= 0 && tz == tl && hole >= bound;
            check(tz >= 0 && cz >= 0 && (cz <= bound || in_hole),
                  "%s controller at zero current %.0f cycles (%.1f ms) after the fault (stale %.0f + ramp %.0f "
                  "cycles; bound %.0f%s)", s ? "right" : "left", cz, tz, stale_s * 1e3, ramp_s * 1e3, bound,
                  in_hole ? "; the recording has a hole there, zero by its end" : "");
        }
    }
    if (delay_fault) {
        /* the same RackState sample (rig-sim's stamp to arrival) at the gateway, across the vehicle
         * link (delayed once, into the vehicle host), and at a controller on the rig host. The
         * latencies are of the whole armed run, the fault a part of it: the samples of the fault are
         * the top of the crossing hop's distribution, so its p99 is one of them (delay plus up to the
         * jitter) while the fault lasts over 2 % of the run, and its p50 is not while the fault lasts
         * under 40 % (the delay ended with it). Against the same-host hop's p50: its p99 is the
         * machine's stalls (10 ms and more at a load of 13 here), not a baseline */
        const cJSON *lat = obj(root, "latency_us");
        const cJSON *cross = obj(lat, "RackState@vehicle-gateway");
        const cJSON *same = obj(lat, "RackState@actuator-controller/L");
        const char *same_name = "RackState@actuator-controller/L";
        if (!same) {
            same = obj(lat, "RigSensors@rack-fusion");
            same_name = "RigSensors@rack-fusion";
        }
        double delay_us = num(f, "delay_ms") * 1e3, jitter_us = num(f, "jitter_ms") * 1e3;
        double frac = num(f, "fault_for_s") / num(root, "duration_s");
        const char *method = cJSON_GetStringValue(obj(f, "method"));
        printf("delay by: %s\n", method ? method : "?");
        printf("RackState@vehicle-gateway p50/p99/max %.0f/%.0f/%.0f us, %s %.0f/%.0f/%.0f us; fault %.1f s of "
               "%.1f s armed (%.0f %%)\n", num(cross, "p50"), num(cross, "p99"), num(cross, "max"), same_name,
               num(same, "p50"), num(same, "p99"), num(same, "max"), num(f, "fault_for_s"), num(root, "duration_s"),
               100 * frac);
        double d99 = num(cross, "p99") - num(same, "p50"), d50 = num(cross, "p50") - num(same, "p50");
        check(cross && same && frac > 0.02 && d99 >= delay_us - 500.0,
              "the vehicle link delays: RackState p99 across it %.0f us above the same-host hop's p50 (>= delay %.0f "
              "- 500 us; jitter %.0f us)", d99, delay_us, jitter_us);
        if (frac < 0.4)
            check(cross && same && d50 < delay_us - 500.0,
                  "the delay ended with the fault: RackState p50 across the link %.0f us above the same-host hop's "
                  "(< delay %.0f - 500 us)", d50, delay_us);
        /* during the fault (the monitor's counts at its start and end): the jitter reorders cycles
         * T = 1 ms apart when one's draw exceeds the next one's by more than T: for independent
         * uniform draws in [-J, J] that is P = (2J - T)^2 / (8 J^2) (J >= T/2; 1/8 for J = 1 ms), and
         * each reordered cycle is a miss (the newer sample first, the older one then rejected). The
         * excess over the same sample's miss rate at a controller on the rig host (the machine's own)
         * must be at least half of that */
        double x_miss = 0, x_cyc = 0, s_miss = 0, s_cyc = 0;
        cJSON_ArrayForEach(e, md)
        {
            const char *svc = cJSON_GetStringValue(obj(e, "service"));
            const char *in = cJSON_GetStringValue(obj(e, "input"));
            if (!svc || !in || strcmp(in, "RackState") != 0)
                continue;
            if (strcmp(svc, "vehicle-gateway") == 0) {
                x_miss += num(e, "misses");
                x_cyc += num(e, "cycles");
            } else if (strncmp(svc, "actuator-controller", 19) == 0) {
                s_miss += num(e, "misses");
                s_cyc += num(e, "cycles");
            }
        }
        double xr = x_cyc > 0 ? x_miss / x_cyc : 0, sr = s_cyc > 0 ? s_miss / s_cyc : 0;
        const double period_us = 1000.0;
        double p_reorder = jitter_us >= period_us / 2
                               ? (2 * jitter_us - period_us) * (2 * jitter_us - period_us) / (8 * jitter_us * jitter_us)
                               : 0.0;
        check(jitter_us <= 0 || (x_miss > 0 && xr - sr >= 0.5 * p_reorder),
              "misses reported across the link during the fault: gateway's RackState %.0f in %.0f cycles (%.1f %%), "
              "controllers' (same host) %.0f in %.0f (%.2f %%): excess %.1f %% >= half the %.1f %% of cycles the "
              "jitter reorders", x_miss, x_cyc, 100 * xr, s_miss, s_cyc, 100 * sr, 100 * (xr - sr), 100 * p_reorder);
    }
    const cJSON *rec = obj(f, "recording");
    double gaps = num(rec, "seq_gaps_total");
    check(rec && !isnan(gaps), "the recording kept %.0f rows and records %.0f lost samples", num(rec, "rows"), gaps);
    if (!netem && strstr(spec, "recorder") == NULL) {
        const cJSON *lg = obj(rec, "largest_gap_cycles");
        double worst = 0;
        cJSON_ArrayForEach(e, lg) if (e->valuedouble > worst) worst = e->valuedouble;
        check(worst > 0, "the gap of the fault is in the recording (largest %.0f cycles)", worst);
    }
    /* recovered: both controllers reported 10 again, or the recording shows them back at 10 after
     * the re-arm (the run may end before the next 1 Hz status) */
    double back_l = num(side[0], "back_to_10_after_rearm_ms"), back_r = num(side[1], "back_to_10_after_rearm_ms");
    check(num(f, "recovered_after_s") >= 0 || (back_l >= 0 && back_r >= 0),
          "the stack recovered %.1f s after the fault ended (%.0f re-arms; in the recording L %.0f ms, R %.0f ms "
          "after the re-arm)", num(f, "recovered_after_s"), num(f, "rearms"), back_l, back_r);
    cJSON_Delete(root);
    return failures ? 1 : 0;
}

/* epsil bench floor --hosts FILE --compose: the bare chain on the layout's route (rig -> vehicle
 * -> rig by UDP between the namespaces) beside the bare loop: every token of stage 0 reaches both
 * later stages (the bridge loses nothing unloaded, and the stall count is the loop's business),
 * a token's age only grows down the route and a UDP hop between namespaces takes time, and the
 * namespaces are gone afterwards. */
static int scenario_floor(int argc, char **argv)
{
    const char *epsil = arg(argc, argv, "--epsil", NULL), *hosts = arg(argc, argv, "--hosts", NULL);
    const char *dur = arg(argc, argv, "--duration", "3");
    char json[256];
    snprintf(json, sizeof json, "/tmp/epsil-netns-floor-%d.json", (int)getpid());
    ns_tag = "bf";
    /* the vehicle stage spins 200 us per token, as the vehicle host's services compute and send */
    char *av[] = { (char *)epsil, "bench", "floor", "--hosts", (char *)hosts, "--compose", "--duration", (char *)dur,
                   "--fifo", "10", "--work-us", "200", "--json", json, NULL };
    pid_t pid;
    cJSON *root = run_up(av, &pid);
    unlink(json);
    const cJSON *runs = obj(root, "runs");
    check(cJSON_GetArraySize(runs) >= 1, "%d scheduling classes measured", cJSON_GetArraySize(runs));
    const cJSON *run;
    cJSON_ArrayForEach(run, runs)
    {
        const cJSON *c = obj(run, "bare_chain");
        const cJSON *tr = obj(c, "transport");
        check(cJSON_IsString(tr) && strcmp(tr->valuestring, "udp") == 0 && num(c, "stages") == 3,
              "%s: the chain is 3 stages by UDP (rig -> vehicle -> rig)", cJSON_GetStringValue(obj(run, "scheduling")));
        double cycles = num(c, "stage0_cycles");
        double age_prev = 0;
        const cJSON *d;
        cJSON_ArrayForEach(d, obj(c, "depths"))
        {
            check(cycles > 1000 && num(d, "samples") == cycles, "  hop %.0f: %.0f tokens of stage 0's %.0f cycles",
                  num(d, "hops"), num(d, "samples"), cycles);
            /* a token leaves stage 1 at least 200 us after it came (its spin): every age at stage 2
             * is the one at stage 1 + 200 us or more, so is the median, to within the
             * histogram's bin (under 10 %) */
            double least = num(d, "hops") >= 2 ? 0.9 * (age_prev + 200.0) : age_prev;
            check(num(d, "age_p50_us") > least, "  hop %.0f: age p50 %.0f us, after the hop before (%.0f us%s)",
                  num(d, "hops"), num(d, "age_p50_us"), age_prev, num(d, "hops") >= 2 ? " + 200 us of spin" : "");
            age_prev = num(d, "age_p50_us");
        }
    }
    cJSON_Delete(root);
    return failures ? 1 : 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: netns_test layout|fault|floor ...\n");
        return 2;
    }
    const char *epsil = arg(argc, argv, "--epsil", NULL), *hosts = arg(argc, argv, "--hosts", NULL);
    if (!epsil || access(epsil, X_OK) != 0 || !hosts || access(hosts, R_OK) != 0) {
        printf("skip: epsil (%s) or hosts file (%s) missing\n", epsil ? epsil : "-", hosts ? hosts : "-");
        return 77;
    }
    if (!can_netns()) {
        printf("skip: network namespaces need root and iproute2\n");
        return 77;
    }
    if (strcmp(argv[1], "layout") == 0)
        return scenario_layout(argc, argv);
    if (strcmp(argv[1], "fault") == 0)
        return scenario_fault(argc, argv);
    if (strcmp(argv[1], "floor") == 0)
        return scenario_floor(argc, argv);
    fprintf(stderr, "netns_test: unknown scenario %s\n", argv[1]);
    return 2;
}
