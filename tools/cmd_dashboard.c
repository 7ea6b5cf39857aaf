/* epsil dashboard: the live web view of a running stack (dashboard/dashboard.h) until Ctrl-C,
 * or --for S seconds. */
#include <getopt.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include "core/clock.h"
#include "dashboard/dashboard.h"
#include "dds/endpoint.h"
#include "tools/epsil.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil dashboard [--profile shm|net] [--domain N] [--port P] [--bind ADDR]\n"
               "                       [--run-dir DIR] [--no-plots] [--bin S] [--udp] [--for S]\n"
               "Live strip charts of a running stack in a web browser: wheel angle and torque, tie-rod\n"
               "target against load cell per side with the eq. 19 error, rack position, speed, lateral\n"
               "acceleration, FSM state per side, per-topic misses and latency, the verdict so far.\n"
               "Its own best-effort readers: it never writes, never holds a writer up, and the recording\n"
               "keeps every sample whatever the page shows.\n"
               "  --profile P   the stack's profile (default shm)\n"
               "  --domain N    the stack's DDS domain (the one epsil up printed)\n"
               "  --port P      HTTP port (default 8160), on --bind ADDR (default 127.0.0.1)\n"
               "  --run-dir DIR the run's directory (epsil up --run-dir): after the run, links to its\n"
               "                recording and the analysis plots (made into DIR/plots unless --no-plots)\n"
               "  --bin S       display bin (default 0.02 s: each keeps min and max of its cycles)\n"
               "  --udp         under shm, read over loopback UDP instead of iceoryx: no RouDi client\n"
               "                to outlive RouDi, but the writers serialise one more copy per sample\n"
               "  --for S       exit after S seconds (default: until Ctrl-C)\n");
}

static int parse(int argc, char **argv, epsil_dashboard_opts *o, double *for_s)
{
    static const struct option lo[] = {
        { "profile", required_argument, 0, 'p' }, { "domain", required_argument, 0, 'd' },
        { "port", required_argument, 0, 'P' },    { "bind", required_argument, 0, 'b' },
        { "run-dir", required_argument, 0, 'r' }, { "no-plots", no_argument, 0, 'n' },
        { "bin", required_argument, 0, 'B' },     { "for", required_argument, 0, 'f' },
        { "udp", no_argument, 0, 'u' },
        { "help", no_argument, 0, 'h' },          { 0, 0, 0, 0 },
    };
    optind = 1;
    int c;
    char *end = NULL;
    while ((c = getopt_long(argc, argv, "p:d:P:b:r:nB:f:uh", lo, NULL)) != -1) {
        switch (c) {
        case 'p': o->profile_name = optarg; break;
        case 'd': o->domain = (int)strtol(optarg, &end, 10); if (*end || o->domain < 0 || o->domain > 232) goto bad; break;
        case 'P': o->port = (int)strtol(optarg, &end, 10); if (*end || o->port < 1 || o->port > 65535) goto bad; break;
        case 'b': o->bind = optarg; break;
        case 'r': o->run_dir = optarg; break;
        case 'n': o->analyze = 0; break;
        case 'u': o->net_participant = 1; break;
        case 'B': o->bin_s = strtod(optarg, &end); if (*end || o->bin_s < 0.001 || o->bin_s > 1.0) goto bad; break;
        case 'f': *for_s = strtod(optarg, &end); if (*end || *for_s <= 0) goto bad; break;
        case 'h': usage(stdout); return 1;
        default: usage(stderr); return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "epsil dashboard: unexpected argument '%s'\n", argv[optind]);
        return 2;
    }
    return 0;
bad:
    for (const struct option *p = lo; p->name; p++)
        if (p->val == c)
            fprintf(stderr, "epsil dashboard: --%s %s: out of range\n", p->name, optarg);
    return 2;
}

int epsil_cmd_dashboard(int argc, char **argv)
{
    epsil_dashboard_opts o;
    epsil_dashboard_defaults(&o);
    o.analyze = 1;
    double for_s = 0;
    int prc = parse(argc, argv, &o, &for_s);
    if (prc)
        return prc == 1 ? 0 : prc;
    sigset_t set, old;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigprocmask(SIG_BLOCK, &set, &old);
    int sigfd = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
    epsil_error err = { 0 };
    epsil_dashboard *d = NULL;
    if (epsil_dashboard_start(&o, &d, &err) < 0) {
        fprintf(stderr, "epsil dashboard: %s\n", err.msg);
        close(sigfd);
        sigprocmask(SIG_SETMASK, &old, NULL);
        return 1;
    }
    printf("epsil dashboard: %s (profile %s, domain %d)\n", epsil_dashboard_url(d), o.profile_name, o.domain);
    fflush(stdout);
    int64_t t_end = for_s > 0 ? epsil_now_ns() + (int64_t)(for_s * 1e9) : INT64_MAX;
    struct signalfd_siginfo si;
    while (epsil_now_ns() < t_end && read(sigfd, &si, sizeof si) != (ssize_t)sizeof si)
        epsil_nap(50000000LL);
    epsil_dashboard_stop(d);
    close(sigfd);
    sigprocmask(SIG_SETMASK, &old, NULL);
    return 0;
}
