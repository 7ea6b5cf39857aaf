/* The floors every timing figure is compared with, measured next to the stack in the same run:
 * the bare loop (floor.c) and the bare chain (bare_chain.c). */
#ifndef EPSIL_SUPERVISE_FLOOR_H
#define EPSIL_SUPERVISE_FLOOR_H

#include <stdint.h>
#include <stdio.h>
#include <sys/types.h>

#include "core/histogram.h"

/* The floor every timing figure is compared with: a bare 1 kHz clock_nanosleep(CLOCK_MONOTONIC)
 * loop in a child process (SCHED_FIFO at fifo if > 0) for duration_s, measured next to the stack
 * in the same run. late: wake-ups more than 1 ms late; missed: the whole periods those left
 * without a cycle (the unit the deadline monitor counts in). */
typedef struct epsil_bare_result {
    uint64_t cycles, late, missed;
    double max_late_us;
} epsil_bare_result;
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
