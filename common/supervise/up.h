/* One `epsil up` run, for `epsil up` and `epsil faults`: the hosts layout in network namespaces
 * (optional), the stack started in order (the recorder, the chain, rig-sim last; supervise/stack.h),
 * armed, run with a live progress line, a fault injected on schedule (supervise/faults.h) and the
 * floors beside it (supervise/floor.h), everything stopped and removed again, also on a failure or
 * Ctrl-C; then its report (supervise/report.h): the summary table and its JSON.
 *
 *   epsil_up_opts o; epsil_up_opts_init(&o); o.profile = "net"; ...
 *   epsil_up *r; int rc = epsil_up_run(&o, &r);
 *   if (r) { rc = epsil_up_report(r, NULL); epsil_up_free(r); } */
#ifndef EPSIL_SUPERVISE_UP_H
#define EPSIL_SUPERVISE_UP_H

#include <cjson/cJSON.h>

#include "supervise/faults.h"

typedef struct epsil_up_opts {
    const char *profile;       /* shm | net; NULL: shm, or net with hosts (which runs net only) */
    const char *manoeuvre;     /* default ramp_steer */
    double duration_s;         /* <= 0: the manoeuvre's own (10 s for one without an end) */
    const char *json;          /* the summary as JSON to this file, or NULL */
    const char *config;        /* parameters of every service, or NULL */
    const char *run_dir;       /* logs and recording; NULL: runs/up-YYYYmmdd-HHMMSS */
    int domain;                /* < 0: 20 + pid % 200 */
    int no_recorder;
    int rt_priority;           /* > 0: the services SCHED_FIFO at this priority */
    const char *cpu;           /* the control services (and the bare loop) on this CPU, or NULL */
    double ready_timeout_s;    /* <= 0: 30 s */
    const char *hosts;         /* a hosts file: its layout in network namespaces, or NULL */
    epsil_fault_spec fault;    /* kind EPSIL_FAULT_NONE: no fault */
    double fault_at_s;         /* after the arm; < 0: a third of the run */
    double fault_for_s;        /* its length before the undo and the re-arm (default 2) */
    int floor;                 /* 1: the bare loop beside the run; 2: and the bare chain */
    int compose;               /* each host's control services in one epsil-compose process */
    double max_miss_ratio;     /* the worst input over the bare loop's floor the verdict allows;
                                * < 0 (default): 1.5 with a floor, else not judged; 0: not judged */
    int allow_trip;            /* a controller's trip is a reason, not the verdict (set by a fault) */
    int settle_cycles;         /* eq. 19 over the settled window: after the arm ramp and this many
                                * cycles (< 0: EPSIL_UP_SETTLE_CYCLES) */
    const char *lock_dir;      /* the run locks (supervise/runlock.h); NULL: epsil_runlock_dir() */
} epsil_up_opts;

/* Cycles after the arm ramp (the FSM's walk to 10 and the fade-in) before the settled window of
 * the eq. 19 figure begins: the arming transient of the force loop is over by then. */
#define EPSIL_UP_SETTLE_CYCLES 2000
/* The longest run, as epsil sim's */
#define EPSIL_UP_MAX_DURATION_S 86400.0

void epsil_up_opts_init(epsil_up_opts *o);

typedef struct epsil_up epsil_up;

/* The run, from the checks of o to the last process stopped. Returns its exit status: 0, 1
 * (failed, said on stderr), 2 (bad options), 6 (refused: another run holds the host's RouDi or
 * the domain, said) or 130 (interrupted). *out: the run for its report (and verdict), NULL when
 * it failed on its options. */
int epsil_up_run(const epsil_up_opts *o, epsil_up **out);
/* The summary on stdout (when the run was armed) ending with the verdict's line
 * (supervise/verdict.h), the JSON to o->json (with "verdict", "reasons", ...); *json (may be NULL)
 * gets the summary object (the caller's to delete). Returns the verdict's exit status (1 also when
 * the JSON could not be written). */
int epsil_up_report(epsil_up *r, cJSON **json);
void epsil_up_free(epsil_up *r);

#endif
