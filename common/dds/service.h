/* The shell every service main.c shares: arguments, parameters, SIGTERM/SIGINT (signalfd, no
 * global state), the participant, RunControl (arm / disarm / stop), the input monitor, and the
 * ServiceStatus published once a second with the sd_notify watchdog.
 *
 *   epsil_svc s; epsil_svc_init(&s, "shaper", 0, &args, &err);  ... create inputs/writers ...
 *   epsil_svc_ready(&s);
 *   epsil_svc_run(&s, &spec);      (data-triggered: rack-fusion, vehicle-gateway, shaper, controllers)
 *   epsil_svc_run_clock(&s, &spec); (the clock master: rig-sim)
 *   or, a service with a loop of its own (the recorder):
 *   while (epsil_svc_poll(&s)) { ... one cycle, s.counters.cycles++ ... }
 *   epsil_svc_fini(&s);                                           (publishes a last status) */
#ifndef EPSIL_DDS_SERVICE_H
#define EPSIL_DDS_SERVICE_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>

#include <dds/dds.h>

#include "core/error.h"
#include "core/params.h"
#include "dds/endpoint.h"
#include "dds/monitor.h"
#include "dds/profile.h"
#include "dds/status.h"
#include "epsil_vehicle.h"

/* ServiceStatus.state of the services without an FSM (controllers report their FSM 0..10). */
enum { EPSIL_SVC_STATE_WAITING = 1, EPSIL_SVC_STATE_RUNNING = 2, EPSIL_SVC_STATE_STOPPING = 3 };

/* RunControl.command */
enum { EPSIL_RC_NONE = 0, EPSIL_RC_ARM = 1, EPSIL_RC_DISARM = 2, EPSIL_RC_STOP = 3 };

/* A service's main: `int EPSIL_SVC_MAIN(int argc, char **argv)` is main(), or epsil_NAME_main when
 * the same main.c is built into epsil-compose (-DEPSIL_SVC_MAIN=..., services/meson.build). */
#ifndef EPSIL_SVC_MAIN
#define EPSIL_SVC_MAIN main
#else
int EPSIL_SVC_MAIN(int argc, char **argv);
#endif

/* What a service's main accepts beyond --config/--profile/--domain. */
enum { EPSIL_SVC_OPT_SIDE = 1u, EPSIL_SVC_OPT_MANOEUVRE = 2u, EPSIL_SVC_OPT_OUT = 4u };

typedef struct epsil_svc_args {
    const char *config;       /* --config FILE (INI over the defaults; optional) */
    const char *profile;      /* --profile shm|net (default shm) */
    int domain;               /* --domain N (default 0) */
    int side;                 /* --side left|right -> 0/1; -1 when not given */
    const char *manoeuvre;    /* --manoeuvre NAME (default ramp_steer) */
    double duration_s;        /* --duration S (<= 0: the manoeuvre's own) */
    const char *out;          /* --out FILE (recorder) */
    int rt_priority;          /* --rt-priority N (SCHED_FIFO, 0 = off) */
    int cpu;                  /* --cpu N (pin, -1 = off) */
    int lockstep;             /* --lockstep: deterministic, data-paced cycles (see below) */
    int stop_fd;              /* --stop-fd N: stop when it is readable, instead of a signalfd of
                               * SIGTERM/SIGINT (-1: off; epsil-compose, several services in one
                               * process, where one signalfd would take a signal from the others) */
    int ready_fd;             /* --ready-fd N: epsil_svc_ready writes 1 to this eventfd (-1: off) */
    const char *dds_xml;      /* set by the main, not an option: a Cyclone XML fragment layered
                               * over the profile's (EPSIL_DDS_RECORDER_XML); NULL: none */
} epsil_svc_args;

/* Parse argv. Returns 0 to run, 1 when --help was printed (exit 0), 2 on a usage error (printed
 * to stderr; exit 2). */
int epsil_svc_parse(int argc, char **argv, const char *name, unsigned opts, epsil_svc_args *a);

struct epsil_svc;
/* Called for every RunControl sample the poll takes, before the shell applies it (armed,
 * arm_count, stop), on the service's thread with the cycle lock held: never during a cycle, and
 * no cycle sees the command before it returns. A service prepares there what the command's
 * cycles will need, so that no cycle reads files or allocates (vehicle-gateway: builds the
 * manoeuvre an arm names). Set s.on_run_control (and its arg) after epsil_svc_init. */
typedef void (*epsil_run_control_fn)(struct epsil_svc *s, void *arg, const epsil_RunControl *rc);

typedef struct epsil_svc {
    char name[32];
    uint8_t instance;
    epsil_profile profile;
    int domain;
    epsil_params params;
    int64_t period_ns;            /* [sim] dt_s */
    dds_entity_t pp, rc_reader, status_writer;
    int sigfd;
    int stop_fd, ready_fd;        /* epsil_svc_args; -1 when not given */
    _Atomic int rc_arrived;       /* RunControl samples wait to be taken (its listener sets it) */
    int stop;                     /* a signal or RunControl stop arrived */
    unsigned signals;             /* SIGTERM/SIGINT received (the recorder: a second one skips its tail) */
    int armed;                    /* last RunControl arm (1) / disarm (0) */
    uint64_t arm_count;           /* arm commands received (edges) */
    epsil_RunControl rc;          /* last RunControl received */
    epsil_monitor mon;
    epsil_wake wake;              /* the inputs' listeners wake the service's thread here */
    epsil_status_counters counters;
    int64_t t_start_ns, next_status_ns;
    uint64_t status_seq;
    double cpu_last_s;
    uint64_t cycles_last;
    double cpu_us_per_cycle;
    int64_t next_poll_ns;
    int stats_reset;              /* set at the first arm: mains zero their own counters (then clear it) */
    int lockstep;                 /* --lockstep given */
    /* the cycle executor (epsil_svc_run) */
    pthread_mutex_t cycle_lock;   /* recursive; held by whoever runs a cycle or polls the service */
    _Atomic int cycle_again;      /* an arrival found the lock taken: its holder runs the cycle */
    _Atomic int exec_on;          /* epsil_svc_run is running cycles on arrival */
    const struct epsil_cycle_spec *spec;
    int cycle_rc;                 /* first negative return of the cycle function */
    int have_pending;             /* a trigger sample waits for its companions ... */
    uint64_t pending_seq;         /* ... of this cycle ... */
    int64_t pending_deadline_ns;  /* ... until then */
    int64_t next_deadline_ns;     /* the companion deadline the next cycle will have (guess) */
    /* a service that publishes a ServiceStatus of its own instead of the shell's (the recorder:
     * two, with its per-topic counts): epsil_svc_publish_status calls it; set after init */
    void (*status_fn)(struct epsil_svc *s, void *arg);
    void *status_arg;
    epsil_run_control_fn on_run_control; /* (epsil_run_control_fn) NULL: none */
    void *on_run_control_arg;
    dds_entity_t out_writers[8];  /* the writers the recorder must match before the first cycle */
    int n_out_writers;
} epsil_svc;

/* One cycle of a data-triggered service (rack-fusion, vehicle-gateway, shaper, controllers):
 * trigger is the trigger input's sample of cycle k; the companions are read through their
 * inputs' accessors (a missing one is late: the step holds it). It runs with the service's cycle
 * lock held, either on Cyclone's listener thread that delivered the last input of the cycle or
 * on the service's own thread (companion deadline passed, --lockstep, [dds] step_on_arrival = 0),
 * never two at a time. The executor counts the cycle and its overrun (longer than a period).
 * Returns 0, or a negative errno that stops the service. */
typedef int (*epsil_cycle_fn)(epsil_svc *s, void *ctx, const void *trigger);

typedef struct epsil_cycle_spec {
    epsil_input *trigger;         /* the input whose sample k starts cycle k */
    int key;                      /* its key (side), 0 if unkeyed */
    epsil_input *comps[4];        /* needed for cycle k; the one expected last first */
    int n_comps;
    double fraction;              /* companion deadline, fraction of the period (epsil_svc_companion_deadline) */
    epsil_cycle_fn fn;
    void *ctx;
    int wait_arm;                 /* --lockstep: a cycle waits (bounded) until the service is armed */
} epsil_cycle_spec;

/* Run the service's cycles until it must stop. With [dds] step_on_arrival = 1 (default; not
 * --lockstep) a cycle runs as soon as its last input arrives, inside the data-available listener
 * that took it: one thread wake-up per hop instead of two (listener, then a futex wake of the
 * service's thread). The service's thread then only polls once a period (signals, RunControl,
 * monitor, status) and runs the cycles whose companion deadline passed. Otherwise the thread
 * waits for the trigger and its companions and runs the cycle itself. Returns 0 or the cycle
 * function's error. */
int epsil_svc_run(epsil_svc *s, const epsil_cycle_spec *spec);

/* --lockstep (same answer as `epsil sim`, common/sim/lockstep.c), the executors' part:
 * epsil_svc_run_clock (rig-sim) does not pace on the clock; it starts cycle 0 once armed (plus
 * EPSIL_LOCKSTEP_ARM_SETTLE_NS, for the arm to reach every service) and steps k -> k+1 when its
 * inputs of the cycle are there (ActuatorCommand[k], DriverCommand[k+1]; bounded by
 * EPSIL_LOCKSTEP_WAIT_NS, then it holds and counts a late cycle); epsil_svc_run waits for every
 * cycle's companions up to EPSIL_LOCKSTEP_WAIT_NS instead of a fraction of the period, runs the
 * cycles on the service's thread, and with epsil_cycle_spec.wait_arm holds a cycle (bounded)
 * until the service is armed. The services' own lockstep rules are in their steps: the
 * controllers take the arm as it is from cycle 0 (actuator-controller.h, epsil_actctl_arm), the
 * vehicle-gateway (and the shaper, if enabled) hold the pre-roll (vehicle-gateway.h,
 * epsil_preroll), paced by the controllers' states (epsil_svc_controller_states). */
#define EPSIL_LOCKSTEP_WAIT_NS 5000000000LL
#define EPSIL_LOCKSTEP_ARM_SETTLE_NS 500000000LL

/* In lockstep mode, poll the service (bounded) until it is armed. Returns 1 if armed. */
int epsil_svc_wait_armed(epsil_svc *s, int64_t timeout_ns);

/* --lockstep: the controllers' FSM states after their step k-1, from ActuatorCommand[k-1] of
 * input acmd (waited for up to EPSIL_LOCKSTEP_WAIT_NS); -1 where unknown (k = 0, or missing). */
void epsil_svc_controller_states(epsil_svc *s, epsil_input *acmd, uint64_t k, int state[2]);

/* A clock master's cycle (rig-sim): cycle k applies the inputs of cycle k and publishes the
 * outputs of k + 1; start publishes those of cycle 0 (k = 0). The executor counts the cycle and
 * its overrun. Returns 0, or a negative errno that stops the service. */
typedef int (*epsil_tick_fn)(epsil_svc *s, void *ctx, uint64_t k);

typedef struct epsil_clock_spec {
    epsil_input *ins[4];          /* polled before every cycle */
    uint64_t lead[4];             /* --lockstep: cycle k waits for ins[i]'s samples of k + lead[i] */
    int n_ins;
    epsil_tick_fn start;          /* cycle 0's outputs (NULL: none) */
    epsil_tick_fn fn;             /* cycle k -> k + 1 */
    void *ctx;
} epsil_clock_spec;

/* Run a clock master until it must stop: once a period on the clock (epsil_period: a late
 * wake-up is counted in timer_late and the schedule skips forward), or under --lockstep as
 * above. Counts cycles and overruns (a cycle longer than a period, the wait excluded). Sets
 * the state RUNNING once cycle 0 starts. Returns 0 or the cycle function's error. */
int epsil_svc_run_clock(epsil_svc *s, const epsil_clock_spec *spec);

/* Block SIGTERM/SIGINT into a signalfd, load the parameters, create the participant (profile,
 * domain), the RunControl reader and the ServiceStatus writer. Returns 0 or negative errno. */
int epsil_svc_init(epsil_svc *s, const char *name, int instance, const epsil_svc_args *a, epsil_error *err);
/* Open a monitored input of the service (its wake, its monitor: DDS misses, ServiceStatus rows). */
int epsil_svc_input(epsil_svc *s, epsil_input *in, epsil_topic_id id, int only_key, epsil_error *err);
dds_entity_t epsil_svc_writer(epsil_svc *s, epsil_topic_id id, epsil_error *err);
/* A writer made otherwise (epsil_writers: each of w[]) that the recorder wait covers too;
 * epsil_svc_writer's are covered already. */
void epsil_svc_watch_writer(epsil_svc *s, dds_entity_t w);
/* The recorder wait, before a service's first cycle (epsil_svc_run, epsil_svc_run_clock: rig-sim's
 * cycle 0): up to [dds] recorder_expect_s (or EPSIL_RECORDER_ARM_GRACE_NS after the arm) for a
 * recorder reader (EPSIL_RECORDER_USERDATA) to match one of the service's writers (none: the run
 * has no recorder, the service starts), then
 * up to [dds] recorder_wait_s until every writer has one, so that the recording holds every
 * output from the service's first. Returns 0, or -ETIMEDOUT with the writer's topic named in
 * err; 0 at once when recorder_expect_s is 0 or the service must stop. */
int epsil_svc_wait_recorder(epsil_svc *s, epsil_error *err);
/* ... the first wait ends this long after the arm (epsil up arms once every service, the
 * recorder included, is ready). */
#define EPSIL_RECORDER_ARM_GRACE_NS 500000000LL
/* ... and once every writer has matched a recorder reader, this long for the reader to match the
 * writer in turn (discovery is two-sided: before that the recorder drops the writer's samples;
 * seen on the net profile as a recording from cycle 1). */
#define EPSIL_RECORDER_MATCH_SETTLE_NS 300000000LL
/* Endpoints are up: sd_notify READY and a first status. */
void epsil_svc_ready(epsil_svc *s);
/* Once per loop iteration (cheap): signals, RunControl, monitor deadlines, the 1 Hz status and
 * watchdog. The first RunControl arm zeroes the statistics (a run starts there). Returns 1 while the service should keep running. */
int epsil_svc_poll(epsil_svc *s);
/* Publish the status now. */
void epsil_svc_publish_status(epsil_svc *s);
/* Last status, STOPPING, delete the participant. */
void epsil_svc_fini(epsil_svc *s);

/* Wait for the next sample of a trigger input (key: its side, 0 if unkeyed): blocks on its
 * arrival (epsil_inputs_block), waking at least once a period to run epsil_svc_poll. Returns
 * the sample, or NULL when the service must stop. */
const void *epsil_svc_wait_trigger(epsil_svc *s, epsil_input *in, int key);

/* Deadline for the companions of a trigger sample stamped t_source_ns: t_source + fraction of the
 * period when the stamp is from this clock (same host), else now + fraction/4 of a period. */
int64_t epsil_svc_companion_deadline(const epsil_svc *s, int64_t t_source_ns, double fraction);

/* The record of what a cycle's step used, carried by the service's primary output (epsil_rig.idl,
 * INPUTS_*; epsil replay repeats the step from it): epsil_svc_used_begin sets *mask to
 * INPUTS_FILLED (| INPUTS_ARMED when armed) and *arm_count, zeroes seq[epsil_INPUTS_MAX];
 * epsil_svc_used_input notes input i as sample x of topic id (NULL: none, the step held it). */
void epsil_svc_used_begin(const epsil_svc *s, uint32_t *mask, uint32_t *arm_count, uint64_t *seq);
void epsil_svc_used_input(uint32_t *mask, uint64_t *seq, int i, epsil_topic_id id, const void *x);

#endif
