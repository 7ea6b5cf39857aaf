/* The recording format: the recorder's HDF5 file, one self-describing file per run.
 *   /<Topic>   one extendible, chunked dataset per topic (RigSensors, ActuatorFeedback, ...);
 *              its compound type mirrors the IDL struct member by member (same names, native
 *              types, string<N> as fixed strings, ServiceStatus.inputs as an array of a compound;
 *              the C layout with its padding unless meta.pack);
 *              attribute "units.<member>" per member (epsil_fields.h, from the name suffix;
 *              nested members as "units.inputs.<member>"), attribute "key" (side,
 *              service+instance or none).
 *   /gaps      loss by seq per topic instance (topic, instance, received, gaps, gap_events,
 *              duplicates, late, restarts, first_seq, last_seq), rewritten at every flush.
 *   /          attributes format, config (the full parameter set as INI text), build_rev,
 *              created_utc, source, profile, domain, period_s, samples_total, seq_gaps_total.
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
    size_t n[EPSIL_REC_NTOPICS];
    const epsil_rec_gap_row *gaps;
    size_t n_gaps;
} epsil_rec_pending;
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

#endif
