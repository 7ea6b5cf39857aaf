/* Faults injected into a running stack (supervise/stack.h), one module for `epsil up --fault` and
 * `epsil faults`: the spec parsed, injected and ended, and the schedule of one run (inject into an
 * active bench at a time, end it after a while, re-arm until both controllers are back at 10).
 *
 *   kill:SERVICE      SIGKILL, then a new process after the fault's length
 *   stop:SERVICE      SIGSTOP, then SIGCONT
 *   restart:SERVICE   SIGTERM, and a new process once it has exited
 *   netem:HOST:delay=MS,jitter=MS,loss=PCT   on the host's link (a hosts layout only)
 *
 * SERVICE as a hosts file names it (epsil_svc_names); with compose the fault hits the service's
 * whole process. */
#ifndef EPSIL_SUPERVISE_FAULTS_H
#define EPSIL_SUPERVISE_FAULTS_H

#include <stdint.h>

#include "core/error.h"
#include "dds/status.h"

enum { EPSIL_FAULT_NONE, EPSIL_FAULT_KILL, EPSIL_FAULT_STOP, EPSIL_FAULT_RESTART, EPSIL_FAULT_NETEM };
/* "none", "kill", "stop", "restart", "netem", by EPSIL_FAULT_* */
extern const char *const epsil_fault_kind_names[];

typedef struct epsil_fault_spec {
    int kind;              /* EPSIL_FAULT_* */
    int svc;               /* kill/stop/restart: EPSIL_SVC_* */
    char host[16];         /* netem: the host's name */
    double delay_ms, jitter_ms, loss_pct;
    char text[96];         /* the spec as given */
    char method[96];       /* netem: how it was done (epsil_netns_netem) */
} epsil_fault_spec;

/* Parse spec into f. 0, or -EINVAL with err naming what is wrong ("--fault SPEC: ..."). */
int epsil_fault_parse(const char *spec, epsil_fault_spec *f, epsil_error *err);

struct epsil_stack;
struct epsil_hosts;

/* Inject f (undo 0) or end it (undo 1) on the stack, or on host f->host of the layout h. 0 or
 * negative errno (err). */
int epsil_fault_apply(epsil_fault_spec *f, struct epsil_stack *st, struct epsil_hosts *h, int undo, epsil_error *err);

/* When the fault of a run came and went (CLOCK_MONOTONIC ns, 0: not yet). */
typedef struct epsil_fault_times {
    int64_t fault_ns, undo_ns, rearm_ns, recovered_ns;
    int rearms, pre_rearms;  /* re-arms after the fault, and before it (controllers not at 10) */
} epsil_fault_times;

/* The schedule of one run's fault. */
typedef struct epsil_fault_run {
    epsil_fault_spec *spec;
    double at_s, for_s;      /* after the arm, and how long (restart: until the process exited) */
    const char *manoeuvre;   /* of the re-arms */
    int phase;               /* 0 no fault, 1 pending, 2 on, 3 ended: wait, 4 re-armed, 5 done */
    int64_t pre_arm_ns;
    epsil_fault_times t;
    epsil_status_set *s_fault, *s_undo; /* the statuses at the injection and at the end */
} epsil_fault_run;

/* A run's schedule for spec (NULL or kind NONE: none); s_fault and s_undo are the caller's. */
void epsil_fault_run_init(epsil_fault_run *fr, epsil_fault_spec *spec, double at_s, double for_s,
                          const char *manoeuvre, epsil_status_set *s_fault, epsil_status_set *s_undo);
/* One step at now (t_arm_ns: the arm): inject into an active bench (both controllers at 10, else
 * re-arm them first), end it, re-arm and note the recovery. Said on stderr. 0 or negative errno
 * when injecting or ending failed (err). */
int epsil_fault_step(epsil_fault_run *fr, struct epsil_stack *st, struct epsil_hosts *h, int64_t t_arm_ns,
                     int64_t now, epsil_error *err);
/* The run ended inside the fault: end it where it can be (SIGCONT, netem off). */
void epsil_fault_close(epsil_fault_run *fr, struct epsil_stack *st, struct epsil_hosts *h);

#endif
