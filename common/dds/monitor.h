/* Input monitor, one for both profiles: per input (topic instance) the arrival deadline
 * (period + tolerance), the latency from the sample's t_source_ns to its arrival (histogram),
 * seq gaps, rejected samples, and, under the net profile, the DDS requested-deadline-missed
 * count kept apart from the app-level one. Pure bookkeeping: the caller passes the time. */
#ifndef EPSIL_DDS_MONITOR_H
#define EPSIL_DDS_MONITOR_H

#include <stdint.h>

#include <dds/dds.h>

#include "core/histogram.h"

#define EPSIL_MON_MAX_INPUTS 6
/* A miss is a cycle whose sample came more than one period late, the unit of the bare loop's
 * floor ("wakes more than 1 ms late", supervise/floor.h): an input silent for period + tolerance
 * counts one miss per period it stays silent, and a sample lost (seq gap) counts one unless the
 * silence already counted it. 0.5 ms (until 2026-12-13) counted a sample 0.6 ms late as a miss
 * where the floor counts a wake 0.6 ms late as none: the two rates were not comparable. */
#define EPSIL_MON_TOLERANCE_NS 1000000LL /* default arrival tolerance beyond one period */
#define EPSIL_MON_RESTART_SEQS 1000     /* a seq this far below the last one: the source restarted */

typedef struct epsil_mon_input {
    char topic[32];               /* e.g. "RigSensors", "ActuatorFeedback/L" */
    int64_t period_ns, tolerance_ns;
    int64_t next_deadline_ns;     /* 0 until the first arrival: silence before it is no miss */
    uint64_t samples, deadline_misses, dds_deadline_misses, seq_gaps, rejected;
    uint64_t last_seq;
    uint64_t silent_misses;       /* misses the deadline check counted since the last arrival */
    int have_seq;
    epsil_histogram latency;      /* arrival - t_source_ns (the sample's age), since the start */
    epsil_histogram hop;          /* arrival - the writer's DDS source timestamp: this hop alone */
} epsil_mon_input;

typedef struct epsil_monitor {
    int n;
    epsil_mon_input in[EPSIL_MON_MAX_INPUTS];
} epsil_monitor;

void epsil_monitor_init(epsil_monitor *m);
/* Add an input; returns its index or -ENOSPC. tolerance_ns < 0: EPSIL_MON_TOLERANCE_NS. */
int epsil_monitor_add(epsil_monitor *m, const char *topic, int64_t period_ns, int64_t tolerance_ns);
/* A sample arrived at now_ns. A seq not above the last one is rejected (repeat or stale) and
 * returns 0, unless it is EPSIL_MON_RESTART_SEQS below (a restarted source: accepted);
 * otherwise seq jumps count gaps (and the misses of the lost cycles the silence before did not
 * count), the latency is recorded, returns 1. */
int epsil_monitor_arrival(epsil_monitor *m, int idx, uint64_t seq, int64_t t_source_ns, int64_t now_ns);
/* The one-hop latency of the sample just accepted: its arrival (CLOCK_REALTIME) minus the DDS
 * source timestamp its writer took in dds_write. t_source_ns is the cycle's origin at rig-sim, so
 * the latency from it adds up every hop before; this is the transport of the last one, the figure
 * ddsperf's ping-pong measures. Across hosts it needs their clocks in step (PTP); a negative
 * value (clocks apart) counts as 0. */
void epsil_monitor_hop(epsil_monitor *m, int idx, int64_t hop_ns);
/* A sample failed validation (NaN, out of range): counted, not delivered. */
void epsil_monitor_reject(epsil_monitor *m, int idx);
/* Count the deadlines passed without an arrival up to now_ns (one per elapsed period). */
void epsil_monitor_check(epsil_monitor *m, int64_t now_ns);
/* Add DDS requested-deadline-missed counts (from the reader status) to an input. */
void epsil_monitor_dds_misses(epsil_monitor *m, int idx, uint64_t count);
/* Zero the statistics (counts, histograms), keeping the rows, their last seq and deadlines. */
void epsil_monitor_reset_stats(epsil_monitor *m);
uint64_t epsil_monitor_total_misses(const epsil_monitor *m);

#endif
