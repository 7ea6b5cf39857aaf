/* epsil-compose: several services in one process, each on its own thread with its own
 * participant, exactly as their own executables run them (the same main, built in with
 * -DEPSIL_SVC_MAIN=epsil_NAME_main). They still talk over DDS topics: the recorder, the monitor
 * and services in other processes see the same data and statuses. What changes is the hop
 * between two hosted services: Cyclone delivers a sample to a reader in the same process in the
 * writer's own thread, so with step on arrival (dds/service.h) a cycle runs down the hosted
 * services without a thread wake-up per hop (docs/timing.md, "One process per host").
 *
 * --profile shm runs the hosted participants on the net profile: Cyclone 0.10 sends a sample of
 * an iceoryx writer to every reader through iceoryx, also to the readers in its own process, and
 * then skips its in-process path (dds_write.c, deliver_data: "suppress_local_delivery"), so each
 * hosted hop would wake the iceoryx listener thread again. Readers in other processes (the
 * recorder, the monitor) get the samples over UDP on loopback instead of shared memory.
 *
 *   epsil-compose [--config F] [--profile shm|net] [--domain N] [--rt-priority N] [--cpu N]
 *                 [--lockstep] [--manoeuvre NAME] [--duration S] SERVICE...
 *   SERVICE: rig-sim | rack-fusion | vehicle-gateway | shaper | actuator-controller-left |
 *            actuator-controller-right
 *
 * The services start one after the other, rig-sim last (each parses its arguments and creates its endpoints
 * before the next starts: getopt and setenv are not thread-safe) and this thread takes SIGTERM
 * and SIGINT for all of them: it makes the stop eventfd readable and every service ends as it
 * would on the signal. A service that ends on its own (an error, or RunControl stop) ends the
 * others too: the process is the unit that systemd or epsil up restarts. */
#include <errno.h>
#include <getopt.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include "core/notify.h"

int epsil_rig_sim_main(int argc, char **argv);
int epsil_rack_fusion_main(int argc, char **argv);
int epsil_vehicle_gateway_main(int argc, char **argv);
int epsil_shaper_main(int argc, char **argv);
int epsil_actuator_controller_main(int argc, char **argv);

typedef int (*svc_main_fn)(int, char **);

static const struct {
    const char *name, *side;
    svc_main_fn fn;
    int manoeuvre; /* takes --manoeuvre / --duration */
} known[] = {
    { "rig-sim", NULL, epsil_rig_sim_main, 0 },
    { "rack-fusion", NULL, epsil_rack_fusion_main, 0 },
    { "vehicle-gateway", NULL, epsil_vehicle_gateway_main, 1 },
    { "shaper", NULL, epsil_shaper_main, 0 },
    { "actuator-controller-left", "left", epsil_actuator_controller_main, 0 },
    { "actuator-controller-right", "right", epsil_actuator_controller_main, 0 },
};
#define N_KNOWN (sizeof known / sizeof known[0])
#define MAX_ARGS 40
#define READY_TIMEOUT_MS 60000

typedef struct hosted {
    int kind;
    char *argv[MAX_ARGS];
    int argc;
    char fdbuf[2][16];
    int ready_fd;  /* the service writes 1 once ready; this thread adds 2 when its main returned */
    int done_fd;   /* shared: each returning service adds 1 */
    int rc;
    pthread_t th;
    int started;
} hosted;

static void *run_hosted(void *arg)
{
    hosted *h = arg;
    h->rc = known[h->kind].fn(h->argc, h->argv);
    uint64_t two = 2, one = 1;
    if (write(h->ready_fd, &two, sizeof two) < 0 || write(h->done_fd, &one, sizeof one) < 0)
        fprintf(stderr, "epsil-compose: %s: cannot report its end: %s\n", known[h->kind].name, strerror(errno));
    return NULL;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil-compose [--config FILE] [--profile shm|net] [--domain N] [--rt-priority N] [--cpu N]\n"
               "                     [--lockstep] [--manoeuvre NAME] [--duration S] SERVICE...\n"
               "Runs the services in one process, a thread and a participant each; they still talk over DDS\n"
               "and publish their own ServiceStatus. SERVICE:");
    for (size_t i = 0; i < N_KNOWN; i++)
        fprintf(f, " %s", known[i].name);
    fprintf(f, "\nSIGTERM/SIGINT stop them all; one ending ends the others. Logs go to stderr.\n");
}

/* Wait until the service is ready (1) or has ended (>= 2). Returns 1 ready, 0 ended, -1 timeout. */
static int wait_ready(hosted *h)
{
    struct pollfd pf = { .fd = h->ready_fd, .events = POLLIN };
    int n = poll(&pf, 1, READY_TIMEOUT_MS);
    if (n <= 0)
        return -1;
    uint64_t v = 0;
    if (read(h->ready_fd, &v, sizeof v) != (ssize_t)sizeof v)
        return -1;
    if (v >= 2)
        return 0;
    return 1; /* (its end, later, is counted on the shared done_fd) */
}

/* The options every hosted service is given (--profile shm: net, see above) and the gateway's
 * --manoeuvre / --duration. */
typedef struct compose_opts {
    const char *common[24];
    int nc;
    const char *manoeuvre, *duration;
} compose_opts;

/* Returns 0 to run (optind at the first SERVICE), 1 after --help, 2 on a usage error. */
static int parse_options(int argc, char **argv, compose_opts *o)
{
    static const struct option lo[] = {
        { "config", required_argument, 0, 'c' },  { "profile", required_argument, 0, 'p' },
        { "domain", required_argument, 0, 'd' },  { "rt-priority", required_argument, 0, 'r' },
        { "cpu", required_argument, 0, 'u' },     { "lockstep", no_argument, 0, 'L' },
        { "manoeuvre", required_argument, 0, 'm' }, { "duration", required_argument, 0, 't' },
        { "help", no_argument, 0, 'h' },          { 0, 0, 0, 0 },
    };
    memset(o, 0, sizeof *o);
    const char **common = o->common;
    int c, nc = 0;
    while ((c = getopt_long(argc, argv, "+c:p:d:r:u:m:t:h", lo, NULL)) != -1) {
        switch (c) {
        case 'c': common[nc++] = "--config"; common[nc++] = optarg; break;
        case 'p':
            common[nc++] = "--profile";
            if (strcmp(optarg, "shm") == 0) {
                fprintf(stderr, "epsil-compose: profile shm: the hosted services use the net profile, so that a\n"
                                "  sample reaches a reader in this process in the writer's thread (Cyclone 0.10 would\n"
                                "  route it through iceoryx); other processes receive it over UDP\n");
                common[nc++] = "net";
            } else {
                common[nc++] = optarg;
            }
            break;
        case 'd': common[nc++] = "--domain"; common[nc++] = optarg; break;
        case 'r': common[nc++] = "--rt-priority"; common[nc++] = optarg; break;
        case 'u': common[nc++] = "--cpu"; common[nc++] = optarg; break;
        case 'L': common[nc++] = "--lockstep"; break;
        case 'm': o->manoeuvre = optarg; break;
        case 't': o->duration = optarg; break;
        case 'h': usage(stdout); return 1;
        default: usage(stderr); return 2;
        }
        if (nc > 20) {
            fprintf(stderr, "epsil-compose: too many options\n");
            return 2;
        }
    }
    o->nc = nc;
    return 0;
}

/* The n services named, each once, rig-sim last. Returns 0, or 2 (usage, printed). */
static int parse_services(int n, char **names, hosted *hs)
{
    for (int i = 0; i < n; i++) {
        hs[i].kind = -1;
        for (size_t k = 0; k < N_KNOWN; k++)
            if (strcmp(names[i], known[k].name) == 0)
                hs[i].kind = (int)k;
        if (hs[i].kind < 0) {
            fprintf(stderr, "epsil-compose: unknown service '%s'\n", names[i]);
            usage(stderr);
            return 2;
        }
        for (int j = 0; j < i; j++)
            if (hs[j].kind == hs[i].kind) {
                fprintf(stderr, "epsil-compose: service '%s' given twice\n", names[i]);
                return 2;
            }
    }
    /* rig-sim, the clock master, starts last whatever the order given: its first cycles then
     * find every hosted reader up, as epsil up starts it last among separate processes */
    for (int i = 0; i + 1 < n; i++)
        if (strcmp(known[hs[i].kind].name, "rig-sim") == 0) {
            hosted rig = hs[i];
            memmove(&hs[i], &hs[i + 1], (size_t)(n - 1 - i) * sizeof *hs);
            hs[n - 1] = rig;
            break;
        }
    return 0;
}

/* The hosted service's argv: its name, the common options, its own, the stop and ready fds. */
static void build_argv(hosted *h, const compose_opts *o, int stop_fd)
{
    int a = 0;
    h->argv[a++] = (char *)known[h->kind].name;
    for (int j = 0; j < o->nc; j++)
        h->argv[a++] = (char *)o->common[j];
    if (known[h->kind].side) {
        h->argv[a++] = "--side";
        h->argv[a++] = (char *)known[h->kind].side;
    }
    if (known[h->kind].manoeuvre && o->manoeuvre) {
        h->argv[a++] = "--manoeuvre";
        h->argv[a++] = (char *)o->manoeuvre;
    }
    if (known[h->kind].manoeuvre && o->duration) {
        h->argv[a++] = "--duration";
        h->argv[a++] = (char *)o->duration;
    }
    snprintf(h->fdbuf[0], sizeof h->fdbuf[0], "%d", stop_fd);
    snprintf(h->fdbuf[1], sizeof h->fdbuf[1], "%d", h->ready_fd);
    h->argv[a++] = "--stop-fd";
    h->argv[a++] = h->fdbuf[0];
    h->argv[a++] = "--ready-fd";
    h->argv[a++] = h->fdbuf[1];
    h->argv[a] = NULL;
    h->argc = a;
}

/* Start the services one after the other, each once the one before is ready. Returns 0, or 1
 * when one could not start or ended before it was ready (the started ones are left to stop). */
static int start_all(hosted *hs, int n, const compose_opts *o, int stop_fd, int done_fd)
{
    for (int i = 0; i < n; i++) {
        hosted *h = &hs[i];
        h->ready_fd = eventfd(0, EFD_CLOEXEC);
        if (h->ready_fd < 0) {
            fprintf(stderr, "epsil-compose: eventfd: %s\n", strerror(errno));
            return 1;
        }
        h->done_fd = done_fd;
        build_argv(h, o, stop_fd);
        int e = pthread_create(&h->th, NULL, run_hosted, h);
        if (e != 0) {
            fprintf(stderr, "epsil-compose: thread for %s: %s\n", known[h->kind].name, strerror(e));
            return 1;
        }
        h->started = 1;
        int r = wait_ready(h);
        if (r <= 0) {
            fprintf(stderr, "epsil-compose: %s %s before it was ready; stopping the others\n", known[h->kind].name,
                    r == 0 ? "ended" : "took more than 60 s");
            return 1;
        }
    }
    return 0;
}

/* Until a signal or until any service ends. */
static void wait_stop(int sigfd, int done_fd)
{
    struct pollfd pf[2] = { { .fd = sigfd, .events = POLLIN }, { .fd = done_fd, .events = POLLIN } };
    for (;;) {
        if (poll(pf, 2, -1) < 0) {
            if (errno == EINTR)
                continue;
            return;
        }
        if (pf[0].revents & POLLIN) {
            struct signalfd_siginfo si;
            if (read(sigfd, &si, sizeof si) == (ssize_t)sizeof si)
                fprintf(stderr, "epsil-compose: signal %u: stopping all services\n", si.ssi_signo);
            return;
        }
        if (pf[1].revents & POLLIN) {
            fprintf(stderr, "epsil-compose: a service ended: stopping the others\n");
            return;
        }
    }
}

/* Stop every started service and join it; returns the first non-zero exit code (or exit_code). */
static int stop_all(hosted *hs, int n, int stop_fd, int exit_code)
{
    uint64_t one = 1;
    if (write(stop_fd, &one, sizeof one) < 0)
        fprintf(stderr, "epsil-compose: stop eventfd: %s\n", strerror(errno));
    epsil_notify_stopping();
    for (int i = 0; i < n; i++) {
        if (!hs[i].started)
            continue;
        pthread_join(hs[i].th, NULL);
        if (hs[i].rc != 0) {
            fprintf(stderr, "epsil-compose: %s exited with %d\n", known[hs[i].kind].name, hs[i].rc);
            if (exit_code == 0)
                exit_code = hs[i].rc;
        }
        close(hs[i].ready_fd);
    }
    return exit_code;
}

int main(int argc, char **argv)
{
    compose_opts o;
    int prc = parse_options(argc, argv, &o);
    if (prc)
        return prc == 1 ? 0 : 2;
    int n = argc - optind;
    if (n <= 0) {
        fprintf(stderr, "epsil-compose: no SERVICE given\n");
        usage(stderr);
        return 2;
    }
    hosted *hs = calloc((size_t)n, sizeof *hs);
    if (!hs) {
        fprintf(stderr, "epsil-compose: out of memory\n");
        return 1;
    }
    if (parse_services(n, argv + optind, hs) != 0) {
        free(hs);
        return 2;
    }

    /* every thread inherits the mask: only this one takes the signals */
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    pthread_sigmask(SIG_BLOCK, &set, NULL);
    int sigfd = signalfd(-1, &set, SFD_CLOEXEC);
    int stop_fd = eventfd(0, EFD_CLOEXEC);
    int done_fd = eventfd(0, EFD_CLOEXEC);
    if (sigfd < 0 || stop_fd < 0 || done_fd < 0) {
        fprintf(stderr, "epsil-compose: signalfd/eventfd: %s\n", strerror(errno));
        free(hs);
        return 1;
    }

    int exit_code = start_all(hs, n, &o, stop_fd, done_fd);
    if (exit_code == 0) {
        epsil_notify_ready();
        fprintf(stderr, "epsil-compose: %d services ready in one process (pid %ld)\n", n, (long)getpid());
        wait_stop(sigfd, done_fd);
    }
    exit_code = stop_all(hs, n, stop_fd, exit_code);
    close(sigfd);
    close(stop_fd);
    close(done_fd);
    free(hs);
    return exit_code;
}
