/* A reusable launcher of the whole service stack on this host (what `epsil up` does, for the
 * benchmarks and tests): iox-roudi for shm (deploy/roudi.toml; an already running one is used and
 * left alone), the six services and optionally the recorder, each in its own process group with
 * its log in run_dir, readiness from ServiceStatus, RunControl arm / stop, and a clean stop
 * (RunControl stop, SIGTERM, SIGKILL, RouDi last).
 *
 *   epsil_stack *st; epsil_stack_start(&opts, &st, &err);
 *   epsil_stack_arm(st, "weave60", 5.0);
 *   while (...) { epsil_stack_poll(st, &err); ... epsil_stack_statuses(st) ... }
 *   epsil_stack_stop(st, &err); epsil_stack_free(st); */
#ifndef EPSIL_SUPERVISE_STACK_H
#define EPSIL_SUPERVISE_STACK_H

#include <stdint.h>
#include <stdio.h>
#include <sys/types.h>

#include "core/error.h"
#include "core/histogram.h"
#include "dds/status.h"

typedef struct epsil_stack_opts {
    const char *profile;       /* shm | net (default shm) */
    int domain;
    const char *config;        /* --config for every service, or NULL */
    const char *manoeuvre;     /* vehicle-gateway --manoeuvre (NULL: its default) */
    double duration_s;         /* vehicle-gateway --duration (<= 0: the manoeuvre's own) */
    int rt_priority;           /* > 0: every service --rt-priority N (this process: N-1) */
    const char *cpu;           /* every control service --cpu N (the recorder not), or NULL */
    int lockstep;              /* every service --lockstep */
    int compose;               /* the six control services in one epsil-compose process */
    const char *run_dir;       /* logs go to run_dir/NAME.log (created) */
    const char *record;        /* recorder --out path, or NULL: no recorder */
    const char *services_dir;  /* build tree's services/ or the install dir; NULL: found next to
                                * this executable ($EPSIL_SERVICES_DIR first) */
    double ready_timeout_s;    /* <= 0: 30 s */
} epsil_stack_opts;

typedef struct epsil_stack epsil_stack;

/* Start everything and wait until each service has published a ServiceStatus. On failure every
 * started process is stopped again. Returns 0 or negative errno (err names the service/log). */
int epsil_stack_start(const epsil_stack_opts *o, epsil_stack **out, epsil_error *err);
/* RunControl arm with this manoeuvre and duration (NULL / 0: the gateway's own). */
int epsil_stack_arm(epsil_stack *st, const char *manoeuvre, double duration_s);
/* Take pending statuses, reap children. Returns 0, or -ECHILD when a service died (err names it). */
int epsil_stack_poll(epsil_stack *st, epsil_error *err);
const epsil_status_set *epsil_stack_statuses(const epsil_stack *st);
/* The path of the executable epsil-NAME in the stack's services dir. Returns 0 or -ENOENT. */
int epsil_stack_exe(const epsil_stack *st, const char *name, char *out, size_t outlen);
/* RunControl stop, wait (3 s), SIGTERM, SIGKILL (8 s), then RouDi if we started it; the last
 * statuses are taken. Returns 0 when every service exited with status 0, else -ECHILD. */
int epsil_stack_stop(epsil_stack *st, epsil_error *err);
void epsil_stack_free(epsil_stack *st);

/* mkdir -p: create path and its parents (0777 less umask); 0 or negative errno. */
int epsil_mkdir_p(const char *path);

/* fork + exec argv (argv[0] a path) with stdout/stderr to log, stdin from /dev/null, its own
 * process group, SIGTERM when this process dies. env_name/env_value non-NULL: set for the child
 * (e.g. CYCLONEDDS_URI); append: add to the log (a restart) instead of truncating it. */
pid_t epsil_stack_spawn(char *const argv[], const char *log, const char *env_name, const char *env_value, int append);

/* A service's command line, as both launchers (this one and `epsil up`) start it: every string
 * is used as given (NULL or 0: the option is not passed). */
typedef struct epsil_svc_cmd {
    const char *exe;               /* the service's executable, or epsil-compose */
    const char *profile, *domain;  /* --profile, --domain (always) */
    const char *config;            /* --config */
    const char *rt_priority;       /* --rt-priority */
    int lockstep;                  /* --lockstep */
    const char *cpu;               /* --cpu */
    const char *side;              /* a controller's --side left|right */
    const char *manoeuvre;         /* the gateway's (or its process's) --manoeuvre */
    const char *duration;          /* and --duration */
    const char *out;               /* the recorder's --out */
    const char *hosted[8];         /* epsil-compose: the services it runs, in order */
    int n_hosted;
} epsil_svc_cmd;
/* Append c's argument vector to av[n ..] and terminate it with NULL; av holds max entries.
 * Returns the index of the NULL (the new n), or -E2BIG when it does not fit. */
int epsil_svc_cmd_argv(const epsil_svc_cmd *c, char **av, int n, int max);

/* End child pid: send sig (0: none, it is ending by itself), wait up to timeout_ns, then
 * SIGKILL. Returns 1 when it exited within the time, 0 when it had to be killed; *status
 * (may be NULL) is its wait status. */
int epsil_child_stop(pid_t pid, int sig, int64_t timeout_ns, int *status);

/* The floor every timing figure is compared with: a bare 1 kHz clock_nanosleep(CLOCK_MONOTONIC)
 * loop in a child process (SCHED_FIFO at fifo if > 0) for duration_s, measured next to the stack
 * in the same run. late: wake-ups more than 1 ms late; missed: the whole periods those left
 * without a cycle (the unit the deadline monitor counts in). */
typedef struct epsil_bare_result {
    uint64_t cycles, late, missed;
    double max_late_us;
} epsil_bare_result;
/* A --cpu argument: the CPU number, or -1 unless it is a whole number below the CPUs online. */
long epsil_cpu_parse(const char *s);
/* Fork a floor's measuring process with a pipe for its result: in the parent the child's pid
 * (*rfd: the read end) or -errno; in the child 0 (*wfd: the write end), with SIGTERM (the finish
 * call, or the parent's death) setting epsil_floor_stopped() and SIGPIPE ignored. */
pid_t epsil_floor_fork(int *rfd, int *wfd);
int epsil_floor_stopped(void);
/* cpu >= 0: on that CPU; fifo > 0: SCHED_FIFO (epsil_rt_setup, as the services) */
pid_t epsil_bare_loop_start(double duration_s, int fifo, int cpu, int *rfd);
/* Stop it (SIGTERM: the counts so far) and read them; 0, or -1 when it failed. */
int epsil_bare_loop_finish(pid_t pid, int rfd, epsil_bare_result *r);
/* misses / (cycles + misses) of the loop's missed periods, floored at one (a ratio against 0). */
double epsil_bare_floor_rate(const epsil_bare_result *r);

/* The bare chain (common/supervise/bare_chain.c): the floor of a pipeline. Stage 0 is a bare 1 kHz loop that
 * hands a token (seq, its wake-up time) to stage 1 through a pipe, and each stage to the next, as
 * rig-sim hands cycle k down the services; every stage counts its arrivals with the services'
 * input monitor (dds/monitor.h). Each stage is a process in the services' class and on their CPU
 * (cpu >= 0). No DDS, no compute: a lower bound for any chain of that many processes here. */
#define EPSIL_BARE_CHAIN_MAX 8
typedef struct epsil_bare_stage {
    uint64_t samples, misses;  /* as an input of a service: misses / (samples + misses) */
    epsil_histogram age;       /* arrival - stage 0's wake-up, per token */
} epsil_bare_stage;
typedef struct epsil_bare_chain_result {
    int stages;
    int udp;                                      /* 1: the tokens went as UDP datagrams (a route) */
    epsil_bare_result loop;                       /* stage 0's own wake-ups: a bare loop */
    epsil_bare_stage stage[EPSIL_BARE_CHAIN_MAX]; /* index = hops from stage 0 (0: unused) */
} epsil_bare_chain_result;
/* Where each stage runs when the tokens cross hosts: stage i in network namespace ns[i] (NULL or
 * "": the caller's) at IPv4 address addr[i]; stage i sends to stage i + 1 by UDP, so a token
 * takes the path a DDS sample between those hosts takes (veth, bridge, the receiver's socket
 * wake-up). */
typedef struct epsil_bare_route {
    const char *ns[EPSIL_BARE_CHAIN_MAX];
    const char *addr[EPSIL_BARE_CHAIN_MAX];
    int work_us; /* each later stage spins this long per token before it passes it on (a service's
                  * compute and sends on the way, as CPU time a stalled vCPU can catch); 0: none */
} epsil_bare_route;
/* 2 <= stages <= EPSIL_BARE_CHAIN_MAX; route NULL: pipes between the stages, all in the caller's
 * namespace. Returns the leader's pid (> 0) or -errno. */
pid_t epsil_bare_chain_start(double duration_s, int fifo, int cpu, int stages, const epsil_bare_route *route, int *rfd);
/* Stop it (SIGTERM: the counts so far) and read them; 0, or -1 when it failed. */
int epsil_bare_chain_finish(pid_t pid, int rfd, epsil_bare_chain_result *r);
/* The miss rate of the stage that many hops down (1 .. stages-1), floored at one miss (a ratio
 * against 0); at 0 hops the bare loop's own missed periods; NAN when there is no such stage. */
double epsil_bare_chain_floor(const epsil_bare_chain_result *r, int hops);
/* Print the chain's table (per depth: misses, their ratio to loop_floor, the bare loop of the same
 * run, and the token's age p50/p99) and return it as JSON. */
struct cJSON *epsil_bare_chain_report(FILE *out, const epsil_bare_chain_result *r, double loop_floor);
/* Hops from rig-sim's publish to the arrival of a topic (t_source_ns is carried along): the depth
 * of the bare chain an input compares with. */
int epsil_topic_hops(const char *topic);

/* The bare chain of a hosts layout (supervise/netns.h, namespaces up): rig-sim → rack-fusion →
 * vehicle-gateway → shaper → actuator-controller-left → rig-sim on the hosts that run them.
 * compose 0: a stage per service (6); compose 1: a stage per process, so consecutive services
 * of one host are one stage (three-hosts.ini: rig → vehicle → rig, 3). Returns the stages. */
struct epsil_hosts;
int epsil_bare_route_hosts(const struct epsil_hosts *h, int compose, epsil_bare_route *r);
/* The stage of that chain an input compares with: wake-ups from rig-sim's tick to the arrival of
 * topic at service ("actuator-controller/L", as the status names it). h NULL or compose 0:
 * epsil_topic_hops; composed: the host crossings on the sample's path (0: in rig-sim's own
 * process, the bare loop itself). */
int epsil_input_depth(const struct epsil_hosts *h, int compose, const char *topic, const char *service);

#endif
