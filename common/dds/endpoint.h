/* Topics, typed readers/writers and monitored inputs.
 * Every epsil topic is listed once in the topic table (name, type, role); readers and writers take
 * their QoS from dds/qos.h through it. An epsil_input is a reader plus its monitor rows: it
 * takes without blocking, feeds every sample to the monitor and keeps the newest per key. */
#ifndef EPSIL_DDS_ENDPOINT_H
#define EPSIL_DDS_ENDPOINT_H

#include <stddef.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>

#include <dds/dds.h>

/* Takes see alive instances only: the key-only samples of unregistered instances from a remote
 * writer crash Cyclone 0.10.2 in dds_stream_read_key (seen with ServiceStatus's string key). */
#define EPSIL_TAKE_MASK (DDS_ANY_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_ALIVE_INSTANCE_STATE)

#include "core/error.h"
#include "dds/monitor.h"
#include "dds/profile.h"
#include "dds/qos.h"

typedef enum epsil_topic_id {
    EPSIL_T_RIG_SENSORS,
    EPSIL_T_ACTUATOR_FEEDBACK,  /* keyed by side */
    EPSIL_T_ACTUATOR_COMMAND,   /* keyed by side */
    EPSIL_T_RACK_STATE,
    EPSIL_T_TIEROD_TARGET,
    EPSIL_T_TIEROD_COMMAND,
    EPSIL_T_DRIVER_COMMAND,
    EPSIL_T_VEHICLE_STATE,
    EPSIL_T_RUN_CONTROL,
    EPSIL_T_SERVICE_STATUS,
    EPSIL_T_COUNT
} epsil_topic_id;

typedef enum epsil_topic_kind {
    EPSIL_TOPIC_CONTROL,   /* 1 kHz cycle data: seq + t_source_ns */
    EPSIL_TOPIC_STATUS,
    EPSIL_TOPIC_RUN_CONTROL,
} epsil_topic_kind;

#define EPSIL_SAMPLE_MAX 128  /* largest control sample (bytes) */

typedef struct epsil_topic_info {
    epsil_topic_id id;
    const char *name;                   /* DDS topic name, e.g. "RigSensors" */
    const dds_topic_descriptor_t *desc;
    size_t size;                        /* sizeof the C struct */
    epsil_topic_kind kind;
    int keyed;                          /* 1: @key octet side is the first member */
    int side_routed;                    /* keyed, and each side travels in its own partition */
    size_t seq_offset, t_source_offset; /* control and status topics */
} epsil_topic_info;

const epsil_topic_info *epsil_topic_table(size_t *count);
const epsil_topic_info *epsil_topic_get(epsil_topic_id id);
const epsil_topic_info *epsil_topic_find(const char *name);

dds_entity_t epsil_topic_create(dds_entity_t pp, epsil_topic_id id, epsil_error *err);
/* Writer / reader with the QoS of the topic's role (control, status, run control). A side-routed
 * topic has no such endpoint (-EINVAL): it takes the side's, below. */
dds_entity_t epsil_writer_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err);
dds_entity_t epsil_reader_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err);
/* Recorder reader: reliable, KEEP_ALL, whatever the topic (a side-routed one: per side, below). */
dds_entity_t epsil_recorder_reader_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err);

/* Side routing (ActuatorFeedback): each side's samples travel in a DDS partition of their own
 * (EPSIL_SIDE_PARTITION_L/R, on a publisher / subscriber of that partition), so a reader of one
 * side is not even sent the other's. Before, every feedback went to both controllers, which woke
 * for it and dropped it: a third delivery per sample, and rig-sim's third write of the cycle
 * left after it. iceoryx carries one non-wildcard partition per endpoint, so a reader of both
 * sides (rack-fusion, the recorder) has one reader per side. side: 0 left, 1 right. */
#define EPSIL_SIDE_PARTITION_L "side-left"
#define EPSIL_SIDE_PARTITION_R "side-right"
dds_entity_t epsil_side_writer_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, int side, epsil_error *err);
dds_entity_t epsil_side_reader_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, int side, int recorder,
                                      epsil_error *err);

/* The writers of a topic: one, or one per side for a side-routed topic; epsil_writers_write sends
 * a sample with the one of its side (the first byte, the key). */
typedef struct epsil_writers {
    dds_entity_t w[2];
    int routed;
} epsil_writers;
int epsil_writers_create(epsil_writers *ws, dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err);
int epsil_writers_write(const epsil_writers *ws, const void *sample, size_t size);

/* Write one sample of size bytes; a full writer history never blocks (best effort towards that
 * reader). Under shm (fixed-size control types, no deadline QoS: dds_is_loan_available) it goes
 * through a loaned iceoryx chunk: one copy into the chunk the readers then take in place, no
 * serialisation; one loan outstanding at a time (Cyclone allows 8 per writer). Otherwise
 * dds_write serialises it. Returns 0 or negative errno. */
int epsil_write(dds_entity_t wr, const void *sample, size_t size);
/* The same, but the network send waits for epsil_flush(wr) (readers in this process have it at
 * once; see EPSIL_DDS_BATCH_XML): a service writes its outputs whose remote readers are not on
 * the cycle's path this way, lets the cycle run on, and flushes them after. */
int epsil_write_later(dds_entity_t wr, const void *sample, size_t size);
void epsil_flush(dds_entity_t wr);
int epsil_writers_write_later(const epsil_writers *ws, const void *sample, size_t size);
void epsil_writers_flush(const epsil_writers *ws);

/* seq / t_source_ns of a control sample of topic id. */
uint64_t epsil_sample_seq(epsil_topic_id id, const void *sample);
int64_t epsil_sample_t_source(epsil_topic_id id, const void *sample);
/* 1 if every double member of a control sample is finite and a side key is 0..1 (over the
 * generated member table, epsil_fields.h); run control and status samples: 1. */
int epsil_sample_valid(epsil_topic_id id, const void *sample);

/* One per waiting thread (a service): the data-available listeners of its inputs count arrivals
 * here and wake the thread with a futex only when it sleeps on one of the inputs it wants. A
 * wait costs one futex syscall and one wake-up per awaited arrival, nothing per other arrival
 * (on this paravirtualised VM every kernel entry costs several microseconds). */
typedef struct epsil_wake {
    _Atomic uint32_t arrivals;
    _Atomic int sleeping;
    pthread_mutex_t lock;         /* the inputs' rings and the monitor: the listeners take on */
                                  /* arrival (Cyclone's thread), the service reads (its own) */
    /* Called on the listener's thread after an arrival was kept, with the lock released (the
     * service's step-on-arrival, dds/service.h); NULL: none. Set before the inputs open. */
    void (*on_arrival)(void *arg);
    void *on_arrival_arg;
} epsil_wake;
void epsil_wake_init(epsil_wake *w);
/* Hold the wake's lock around any use of the monitor the inputs feed (NULL: no-op). The service
 * never calls into DDS while holding it, so the listener -> lock -> dds_take order is the only one. */
void epsil_wake_lock(epsil_wake *w);
void epsil_wake_unlock(epsil_wake *w);

/* Samples kept per key: a service that falls behind by a few cycles processes each of them in
 * turn (late, counted by the monitor) instead of skipping cycles, so every cycle k has its
 * output k and the recording has every cycle of every topic. The control readers keep as many. */
#define EPSIL_INPUT_RING EPSIL_CONTROL_READER_DEPTH

typedef struct epsil_input {
    dds_entity_t reader[2];               /* [0]; a side-routed topic: the reader of each kept side */
    epsil_topic_id topic;
    epsil_monitor *mon;
    int only_key;                         /* keyed: -1 both sides, else the one side kept */
    int mon_idx[2];                       /* monitor row per key (unkeyed: [0]) */
    dds_instance_handle_t ih[2];          /* instance handle per key, to attribute DDS misses */
    int have[2];                          /* a sample was ever kept for that key */
    uint64_t newest[2];                   /* seq of the newest kept sample */
    uint64_t consumed[2];                 /* seq of the last one epsil_input_take_new returned */
    int consumed_any[2];
    uint64_t slot_seq[2][EPSIL_INPUT_RING];
    int slot_used[2][EPSIL_INPUT_RING];
    unsigned char buf[2][EPSIL_INPUT_RING][EPSIL_SAMPLE_MAX]; /* slot seq % EPSIL_INPUT_RING */
    unsigned char out[2][EPSIL_SAMPLE_MAX]; /* what the accessors return: a copy made under the lock */
    epsil_wake *wake;                     /* the waiting thread's (NULL: poll only) */
    _Atomic int wanted;                   /* the thread sleeps until this input has data */
    uint32_t seen;                        /* wake->arrivals when the last poll began */
} epsil_input;

/* Create the reader and its monitor row(s) ("Topic" or "Topic/L", "Topic/R"); only_key: keyed
 * topics, -1 for both sides or the side to keep (the other is ignored). wake: the thread's wake
 * word (outlives the reader; NULL: no listener, epsil_inputs_block only sleeps). */
int epsil_input_open(epsil_input *in, dds_entity_t pp, epsil_profile p, epsil_topic_id id, int only_key,
                     epsil_monitor *mon, int64_t period_ns, epsil_wake *wake, epsil_error *err);
/* Take everything pending (never blocks): each sample is checked (valid, newer seq) and counted by
 * the monitor at its arrival time; accepted ones are kept in their key's ring. Returns samples
 * accepted. With a wake, the reader's data-available listener does this on arrival, on
 * Cyclone's thread, so the monitor's latency and deadlines are the sample's reception, not the
 * moment the service got round to it; then this only notes the wake count (see
 * epsil_inputs_block) and returns 0. The accessors below copy the sample out under the lock:
 * the pointer stays valid until the next accessor call for that key. */
int epsil_input_poll(epsil_input *in, int64_t now_ns);
/* The kept sample of key for cycle seq (one of the last EPSIL_INPUT_RING), else NULL. */
const void *epsil_input_get(epsil_input *in, int key, uint64_t seq);
/* The newest kept sample of key, or NULL if none ever. */
const void *epsil_input_latest(epsil_input *in, int key);
/* The oldest kept sample newer than the last one returned (then marks it consumed), else NULL:
 * in order, none skipped while the ring holds them. */
const void *epsil_input_take_new(epsil_input *in, int key);
/* What epsil_input_get_recent returned last, the caller's own record (zero it at the start). */
typedef struct epsil_recent {
    uint64_t seq;
    int any;
} epsil_recent;
/* The sample of key for cycle seq; else, when max_behind > 0, the newest kept one if it is at
 * most max_behind cycles older than seq and newer than the one returned last (*last). A sample
 * that came a cycle or two late is fresher data than holding an older one; it is used once.
 * NULL otherwise. */
const void *epsil_input_get_recent(epsil_input *in, int key, uint64_t seq, uint64_t max_behind, epsil_recent *last);
/* As epsil_input_take_new without marking it consumed. */
const void *epsil_input_peek_new(epsil_input *in, int key);
/* 1 if every kept key of the input has its sample of cycle seq. */
int epsil_input_has_all(epsil_input *in, uint64_t seq);

/* Sleep until one of the inputs (all with the same wake) may have data its last epsil_input_poll
 * did not take (an arrival counted since the oldest of their polls: nothing is lost, a wake may
 * be spurious), or for timeout_ns (futex: CLOCK_MONOTONIC; Cyclone's own waitset timeouts
 * follow CLOCK_REALTIME). The readers' data-available listeners run on Cyclone's receive (UDP)
 * or iceoryx listener (shm) threads. Returns 1 when woken by data, 0 on timeout. */
int epsil_inputs_block(epsil_input *const *ins, int n, int64_t timeout_ns);
/* Take from the inputs until each has a sample for cycle seq (keys: all kept ones) or until
 * deadline_ns (CLOCK_MONOTONIC), sleeping on the first still missing one in between (list the
 * input expected last first: one wake-up per cycle). Returns 1 if all arrived. */
int epsil_inputs_wait(epsil_input *const *ins, int n, uint64_t seq, int64_t deadline_ns);

/* Sleep ns on CLOCK_MONOTONIC (short polling naps). */
void epsil_nap(int64_t ns);

#endif
