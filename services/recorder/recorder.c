#include "recorder/recorder.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- field tables (mirror the IDL files; offsets from the generated structs) ------------------ */

#define FLD(T, m, k) { #m, offsetof(T, m), k, sizeof(((T *)0)->m), 1, NULL, 0 }
#define FSTR(T, m) { #m, offsetof(T, m), EPSIL_REC_STR, sizeof(((T *)0)->m), 1, NULL, 0 }
#define NF(a) (sizeof(a) / sizeof((a)[0]))

static const epsil_rec_field f_rig[] = {
    FLD(epsil_RigSensors, seq, EPSIL_REC_U64),
    FLD(epsil_RigSensors, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_RigSensors, sw_angle_rad, EPSIL_REC_F64),
    FLD(epsil_RigSensors, sw_torque_Nm, EPSIL_REC_F64),
    FLD(epsil_RigSensors, rack_pos_laser_m, EPSIL_REC_F64),
    FLD(epsil_RigSensors, vehicle_speed_mps, EPSIL_REC_F64),
};

static const epsil_rec_field f_afb[] = {
    FLD(epsil_ActuatorFeedback, side, EPSIL_REC_U8),
    FLD(epsil_ActuatorFeedback, seq, EPSIL_REC_U64),
    FLD(epsil_ActuatorFeedback, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_ActuatorFeedback, rod_pos_m, EPSIL_REC_F64),
    FLD(epsil_ActuatorFeedback, rod_vel_mps, EPSIL_REC_F64),
    FLD(epsil_ActuatorFeedback, loadcell_force_N, EPSIL_REC_F64),
    FLD(epsil_ActuatorFeedback, current_A, EPSIL_REC_F64),
    FLD(epsil_ActuatorFeedback, tierod_perp_N, EPSIL_REC_F64),
    FLD(epsil_ActuatorFeedback, drive_fault, EPSIL_REC_U8),
};

static const epsil_rec_field f_acmd[] = {
    FLD(epsil_ActuatorCommand, side, EPSIL_REC_U8),
    FLD(epsil_ActuatorCommand, seq, EPSIL_REC_U64),
    FLD(epsil_ActuatorCommand, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_ActuatorCommand, current_cmd_A, EPSIL_REC_F64),
    FLD(epsil_ActuatorCommand, force_target_N, EPSIL_REC_F64),
    FLD(epsil_ActuatorCommand, force_ff_N, EPSIL_REC_F64),
    FLD(epsil_ActuatorCommand, fsm_state, EPSIL_REC_U8),
    FLD(epsil_ActuatorCommand, misses, EPSIL_REC_U32),
};

static const epsil_rec_field f_rack[] = {
    FLD(epsil_RackState, seq, EPSIL_REC_U64),
    FLD(epsil_RackState, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_RackState, rack_pos_m, EPSIL_REC_F64),
    FLD(epsil_RackState, rack_vel_mps, EPSIL_REC_F64),
    FLD(epsil_RackState, rack_acc_mps2, EPSIL_REC_F64),
    FLD(epsil_RackState, sw_angle_rad, EPSIL_REC_F64),
    FLD(epsil_RackState, sw_torque_Nm, EPSIL_REC_F64),
    FLD(epsil_RackState, vehicle_speed_mps, EPSIL_REC_F64),
};

static const epsil_rec_field f_trt[] = {
    FLD(epsil_TieRodTarget, seq, EPSIL_REC_U64),
    FLD(epsil_TieRodTarget, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_TieRodTarget, force_left_N, EPSIL_REC_F64),
    FLD(epsil_TieRodTarget, force_right_N, EPSIL_REC_F64),
    FLD(epsil_TieRodTarget, perp_left_N, EPSIL_REC_F64),
    FLD(epsil_TieRodTarget, perp_right_N, EPSIL_REC_F64),
    FLD(epsil_TieRodTarget, vehicle_speed_mps, EPSIL_REC_F64),
    FLD(epsil_TieRodTarget, sw_angle_rad, EPSIL_REC_F64),
    FLD(epsil_TieRodTarget, lat_acc_mps2, EPSIL_REC_F64),
};

static const epsil_rec_field f_trc[] = {
    FLD(epsil_TieRodCommand, seq, EPSIL_REC_U64),
    FLD(epsil_TieRodCommand, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_TieRodCommand, force_left_N, EPSIL_REC_F64),
    FLD(epsil_TieRodCommand, force_right_N, EPSIL_REC_F64),
    FLD(epsil_TieRodCommand, shaper_active, EPSIL_REC_U8),
    FLD(epsil_TieRodCommand, model_sw_torque_Nm, EPSIL_REC_F64),
    FLD(epsil_TieRodCommand, model_rack_pos_m, EPSIL_REC_F64),
};

static const epsil_rec_field f_drv[] = {
    FLD(epsil_DriverCommand, seq, EPSIL_REC_U64),
    FLD(epsil_DriverCommand, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_DriverCommand, sw_angle_rad, EPSIL_REC_F64),
    FLD(epsil_DriverCommand, sw_rate_rad_per_s, EPSIL_REC_F64),
    FLD(epsil_DriverCommand, sw_acc_rad_per_s2, EPSIL_REC_F64),
    FLD(epsil_DriverCommand, vehicle_speed_mps, EPSIL_REC_F64),
};

static const epsil_rec_field f_veh[] = {
    FLD(epsil_VehicleState, seq, EPSIL_REC_U64),
    FLD(epsil_VehicleState, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_VehicleState, x_m, EPSIL_REC_F64),
    FLD(epsil_VehicleState, y_m, EPSIL_REC_F64),
    FLD(epsil_VehicleState, yaw_rad, EPSIL_REC_F64),
    FLD(epsil_VehicleState, speed_mps, EPSIL_REC_F64),
    FLD(epsil_VehicleState, yaw_rate_rad_per_s, EPSIL_REC_F64),
    FLD(epsil_VehicleState, lat_acc_mps2, EPSIL_REC_F64),
    FLD(epsil_VehicleState, slip_front_rad, EPSIL_REC_F64),
    FLD(epsil_VehicleState, slip_rear_rad, EPSIL_REC_F64),
    FLD(epsil_VehicleState, road_wheel_angle_rad, EPSIL_REC_F64),
};

static const epsil_rec_field f_run[] = {
    FLD(epsil_RunControl, seq, EPSIL_REC_U64),
    FLD(epsil_RunControl, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_RunControl, command, EPSIL_REC_U8),
    FSTR(epsil_RunControl, manoeuvre),
    FLD(epsil_RunControl, duration_s, EPSIL_REC_F64),
};

static const epsil_rec_field f_input[] = {
    FSTR(epsil_InputStatus, topic),
    FLD(epsil_InputStatus, samples, EPSIL_REC_U64),
    FLD(epsil_InputStatus, deadline_misses, EPSIL_REC_U64),
    FLD(epsil_InputStatus, dds_deadline_misses, EPSIL_REC_U64),
    FLD(epsil_InputStatus, seq_gaps, EPSIL_REC_U64),
    FLD(epsil_InputStatus, rejected, EPSIL_REC_U64),
    FLD(epsil_InputStatus, latency_p50_us, EPSIL_REC_F64),
    FLD(epsil_InputStatus, latency_p99_us, EPSIL_REC_F64),
    FLD(epsil_InputStatus, latency_max_us, EPSIL_REC_F64),
    FLD(epsil_InputStatus, hop_p50_us, EPSIL_REC_F64),
    FLD(epsil_InputStatus, hop_p99_us, EPSIL_REC_F64),
    FLD(epsil_InputStatus, hop_max_us, EPSIL_REC_F64),
};

static const epsil_rec_field f_status[] = {
    FSTR(epsil_ServiceStatus, service),
    FLD(epsil_ServiceStatus, instance, EPSIL_REC_U8),
    FLD(epsil_ServiceStatus, seq, EPSIL_REC_U64),
    FLD(epsil_ServiceStatus, t_source_ns, EPSIL_REC_I64),
    FLD(epsil_ServiceStatus, cycles, EPSIL_REC_U64),
    FLD(epsil_ServiceStatus, overruns, EPSIL_REC_U64),
    FLD(epsil_ServiceStatus, late_cycles, EPSIL_REC_U64),
    FLD(epsil_ServiceStatus, state, EPSIL_REC_U8),
    FLD(epsil_ServiceStatus, cpu_us_per_cycle, EPSIL_REC_F64),
    FLD(epsil_ServiceStatus, rss_MB, EPSIL_REC_F64),
    FLD(epsil_ServiceStatus, n_inputs, EPSIL_REC_U32),
    { "inputs", offsetof(epsil_ServiceStatus, inputs), EPSIL_REC_SUB, sizeof(epsil_InputStatus),
      epsil_STATUS_MAX_INPUTS, f_input, NF(f_input) },
    FLD(epsil_ServiceStatus, timer_late, EPSIL_REC_U64),
    FLD(epsil_ServiceStatus, uptime_s, EPSIL_REC_F64),
};

#define TOPIC(name, T, key, f) \
    { name, sizeof(T), offsetof(T, seq), offsetof(T, t_source_ns), key, f, NF(f) }

static const epsil_rec_topic_info topics[EPSIL_REC_NTOPICS] = {
    [EPSIL_REC_RIG_SENSORS] = TOPIC("RigSensors", epsil_RigSensors, EPSIL_REC_KEY_NONE, f_rig),
    [EPSIL_REC_ACTUATOR_FEEDBACK] =
        TOPIC("ActuatorFeedback", epsil_ActuatorFeedback, EPSIL_REC_KEY_SIDE, f_afb),
    [EPSIL_REC_ACTUATOR_COMMAND] =
        TOPIC("ActuatorCommand", epsil_ActuatorCommand, EPSIL_REC_KEY_SIDE, f_acmd),
    [EPSIL_REC_RACK_STATE] = TOPIC("RackState", epsil_RackState, EPSIL_REC_KEY_NONE, f_rack),
    [EPSIL_REC_TIEROD_TARGET] = TOPIC("TieRodTarget", epsil_TieRodTarget, EPSIL_REC_KEY_NONE, f_trt),
    [EPSIL_REC_TIEROD_COMMAND] =
        TOPIC("TieRodCommand", epsil_TieRodCommand, EPSIL_REC_KEY_NONE, f_trc),
    [EPSIL_REC_DRIVER_COMMAND] =
        TOPIC("DriverCommand", epsil_DriverCommand, EPSIL_REC_KEY_NONE, f_drv),
    [EPSIL_REC_VEHICLE_STATE] = TOPIC("VehicleState", epsil_VehicleState, EPSIL_REC_KEY_NONE, f_veh),
    [EPSIL_REC_RUN_CONTROL] = TOPIC("RunControl", epsil_RunControl, EPSIL_REC_KEY_NONE, f_run),
    [EPSIL_REC_SERVICE_STATUS] =
        TOPIC("ServiceStatus", epsil_ServiceStatus, EPSIL_REC_KEY_SERVICE, f_status),
};

const epsil_rec_topic_info *epsil_rec_topic_get(epsil_rec_topic t)
{
    if ((int)t < 0 || t >= EPSIL_REC_NTOPICS)
        return NULL;
    return &topics[t];
}

int epsil_rec_topic_find(const char *name)
{
    for (int i = 0; i < EPSIL_REC_NTOPICS; i++)
        if (strcmp(topics[i].name, name) == 0)
            return i;
    return -1;
}

static int ends_with(const char *s, const char *suf)
{
    size_t n = strlen(s), m = strlen(suf);
    return n > m && strcmp(s + n - m, suf) == 0;
}

const char *epsil_rec_unit(const char *name)
{
    /* longest suffixes first: _rad_per_s2 before _rad_per_s before _s, _mps2 before _mps */
    static const struct { const char *suffix, *unit; } units[] = {
        { "_rad_per_s2", "rad/s^2" }, { "_rad_per_s", "rad/s" }, { "_mps2", "m/s^2" },
        { "_mps", "m/s" },            { "_Nm", "N.m" },          { "_ns", "ns" },
        { "_us", "us" },              { "_MB", "MB" },           { "_rad", "rad" },
        { "_m", "m" },                { "_N", "N" },             { "_A", "A" },
        { "_s", "s" },
    };
    for (size_t i = 0; i < NF(units); i++)
        if (ends_with(name, units[i].suffix))
            return units[i].unit;
    if (strcmp(name, "topic") == 0 || strcmp(name, "service") == 0 || strcmp(name, "manoeuvre") == 0)
        return "";
    return "1";
}

/* ---- seq counting ------------------------------------------------------------------------- */

enum epsil_seq_class epsil_seq_counter_add(epsil_seq_counter *c, uint64_t seq)
{
    c->received++;
    if (!c->started) {
        c->started = 1;
        c->first_seq = c->last_seq = seq;
        return EPSIL_SEQ_FIRST;
    }
    uint64_t d = seq - c->last_seq;   /* modulo 2^64: wrap-around is a normal step */
    if (c->zero_is_initial && c->last_seq == 0 && seq > 0 && seq < (UINT64_C(1) << 63)) {
        c->last_seq = seq;   /* the first cycle after the initial sample: the count starts */
        return EPSIL_SEQ_NEXT;
    }
    if (d == 1) {
        c->last_seq = seq;
        return EPSIL_SEQ_NEXT;
    }
    if (d == 0) {
        c->duplicates++;
        return EPSIL_SEQ_DUPLICATE;
    }
    uint64_t back = c->last_seq - seq;
    if (seq == 0 || (back >= EPSIL_SEQ_RESTART_WINDOW && d >= (UINT64_C(1) << 63))) {
        c->restarts++;   /* a publisher that starts again counts from 0 */
        c->last_seq = seq;
        return EPSIL_SEQ_RESTART;
    }
    if (back < EPSIL_SEQ_RESTART_WINDOW) {
        c->late++;
        return EPSIL_SEQ_LATE;
    }
    c->gaps += d - 1;
    c->gap_events++;
    c->last_seq = seq;
    return EPSIL_SEQ_GAP;
}

/* ---- recorder ----------------------------------------------------------------------------- */

typedef struct rec_buffer {
    unsigned char *rows;
    size_t n, cap;
} rec_buffer;

typedef struct rec_slot {
    uint64_t key;       /* side, or hash of service + instance */
    epsil_rec_instance inst;
} rec_slot;

struct epsil_recorder {
    size_t block_rows;
    rec_buffer buf[EPSIL_REC_NTOPICS];
    rec_slot slots[EPSIL_REC_NTOPICS][EPSIL_REC_MAX_INSTANCES];
    size_t n_slots[EPSIL_REC_NTOPICS];
};

int epsil_recorder_new(size_t block_rows, epsil_recorder **ret, epsil_error *err)
{
    *ret = NULL;
    if (block_rows == 0)
        return epsil_fail(err, -EINVAL, "recorder: block_rows must be > 0");
    epsil_recorder *r = calloc(1, sizeof *r);
    if (!r)
        return epsil_fail(err, -ENOMEM, "recorder: out of memory");
    r->block_rows = block_rows;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        r->buf[t].cap = block_rows;
        r->buf[t].rows = malloc(block_rows * topics[t].size);
        if (!r->buf[t].rows) {
            epsil_recorder_free(r);
            return epsil_fail(err, -ENOMEM, "recorder: out of memory for %zu rows", block_rows);
        }
    }
    *ret = r;
    return 0;
}

void epsil_recorder_free(epsil_recorder *r)
{
    if (!r)
        return;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        free(r->buf[t].rows);
    free(r);
}

static uint64_t fnv1a(const char *s, size_t n, uint64_t h)
{
    for (size_t i = 0; i < n && s[i]; i++) {
        h ^= (unsigned char)s[i];
        h *= UINT64_C(1099511628211);
    }
    return h;
}

static rec_slot *slot_for(epsil_recorder *r, epsil_rec_topic t, const void *sample)
{
    const epsil_rec_topic_info *ti = &topics[t];
    uint64_t key = 0;
    char name[EPSIL_REC_INSTANCE_NAME] = "";
    if (ti->key == EPSIL_REC_KEY_SIDE) {
        uint8_t side = *(const uint8_t *)sample;   /* side is the first member of both */
        key = side;
        snprintf(name, sizeof name, "%s", side == 0 ? "left" : side == 1 ? "right" : "side?");
        if (side > 1)
            snprintf(name, sizeof name, "side%u", side);
    } else if (ti->key == EPSIL_REC_KEY_SERVICE) {
        const epsil_ServiceStatus *st = sample;
        key = fnv1a(st->service, sizeof st->service, UINT64_C(14695981039346656037));
        key = key * 31 + st->instance;
        snprintf(name, sizeof name, "%.31s/%u", st->service, st->instance);
    }
    for (size_t i = 0; i < r->n_slots[t]; i++)
        if (r->slots[t][i].key == key)
            return &r->slots[t][i];
    if (r->n_slots[t] == EPSIL_REC_MAX_INSTANCES)
        return &r->slots[t][EPSIL_REC_MAX_INSTANCES - 1];   /* overflow: pooled in the last */
    rec_slot *s = &r->slots[t][r->n_slots[t]++];
    memset(s, 0, sizeof *s);
    s->key = key;
    s->inst.topic = t;
    s->inst.c.zero_is_initial = t != EPSIL_REC_RUN_CONTROL && t != EPSIL_REC_SERVICE_STATUS;
    snprintf(s->inst.instance, sizeof s->inst.instance, "%s", name);
    return s;
}

int epsil_recorder_add(epsil_recorder *r, epsil_rec_topic t, const void *sample)
{
    if ((int)t < 0 || t >= EPSIL_REC_NTOPICS)
        return -EINVAL;
    rec_buffer *b = &r->buf[t];
    const size_t sz = topics[t].size;
    if (b->n == b->cap) {
        size_t cap = b->cap * 2;
        unsigned char *p = realloc(b->rows, cap * sz);
        if (!p)
            return -ENOMEM;
        b->rows = p;
        b->cap = cap;
    }
    memcpy(b->rows + b->n * sz, sample, sz);
    b->n++;
    epsil_seq_counter_add(&slot_for(r, t, sample)->inst.c, epsil_rec_seq(&topics[t], sample));
    return b->n >= r->block_rows ? 1 : 0;
}

const void *epsil_recorder_rows(const epsil_recorder *r, epsil_rec_topic t, size_t *n)
{
    *n = r->buf[t].n;
    return r->buf[t].rows;
}

void epsil_recorder_clear(epsil_recorder *r, epsil_rec_topic t)
{
    r->buf[t].n = 0;
}

size_t epsil_recorder_buffered(const epsil_recorder *r)
{
    size_t n = 0;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        n += r->buf[t].n;
    return n;
}

size_t epsil_recorder_instances(const epsil_recorder *r, epsil_rec_instance *out, size_t max)
{
    size_t k = 0;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        for (size_t i = 0; i < r->n_slots[t]; i++, k++)
            if (out && k < max)
                out[k] = r->slots[t][i].inst;
    return k;
}

void epsil_recorder_topic_counter(const epsil_recorder *r, epsil_rec_topic t, epsil_seq_counter *sum)
{
    memset(sum, 0, sizeof *sum);
    for (size_t i = 0; i < r->n_slots[t]; i++) {
        const epsil_seq_counter *c = &r->slots[t][i].inst.c;
        sum->received += c->received;
        sum->gaps += c->gaps;
        sum->gap_events += c->gap_events;
        sum->duplicates += c->duplicates;
        sum->late += c->late;
        sum->restarts += c->restarts;
        if (!sum->started || c->first_seq < sum->first_seq)
            sum->first_seq = c->first_seq;
        if (!sum->started || c->last_seq > sum->last_seq)
            sum->last_seq = c->last_seq;
        sum->started = 1;
    }
}

void epsil_recorder_fill_status(const epsil_recorder *r, int part, epsil_ServiceStatus *st)
{
    const int first = part == 0 ? 0 : epsil_STATUS_MAX_INPUTS;
    const int last = part == 0 ? epsil_STATUS_MAX_INPUTS : EPSIL_REC_NTOPICS;
    st->n_inputs = 0;
    for (int t = first; t < last && t < EPSIL_REC_NTOPICS; t++) {
        epsil_InputStatus *in = &st->inputs[st->n_inputs++];
        epsil_seq_counter c;
        epsil_recorder_topic_counter(r, (epsil_rec_topic)t, &c);
        snprintf(in->topic, sizeof in->topic, "%s", topics[t].name);
        in->samples = c.received;
        in->seq_gaps = c.gaps;
        in->rejected = c.duplicates + c.late + c.restarts;
    }
}
