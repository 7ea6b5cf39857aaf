/* epsil up: start RouDi (shm) and every service on this host (or on a hosts layout in network
 * namespaces), arm, run a manoeuvre with a live progress line, stop everything, summarise (misses
 * per topic, latency per hop, force tracking, recording) and optionally write the summary as JSON.
 * The options go to the supervisor's run (supervise/up.h), which cleans up on failure and on
 * Ctrl-C too, and its report. */
#include <getopt.h>
#include <time.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "dashboard/dashboard.h"
#include "supervise/netns.h"
#include "supervise/spawn.h"
#include "supervise/up.h"
#include "tools/epsil.h"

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
               "                  A --fault on a service hits its whole process\n"
               "  --max-miss-ratio R  the worst input's miss rate over the bare loop's the verdict allows\n"
               "                  (default 1.5 with --floor, else not judged; 0: not judged)\n"
               "  --allow-trip    a controller's trip is a reason, not the verdict (implied by --fault)\n"
               "  --dashboard[=PORT] the live dashboard on http://127.0.0.1:PORT (default 8160) during the\n"
               "                  run (epsil dashboard --help); with --run-dir it links the recording\n"
               "                  and the plots after the run and stays up 10 s for the page to fetch them\n"
               "  --settle-cycles N  eq. 19's settled window starts N cycles after the arm ramp (the FSM's\n"
               "                  walk to 10 and the fade-in; default %d); the whole run's figure beside it\n"
               "One run per host and domain: a second epsil up on the same domain (or any second shm run,\n"
               "which would share RouDi) is refused naming the first (locks in $EPSIL_LOCK_DIR or /tmp).\n"
               "The summary ends with one verdict (also \"verdict\" and \"reasons\" in the JSON); exit status:\n"
               "  0 pass, 3 tripped (a controller left 10 on a failed check), 4 no-cycles (a service ran\n"
               "  none), 5 misses-over-target, 6 refused (another run), 130 interrupted, 1 error, 2 usage\n",
            EPSIL_UP_SETTLE_CYCLES);
}

/* 0, 1 (--help), 2 (bad options, said) */
static int parse(int argc, char **argv, epsil_up_opts *o, int *cleanup, int *dash_port)
{
    epsil_up_opts_init(o);
    *cleanup = 0;
    *dash_port = 0;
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
        { "cpu", required_argument, 0, 'U' },      { "max-miss-ratio", required_argument, 0, 'M' },
        { "allow-trip", no_argument, 0, 'T' },     { "settle-cycles", required_argument, 0, 'S' },
        { "dashboard", optional_argument, 0, 'D' },
        { 0, 0, 0, 0 },
    };
    optind = 1;
    int c;
    char *end;
    while ((c = getopt_long(argc, argv, "p:m:t:j:d:c:r:nR:hH:CF:A:B:LU:M:TS:", lo, NULL)) != -1) {
        switch (c) {
        case 'p': o->profile = optarg; break;
        case 'H': o->hosts = optarg; break;
        case 'C': *cleanup = 1; break;
        case 'L': o->floor = 1; break;
        case 'Q': o->floor = 2; break;
        case 'K': o->compose = 1; break;
        case 'F': {
            epsil_error err = { 0 };
            if (epsil_fault_parse(optarg, &o->fault, &err) < 0) {
                fprintf(stderr, "epsil up: %s\n", err.msg);
                return 2;
            }
            break;
        }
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
        case 'M':
            o->max_miss_ratio = strtod(optarg, &end);
            if (*end || end == optarg || !(o->max_miss_ratio >= 0)) {
                fprintf(stderr, "epsil up: --max-miss-ratio %s: expected a ratio >= 0\n", optarg);
                return 2;
            }
            break;
        case 'T': o->allow_trip = 1; break;
        case 'D': {
            long v = optarg ? strtol(optarg, &end, 10) : 8160;
            if ((optarg && (*end || end == optarg)) || v < 1 || v > 65535) {
                fprintf(stderr, "epsil up: --dashboard=%s: expected a TCP port 1..65535\n", optarg);
                return 2;
            }
            *dash_port = (int)v;
            break;
        }
        case 'S': {
            long v = strtol(optarg, &end, 10);
            if (*end || end == optarg || v < 0 || v > 100000000) {
                fprintf(stderr, "epsil up: --settle-cycles %s: expected cycles >= 0\n", optarg);
                return 2;
            }
            o->settle_cycles = (int)v;
            break;
        }
        case 'm': o->manoeuvre = optarg; break;
        case 't':
            o->duration_s = strtod(optarg, &end);
            if (*end || end == optarg || !(o->duration_s > 0 && o->duration_s <= EPSIL_UP_MAX_DURATION_S)) {
                fprintf(stderr, "epsil up: --duration %s: expected seconds in (0, %.0f]\n", optarg,
                        EPSIL_UP_MAX_DURATION_S);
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
        case 'R':
            o->rt_priority = (int)strtol(optarg, &end, 10);
            if (*end || end == optarg || o->rt_priority < 0 || o->rt_priority > 99) {
                fprintf(stderr, "epsil up: --rt-priority %s: expected a priority 0..99\n", optarg);
                return 2;
            }
            break;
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

/* The dashboard beside the run: one more subscriber in this process, on the net configuration
 * (no RouDi client of its own); NULL when not asked for or when it cannot start (said). */
static epsil_dashboard *dashboard_start(epsil_up_opts *o, int port)
{
    if (!port)
        return NULL;
    if (o->domain < 0) /* as the run would pick it (supervise/up.c), so the page shows this run */
        o->domain = 20 + (int)(getpid() % 200);
    epsil_dashboard_opts dopt;
    epsil_dashboard_defaults(&dopt);
    dopt.profile_name = o->profile;
    dopt.domain = o->domain;
    dopt.port = port;
    dopt.net_participant = 1;
    dopt.run_dir = o->run_dir;
    dopt.analyze = o->run_dir != NULL;
    epsil_dashboard *dash = NULL;
    epsil_error err = { 0 };
    if (epsil_dashboard_start(&dopt, &dash, &err) < 0) {
        fprintf(stderr, "epsil up: --dashboard: %s (the run goes on without it)\n", err.msg);
        return NULL;
    }
    fprintf(stderr, "epsil up: dashboard at %s\n", epsil_dashboard_url(dash));
    return dash;
}

/* After the summary: the page gets the recording's and the plots' links, 10 s to fetch them. */
static void dashboard_end(epsil_dashboard *dash, const epsil_up_opts *o)
{
    if (!dash)
        return;
    epsil_dashboard_run_ended(dash);
    for (int i = 0; o->run_dir && i < 100 && !epsil_dashboard_links_ready(dash); i++)
        nanosleep(&(struct timespec){ 0, 100000000L }, NULL);
    if (o->run_dir)
        nanosleep(&(struct timespec){ 10, 0 }, NULL);
    epsil_dashboard_stop(dash);
}

int epsil_cmd_up(int argc, char **argv)
{
    epsil_up_opts o;
    int cleanup, dash_port;
    int prc = parse(argc, argv, &o, &cleanup, &dash_port);
    if (prc)
        return prc == 1 ? 0 : 2;
    if (cleanup) {
        int n = epsil_netns_cleanup_all(1);
        printf("epsil up: %d leftover namespace%s removed\n", n, n == 1 ? "" : "s");
        return 0;
    }
    epsil_dashboard *dash = dashboard_start(&o, dash_port);
    epsil_up *run = NULL;
    int rc = epsil_up_run(&o, &run);
    if (run) {
        rc = epsil_up_report(run, NULL);
        epsil_up_free(run);
    }
    dashboard_end(dash, &o);
    return rc;
}
