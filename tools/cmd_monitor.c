/* epsil monitor: live table of a running stack from its ServiceStatus (1 Hz): per service its cycle
 * rate, state, CPU and memory; per input its sample rate, latency p50/p99/max, deadline misses
 * (app monitor and DDS) and seq gaps, with the change over the last interval. */
#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include "core/clock.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/status.h"
#include "tools/epsil.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil monitor [--profile shm|net] [--domain N] [--interval S] [--count N]\n"
               "Live table of every service's cycle rate and each input's rate, latency and misses,\n"
               "from their ServiceStatus. --count N: print N tables and exit (default: until Ctrl-C).\n"
               "The domain is the one epsil up printed (epsil up --domain N to choose it).\n");
}

static void table(FILE *f, const epsil_status_set *cur, const epsil_status_set *prev, double dt_s, int64_t now)
{
    fprintf(f, "%-22s %-20s %8s %8s %7s %7s %7s %8s %8s %8s %8s %8s %5s\n", "service", "input", "rate/s", "total",
            "miss", "dmiss", "gaps", "p50 us", "p99 us", "max us", "hop50 us", "hop99 us", "state");
    for (int i = 0; i < cur->n; i++) {
        const epsil_ServiceStatus *st = &cur->st[i];
        const epsil_ServiceStatus *pv = epsil_status_set_find(prev, st->service, st->instance);
        if (pv && pv->uptime_s > st->uptime_s)
            pv = NULL; /* restarted */
        char lab[48];
        if (strcmp(st->service, "actuator-controller") == 0)
            snprintf(lab, sizeof lab, "%s/%c", st->service, st->instance ? 'R' : 'L');
        else if (st->instance)
            snprintf(lab, sizeof lab, "%s#%u", st->service, (unsigned)st->instance);
        else
            snprintf(lab, sizeof lab, "%s", st->service);
        double age = (double)(now - cur->rx_ns[i]) * 1e-9;
        double rate = pv && dt_s > 0 ? (double)(st->cycles - pv->cycles) / dt_s : 0.0;
        fprintf(f, "%-22s %-20s %8.0f %8llu %7s %7s %7s %8s %8s %8s %8s %8s %5u%s\n", lab, "(cycles)", rate,
                (unsigned long long)st->cycles, "", "", "", "", "", "", "", "", (unsigned)st->state,
                age > 2.5 ? "  STALE" : "");
        for (uint32_t j = 0; j < st->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
            const epsil_InputStatus *in = &st->inputs[j];
            const epsil_InputStatus *pin = pv && j < pv->n_inputs ? &pv->inputs[j] : NULL;
            double r = pin && dt_s > 0 ? (double)(in->samples - pin->samples) / dt_s : 0.0;
            char miss[24], dmiss[24], gaps[24];
            snprintf(miss, sizeof miss, "%llu", (unsigned long long)in->deadline_misses);
            snprintf(dmiss, sizeof dmiss, "%llu", (unsigned long long)in->dds_deadline_misses);
            snprintf(gaps, sizeof gaps, "%llu", (unsigned long long)in->seq_gaps);
            fprintf(f, "%-22s %-20s %8.0f %8llu %7s %7s %7s %8.1f %8.1f %8.1f %8.1f %8.1f\n", "", in->topic, r,
                    (unsigned long long)in->samples, miss, dmiss, gaps, in->latency_p50_us, in->latency_p99_us,
                    in->latency_max_us, in->hop_p50_us, in->hop_p99_us);
        }
    }
    fflush(f);
}

int epsil_cmd_monitor(int argc, char **argv)
{
    const char *profile_name = "shm";
    int domain = 0;
    double interval_s = 1.0;
    long count = -1;
    static const struct option lo[] = {
        { "profile", required_argument, 0, 'p' }, { "domain", required_argument, 0, 'd' },
        { "interval", required_argument, 0, 'i' }, { "count", required_argument, 0, 'n' },
        { "help", no_argument, 0, 'h' },          { 0, 0, 0, 0 },
    };
    optind = 1;
    int c;
    char *end;
    while ((c = getopt_long(argc, argv, "p:d:i:n:h", lo, NULL)) != -1) {
        switch (c) {
        case 'p': profile_name = optarg; break;
        case 'd':
            domain = (int)strtol(optarg, &end, 10);
            if (*end || domain < 0 || domain > 232) {
                fprintf(stderr, "epsil monitor: --domain %s: expected 0..232\n", optarg);
                return 2;
            }
            break;
        case 'i':
            interval_s = strtod(optarg, &end);
            if (*end || interval_s < 0.1) {
                fprintf(stderr, "epsil monitor: --interval %s: expected seconds >= 0.1\n", optarg);
                return 2;
            }
            break;
        case 'n': count = strtol(optarg, &end, 10); break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    epsil_error err = { 0 };
    epsil_profile prof;
    if (epsil_profile_parse(profile_name, &prof, &err) < 0) {
        fprintf(stderr, "epsil monitor: %s\n", err.msg);
        return 2;
    }
    sigset_t set, old;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigprocmask(SIG_BLOCK, &set, &old);
    int sigfd = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
    /* ServiceStatus travels over UDP under both profiles: no need to be a RouDi client */
    dds_entity_t pp = epsil_participant_create(EPSIL_PROFILE_NET, domain, &err);
    if (pp < 0) {
        fprintf(stderr, "epsil monitor: %s\n", err.msg);
        close(sigfd);
        sigprocmask(SIG_SETMASK, &old, NULL);
        return 1;
    }
    dds_entity_t rd = epsil_reader_create(pp, prof, EPSIL_T_SERVICE_STATUS, &err);
    if (rd < 0) {
        fprintf(stderr, "epsil monitor: %s\n", err.msg);
        dds_delete(pp);
        close(sigfd);
        sigprocmask(SIG_SETMASK, &old, NULL);
        return 1;
    }
    int tty = isatty(1);
    epsil_status_set cur, prev;
    epsil_status_set_init(&cur);
    epsil_status_set_init(&prev);
    int64_t t_prev = epsil_now_ns();
    long printed = 0;
    int rc = 0;
    for (;;) {
        int64_t t_next = epsil_now_ns() + (int64_t)(interval_s * 1e9);
        int stop = 0;
        while (epsil_now_ns() < t_next) {
            epsil_status_set_poll(&cur, rd, epsil_now_ns());
            struct signalfd_siginfo si;
            if (read(sigfd, &si, sizeof si) == (ssize_t)sizeof si) {
                stop = 1;
                break;
            }
            epsil_nap(50000000LL);
        }
        if (stop)
            break;
        int64_t now = epsil_now_ns();
        if (tty)
            printf("\033[H\033[2J");
        printf("epsil monitor: profile %s, domain %d, %d service(s)\n", profile_name, domain, cur.n);
        if (cur.n == 0)
            printf("  (no ServiceStatus yet: is a stack running on domain %d with profile %s?)\n", domain, profile_name);
        else
            table(stdout, &cur, &prev, (double)(now - t_prev) * 1e-9, now);
        prev = cur;
        t_prev = now;
        if (count > 0 && ++printed >= count)
            break;
    }
    if (count > 0 && cur.n == 0)
        rc = 1;
    dds_delete(pp);
    close(sigfd);
    sigprocmask(SIG_SETMASK, &old, NULL);
    return rc;
}
