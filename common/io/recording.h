/* Reading a recording (the recorder's HDF5 file, io/recording_h5.h): every topic in memory,
 * lookup by (topic, side, seq), the parameter set it was recorded with, and the join of the
 * topics on seq into a run table of DESIGN.md's run format (for export, up, diagnose, analyze,
 * replay). */
#ifndef EPSIL_IO_RECORDING_H
#define EPSIL_IO_RECORDING_H

#include <stddef.h>
#include <stdint.h>

#include "core/error.h"
#include "core/params.h"
#include "io/runfile.h"
#include "io/recording_h5.h"

typedef struct epsil_recording {
    char *path;
    void *rows[EPSIL_REC_NTOPICS];       /* C structs of each topic, in file order */
    size_t n[EPSIL_REC_NTOPICS];
    double period_s;                     /* root attribute period_s (0.001 if absent) */
    char *config_ini;                    /* root attribute config (NULL if absent) */
    char *build_rev;                     /* root attribute build_rev (NULL if absent) */
    uint64_t seq_gaps_total;             /* sum of /gaps gaps */
    uint64_t duplicates_total;           /* sum of /gaps duplicates (a seq received twice) */
    uint64_t late_total;                 /* sum of /gaps late (out of order, not lost) */
    uint64_t restarts_total;             /* sum of /gaps restarts (a publisher counting anew) */
    /* private: dense seq -> row index per (topic, side), built on first lookup */
    struct epsil_rec_index *index[EPSIL_REC_NTOPICS][2];
} epsil_recording;

int epsil_recording_load(const char *path, epsil_recording **out, epsil_error *err);

/* The loss totals of a recording (its /gaps table summed over every topic instance), read
 * without loading the rows: for a run's summary (epsil up). samples = rows received, gaps = lost
 * by seq, duplicates, late and restarts counted apart (none of them is a loss). */
typedef struct epsil_rec_loss {
    uint64_t samples, gaps, gap_events, duplicates, late, restarts;
    size_t instances;                    /* rows of /gaps */
} epsil_rec_loss;
int epsil_recording_loss(const char *path, epsil_rec_loss *out, epsil_error *err);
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

/* 1 if path is a recorder file (HDF5 with format attribute epsil-recording/...). */
int epsil_recording_is_recorder_file(const char *path);

#endif
