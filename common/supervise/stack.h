/* The one supervisor of the service stack, for `epsil up`, `epsil faults`, the benchmarks and the
 * tests: iox-roudi for shm (deploy/roudi.toml; an already running one is used and left alone),
 * the six services and optionally the recorder, each in its own process group with its log in
 * run_dir (RUN_DIR/LABEL.log); on a hosts layout each in its host's network namespace with its
 * host's Cyclone configuration; with compose each host's control services in one epsil-compose
 * process. Readiness from ServiceStatus, RunControl arm / re-arm / stop, faults (a service's
 * process signalled or started again), and a clean stop (RunControl stop, SIGTERM, SIGKILL,
 * RouDi last).
 *
 *   epsil_stack *st; epsil_stack_start(&opts, &st, &err);     (new, open, launch and wait: all)
 *   epsil_stack_arm(st, "weave60", 5.0);
 *   while (...) { epsil_stack_poll(st, &err); ... epsil_stack_statuses(st) ... }
 *   epsil_stack_stop(st, &err); epsil_stack_free(st);
 *
 * or step by step, as epsil up does (the recorder first, then the chain, rig-sim last):
 *   epsil_stack_new, epsil_stack_open, epsil_stack_launch + epsil_stack_wait_ready per group,
 *   ..., epsil_stack_shutdown, epsil_stack_free. */
#ifndef EPSIL_SUPERVISE_STACK_H
#define EPSIL_SUPERVISE_STACK_H

#include <stdint.h>
#include <stdio.h>
#include <sys/types.h>

#include "core/error.h"
#include "dds/status.h"
#include "supervise/floor.h"
#include "supervise/spawn.h"

/* The services, as the supervisor's masks (1u << EPSIL_SVC_*) name them. */
enum {
    EPSIL_SVC_RIG, EPSIL_SVC_FUSION, EPSIL_SVC_GATEWAY, EPSIL_SVC_SHAPER, EPSIL_SVC_CTL_L, EPSIL_SVC_CTL_R,
    EPSIL_SVC_RECORDER, EPSIL_SVC_N
};
#define EPSIL_SVC_ALL ((1u << EPSIL_SVC_N) - 1u)
/* Their names in a hosts file (supervise/netns.h) and in a fault spec, by EPSIL_SVC_*. */
extern const char *const epsil_svc_names[EPSIL_SVC_N];
/* EPSIL_SVC_* of a name above, -1 for none. */
int epsil_svc_index(const char *name);

struct epsil_hosts;

typedef struct epsil_stack_opts {
    const char *profile;       /* shm | net (default shm) */
    int domain;
    const char *config;        /* --config for every service, or NULL */
    const char *manoeuvre;     /* vehicle-gateway --manoeuvre (NULL: its default) */
    double duration_s;         /* vehicle-gateway --duration (<= 0: the manoeuvre's own) */
    int rt_priority;           /* > 0: every control service --rt-priority N, the recorder under
                                * chrt -f N-5 (at least 1), this process N-1 */
    const char *cpu;           /* every control service --cpu N (the recorder not), or NULL */
    int lockstep;              /* every service --lockstep */
    int compose;               /* each host's control services in one epsil-compose process */
    const char *run_dir;       /* logs go to run_dir/LABEL.log (created) */
    const char *record;        /* recorder --out path, or NULL: no recorder */
    const char *services_dir;  /* build tree's services/ or the install dir; NULL: found next to
                                * this executable ($EPSIL_SERVICES_DIR first) */
    double ready_timeout_s;    /* <= 0: 30 s */
    const struct epsil_hosts *hosts; /* a layout whose namespaces are up, or NULL: this host */
    const char *const *dds_config;   /* with hosts: per host, its services' EPSIL_DDS_CONFIG */
    const char *who;           /* non-NULL: what happens is said on stderr, "WHO: ..." (epsil up);
                                * NULL: only in err */
} epsil_stack_opts;

typedef struct epsil_stack epsil_stack;

/* Check the options, find the executables (the six services, the recorder with record,
 * epsil-compose with compose), place the services (hosts, compose processes and their labels:
 * "compose", or "compose-HOST" on a layout), create run_dir. Nothing runs yet. 0 or negative
 * errno (err names the cause). */
int epsil_stack_new(const epsil_stack_opts *o, epsil_stack **out, epsil_error *err);
/* iox-roudi for shm, this process's SCHED_FIFO with rt_priority, and the participant that writes
 * RunControl and reads ServiceStatus (UDP under both profiles). 0 or negative errno. */
int epsil_stack_open(epsil_stack *st, epsil_error *err);
/* Start the processes of the services in mask (1u << EPSIL_SVC_*; with compose the process of a
 * service started once, by its first service). 0 or negative errno. */
int epsil_stack_launch(epsil_stack *st, unsigned mask, epsil_error *err);
/* Wait until each service in mask has published a ServiceStatus received after since_ns. 0,
 * -ECHILD (one exited), -ETIMEDOUT, or -EINTR when a signal came on sigfd (a signalfd, or -1).
 * what names the group in the message ("the services"). */
int epsil_stack_wait_ready(epsil_stack *st, unsigned mask, int64_t since_ns, const char *what, int sigfd,
                           epsil_error *err);
/* New, open, launch everything and wait. On failure every started process is stopped again and
 * nothing is left. Returns 0 or negative errno (err names the service/log). */
int epsil_stack_start(const epsil_stack_opts *o, epsil_stack **out, epsil_error *err);

/* RunControl arm with this manoeuvre and duration (NULL / 0: the gateway's own). */
int epsil_stack_arm(epsil_stack *st, const char *manoeuvre, double duration_s);
/* Disarm, 50 ms, arm again (the gateway's duration), as an operator re-arms the bench. */
void epsil_stack_rearm(epsil_stack *st, const char *manoeuvre);
/* Take pending statuses, reap children. Returns 0, or -ECHILD when a service's process died
 * (not one a fault ended: epsil_stack_signal), err naming it and epsil_stack_died saying which. */
int epsil_stack_poll(epsil_stack *st, epsil_error *err);
/* The service whose process died (EPSIL_SVC_*), or -1. */
int epsil_stack_died(const epsil_stack *st);
const epsil_status_set *epsil_stack_statuses(const epsil_stack *st);
/* The last status of service svc when it was received after since_ns, else NULL. */
const epsil_ServiceStatus *epsil_stack_status_after(const epsil_stack *st, int svc, int64_t since_ns);
/* The path of the executable epsil-NAME in the stack's services dir. Returns 0 or -ENOENT. */
int epsil_stack_exe(const epsil_stack *st, const char *name, char *out, size_t outlen);

/* Service svc runs (its executable found, the recorder when recording). */
int epsil_stack_present(const epsil_stack *st, int svc);
/* The service whose process runs svc: svc itself, or with compose its process's first service. */
int epsil_stack_leader(const epsil_stack *st, int svc);
/* The label of svc's process (its log's stem): the service's name, or its compose process's. */
const char *epsil_stack_label(const epsil_stack *st, int svc);
/* Print the last lines of svc's log on stderr. */
void epsil_stack_log_tail(const epsil_stack *st, int svc, int lines);

/* Faults: send sig to the process running svc; faulted 1: its exit is no failure until it is
 * started again. 0, or -ESRCH when it has no process. */
int epsil_stack_signal(epsil_stack *st, int svc, int sig, int faulted);
/* The process running svc has exited. */
int epsil_stack_exited(const epsil_stack *st, int svc);
/* Start the process running svc again (its log continued after a "restarting" line), once it has
 * exited (waited for). 0 or negative errno. */
int epsil_stack_restart(epsil_stack *st, int svc, epsil_error *err);

/* Stop everything: SIGCONT (a stopped service must see the stop), then with graceful a RunControl
 * stop and 3 s for the services to end by themselves, else SIGTERM at once (also when a signal
 * comes on sigfd, -1: none); SIGKILL after 8 s. The last statuses are taken, the participant
 * deleted, RouDi stopped if this stack started it. Returns 0 when every service ended with status
 * 0 (a faulted one aside), else -ECHILD. */
int epsil_stack_shutdown(epsil_stack *st, int graceful, int sigfd, epsil_error *err);
/* epsil_stack_shutdown(st, 1, -1, err). */
int epsil_stack_stop(epsil_stack *st, epsil_error *err);
void epsil_stack_free(epsil_stack *st);

/* The RouDi of a shm stack: iox-roudi -c DEPLOY/roudi.toml with its log in run_dir, waited for
 * (10 s). Its pid, 0 when one was running already (not ours), or negative errno (err). */
pid_t epsil_roudi_start(const char *run_dir, int append, epsil_error *err);

#endif
