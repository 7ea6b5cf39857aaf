/* epsil faults: a fault campaign. Each fault is one run of the supervisor's `epsil up` with that
 * fault (supervise/up.h: by default on the three-host layout in network namespaces), one after
 * the other in this process; the outcome is read from that run's summary (the controllers' time to state != 10 and to zero current from the
 * recording, the misses the monitor counted during the fault, the recorder's gaps, the time to
 * recover after the restart / SIGCONT / netem removal and the re-arm) and printed as a markdown
 * table (docs/faults.md's format).
 *   epsil faults [--hosts FILE] [--fault SPEC[@FOR_S]]... [--duration S] [--fault-at S] [--config FILE]
 *                [--rt-priority N] [--out-dir DIR] [--table FILE] */
#include <cjson/cJSON.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "supervise/spawn.h"
#include "supervise/up.h"
#include "tools/epsil.h"

#define MAX_FAULTS 32

static const char *const default_faults[] = {
    "netem:vehicle:loss=1@10", "netem:vehicle:delay=2,jitter=1@5", "kill:vehicle-gateway@2",
    "stop:vehicle-gateway@2",  "restart:vehicle-gateway@0",        "kill:shaper@2",
    "stop:rack-fusion@1",      "stop:recorder@2",                   NULL,
};

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil faults [--hosts FILE] [--fault SPEC[@FOR_S]]... [--duration S] [--fault-at S]\n"
               "                    [--config FILE] [--rt-priority N] [--out-dir DIR] [--table FILE]\n"
               "Runs `epsil up --fault SPEC` once per fault (SPEC as epsil up --help; @FOR_S: how long it\n"
               "lasts, default 2 s; @0 on kill: never restarted) and prints the table of faults tried and\n"
               "survived. Default: the three-host layout and the standard set (netem loss and delay on the\n"
               "vehicle host, SIGKILL/SIGSTOP/restart of vehicle-gateway, SIGKILL of shaper, SIGSTOP of\n"
               "rack-fusion, SIGSTOP of the recorder).\n"
               "Each run allows its trip (the fault causes it); the campaign ends with the first verdict that\n"
               "is not pass, as its exit status (epsil up --help: 4 no-cycles, 5 misses, 6 refused, 1 error),\n"
               "130 when interrupted, 0 when every run passed.\n");
}

static const char *opt(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 1; i + 1 < argc; i++)
        if (strcmp(argv[i], name) == 0)
            return argv[i + 1];
    return def;
}

static double num(const cJSON *o, const char *key)
{
    const cJSON *v = o ? cJSON_GetObjectItemCaseSensitive(o, key) : NULL;
    return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

static void ms(char *out, size_t n, double v)
{
    if (isnan(v) || v < 0)
        snprintf(out, n, "-");
    else
        snprintf(out, n, "%.0f", v);
}

/* one markdown row from a run's JSON */
static void row(FILE *f, const char *spec, double for_s, int rc, const cJSON *root)
{
    const cJSON *fj = root ? cJSON_GetObjectItemCaseSensitive(root, "fault") : NULL;
    const char *kind = fj ? cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(fj, "kind")) : NULL;
    const char *target = fj ? cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(fj, "service")) : NULL;
    if (!target && fj)
        target = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(fj, "host"));
    /* the monitor: misses during the fault, the three largest inputs */
    char mon[400] = "";
    const cJSON *md = fj ? cJSON_GetObjectItemCaseSensitive(fj, "misses_during_fault") : NULL;
    double total = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, md) total += num(e, "misses");
    size_t len = (size_t)snprintf(mon, sizeof mon, "%.0f misses", total);
    const cJSON *picked[3] = { NULL, NULL, NULL };
    for (int pick = 0; pick < 3; pick++) {
        const cJSON *best = NULL;
        double bm = 0;
        cJSON_ArrayForEach(e, md)
        {
            double m = num(e, "misses");
            int used = 0;
            for (int q = 0; q < pick; q++)
                used |= picked[q] == e;
            if (!used && m > bm) {
                bm = m;
                best = e;
            }
        }
        if (!best)
            break;
        picked[pick] = best;
        double cyc = num(best, "cycles");
        len += (size_t)snprintf(mon + len, sizeof mon - len, "%s %s@%s %.0f (%.2f %%)", pick ? "," : ";",
                                cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(best, "input")),
                                cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(best, "service")), bm,
                                cyc > 0 ? 100.0 * bm / cyc : NAN);
        if (len >= sizeof mon)
            break;
    }
    const cJSON *ctl = fj ? cJSON_GetObjectItemCaseSensitive(fj, "controllers") : NULL;
    const cJSON *l = ctl ? cJSON_GetObjectItemCaseSensitive(ctl, "left") : NULL;
    const cJSON *r = ctl ? cJSON_GetObjectItemCaseSensitive(ctl, "right") : NULL;
    char a[4][16];
    ms(a[0], sizeof a[0], num(l, "left_state10_after_ms"));
    ms(a[1], sizeof a[1], num(r, "left_state10_after_ms"));
    ms(a[2], sizeof a[2], num(l, "zero_current_after_ms"));
    ms(a[3], sizeof a[3], num(r, "zero_current_after_ms"));
    double rec = num(fj, "recovered_after_s");
    char recov[96];
    if (rc != 0)
        snprintf(recov, sizeof recov, "run failed (status %d)", rc);
    else if (isnan(rec) || rec < 0)
        snprintf(recov, sizeof recov, "not back at 10 by the end");
    else
        snprintf(recov, sizeof recov, "%.1f s (%s)", rec,
                 num(fj, "rearms") > 0 ? "re-armed" : "rode it out, no re-arm");
    const cJSON *recj = fj ? cJSON_GetObjectItemCaseSensitive(fj, "recording") : NULL;
    const cJSON *gaps = recj ? cJSON_GetObjectItemCaseSensitive(recj, "largest_gap_cycles") : NULL;
    double worst = 0;
    const char *wt = "";
    cJSON_ArrayForEach(e, gaps) if (e->valuedouble > worst)
    {
        worst = e->valuedouble;
        wt = e->string;
    }
    fprintf(f, "| %s (%.0f s) | %s | %s | L %s / R %s ms | L %s / R %s ms | %s | %.0f gaps, largest %.0f cycles (%s) |\n",
            kind ? kind : spec, for_s, target ? target : "?", mon, a[0], a[1], a[2], a[3], recov,
            num(recj, "seq_gaps_total"), worst, wt);
    fflush(f);
}

/* One fault's run: the supervisor's epsil up with it, its summary in *root (NULL when the run had
 * none). Returns the run's exit status. */
static int run_fault(const char *text, double for_s, int k, const char *hosts, double duration, double fault_at,
                     const char *config, int rt, const char *rundir, const char *json, cJSON **root)
{
    *root = NULL;
    epsil_up_opts o;
    epsil_up_opts_init(&o);
    epsil_error err = { 0 };
    if (epsil_fault_parse(text, &o.fault, &err) < 0) {
        fprintf(stderr, "epsil up: %s\n", err.msg);
        return 2;
    }
    if (hosts && strcmp(hosts, "none") != 0)
        o.hosts = hosts;
    else
        o.profile = "net";
    o.duration_s = duration;
    o.fault_at_s = fault_at;
    o.fault_for_s = for_s;
    o.run_dir = rundir;
    o.json = json;
    o.config = config;
    o.rt_priority = rt;
    o.domain = 20 + (int)((getpid() + k) % 200); /* a domain of its own per run */
    epsil_up *run = NULL;
    int rc = epsil_up_run(&o, &run);
    if (run) {
        rc = epsil_up_report(run, root);
        epsil_up_free(run);
    }
    return rc;
}

/* a number option of this command: 0, or 2 (said: expected WHAT) when it is not one in [lo, hi] */
static int num_opt(const char *name, const char *text, double lo, double hi, const char *what, double *v)
{
    char *end = NULL;
    *v = strtod(text, &end);
    if (end == text || *end || !(*v >= lo && *v <= hi)) {
        fprintf(stderr, "epsil faults: %s %s: expected %s\n", name, text, what);
        return 2;
    }
    return 0;
}

int epsil_cmd_faults(int argc, char **argv)
{
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        }
    const char *faults[MAX_FAULTS];
    int nf = 0;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--fault") == 0 && i + 1 < argc && nf < MAX_FAULTS)
            faults[nf++] = argv[++i];
        else if (argv[i][0] == '-' && i + 1 < argc)
            i++;
        else {
            fprintf(stderr, "epsil faults: unexpected argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if (nf == 0)
        for (int i = 0; default_faults[i]; i++)
            faults[nf++] = default_faults[i];
    const char *hosts = opt(argc, argv, "--hosts", EPSIL_SOURCE_ROOT "/deploy/hosts/three-hosts.ini");
    const char *config = opt(argc, argv, "--config", NULL);
    const char *table = opt(argc, argv, "--table", NULL);
    double duration, fault_at, rt;
    if (num_opt("--duration", opt(argc, argv, "--duration", "20"), 1e-9, EPSIL_UP_MAX_DURATION_S,
                "seconds in (0, 86400]", &duration) ||
        num_opt("--fault-at", opt(argc, argv, "--fault-at", "5"), 0, 1e9, "seconds >= 0", &fault_at) ||
        num_opt("--rt-priority", opt(argc, argv, "--rt-priority", "0"), 0, 99, "a priority 0..99", &rt))
        return 2;
    char outdir[PATH_MAX];
    const char *od = opt(argc, argv, "--out-dir", NULL);
    if (od)
        snprintf(outdir, sizeof outdir, "%s", od);
    else {
        time_t now = time(NULL);
        struct tm tm;
        localtime_r(&now, &tm);
        char stamp[32];
        strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
        snprintf(outdir, sizeof outdir, "runs/faults-%s", stamp);
    }
    int mk = epsil_mkdir_p(outdir);
    if (mk < 0) {
        fprintf(stderr, "epsil faults: cannot create %s: %s\n", outdir, strerror(-mk));
        return 1;
    }
    FILE *tf = table ? fopen(table, "w") : NULL;
    if (table && !tf) {
        fprintf(stderr, "epsil faults: cannot write %s: %s\n", table, strerror(errno));
        return 1;
    }
    static const char *const head =
        "| fault | host/service | what the monitor showed during the fault | left state 10 after | zero "
        "current after | recovery after the fault ended | recording |\n"
        "|---|---|---|---|---|---|---|\n";
    cJSON *roots[MAX_FAULTS] = { 0 };
    int rcs[MAX_FAULTS];
    double fors[MAX_FAULTS];
    int done = 0;
    for (int k = 0; k < nf; k++, done++) {
        char spec[160];
        snprintf(spec, sizeof spec, "%s", faults[k]);
        double for_s = 2.0;
        char *at = strrchr(spec, '@');
        if (at) {
            *at = 0;
            for_s = atof(at + 1);
        }
        fors[k] = for_s;
        char rundir[PATH_MAX + 32], json[PATH_MAX + 64];
        snprintf(rundir, sizeof rundir, "%s/%02d", outdir, k);
        snprintf(json, sizeof json, "%s/%02d.json", outdir, k);
        printf("epsil faults: [%d/%d] %s for %g s (run dir %s)\n", k + 1, nf, spec, for_s, rundir);
        fflush(stdout);
        fflush(stderr);
        rcs[k] = run_fault(spec, for_s, k, hosts, duration, fault_at, config, (int)rt, rundir, json, &roots[k]);
        if (rcs[k] == 130) { /* Ctrl-C: the campaign ends with this run */
            done++;
            break;
        }
    }
    FILE *outs[2] = { stdout, tf };
    for (int w = 0; w < 2; w++) {
        if (!outs[w])
            continue;
        fprintf(outs[w], "\n%s", head);
        for (int k = 0; k < done; k++) {
            char spec[160];
            snprintf(spec, sizeof spec, "%s", faults[k]);
            row(outs[w], spec, fors[k], rcs[k], roots[k]);
        }
    }
    if (tf)
        fclose(tf);
    /* the campaign's verdict: the first run's that did not pass (each run allows its trip) */
    int first = 0;
    const char *why = "every fault's run passed";
    for (int k = 0; k < done; k++) {
        if (rcs[k] != 0 && !first) {
            first = rcs[k];
            cJSON *vj = roots[k] ? cJSON_GetObjectItem(roots[k], "verdict") : NULL;
            why = cJSON_IsString(vj) ? vj->valuestring : "error";
            printf("epsil faults: verdict %s (exit %d) from fault %d, %s\n", why, first, k + 1, faults[k]);
        }
        cJSON_Delete(roots[k]);
    }
    if (!first)
        printf("epsil faults: verdict pass (exit 0): %s\n", why);
    return done < nf ? 130 : first;
}
