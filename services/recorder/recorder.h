/* recorder, pure part: the topic/field tables that mirror the IDL structs (the HDF5 writer and
 * reader build their compound types from them), per-topic row buffers appended in blocks, and
 * loss counting by `seq` per topic instance (side for the actuator topics, service+instance for
 * ServiceStatus). No DDS, no clocks, no files here: services/recorder/recorder_h5.h writes and
 * reads the HDF5 file, main.c wires DDS. */
#ifndef EPSIL_SERVICE_RECORDER_H
#define EPSIL_SERVICE_RECORDER_H

#include <stddef.h>
#include <stdint.h>

#include "epsil_control.h"
#include "epsil_health.h"
#include "epsil_rig.h"
#include "epsil_vehicle.h"
#include "core/error.h"

/* Every topic of the bench, in the order of the cycle (DESIGN.md). */
typedef enum epsil_rec_topic {
    EPSIL_REC_RIG_SENSORS,
    EPSIL_REC_ACTUATOR_FEEDBACK,
    EPSIL_REC_ACTUATOR_COMMAND,
    EPSIL_REC_RACK_STATE,
    EPSIL_REC_TIEROD_TARGET,
    EPSIL_REC_TIEROD_COMMAND,
    EPSIL_REC_DRIVER_COMMAND,
    EPSIL_REC_VEHICLE_STATE,
    EPSIL_REC_RUN_CONTROL,
    EPSIL_REC_SERVICE_STATUS,
    EPSIL_REC_NTOPICS
} epsil_rec_topic;

/* Member kinds of the IDL structs (all topics are flat @final structs: no pointers). */
enum epsil_rec_kind {
    EPSIL_REC_U8,    /* octet */
    EPSIL_REC_U32,   /* unsigned long */
    EPSIL_REC_U64,   /* unsigned long long */
    EPSIL_REC_I64,   /* long long */
    EPSIL_REC_F64,   /* double */
    EPSIL_REC_STR,   /* string<N>: char[N+1], NUL terminated */
    EPSIL_REC_SUB    /* fixed array of a nested struct (ServiceStatus.inputs) */
};

typedef struct epsil_rec_field {
    const char *name;
    size_t offset;
    enum epsil_rec_kind kind;
    size_t size;                         /* bytes of one element (STR: capacity incl. NUL) */
    size_t count;                        /* SUB: array length, else 1 */
    const struct epsil_rec_field *sub;   /* SUB: members of the element */
    size_t n_sub;
} epsil_rec_field;

enum epsil_rec_key { EPSIL_REC_KEY_NONE, EPSIL_REC_KEY_SIDE, EPSIL_REC_KEY_SERVICE };

typedef struct epsil_rec_topic_info {
    const char *name;           /* DDS topic name and HDF5 dataset name, e.g. "RigSensors" */
    size_t size;                /* sizeof the generated C struct */
    size_t seq_offset;          /* uint64_t seq */
    size_t t_source_offset;     /* int64_t t_source_ns */
    enum epsil_rec_key key;     /* how instances are told apart for the seq counting */
    const epsil_rec_field *fields;
    size_t n_fields;
} epsil_rec_topic_info;

const epsil_rec_topic_info *epsil_rec_topic_get(epsil_rec_topic t);
/* Topic by DDS/dataset name; -1 if unknown. */
int epsil_rec_topic_find(const char *name);

/* Unit of a member from its name suffix (_s _ns _us _rad _Nm _m _N _mps _mps2 _A _rad_per_s
 * _rad_per_s2 _MB); "1" for counts, flags, states and seq; "" for strings. */
const char *epsil_rec_unit(const char *field_name);

static inline uint64_t epsil_rec_seq(const epsil_rec_topic_info *ti, const void *row)
{
    uint64_t s;
    __builtin_memcpy(&s, (const char *)row + ti->seq_offset, sizeof s);
    return s;
}

/* ---- loss counting by seq --------------------------------------------------------------- */

enum epsil_seq_class {
    EPSIL_SEQ_FIRST,       /* first sample of the instance */
    EPSIL_SEQ_NEXT,        /* seq = last + 1 (modulo 2^64: wrap is not a gap) */
    EPSIL_SEQ_GAP,         /* seq > last + 1: seq - last - 1 samples lost */
    EPSIL_SEQ_DUPLICATE,   /* seq = last */
    EPSIL_SEQ_LATE,        /* last - window < seq < last: out of order (not counted as lost) */
    EPSIL_SEQ_RESTART      /* seq far behind last: the publisher restarted; resynchronised */
};

typedef struct epsil_seq_counter {
    uint64_t received;
    uint64_t gaps;            /* samples lost */
    uint64_t gap_events;      /* number of holes */
    uint64_t duplicates;
    uint64_t late;
    uint64_t restarts;
    uint64_t first_seq, last_seq;
    int started;
    /* control topics: seq is the cycle k, and seq 0 is a publisher's initial sample before it
     * follows the cycle count (rig-sim's initial state, the gateway's pre-arm driver command):
     * the first cycle after a seq-0 sample joins the count instead of showing cycles 1..k-1 lost */
    int zero_is_initial;
} epsil_seq_counter;

/* Seq values more than this far behind the last one mean a publisher restart. */
#define EPSIL_SEQ_RESTART_WINDOW 1000u

enum epsil_seq_class epsil_seq_counter_add(epsil_seq_counter *c, uint64_t seq);

/* ---- recorder state: row buffers + counters --------------------------------------------- */

typedef struct epsil_recorder epsil_recorder;

#define EPSIL_REC_INSTANCE_NAME 48
#define EPSIL_REC_MAX_INSTANCES 32   /* per topic; more are counted in the last slot */

typedef struct epsil_rec_instance {
    epsil_rec_topic topic;
    char instance[EPSIL_REC_INSTANCE_NAME];   /* "" unkeyed, "left"/"right", "service/instance" */
    epsil_seq_counter c;
} epsil_rec_instance;

/* Rows per block and per HDF5 chunk of the recorder service (and of `epsil bench recorder`):
 * half a second of a 1 kHz topic; the checkpoint writes whole blocks. 1024 put the service's RSS
 * at 20.0 MB, 512 at 19.5 MB (shm, 15 s weave60). */
#define EPSIL_REC_BLOCK_ROWS 512
/* block_rows: rows buffered per topic before epsil_recorder_add reports "append now" (> 0). */
int epsil_recorder_new(size_t block_rows, epsil_recorder **ret, epsil_error *err);
void epsil_recorder_free(epsil_recorder *r);

/* Copy one sample into its topic's buffer and count its seq. Returns 1 when the topic's buffer
 * holds block_rows or more (the caller should append it), 0 otherwise, -ENOMEM. The buffer
 * grows beyond block_rows, so nothing is dropped when the writer lags. */
int epsil_recorder_add(epsil_recorder *r, epsil_rec_topic t, const void *sample);

/* Buffered rows of a topic (contiguous C structs) and their count. */
const void *epsil_recorder_rows(const epsil_recorder *r, epsil_rec_topic t, size_t *n);
void epsil_recorder_clear(epsil_recorder *r, epsil_rec_topic t);
size_t epsil_recorder_buffered(const epsil_recorder *r);   /* rows buffered over all topics */

/* Per-instance counters (in order of first appearance per topic). Returns the number of
 * instances; copies at most max into out (out may be NULL). */
size_t epsil_recorder_instances(const epsil_recorder *r, epsil_rec_instance *out, size_t max);

/* Sum over a topic's instances. */
void epsil_recorder_topic_counter(const epsil_recorder *r, epsil_rec_topic t, epsil_seq_counter *sum);

/* Fill the recorder's ServiceStatus inputs. Ten topics do not fit the six slots of one status:
 * part 0 gets topics 0..5, part 1 topics 6..9 (published as instance 0 and 1). Sets n_inputs,
 * topic, samples, seq_gaps and rejected (duplicates + late + restarts); leaves the rest. */
void epsil_recorder_fill_status(const epsil_recorder *r, int part, epsil_ServiceStatus *st);

#endif
