/* Reading a recorder HDF5 file (services/recorder/recorder_h5.h) in the tools: every topic in
 * memory, lookup by (topic, side, seq), the parameter set it was recorded with, and the join of
 * the topics on seq into a run table of DESIGN.md's run format (for export, up, diagnose,
 * analyze). */
#ifndef EPSIL_TOOLS_RECORDING_H
#define EPSIL_TOOLS_RECORDING_H

#include <stddef.h>
#include <stdint.h>

#include "core/error.h"
#include "core/params.h"
#include "io/runfile.h"
#include "recorder/recorder.h"

typedef struct epsil_recording {
    char *path;
    void *rows[EPSIL_REC_NTOPICS];       /* C structs of each topic, in file order */
    size_t n[EPSIL_REC_NTOPICS];
    double period_s;                     /* root attribute period_s (0.001 if absent) */
    char *config_ini;                    /* root attribute config (NULL if absent) */
    char *build_rev;                     /* root attribute build_rev (NULL if absent) */
    uint64_t seq_gaps_total;             /* sum of /gaps gaps */
    /* private: dense seq -> row index per (topic, side), built on first lookup */
    struct epsil_rec_index *index[EPSIL_REC_NTOPICS][2];
} epsil_recording;

int epsil_recording_load(const char *path, epsil_recording **out, epsil_error *err);
void epsil_recording_free(epsil_recording *r);

/* Row i of topic t. */
static inline const void *epsil_recording_row(const epsil_recording *r, epsil_rec_topic t, size_t i)
{
    return (const char *)r->rows[t] + i * epsil_rec_topic_get(t)->size;
}

/* The sample of topic t for cycle seq (side 0/1 for ActuatorFeedback/Command, else ignored),
 * NULL if the recording has none. The first one wins when a seq was recorded twice. */
const void *epsil_recording_find(epsil_recording *r, epsil_rec_topic t, int side, uint64_t seq);

/* First and last seq of topic t (side as above; -1: any side). Returns 0, or -ENOENT if empty. */
int epsil_recording_seq_range(const epsil_recording *r, epsil_rec_topic t, int side, uint64_t *first,
                              uint64_t *last);

/* The parameter set stored in the file (defaults layered with the config attribute). */
int epsil_recording_params(const epsil_recording *r, epsil_params *p, epsil_error *err);

/* Manoeuvre and duration of the last RunControl arm command, 0 if present, -ENOENT if none. */
int epsil_recording_manoeuvre(const epsil_recording *r, char *out, size_t outlen, double *duration_s);

/* Join the topics on seq into a run table (DESIGN.md): cycle k -> t_s = k * period_s;
 *   sw_angle_rad, sw_torque_Nm, vehicle_speed_mps   RigSensors[k]
 *   rack_pos_m                                      RackState[k] (fused), else the rack laser
 *   tierod_force_{left,right}_N                     ActuatorFeedback[k] loadcell_force_N
 *   tierod_perp_{left,right}_N                      ActuatorFeedback[k] tierod_perp_N
 *   current_{left,right}_A, act_pos_{left,right}_m  ActuatorFeedback[k] current_A, rod_pos_m
 *   force_target_{left,right}_N                     ActuatorCommand[k] force_target_N
 *   lat_acc_mps2                                    VehicleState[k] (else TieRodTarget[k])
 * Rows run over the cycles where every required source has started and not yet ended; a cycle
 * missing in one source holds that source's previous value, and the count of such cycles per
 * column is in the metadata (missing_cycles.COLUMN), as is seq0, params, build_rev, source. */
int epsil_recording_join(epsil_recording *r, epsil_run_table **out, epsil_error *err);

/* Load + join: the run table of a recorder file. */
int epsil_recording_to_table(const char *h5path, epsil_run_table **out, epsil_error *err);

/* ---- replay (tools/cmd_replay.c) ---------------------------------------------------------- */

#define EPSIL_REPLAY_MAX_FIELDS 64

typedef struct epsil_replay_field {
    char topic[32], field[48];
    double max_abs_diff;
    uint64_t mismatches;      /* cycles where |diff| > tolerance */
} epsil_replay_field;

typedef struct epsil_replay_result {
    uint64_t cycles;          /* steps replayed */
    uint64_t compared;        /* recorded output samples compared */
    uint64_t mismatch_cycles; /* steps with any field beyond the tolerance */
    uint64_t first_mismatch_seq;
    uint64_t null_inputs;     /* inputs fed NULL (stale in the live run) */
    uint64_t held_inputs;     /* inputs missing in the recording, previous one fed */
    uint64_t skipped;         /* outputs not replayable (an input never seen) */
    size_t nfields;
    epsil_replay_field fields[EPSIL_REPLAY_MAX_FIELDS];
} epsil_replay_result;

typedef struct epsil_replay_opts {
    double tolerance;         /* 0: identical */
    const char *manoeuvre;    /* vehicle-gateway: NULL = from the recorded RunControl arm */
    double duration_s;
    int default_arm;          /* controllers when no RunControl was recorded (0, as the shells) */
    int lockstep;             /* the run was --lockstep: the shells' lockstep semantics (dds/service.h):
                               * controllers armed from cycle 0 without an edge, the gateway's pre-roll */
} epsil_replay_opts;

/* Feed the recorded inputs of `service` (rack-fusion, vehicle-gateway, shaper,
 * actuator-controller:left|right, rig-sim) through its step function with parameters p and
 * compare with its recorded outputs. opts may be NULL. Returns 0 (see res) or negative errno. */
int epsil_replay_service(epsil_recording *r, const char *service, const epsil_params *p,
                         const epsil_replay_opts *opts, epsil_replay_result *res, epsil_error *err);

/* 1 if path is a recorder file (HDF5 with format attribute epsil-recording/...). */
int epsil_recording_is_recorder_file(const char *path);

#endif
