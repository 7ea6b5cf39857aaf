/* The live dashboard's pure part (no DDS, no clock, no I/O): the display channels, the
 * decimation of the 1 kHz stream into display bins that keep each channel's min and max (so a
 * one-sample spike is still drawn), the ring of closed bins a newly opened page is filled from,
 * the eq. 19 error paired on seq, the verdict so far from the ServiceStatus samples, and the
 * JSON frame the page draws. The DDS and HTTP wiring is dashboard/dashboard.h. */
#ifndef EPSIL_DASHBOARD_FRAME_H
#define EPSIL_DASHBOARD_FRAME_H

#include <stddef.h>
#include <stdint.h>

#include "epsil_health.h"

/* What the page draws, SI units (the page scales for display: deg, mm, km/h, %). */
typedef enum epsil_dash_channel {
    EPSIL_DASH_SW_ANGLE,   /* RigSensors.sw_angle_rad */
    EPSIL_DASH_SW_TORQUE,  /* RigSensors.sw_torque_Nm */
    EPSIL_DASH_RACK_POS,   /* RackState.rack_pos_m (fused) */
    EPSIL_DASH_SPEED,      /* VehicleState.speed_mps */
    EPSIL_DASH_LAT_ACC,    /* VehicleState.lat_acc_mps2 */
    EPSIL_DASH_TARGET_L,   /* ActuatorCommand[left].force_target_N */
    EPSIL_DASH_LOAD_L,     /* ActuatorFeedback[left].loadcell_force_N */
    EPSIL_DASH_TARGET_R,
    EPSIL_DASH_LOAD_R,
    EPSIL_DASH_ERR_L,      /* eq. 19 of the left side, [-] */
    EPSIL_DASH_ERR_R,
    EPSIL_DASH_FSM_L,      /* ActuatorCommand[left].fsm_state */
    EPSIL_DASH_FSM_R,
    EPSIL_DASH_NCH
} epsil_dash_channel;

/* "sw_angle_rad", "sw_torque_Nm", "rack_pos_m", "speed_mps", "lat_acc_mps2", "target_left_N",
 * "loadcell_left_N", "target_right_N", "loadcell_right_N", "eq19_left", "eq19_right",
 * "fsm_left", "fsm_right"; NULL out of range. */
const char *epsil_dash_channel_name(int ch);

/* One display bin: the cycles [index * cycles_per_bin, (index + 1) * cycles_per_bin). Per
 * channel the samples it got (n, 0: none), their min and max with the seq of each (the first
 * one when repeated) and the newest. */
typedef struct epsil_dash_bin {
    uint64_t index;
    uint32_t n[EPSIL_DASH_NCH];
    double lo[EPSIL_DASH_NCH], hi[EPSIL_DASH_NCH], last[EPSIL_DASH_NCH];
    uint64_t lo_seq[EPSIL_DASH_NCH], hi_seq[EPSIL_DASH_NCH], last_seq[EPSIL_DASH_NCH];
} epsil_dash_bin;

#define EPSIL_DASH_OPEN 16 /* bins open at once (samples of a bin may come this many bins late) */
#define EPSIL_DASH_RESTART_BINS 1000 /* a sample this many bins behind: the source restarted */

/* The decimator: samples come per channel in any order across channels (topics arrive apart);
 * a bin closes when a sample more than lag_bins bins newer arrived on any channel, when a sample is
 * EPSIL_DASH_OPEN bins ahead of it, or on epsil_dash_decim_close_all. A sample of a bin already
 * closed is counted in `late` and not drawn (the recording has it; the display is behind it),
 * unless it is EPSIL_DASH_RESTART_BINS behind: the stream starts again there.
 * Closed bins with at least one sample go into a ring of the last history_bins ones; empty ones
 * are skipped (a gap the page shows as such). */
typedef struct epsil_dash_decim {
    uint32_t cycles_per_bin, lag_bins;
    int started;
    uint64_t next_close;  /* index of the oldest open bin */
    uint64_t newest;      /* newest bin index a sample fell into */
    epsil_dash_bin open[EPSIL_DASH_OPEN]; /* slot index % EPSIL_DASH_OPEN */
    uint64_t samples, late;
    epsil_dash_bin *hist;  /* ring: hist_n closed bins, oldest at hist_head */
    size_t hist_cap, hist_n, hist_head;
    uint64_t closed;       /* bins put into the ring so far (a page asks for the ones after its count) */
} epsil_dash_decim;

/* cycles_per_bin >= 1, lag_bins < EPSIL_DASH_OPEN, history_bins >= 1. Returns 0, -EINVAL or -ENOMEM. */
int epsil_dash_decim_init(epsil_dash_decim *d, uint32_t cycles_per_bin, uint32_t lag_bins, size_t history_bins);
void epsil_dash_decim_free(epsil_dash_decim *d);
/* One sample of channel ch for cycle seq. Returns 1 drawn, 0 late (counted), -EINVAL bad channel
 * or a non-finite value. */
int epsil_dash_decim_add(epsil_dash_decim *d, int ch, uint64_t seq, double v);
/* Close every open bin (no more data for now: end of the run, a stall). */
void epsil_dash_decim_close_all(epsil_dash_decim *d);
/* Closed bin i of the ring, 0 the oldest kept, or NULL. */
const epsil_dash_bin *epsil_dash_decim_hist(const epsil_dash_decim *d, size_t i);
/* Ring position of the first closed bin whose closing count is above `after` (a count from
 * d->closed); bins older than the ring are gone: it starts at the oldest kept. */
size_t epsil_dash_decim_hist_after(const epsil_dash_decim *d, uint64_t after);

/* eq. 19, live: e = (target - load cell) / max|target|, the target and the load cell of the
 * same cycle paired on seq (either may come first, up to EPSIL_DASH_EQ19_SLOTS cycles apart),
 * the normaliser the largest |target| received so far (the whole run's in epsil analyze: the
 * live figure is larger early on, never smaller). */
#define EPSIL_DASH_EQ19_SLOTS 64
typedef struct epsil_dash_eq19 {
    double max_abs_target;
    double val[2][EPSIL_DASH_EQ19_SLOTS];   /* [0] target, [1] load cell, slot seq % SLOTS */
    uint64_t seq[2][EPSIL_DASH_EQ19_SLOTS];
    uint8_t have[2][EPSIL_DASH_EQ19_SLOTS];
} epsil_dash_eq19;

void epsil_dash_eq19_init(epsil_dash_eq19 *q);
/* which: 0 target, 1 load cell. Returns 1 and *e when the other of that seq is there (and
 * max|target| > 0), else 0 (kept until its partner comes or its slot is reused). */
int epsil_dash_eq19_add(epsil_dash_eq19 *q, int which, uint64_t seq, double v, double *e);

/* The verdict so far, from the controllers' FSM state (ActuatorCommand at 1 kHz, else their
 * ServiceStatus at 1 Hz, which can miss a short stay at 10), their ServiceStatus and RunControl:
 *   waiting  no controller status yet        idle     controllers at 0, never armed
 *   arming   an arm given, walking 2..8      armed    both controllers at 10
 *   tripped  a controller left 10 without a disarm: its side and the input whose misses
 *            (deadline misses + seq gaps) grew most over its status before and its first
 *            status after the trip
 *   disarmed the last RunControl was a disarm or stop
 * A trip stays reported (trips, trip_side, trip_input) after a re-arm. */
typedef struct epsil_dash_verdict {
    int have[2], state[2];
    int have_fsm[2];            /* the 1 kHz state came: the statuses' state is not used */
    int input_pending[2];       /* a trip of this side waits for its next status to name the input */
    int arm_given;              /* last RunControl: 1 arm, 2 disarm, 3 stop, 0 none */
    int tripped;                /* the last trip was not followed by both sides back at 10 */
    uint64_t trips;
    int trip_side;              /* 0 left, 1 right, -1 none */
    char trip_input[32];        /* "" when no input's misses grew */
    double trip_uptime_s;       /* the controller's uptime at the status that showed it (0: seen at 1 kHz) */
    uint32_t n_prev[2];
    char prev_topic[2][epsil_STATUS_MAX_INPUTS][32];
    uint64_t prev_miss[2][epsil_STATUS_MAX_INPUTS];
} epsil_dash_verdict;

void epsil_dash_verdict_init(epsil_dash_verdict *v);
/* Every ServiceStatus received (others than the controllers' are ignored). */
void epsil_dash_verdict_status(epsil_dash_verdict *v, const epsil_ServiceStatus *st);
/* The FSM state of one side's ActuatorCommand (every sample, in seq order). */
void epsil_dash_verdict_fsm(epsil_dash_verdict *v, int side, int state);
/* A RunControl command (1 arm, 2 disarm, 3 stop). */
void epsil_dash_verdict_command(epsil_dash_verdict *v, int command);
/* "waiting", "idle", "arming", "armed", "tripped", "disarmed". */
const char *epsil_dash_verdict_state(const epsil_dash_verdict *v);

/* Per input topic over every service's newest status: samples, misses and gaps summed over the
 * services that read it, latency p50 / p99 / max the largest of them. */
typedef struct epsil_dash_topic_row {
    char topic[32];
    uint64_t samples, misses, gaps;
    double p50_us, p99_us, max_us;
} epsil_dash_topic_row;
/* Returns the rows written (at most max), in order of first appearance. */
size_t epsil_dash_topics(const epsil_ServiceStatus *st, size_t n, epsil_dash_topic_row *rows, size_t max);

/* The per-topic rows at one moment (about once a second, as the statuses come), for the
 * latency and misses charts; t_s the run time of the newest cycle then. */
#define EPSIL_DASH_MAX_TOPICS 16
typedef struct epsil_dash_status_snap {
    double t_s;
    size_t n;
    epsil_dash_topic_row rows[EPSIL_DASH_MAX_TOPICS];
} epsil_dash_status_snap;

/* The newest sample of each channel (the page's readout). */
typedef struct epsil_dash_latest {
    int have[EPSIL_DASH_NCH];
    double v[EPSIL_DASH_NCH];
    uint64_t seq[EPSIL_DASH_NCH];
} epsil_dash_latest;

typedef struct epsil_dash_link {
    const char *name, *href;
} epsil_dash_link;

typedef struct epsil_dash_frame {
    uint64_t frame;               /* frame number */
    double period_s;              /* t_s of a cycle = seq * period_s, the run table's time */
    uint32_t cycles_per_bin;
    const epsil_dash_bin *const *bins; /* oldest first */
    size_t nbins;
    uint64_t closed;              /* the decimator's closing count after the last bin here */
    const epsil_dash_latest *latest;      /* NULL: none */
    const epsil_dash_verdict *verdict;    /* NULL: none */
    uint64_t misses_total;        /* deadline misses over every service's inputs */
    uint64_t late_samples;        /* samples the display dropped (late), not the recording */
    const epsil_dash_topic_row *topics;
    size_t ntopics;
    const epsil_dash_status_snap *const *snaps; /* oldest first, the ones the page lacks */
    size_t nsnaps;
    uint64_t snap_count;          /* snapshots taken so far (the page asks for the ones after) */
    const char *run_state;        /* "waiting", "running", "ended" */
    const epsil_dash_link *links; /* the run directory's files, after the run */
    size_t nlinks;
} epsil_dash_frame;

/* The frame as compact JSON (malloc'd, NULL on allocation failure):
 * {"frame":N,"period_s":..,"cycles_per_bin":..,"closed":..,"channels":[names],
 *  "bins":[{"bin":I,"t_s":..,"seq":first cycle,"n":[..],"lo":[..],"hi":[..],"lo_seq":[..],
 *           "hi_seq":[..]}],           (a channel without samples in the bin: null)
 *  "latest":{"seq":[..],"v":[..]},     (null where none)
 *  "verdict":{"state":"armed","fsm":[l,r],"trips":N,"tripped":bool,"trip_side":"left"|null,
 *             "trip_input":".."|null,"misses":N},
 *  "late_samples":N,"topics":[{"topic","samples","misses","gaps","p50_us","p99_us","max_us"}],
 *  "snap_count":N,"status_history":[{"t_s":..,"topics":[{"topic","misses","p99_us"}]}],
 *  "run":{"state":"..","links":[{"name","href"}]}} */
char *epsil_dash_frame_json(const epsil_dash_frame *f);

#endif
