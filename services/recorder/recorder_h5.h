/* The recorder's HDF5 file: one self-describing file per run.
 *   /<Topic>   one extendible, chunked dataset per topic (RigSensors, ActuatorFeedback, ...);
 *              its compound type mirrors the IDL struct member by member (same names, native
 *              types, string<N> as fixed strings, ServiceStatus.inputs as an array of a compound;
 *              the C layout with its padding unless meta.pack);
 *              attribute "units.<member>" per member (from the name suffix; nested members as
 *              "units.inputs.<member>"), attribute "key" (side, service+instance or none).
 *   /gaps      loss by seq per topic instance (topic, instance, received, gaps, gap_events,
 *              duplicates, late, restarts, first_seq, last_seq), rewritten at every flush.
 *   /          attributes format, config (the full parameter set as INI text), build_rev,
 *              created_utc, source, profile, domain, period_s, samples_total, seq_gaps_total.
 * Plain HDF5 (earliest format): h5dump and h5py read it; after each flush the file is complete
 * up to that point. */
#ifndef EPSIL_SERVICE_RECORDER_H5_H
#define EPSIL_SERVICE_RECORDER_H5_H

#include <stddef.h>
#include <stdint.h>

#include "recorder/recorder.h"

#define EPSIL_REC_FORMAT "epsil-recording/1"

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
/* Append every buffered row of the recorder and clear its buffers. */
int epsil_rec_h5_drain(epsil_rec_h5 *h, epsil_recorder *r, epsil_error *err);
/* Rewrite /gaps and the totals from the recorder's counters. */
int epsil_rec_h5_write_gaps(epsil_rec_h5 *h, const epsil_recorder *r, epsil_error *err);
/* Drain, write the gaps, H5Fflush: the file on disk is complete up to here. */
int epsil_rec_h5_checkpoint(epsil_rec_h5 *h, epsil_recorder *r, epsil_error *err);
uint64_t epsil_rec_h5_rows(const epsil_rec_h5 *h, epsil_rec_topic t);
/* Close (h may be NULL). Does not drain: call epsil_rec_h5_checkpoint first. */
int epsil_rec_h5_close(epsil_rec_h5 *h, epsil_error *err);

/* ---- reading ----------------------------------------------------------------------------- */

typedef struct epsil_rec_gap_row {
    char topic[32];
    char instance[EPSIL_REC_INSTANCE_NAME];
    uint64_t received, gaps, gap_events, duplicates, late, restarts, first_seq, last_seq;
} epsil_rec_gap_row;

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
