/* recorder, pure part: per-topic row buffers appended in blocks, and loss counting by `seq` per
 * topic instance (side for the actuator topics, service+instance for ServiceStatus). The topics
 * and their members are the generated tables (epsil_fields.h, through io/recording_h5.h). No
 * DDS, no clocks, no files here: io/recording_h5.h writes and reads the HDF5 file, main.c wires
 * DDS. */
#ifndef EPSIL_SERVICE_RECORDER_H
#define EPSIL_SERVICE_RECORDER_H

#include <stddef.h>
#include <stdint.h>

#include "core/error.h"
#include "io/recording_h5.h"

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
/* The same with the time the recorder took the sample (CLOCK_MONOTONIC ns, kept per row for
 * /t_receive_ns), which also derives the run's events (io/recording_h5.h epsil_rec_event) from
 * RunControl rows and ServiceStatus state changes. */
int epsil_recorder_add_rx(epsil_recorder *r, epsil_rec_topic t, const void *sample, int64_t rx_ns);
/* Receive times of the buffered rows of a topic (as epsil_recorder_rows). */
const int64_t *epsil_recorder_rx(const epsil_recorder *r, epsil_rec_topic t);
/* Append a topic's buffered rows (and their receive times) to the file and empty its buffer. */
int epsil_recorder_flush_topic(epsil_recorder *r, epsil_rec_h5 *h, epsil_rec_topic t, epsil_error *err);
/* Events derived so far (all of them, in order), and the manoeuvre of the last arm ("" if none). */
const epsil_rec_event *epsil_recorder_events(const epsil_recorder *r, size_t *n);
const char *epsil_recorder_manoeuvre(const epsil_recorder *r);

/* Buffered rows of a topic (contiguous C structs) and their count. */
const void *epsil_recorder_rows(const epsil_recorder *r, epsil_rec_topic t, size_t *n);
void epsil_recorder_clear(epsil_recorder *r, epsil_rec_topic t);
size_t epsil_recorder_buffered(const epsil_recorder *r);   /* rows buffered over all topics */

/* What the next checkpoint writes (io/recording_h5.h): every topic's buffered rows and the loss
 * table of every instance (/gaps). The pointers stay valid until the next add or clear.
 * Returns 0 or -ENOMEM. */
int epsil_recorder_pending(epsil_recorder *r, epsil_rec_pending *p);
/* Empty every topic's buffer (after a checkpoint). */
void epsil_recorder_clear_all(epsil_recorder *r);

/* Checkpoint the recorder into the file: its pending rows and loss table appended and flushed,
 * its buffers emptied. (The glue of the pure part and the file, for the service and the tools.) */
static inline int epsil_recorder_checkpoint(epsil_recorder *r, epsil_rec_h5 *h, epsil_error *err)
{
    epsil_rec_pending p;
    int rc = epsil_recorder_pending(r, &p);
    if (rc < 0)
        return epsil_fail(err, rc, "recorder: out of memory for the loss table");
    rc = epsil_rec_h5_checkpoint(h, &p, err);
    epsil_recorder_clear_all(r);
    if (rc == 0 && epsil_recorder_manoeuvre(r)[0])
        rc = epsil_rec_h5_set_attr(h, "manoeuvre", epsil_recorder_manoeuvre(r), err);
    return rc;
}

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
