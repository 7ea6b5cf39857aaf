/* The recording format: the recorder's HDF5 file, one self-describing file per run.
 *   /<Topic>   one extendible, chunked dataset per topic (RigSensors, ActuatorFeedback, ...);
 *              its compound type mirrors the IDL struct member by member (same names, native
 *              types, string<N> as fixed strings, ServiceStatus.inputs as an array of a compound;
 *              the C layout with its padding unless meta.pack);
 *              attribute "units.<member>" per member (epsil_fields.h, from the name suffix;
 *              nested members as "units.inputs.<member>"), attribute "key" (side,
 *              service+instance or none).
 *   /t_receive_ns/<Topic>  int64 per row of /<Topic>: when the recorder took it (CLOCK_MONOTONIC,
 *              the clock of t_source_ns; anchored to UTC by the root attributes anchor_*).
 *   /ServiceStatus_inputs  ServiceStatus flat (pandas loads it): one row per (sample, input),
 *              service, instance, seq, t_source_ns, cycles, state, input, then InputStatus members.
 *   /events    arm / disarm / stop / command, state changes and trips (epsil_rec_event).
 *   /params/SECTION  one typed attribute per parameter (double or string) and unit.KEY beside it.
 *   /gaps      loss by seq per topic instance (topic, instance, received, gaps, gap_events,
 *              duplicates, late, restarts, first_seq, last_seq), rewritten at every flush.
 *   /          attributes format, config (the full parameter set as INI text), build_rev,
 *              created_utc, source, profile, domain, period_s, samples_total, seq_gaps_total,
 *              duplicates_total, late_total, restarts_total, command_line, manoeuvre (from the
 *              last RunControl arm), anchor_realtime_ns, anchor_monotonic_ns, anchor_utc.
 * Plain HDF5 (the 1.10 file format): h5dump and h5py read it; after each flush the file is
 * complete up to that point. The recorder (services/recorder) writes it, the tools read it
 * (io/recording.h). */
#ifndef EPSIL_IO_RECORDING_H5_H
#define EPSIL_IO_RECORDING_H5_H

#include <stddef.h>
#include <stdint.h>

#include "core/error.h"
#include "epsil_control.h"
#include "epsil_fields.h"
#include "epsil_health.h"
#include "epsil_rig.h"
#include "epsil_vehicle.h"

#define EPSIL_REC_FORMAT "epsil-recording/1"

/* ---- the recorded topics: every IDL topic, its members from the generated tables ---------- */

/* In the order of the cycle (DESIGN.md), as epsil_fields.h numbers them. */
typedef enum epsil_rec_topic {
    EPSIL_REC_RIG_SENSORS = EPSIL_IDL_RIG_SENSORS,
    EPSIL_REC_ACTUATOR_FEEDBACK = EPSIL_IDL_ACTUATOR_FEEDBACK,
    EPSIL_REC_ACTUATOR_COMMAND = EPSIL_IDL_ACTUATOR_COMMAND,
    EPSIL_REC_RACK_STATE = EPSIL_IDL_RACK_STATE,
    EPSIL_REC_TIEROD_TARGET = EPSIL_IDL_TIE_ROD_TARGET,
    EPSIL_REC_TIEROD_COMMAND = EPSIL_IDL_TIE_ROD_COMMAND,
    EPSIL_REC_DRIVER_COMMAND = EPSIL_IDL_DRIVER_COMMAND,
    EPSIL_REC_VEHICLE_STATE = EPSIL_IDL_VEHICLE_STATE,
    EPSIL_REC_RUN_CONTROL = EPSIL_IDL_RUN_CONTROL,
    EPSIL_REC_SERVICE_STATUS = EPSIL_IDL_SERVICE_STATUS,
    EPSIL_REC_NTOPICS = EPSIL_IDL_NTOPICS
} epsil_rec_topic;

/* A topic's type and members are the generated ones (epsil_fields.h: name, size, seq and
 * t_source_ns offsets, key; per member name, offset, kind, size, count, nested members, unit). */
typedef epsil_type_info epsil_rec_topic_info;
typedef epsil_field epsil_rec_field;
#define EPSIL_REC_U8 EPSIL_FIELD_U8
#define EPSIL_REC_U32 EPSIL_FIELD_U32
#define EPSIL_REC_U64 EPSIL_FIELD_U64
#define EPSIL_REC_I64 EPSIL_FIELD_I64
#define EPSIL_REC_F64 EPSIL_FIELD_F64
#define EPSIL_REC_STR EPSIL_FIELD_STR
#define EPSIL_REC_SUB EPSIL_FIELD_STRUCT
#define EPSIL_REC_KEY_NONE EPSIL_KEY_NONE
#define EPSIL_REC_KEY_SIDE EPSIL_KEY_SIDE
#define EPSIL_REC_KEY_SERVICE EPSIL_KEY_SERVICE

const epsil_rec_topic_info *epsil_rec_topic_get(epsil_rec_topic t);
/* Topic by DDS/dataset name; -1 if unknown. */
int epsil_rec_topic_find(const char *name);

static inline uint64_t epsil_rec_seq(const epsil_rec_topic_info *ti, const void *row)
{
    uint64_t s;
    __builtin_memcpy(&s, (const char *)row + ti->seq_offset, sizeof s);
    return s;
}

/* ---- writing ----------------------------------------------------------------------------- */

/* One row of /gaps: loss by seq of one topic instance ("" unkeyed, "left"/"right",
 * "service/instance"). */
#define EPSIL_REC_INSTANCE_NAME 48
typedef struct epsil_rec_gap_row {
    char topic[32];
    char instance[EPSIL_REC_INSTANCE_NAME];
    uint64_t received, gaps, gap_events, duplicates, late, restarts, first_seq, last_seq;
} epsil_rec_gap_row;

/* One row of /events: what happened in the run, derived by the recorder from what it records
 * (services/recorder/recorder.h): kind "arm", "disarm", "stop", "command" (a RunControl row:
 * cycle = its seq, the manoeuvre), "state" (a service's state changed between two of its
 * ServiceStatus: from_state -> to_state, cycle = the service's cycle count), "trip" (a state
 * change from > 0 to 0 after an arm and before a disarm or stop: service, instance = side of
 * an actuator controller, input = the input whose misses, gaps or rejections grew since its
 * previous status, "" if none did). */
typedef struct epsil_rec_event {
    int64_t t_source_ns;         /* the sample's t_source_ns (CLOCK_MONOTONIC of its writer) */
    int64_t t_receive_ns;        /* the recorder's CLOCK_MONOTONIC when it took the sample */
    uint64_t cycle;
    int32_t from_state, to_state;
    uint8_t instance;
    char kind[16];
    char service[32];
    char manoeuvre[64];
    char input[32];
} epsil_rec_event;

typedef struct epsil_rec_h5_meta {
    const char *config_ini;     /* epsil_params_write text (required) */
    const char *build_rev;      /* EPSIL_BUILD_REV of the writer */
    const char *created_utc;    /* ISO 8601, "" if unknown */
    const char *source;         /* "epsil-recorder", "epsil sim", "test", ... */
    const char *profile;        /* "shm", "net" or "" */
    int domain;
    double period_s;            /* control period (cycle k at t = k * period_s) */
    size_t chunk_rows;          /* 0: 1024 */
    int deflate;                /* 0 none, 1..9 gzip level (with shuffle) */
    int pack;                   /* 1: file types without padding (smaller, ~5x slower writes) */
    const char *command_line;   /* root attribute command_line ("" if NULL) */
} epsil_rec_h5_meta;

typedef struct epsil_rec_h5 epsil_rec_h5;

int epsil_rec_h5_create(const char *path, const epsil_rec_h5_meta *meta, epsil_rec_h5 **ret,
                        epsil_error *err);
/* Append n rows (contiguous C structs of the topic) at the end of its dataset. */
int epsil_rec_h5_append(epsil_rec_h5 *h, epsil_rec_topic t, const void *rows, size_t n,
                        epsil_error *err);
/* Rewrite /gaps from n rows, and the totals samples_total (sum of received) and seq_gaps_total
 * (sum of gaps). */
int epsil_rec_h5_write_gaps(epsil_rec_h5 *h, const epsil_rec_gap_row *rows, size_t n, epsil_error *err);
/* What a checkpoint writes: the rows buffered per topic since the last one (contiguous C structs)
 * and the whole loss table. */
typedef struct epsil_rec_pending {
    const void *rows[EPSIL_REC_NTOPICS];
    const int64_t *rx[EPSIL_REC_NTOPICS];   /* receive time per row, or NULL (not written) */
    size_t n[EPSIL_REC_NTOPICS];
    const epsil_rec_gap_row *gaps;
    size_t n_gaps;
    const epsil_rec_event *events;          /* new since the last checkpoint */
    size_t n_events;
} epsil_rec_pending;
/* Append n receive times (CLOCK_MONOTONIC ns, the clock of t_source_ns) to /t_receive_ns/<Topic>:
 * row i there is the time the recorder took row i of /<Topic>. */
int epsil_rec_h5_append_rx(epsil_rec_h5 *h, epsil_rec_topic t, const int64_t *rx, size_t n, epsil_error *err);
/* Append rows to /events. */
int epsil_rec_h5_append_events(epsil_rec_h5 *h, const epsil_rec_event *ev, size_t n, epsil_error *err);
/* The UTC anchor: CLOCK_REALTIME and CLOCK_MONOTONIC read together (at the first sample), root
 * attributes anchor_realtime_ns, anchor_monotonic_ns and anchor_utc (ISO 8601): the UTC time of
 * a t_source_ns t is anchor_realtime_ns + (t - anchor_monotonic_ns). */
int epsil_rec_h5_anchor(epsil_rec_h5 *h, int64_t realtime_ns, int64_t monotonic_ns, epsil_error *err);
/* A root string attribute (e.g. "manoeuvre" once it is known), replaced if present. */
int epsil_rec_h5_set_attr(epsil_rec_h5 *h, const char *name, const char *value, epsil_error *err);
/* Append the pending rows, rewrite /gaps, H5Fflush: the file on disk is complete up to here. */
int epsil_rec_h5_checkpoint(epsil_rec_h5 *h, const epsil_rec_pending *p, epsil_error *err);
uint64_t epsil_rec_h5_rows(const epsil_rec_h5 *h, epsil_rec_topic t);
/* Close (h may be NULL). Writes nothing more: call epsil_rec_h5_checkpoint first. */
int epsil_rec_h5_close(epsil_rec_h5 *h, epsil_error *err);

/* ---- reading ----------------------------------------------------------------------------- */

typedef struct epsil_rec_file epsil_rec_file;

int epsil_rec_file_open(const char *path, epsil_rec_file **ret, epsil_error *err);
void epsil_rec_file_close(epsil_rec_file *f);
/* All rows of a topic as C structs (malloc'd, *rows NULL and *n 0 when the dataset is absent
 * or empty). Members missing in the file are left zero. */
int epsil_rec_file_read(epsil_rec_file *f, epsil_rec_topic t, void **rows, size_t *n,
                        epsil_error *err);
/* A string attribute of the root group (malloc'd, NUL terminated); -ENOENT if absent. */
int epsil_rec_file_attr_string(epsil_rec_file *f, const char *name, char **out, epsil_error *err);
int epsil_rec_file_attr_double(epsil_rec_file *f, const char *name, double *out, epsil_error *err);
/* A string attribute of a topic dataset (e.g. "units.sw_angle_rad"). */
int epsil_rec_file_dataset_attr(epsil_rec_file *f, epsil_rec_topic t, const char *name, char **out,
                                epsil_error *err);
int epsil_rec_file_gaps(epsil_rec_file *f, epsil_rec_gap_row **rows, size_t *n, epsil_error *err);
/* The receive times of a topic's rows (/t_receive_ns/<Topic>, malloc'd; NULL and 0 in a file
 * without them). */
int epsil_rec_file_read_rx(epsil_rec_file *f, epsil_rec_topic t, int64_t **rx, size_t *n, epsil_error *err);
int epsil_rec_file_attr_i64(epsil_rec_file *f, const char *name, int64_t *out, epsil_error *err);

#endif
