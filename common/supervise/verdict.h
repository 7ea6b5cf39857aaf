/* The one verdict of a run of the stack (epsil up, epsil faults, the stack benches): pass, tripped,
 * no-cycles, misses-over-target, refused, interrupted or error, its reasons, and the exit status
 * each verdict ends the command with. Pure: it judges what it is given (the services' last
 * statuses, the controllers' trips, the floor's worst input, the options) and reads nothing.
 *
 *   epsil_verdict_in in; epsil_verdict_in_init(&in); in.set = statuses; ...
 *   epsil_verdict v; epsil_verdict_decide(&in, &v); return epsil_verdict_exit(v.kind);
 *
 * Precedence when several hold (every one is a reason): refused, interrupted, error, no-cycles,
 * tripped (unless allowed), misses-over-target, pass. */
#ifndef EPSIL_SUPERVISE_VERDICT_H
#define EPSIL_SUPERVISE_VERDICT_H

#include <cjson/cJSON.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "dds/status.h"

typedef enum epsil_verdict_kind {
    EPSIL_VERDICT_PASS,
    EPSIL_VERDICT_TRIPPED,
    EPSIL_VERDICT_NO_CYCLES,
    EPSIL_VERDICT_MISSES,
    EPSIL_VERDICT_REFUSED,
    EPSIL_VERDICT_INTERRUPTED,
    EPSIL_VERDICT_ERROR,
    EPSIL_VERDICT_N
} epsil_verdict_kind;

/* Exit statuses (documented in epsil up --help). */
enum {
    EPSIL_EXIT_PASS = 0,
    EPSIL_EXIT_ERROR = 1,
    EPSIL_EXIT_USAGE = 2,
    EPSIL_EXIT_TRIPPED = 3,
    EPSIL_EXIT_NO_CYCLES = 4,
    EPSIL_EXIT_MISSES = 5,
    EPSIL_EXIT_REFUSED = 6,
    EPSIL_EXIT_INTERRUPTED = 130,
};

/* A controller's trip (it left 10 on a failed check, not a disarm), as its log says it. */
typedef struct epsil_verdict_trip {
    int side;          /* 0 left, 1 right */
    uint64_t seq;      /* the cycle */
    double t_s;        /* after the arm; < 0: not known (no recording) */
    char input[32];    /* the stale input (TieRodCommand, RackState, ActuatorFeedback), or "" */
    char cause[160];   /* the check that failed, as logged */
} epsil_verdict_trip;

#define EPSIL_VERDICT_MAX_TRIPS 4
#define EPSIL_VERDICT_MAX_REASONS 8

typedef struct epsil_verdict_in {
    const epsil_status_set *set;   /* the services' last statuses (NULL: none came) */
    int error;                     /* the run failed (a service died, a start failed) */
    const char *error_why;         /* or NULL */
    int refused;                   /* another run holds the host or the domain */
    const char *refused_why;
    int interrupted;               /* SIGINT / SIGTERM */
    double armed_s, planned_s;     /* how long it ran armed, of how long */
    int n_trips;
    epsil_verdict_trip trips[EPSIL_VERDICT_MAX_TRIPS];
    int allow_trip;                /* a trip is a reason, not the verdict (--allow-trip, a fault run) */
    int floor_measured;            /* the bare loop ran: worst_ratio is its worst input's */
    double worst_ratio;            /* worst input's miss rate / the bare loop's */
    const char *worst_input;
    double max_miss_ratio;         /* > 0: judge worst_ratio against it; <= 0: not judged */
} epsil_verdict_in;

void epsil_verdict_in_init(epsil_verdict_in *in);

typedef struct epsil_verdict {
    epsil_verdict_kind kind;
    int n_reasons;
    char reasons[EPSIL_VERDICT_MAX_REASONS][200];
    int trip;                      /* index into in->trips of the first trip, -1: none */
    uint64_t cycle_reached;        /* rig-sim's last cycle count */
} epsil_verdict;

void epsil_verdict_decide(const epsil_verdict_in *in, epsil_verdict *v);
/* "pass", "tripped", "no-cycles", "misses-over-target", "refused", "interrupted", "error" */
const char *epsil_verdict_name(epsil_verdict_kind k);
int epsil_verdict_exit(epsil_verdict_kind k);
/* One line: "verdict: tripped (left tripped at 1.02 s, cycle 5120: stale input TieRodCommand)". */
void epsil_verdict_print(FILE *f, const epsil_verdict *v);
/* Into root: "verdict", "reasons" [...], "exit_status", and "trip" {side, t_s, seq, input,
 * cause} when one tripped, "interrupted_at" {cycle, armed_s, planned_s} when interrupted. */
void epsil_verdict_to_json(cJSON *root, const epsil_verdict *v, const epsil_verdict_in *in);

/* A controller log line "... side left: tripped to 0, ramping to zero: state 10 at cycle N:
 * stale input: TieRodCommand 6 consecutive misses ...": 1 and t filled (t_s -1), 0 for any other
 * line. */
int epsil_verdict_parse_trip(const char *line, epsil_verdict_trip *t);

#endif
