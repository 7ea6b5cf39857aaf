/* The report of an `epsil up` run (supervise/up.h), from the services' last statuses, the
 * recording and the floors: the summary table and its JSON (misses per topic, latency per hop,
 * force tracking, the recording's figures), the floor (--floor: each input's miss rate against the
 * bare loop's and the bare chain's) and a fault's outcome (report_fault.c). */
#ifndef EPSIL_SUPERVISE_REPORT_H
#define EPSIL_SUPERVISE_REPORT_H

#include <cjson/cJSON.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "analysis/analyze.h"
#include "dds/status.h"
#include "supervise/faults.h"
#include "supervise/floor.h"
#include "supervise/verdict.h"

struct epsil_hosts;
struct epsil_stack;

/* The floors beside a run (--floor): the bare loop's result, the bare chain's when it ran. */
typedef struct epsil_up_floor {
    int loop_rc;                     /* 0: loop holds the bare loop's counts */
    epsil_bare_result loop;
    int chain_tried, chain_rc;       /* the chain was started; 0: chain holds its result */
    epsil_bare_chain_result chain;
} epsil_up_floor;

/* Summary totals over the last status of every service. */
typedef struct epsil_up_totals {
    uint64_t cycles, misses, dds_misses, late, overruns, timer_late, gaps;
    uint64_t rec_samples, rec_gaps;
} epsil_up_totals;
void epsil_up_totals_sum(const epsil_status_set *set, epsil_up_totals *t);

/* A status's service as the summary names it: "actuator-controller/L", "recorder#1", "shaper". */
void epsil_status_label(const epsil_ServiceStatus *st, char *out, size_t n);

/* The settled window of the eq. 19 figure: from the arm (the first ActuatorCommand out of state 0)
 * past the FSM's walk to 10 (4 x fsm_step_cycles), the fade-in (ramp_time_s) and settle_cycles. */
typedef struct epsil_up_window {
    double from_s;                     /* t_s of its first row; NAN: no arm in the recording */
    uint64_t arm_seq;
    int walk_cycles, fade_cycles, settle_cycles;
} epsil_up_window;

/* What the summary is made of. */
typedef struct epsil_up_summary {
    const epsil_status_set *set;
    epsil_up_totals totals;
    const char *profile;
    int domain;
    double run_s;                      /* armed */
    const char *recording;             /* the recorder's file, or NULL */
    const epsil_analyze_result *ar;    /* force tracking (eq. 19) over the whole run, or NULL: ar_note says why */
    const char *ar_note;
    const epsil_analyze_result *ar_settled; /* over the settled window (from_s on), or NULL: settled_note */
    const char *settled_note;
    epsil_up_window window;
    const char *hosts;                 /* the hosts file, or NULL */
} epsil_up_summary;

/* Force tracking from the recording: ar, or NULL with note (at most n) saying why not. */
const epsil_analyze_result *epsil_up_force_tracking(const char *recording, epsil_analyze_result *ar, char *note,
                                                    size_t n);
/* Force tracking over the settled window (settle_cycles after the arm ramp): ar and *w, or NULL
 * with note saying why not. */
const epsil_analyze_result *epsil_up_force_settled(const char *recording, int settle_cycles, epsil_analyze_result *ar,
                                                   epsil_up_window *w, char *note, size_t n);
/* The worst input's miss rate over the bare loop's (fl->loop_rc 0), its name into in: the ratio the
 * verdict judges (0 when no input missed). */
double epsil_up_worst_ratio(const epsil_status_set *set, const epsil_up_floor *fl, char *in, size_t n);
/* The summary table. */
void epsil_up_print_summary(FILE *f, const epsil_up_summary *s);
/* The summary as JSON, extra's items (fault outcome, floor, recording range) moved into it (extra
 * is consumed, may be NULL). */
cJSON *epsil_up_summary_json(const epsil_up_summary *s, cJSON *extra);
/* Write root to path (by PATH.tmp and a rename). 0, or negative errno said on stderr. */
int epsil_up_write_json(const char *path, const cJSON *root);

/* Each input's miss rate as a ratio to the bare loop's missed periods and to the bare chain at
 * its depth (hosts and compose: where the services run): printed, and into fj ("bare_loop",
 * "bare_chain"). */
void epsil_up_floor_report(FILE *f, cJSON *fj, const epsil_status_set *set, const epsil_up_floor *fl,
                           const struct epsil_hosts *hosts, int compose);
/* The recording's RigSensors seq range, rows and samples lost by seq: printed, and into fj
 * ("recording_file"). */
void epsil_up_recording_report(FILE *f, cJSON *fj, const char *recording);

/* The outcome of a run's fault (report_fault.c): the spec, when it came and went, the re-arms,
 * the misses between s_fault and s_undo, and from the recording (NULL: none) each controller's
 * time to leave 10 and to zero current, the recorder's gaps and missing share. config: the
 * parameters the services ran with (ramp time, stale limit), NULL for the defaults. */
cJSON *epsil_fault_outcome(const epsil_fault_spec *f, const char *config, const epsil_fault_times *ft,
                           const epsil_status_set *s_fault, const epsil_status_set *s_undo, const char *recording);

/* The controllers' trips in a stack's run (each a line in their logs, run_dir/LABEL.log,
 * supervise/verdict.h), their times after t_arm_ns from the recording's ActuatorCommand of the
 * cycle (NULL or t_arm_ns 0: unknown, -1). Returns how many (at most max). */
int epsil_up_read_trips(const struct epsil_stack *st, const char *run_dir, const char *recording, int64_t t_arm_ns,
                        epsil_verdict_trip *trips, int max);

#endif
