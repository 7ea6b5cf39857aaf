#include "dds/endpoint.h"

#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>
#include <limits.h>
#include <linux/futex.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include <dds/ddsc/dds_loan_api.h>

#include "core/clock.h"
#include "epsil_control.h"
#include "epsil_fields.h"
#include "epsil_health.h"
#include "epsil_rig.h"
#include "epsil_vehicle.h"

#define CTRL(ID, T, NAME, KEYED, ROUTED) \
    { ID, NAME, &epsil_##T##_desc, sizeof(epsil_##T), EPSIL_TOPIC_CONTROL, KEYED, ROUTED, offsetof(epsil_##T, seq), \
      offsetof(epsil_##T, t_source_ns) }

static const epsil_topic_info topics[EPSIL_T_COUNT] = {
    CTRL(EPSIL_T_RIG_SENSORS, RigSensors, "RigSensors", 0, 0),
    /* each controller reads one side of it: routed by side (epsil_side_writer_create) */
    CTRL(EPSIL_T_ACTUATOR_FEEDBACK, ActuatorFeedback, "ActuatorFeedback", 1, 1),
    /* rig-sim, its one reader, needs both sides */
    CTRL(EPSIL_T_ACTUATOR_COMMAND, ActuatorCommand, "ActuatorCommand", 1, 0),
    CTRL(EPSIL_T_RACK_STATE, RackState, "RackState", 0, 0),
    CTRL(EPSIL_T_TIEROD_TARGET, TieRodTarget, "TieRodTarget", 0, 0),
    CTRL(EPSIL_T_TIEROD_COMMAND, TieRodCommand, "TieRodCommand", 0, 0),
    CTRL(EPSIL_T_DRIVER_COMMAND, DriverCommand, "DriverCommand", 0, 0),
    CTRL(EPSIL_T_VEHICLE_STATE, VehicleState, "VehicleState", 0, 0),
    { EPSIL_T_RUN_CONTROL, "RunControl", &epsil_RunControl_desc, sizeof(epsil_RunControl), EPSIL_TOPIC_RUN_CONTROL, 0, 0,
      offsetof(epsil_RunControl, seq), offsetof(epsil_RunControl, t_source_ns) },
    { EPSIL_T_SERVICE_STATUS, "ServiceStatus", &epsil_ServiceStatus_desc, sizeof(epsil_ServiceStatus),
      EPSIL_TOPIC_STATUS, 0, 0, offsetof(epsil_ServiceStatus, seq), offsetof(epsil_ServiceStatus, t_source_ns) },
};

_Static_assert(offsetof(epsil_ActuatorFeedback, side) == 0, "side first");
_Static_assert(offsetof(epsil_ActuatorCommand, side) == 0, "side first");
_Static_assert(sizeof(epsil_ActuatorFeedback) <= EPSIL_SAMPLE_MAX && sizeof(epsil_ActuatorCommand) <= EPSIL_SAMPLE_MAX &&
               sizeof(epsil_RigSensors) <= EPSIL_SAMPLE_MAX && sizeof(epsil_RackState) <= EPSIL_SAMPLE_MAX &&
               sizeof(epsil_TieRodTarget) <= EPSIL_SAMPLE_MAX && sizeof(epsil_TieRodCommand) <= EPSIL_SAMPLE_MAX &&
               sizeof(epsil_DriverCommand) <= EPSIL_SAMPLE_MAX && sizeof(epsil_VehicleState) <= EPSIL_SAMPLE_MAX,
               "EPSIL_SAMPLE_MAX too small");

const epsil_topic_info *epsil_topic_table(size_t *count)
{
    *count = EPSIL_T_COUNT;
    return topics;
}

const epsil_topic_info *epsil_topic_get(epsil_topic_id id)
{
    return (unsigned)id < EPSIL_T_COUNT ? &topics[id] : NULL;
}

const epsil_topic_info *epsil_topic_find(const char *name)
{
    for (size_t i = 0; i < EPSIL_T_COUNT; i++)
        if (strcmp(topics[i].name, name) == 0)
            return &topics[i];
    return NULL;
}

dds_entity_t epsil_topic_create(dds_entity_t pp, epsil_topic_id id, epsil_error *err)
{
    const epsil_topic_info *t = epsil_topic_get(id);
    if (!t)
        return epsil_fail(err, -EINVAL, "unknown topic id %d", (int)id);
    if (!epsil_dds_ros2_names()) {
        dds_entity_t tp = dds_create_topic(pp, t->desc, t->name, NULL, NULL);
        if (tp < 0)
            return epsil_fail(err, -EIO, "dds_create_topic %s: %s", t->name, dds_strretcode(tp));
        return tp;
    }
    /* ROS 2 naming (dds/profile.h): the generated descriptor with another type name; Cyclone
     * copies what it keeps of it (name, ops, keys, type information) into the topic's type */
    char name[96], type[160];
    if (epsil_ros2_topic_name(t->name, name, sizeof name) < 0 ||
        epsil_ros2_type_name(t->desc->m_typename, type, sizeof type) < 0)
        return epsil_fail(err, -ENAMETOOLONG, "ROS 2 names of %s (%s) too long", t->name, t->desc->m_typename);
    const dds_topic_descriptor_t *g = t->desc;
    const dds_topic_descriptor_t d = {
        .m_size = g->m_size, .m_align = g->m_align, .m_flagset = g->m_flagset, .m_nkeys = g->m_nkeys,
        .m_typename = type, .m_keys = g->m_keys, .m_nops = g->m_nops, .m_ops = g->m_ops, .m_meta = g->m_meta,
        .type_information = g->type_information, .type_mapping = g->type_mapping,
        .restrict_data_representation = g->restrict_data_representation,
    };
    dds_entity_t tp = dds_create_topic(pp, &d, name, NULL, NULL);
    if (tp < 0)
        return epsil_fail(err, -EIO, "dds_create_topic %s (type %s): %s", name, type, dds_strretcode(tp));
    return tp;
}

static epsil_qos_role role_of(const epsil_topic_info *t, int writer)
{
    switch (t->kind) {
    case EPSIL_TOPIC_STATUS:
        return EPSIL_QOS_STATUS;
    case EPSIL_TOPIC_RUN_CONTROL:
        return EPSIL_QOS_RUN_CONTROL;
    default:
        return writer ? EPSIL_QOS_CONTROL_WRITER : t->keyed ? EPSIL_QOS_CONTROL_READER_KEYED : EPSIL_QOS_CONTROL_READER;
    }
}

/* side < 0: the participant's own publisher / subscriber (default partition); else one of that
 * side's partition, the endpoint's parent. */
static dds_entity_t create_ep(dds_entity_t pp, epsil_profile p, epsil_topic_id id, int writer, int recorder, int side,
                              epsil_error *err)
{
    const epsil_topic_info *t = epsil_topic_get(id);
    if (!t)
        return epsil_fail(err, -EINVAL, "unknown topic id %d", (int)id);
    if (t->side_routed && (side < 0 || side > 1))
        return epsil_fail(err, -EINVAL, "%s is routed by side: its %s takes a side (epsil_side_%s_create)", t->name,
                          writer ? "writer" : "reader", writer ? "writer" : "reader");
    if (!t->side_routed && side >= 0)
        return epsil_fail(err, -EINVAL, "%s is not routed by side", t->name);
    dds_entity_t tp = epsil_topic_create(pp, id, err);
    if (tp < 0)
        return tp;
    dds_entity_t parent = pp;
    if (side >= 0) {
        dds_qos_t *pq = dds_create_qos();
        dds_qset_partition1(pq, side == 0 ? EPSIL_SIDE_PARTITION_L : EPSIL_SIDE_PARTITION_R);
        parent = writer ? dds_create_publisher(pp, pq, NULL) : dds_create_subscriber(pp, pq, NULL);
        dds_delete_qos(pq);
        if (parent < 0)
            return epsil_fail(err, -EIO, "dds_create_%s for %s/%c: %s", writer ? "publisher" : "subscriber", t->name,
                              side == 0 ? 'L' : 'R', dds_strretcode(parent));
    }
    dds_qos_t *q = epsil_qos_new(p, recorder ? EPSIL_QOS_RECORDER_READER : role_of(t, writer));
    dds_entity_t e = writer ? dds_create_writer(parent, tp, q, NULL) : dds_create_reader(parent, tp, q, NULL);
    dds_delete_qos(q);
    if (e < 0)
        return epsil_fail(err, -EIO, "dds_create_%s %s: %s", writer ? "writer" : "reader", t->name, dds_strretcode(e));
    return e;
}

dds_entity_t epsil_writer_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err)
{
    return create_ep(pp, p, id, 1, 0, -1, err);
}

dds_entity_t epsil_reader_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err)
{
    return create_ep(pp, p, id, 0, 0, -1, err);
}

dds_entity_t epsil_recorder_reader_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err)
{
    return create_ep(pp, p, id, 0, 1, -1, err);
}

dds_entity_t epsil_side_writer_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, int side, epsil_error *err)
{
    if (side < 0 || side > 1)
        return epsil_fail(err, -EINVAL, "side %d: expected 0 (left) or 1 (right)", side);
    return create_ep(pp, p, id, 1, 0, side, err);
}

dds_entity_t epsil_side_reader_create(dds_entity_t pp, epsil_profile p, epsil_topic_id id, int side, int recorder,
                                      epsil_error *err)
{
    if (side < 0 || side > 1)
        return epsil_fail(err, -EINVAL, "side %d: expected 0 (left) or 1 (right)", side);
    return create_ep(pp, p, id, 0, recorder, side, err);
}

int epsil_writers_create(epsil_writers *ws, dds_entity_t pp, epsil_profile p, epsil_topic_id id, epsil_error *err)
{
    const epsil_topic_info *t = epsil_topic_get(id);
    ws->w[0] = ws->w[1] = 0;
    ws->routed = t && t->side_routed;
    for (int k = 0; k < (ws->routed ? 2 : 1); k++) {
        ws->w[k] = ws->routed ? epsil_side_writer_create(pp, p, id, k, err) : epsil_writer_create(pp, p, id, err);
        if (ws->w[k] < 0)
            return (int)ws->w[k];
    }
    return 0;
}

static dds_entity_t side_writer(const epsil_writers *ws, const void *sample)
{
    const unsigned char side = *(const unsigned char *)sample;
    if (ws->routed && side > 1)
        return 0; /* no partition for it: a side is 0 or 1 */
    return ws->routed ? ws->w[side] : ws->w[0];
}

int epsil_writers_write(const epsil_writers *ws, const void *sample, size_t size)
{
    dds_entity_t wr = side_writer(ws, sample);
    return wr > 0 ? epsil_write(wr, sample, size) : -EINVAL;
}

int epsil_writers_write_later(const epsil_writers *ws, const void *sample, size_t size)
{
    dds_entity_t wr = side_writer(ws, sample);
    return wr > 0 ? epsil_write_later(wr, sample, size) : -EINVAL;
}

void epsil_writers_flush(const epsil_writers *ws)
{
    for (int k = 0; k < (ws->routed ? 2 : 1); k++)
        if (ws->w[k] > 0)
            epsil_flush(ws->w[k]);
}

void epsil_flush(dds_entity_t wr)
{
    dds_write_flush(wr);
}

int epsil_write(dds_entity_t wr, const void *sample, size_t size)
{
    int rc = epsil_write_later(wr, sample, size);
    epsil_flush(wr);
    return rc;
}

int epsil_write_later(dds_entity_t wr, const void *sample, size_t size)
{
    dds_return_t rc;
    void *chunk = NULL;
    if (dds_is_loan_available(wr) && dds_loan_sample(wr, &chunk) == DDS_RETCODE_OK && chunk) {
        memcpy(chunk, sample, size);
        rc = dds_write(wr, chunk); /* hands the chunk to iceoryx: the loan ends here */
    } else {
        rc = dds_write(wr, sample);
    }
    if (rc == DDS_RETCODE_OK)
        return 0;
    return rc == DDS_RETCODE_TIMEOUT ? -ETIMEDOUT : -EIO;
}

uint64_t epsil_sample_seq(epsil_topic_id id, const void *sample)
{
    uint64_t v;
    memcpy(&v, (const char *)sample + topics[id].seq_offset, sizeof v);
    return v;
}

int64_t epsil_sample_t_source(epsil_topic_id id, const void *sample)
{
    int64_t v;
    memcpy(&v, (const char *)sample + topics[id].t_source_offset, sizeof v);
    return v;
}

/* The topic table and the generated field tables (epsil_fields.h) number the topics alike. */
_Static_assert((int)EPSIL_T_COUNT == (int)EPSIL_IDL_NTOPICS, "topic count");
_Static_assert((int)EPSIL_T_RIG_SENSORS == (int)EPSIL_IDL_RIG_SENSORS &&
               (int)EPSIL_T_ACTUATOR_FEEDBACK == (int)EPSIL_IDL_ACTUATOR_FEEDBACK &&
               (int)EPSIL_T_ACTUATOR_COMMAND == (int)EPSIL_IDL_ACTUATOR_COMMAND &&
               (int)EPSIL_T_RACK_STATE == (int)EPSIL_IDL_RACK_STATE &&
               (int)EPSIL_T_TIEROD_TARGET == (int)EPSIL_IDL_TIE_ROD_TARGET &&
               (int)EPSIL_T_TIEROD_COMMAND == (int)EPSIL_IDL_TIE_ROD_COMMAND &&
               (int)EPSIL_T_DRIVER_COMMAND == (int)EPSIL_IDL_DRIVER_COMMAND &&
               (int)EPSIL_T_VEHICLE_STATE == (int)EPSIL_IDL_VEHICLE_STATE &&
               (int)EPSIL_T_RUN_CONTROL == (int)EPSIL_IDL_RUN_CONTROL &&
               (int)EPSIL_T_SERVICE_STATUS == (int)EPSIL_IDL_SERVICE_STATUS,
               "epsil_topic_id in the order of the IDL topics");

/* The checks over the generated member table, control topics only (run control and status are
 * not checked): every double member finite, and the one range rule, the side key in 0..1. */
int epsil_sample_valid(epsil_topic_id id, const void *s)
{
    const epsil_topic_info *t = epsil_topic_get(id);
    if (!t || t->kind != EPSIL_TOPIC_CONTROL)
        return 1;
    const epsil_type_info *ti = epsil_idl_topic((int)id);
    for (size_t i = 0; i < ti->n_fields; i++) {
        const epsil_field *f = &ti->fields[i];
        const char *p = (const char *)s + f->offset;
        if (f->kind == EPSIL_FIELD_F64) {
            for (size_t j = 0; j < f->count; j++) {
                double v;
                memcpy(&v, p + j * sizeof v, sizeof v);
                if (!isfinite(v))
                    return 0;
            }
        } else if (f->key && ti->key == EPSIL_KEY_SIDE && *(const uint8_t *)p > 1) {
            return 0;
        }
    }
    return 1;
}

void epsil_wake_init(epsil_wake *w)
{
    atomic_init(&w->arrivals, 0);
    atomic_init(&w->sleeping, 0);
    pthread_mutex_init(&w->lock, NULL);
    w->on_arrival = NULL;
    w->on_arrival_arg = NULL;
}

void epsil_wake_lock(epsil_wake *w)
{
    if (w)
        pthread_mutex_lock(&w->lock);
}

void epsil_wake_unlock(epsil_wake *w)
{
    if (w)
        pthread_mutex_unlock(&w->lock);
}

static int input_take(epsil_input *in, int64_t now_ns);
static int take_from(epsil_input *in, dds_entity_t rd, int64_t now_ns);

/* The monitor row a DDS deadline miss of reader rd belongs to: a side-routed input has a reader
 * per side; else the instance the status names (keyed topics), else the first row. */
static int miss_key(const epsil_input *in, dds_entity_t rd, dds_instance_handle_t last_instance)
{
    int key;
    if (topics[in->topic].side_routed)
        key = rd == in->reader[1] ? 1 : 0;
    else
        key = (in->mon_idx[1] >= 0 && last_instance == in->ih[1]) ? 1 : 0;
    if (in->mon_idx[key] < 0)
        key = 1 - key;
    return in->mon_idx[key] >= 0 ? key : -1;
}

static long futex(_Atomic uint32_t *addr, int op, uint32_t val, const struct timespec *ts)
{
    return syscall(SYS_futex, (uint32_t *)addr, op, val, ts, NULL, 0);
}

/* Runs on a Cyclone thread: count, and a futex wake only if the service sleeps on this input.
 * Ordering (all seq_cst): listener  arrivals++ ; load sleeping   vs   waiter  store sleeping ;
 * futex checks arrivals. Either the listener sees the sleeper or the futex sees the count. */
static void on_data_available(dds_entity_t reader, void *arg)
{
    epsil_input *in = arg;
    epsil_wake *w = in->wake;
    int64_t now = epsil_now_ns();
    pthread_mutex_lock(&w->lock);
    int got = take_from(in, reader, now);
    pthread_mutex_unlock(&w->lock);
    if (got <= 0)
        return;
    atomic_fetch_add(&w->arrivals, 1);
    if (atomic_load(&w->sleeping) && atomic_load(&in->wanted))
        futex(&w->arrivals, FUTEX_WAKE_PRIVATE, INT_MAX, NULL);
    if (w->on_arrival)
        w->on_arrival(w->on_arrival_arg);
}

/* Runs on a Cyclone thread (net profiles: the readers request a finite deadline): each missed
 * deadline as it happens, attributed to the instance it names, so the service's thread need not
 * poll the status every period. */
static void on_deadline_missed(dds_entity_t reader, const dds_requested_deadline_missed_status_t st, void *arg)
{
    epsil_input *in = arg;
    if (st.total_count_change == 0)
        return;
    pthread_mutex_lock(&in->wake->lock);
    int key = miss_key(in, reader, st.last_instance_handle);
    if (key >= 0)
        epsil_monitor_dds_misses(in->mon, in->mon_idx[key], st.total_count_change);
    pthread_mutex_unlock(&in->wake->lock);
}

int epsil_input_open(epsil_input *in, dds_entity_t pp, epsil_profile p, epsil_topic_id id, int only_key,
                     epsil_monitor *mon, int64_t period_ns, epsil_wake *wake, epsil_error *err)
{
    memset(in, 0, sizeof *in);
    const epsil_topic_info *t = epsil_topic_get(id);
    if (!t || t->kind != EPSIL_TOPIC_CONTROL)
        return epsil_fail(err, -EINVAL, "epsil_input_open: topic %d is not a control topic", (int)id);
    in->topic = id;
    in->mon = mon;
    in->only_key = t->keyed ? only_key : -1;
    in->mon_idx[0] = in->mon_idx[1] = -1;
    for (int k = 0; k < (t->keyed ? 2 : 1); k++) {
        if (t->keyed && only_key >= 0 && k != only_key)
            continue;
        char name[32];
        if (t->keyed)
            snprintf(name, sizeof name, "%s/%c", t->name, k == 0 ? 'L' : 'R');
        else
            snprintf(name, sizeof name, "%s", t->name);
        int idx = epsil_monitor_add(mon, name, period_ns, -1);
        if (idx < 0)
            return epsil_fail(err, idx, "monitor full adding %s", name);
        in->mon_idx[k] = idx;
    }
    in->wake = wake;
    atomic_init(&in->wanted, 0);
    for (int k = 0; k < 2; k++) {
        if (t->side_routed ? in->mon_idx[k] < 0 : k > 0)
            continue;
        dds_entity_t rd = t->side_routed ? epsil_side_reader_create(pp, p, id, k, 0, err)
                                         : epsil_reader_create(pp, p, id, err);
        if (rd < 0)
            return rd;
        in->reader[k] = rd;
        if (!wake)
            continue;
        dds_listener_t *l = dds_create_listener(in);
        dds_lset_data_available(l, on_data_available);
        dds_lset_requested_deadline_missed(l, on_deadline_missed);
        dds_return_t lr = dds_set_listener(rd, l);
        dds_delete_listener(l);
        if (lr != DDS_RETCODE_OK)
            return epsil_fail(err, -EIO, "dds_set_listener %s: %s", t->name, dds_strretcode(lr));
    }
    return 0;
}

int epsil_input_poll(epsil_input *in, int64_t now_ns)
{
    if (in->wake) { /* the listener took it on arrival */
        in->seen = atomic_load(&in->wake->arrivals);
        return 0;
    }
    return input_take(in, now_ns);
}

static int input_take(epsil_input *in, int64_t now_ns)
{
    int n = 0;
    for (int k = 0; k < 2; k++)
        if (in->reader[k] > 0)
            n += take_from(in, in->reader[k], now_ns);
    return n;
}

/* Take what reader rd (one of the input's) holds: checked, counted, kept in its key's ring. */
static int take_from(epsil_input *in, dds_entity_t rd, int64_t now_ns)
{
    const epsil_topic_info *t = &topics[in->topic];
    void *ptrs[8] = { 0 };
    dds_sample_info_t infos[8];
    int accepted = 0;
    const dds_time_t now_rt = dds_time(); /* the clock of the DDS source timestamps */
    for (;;) {
        dds_return_t n = dds_take_mask(rd, ptrs, infos, 8, 8, EPSIL_TAKE_MASK);
        if (n <= 0)
            break;
        for (int i = 0; i < n; i++) {
            if (!infos[i].valid_data)
                continue;
            const unsigned char *s = ptrs[i];
            int key = t->keyed ? (s[0] <= 1 ? s[0] : -1) : 0;
            if (key < 0) {
                if (in->mon_idx[0] >= 0)
                    epsil_monitor_reject(in->mon, in->mon_idx[0]);
                continue;
            }
            int idx = in->mon_idx[key];
            if (idx < 0)
                continue; /* the other side: not ours */
            in->ih[key] = infos[i].instance_handle;
            if (!epsil_sample_valid(in->topic, s)) {
                epsil_monitor_reject(in->mon, idx);
                continue;
            }
            if (!epsil_monitor_arrival(in->mon, idx, epsil_sample_seq(in->topic, s), epsil_sample_t_source(in->topic, s),
                                       now_ns))
                continue;
            if (infos[i].source_timestamp != DDS_TIME_INVALID)
                epsil_monitor_hop(in->mon, idx, now_rt - infos[i].source_timestamp);
            uint64_t seq = epsil_sample_seq(in->topic, s);
            if (in->have[key] && seq + EPSIL_MON_RESTART_SEQS < in->newest[key]) {
                /* the source restarted its count (the monitor accepted it): start the ring over */
                memset(in->slot_used[key], 0, sizeof in->slot_used[key]);
                in->consumed_any[key] = 0;
            }
            int slot = (int)(seq % EPSIL_INPUT_RING);
            memcpy(in->buf[key][slot], s, t->size);
            in->slot_seq[key][slot] = seq;
            in->slot_used[key][slot] = 1;
            in->newest[key] = seq;
            in->have[key] = 1;
            accepted++;
        }
        dds_return_loan(rd, ptrs, n);
        if (n < 8)
            break;
    }
    return accepted;
}

static const void *copy_out(epsil_input *in, int key, const unsigned char *src)
{
    memcpy(in->out[key], src, topics[in->topic].size);
    return in->out[key];
}

static const unsigned char *get_locked(const epsil_input *in, int key, uint64_t seq)
{
    int slot = (int)(seq % EPSIL_INPUT_RING);
    if (!in->have[key] || !in->slot_used[key][slot] || in->slot_seq[key][slot] != seq)
        return NULL;
    return in->buf[key][slot];
}

const void *epsil_input_get(epsil_input *in, int key, uint64_t seq)
{
    epsil_wake_lock(in->wake);
    const unsigned char *x = get_locked(in, key, seq);
    const void *r = x ? copy_out(in, key, x) : NULL;
    epsil_wake_unlock(in->wake);
    return r;
}

const void *epsil_input_latest(epsil_input *in, int key)
{
    epsil_wake_lock(in->wake);
    const void *r = in->have[key] ? copy_out(in, key, in->buf[key][in->newest[key] % EPSIL_INPUT_RING]) : NULL;
    epsil_wake_unlock(in->wake);
    return r;
}

const void *epsil_input_get_recent(epsil_input *in, int key, uint64_t seq, uint64_t max_behind, epsil_recent *last)
{
    const void *x = epsil_input_get(in, key, seq);
    if (!x && max_behind > 0) {
        const void *l = epsil_input_latest(in, key);
        if (l) {
            uint64_t q = epsil_sample_seq(in->topic, l);
            if (q <= seq && q + max_behind >= seq && (!last->any || q > last->seq))
                x = l;
        }
    }
    if (x) {
        last->seq = epsil_sample_seq(in->topic, x);
        last->any = 1;
    }
    return x;
}

/* The slot of the oldest kept seq above the last consumed one, else -1 (lock held). */
static int oldest_new_locked(const epsil_input *in, int key)
{
    if (!in->have[key] || (in->consumed_any[key] && in->newest[key] <= in->consumed[key]))
        return -1;
    int best = -1;
    for (int i = 0; i < EPSIL_INPUT_RING; i++) {
        if (!in->slot_used[key][i])
            continue;
        uint64_t q = in->slot_seq[key][i];
        if (in->consumed_any[key] && q <= in->consumed[key])
            continue;
        if (best < 0 || q < in->slot_seq[key][best])
            best = i;
    }
    return best;
}

static const void *next_new(epsil_input *in, int key, int consume)
{
    epsil_wake_lock(in->wake);
    const void *r = NULL;
    int best = oldest_new_locked(in, key);
    if (best >= 0) {
        if (consume) {
            in->consumed[key] = in->slot_seq[key][best];
            in->consumed_any[key] = 1;
        }
        r = copy_out(in, key, in->buf[key][best]);
    }
    epsil_wake_unlock(in->wake);
    return r;
}

const void *epsil_input_take_new(epsil_input *in, int key)
{
    return next_new(in, key, 1);
}

const void *epsil_input_peek_new(epsil_input *in, int key)
{
    return next_new(in, key, 0);
}

int epsil_input_has_all(epsil_input *in, uint64_t seq)
{
    epsil_wake_lock(in->wake);
    int all = 1;
    for (int k = 0; k < 2; k++)
        if (in->mon_idx[k] >= 0 && !get_locked(in, k, seq))
            all = 0;
    epsil_wake_unlock(in->wake);
    return all;
}

void epsil_nap(int64_t ns)
{
    struct timespec ts = { .tv_sec = ns / 1000000000LL, .tv_nsec = ns % 1000000000LL };
    clock_nanosleep(CLOCK_MONOTONIC, 0, &ts, NULL);
}

int epsil_inputs_block(epsil_input *const *ins, int n, int64_t timeout_ns)
{
    if (timeout_ns < 0)
        timeout_ns = 0;
    struct timespec ts = { .tv_sec = timeout_ns / 1000000000LL, .tv_nsec = timeout_ns % 1000000000LL };
    epsil_wake *w = n > 0 ? ins[0]->wake : NULL;
    if (!w) {
        clock_nanosleep(CLOCK_MONOTONIC, 0, &ts, NULL);
        return 0;
    }
    /* the oldest poll's snapshot: an arrival after it may not have been taken */
    uint32_t now_count = atomic_load(&w->arrivals), snap = ins[0]->seen;
    for (int i = 1; i < n; i++)
        if (now_count - ins[i]->seen > now_count - snap)
            snap = ins[i]->seen;
    for (int i = 0; i < n; i++)
        atomic_store(&ins[i]->wanted, 1);
    atomic_store(&w->sleeping, 1);
    long r = futex(&w->arrivals, FUTEX_WAIT_PRIVATE, snap, &ts); /* EAGAIN at once if counted since */
    int e = r < 0 ? errno : 0;
    atomic_store(&w->sleeping, 0);
    for (int i = 0; i < n; i++)
        atomic_store(&ins[i]->wanted, 0);
    return !(r < 0 && e == ETIMEDOUT);
}

int epsil_inputs_wait(epsil_input *const *ins, int n, uint64_t seq, int64_t deadline_ns)
{
    epsil_input *pending[8];
    for (;;) {
        int64_t now = epsil_now_ns();
        int np = 0;
        for (int i = 0; i < n; i++) {
            if (!epsil_input_has_all(ins[i], seq)) {
                epsil_input_poll(ins[i], now);
                if (!epsil_input_has_all(ins[i], seq) && np < 8)
                    pending[np++] = ins[i];
            }
        }
        if (np == 0)
            return 1;
        if (now >= deadline_ns)
            return 0;
        /* all are needed: sleep on the first pending one only (callers list the last to arrive
         * first), so the earlier arrivals do not each cost a wake-up */
        epsil_inputs_block(pending, 1, deadline_ns - now);
    }
}
