/* Replay of a recording through a service's step function (sim/replay.h).
 *
 * Which cycles a service ran: its shell answers cycle k with outputs stamped seq k, so the
 * recorded outputs say when it stepped. The replay walks the service's recorded primary output in
 * order (a repeated seq dropped) and steps once for each. Which inputs the step had: the output's
 * record (epsil_rig.idl, INPUTS_*: inputs_used_mask, input_seq, arm_count), filled by the live
 * shell: each input is the recorded sample of the cycle the live step used (a late companion: an
 * older cycle's), NULL where the live step had none, the arm as the shell had it. A recording
 * without the record (made before it, or by epsil sim) is replayed as before: an input the
 * recording has for k was there, else NULL (or held where the step takes no NULL), the arm from
 * the recorded RunControl's times.
 * seq, t_source_ns, side and the record are the shell's, not the step's, and are not compared. */
#include "sim/replay.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "actuator-controller/actuator-controller.h"
#include "epsil_rig.h"
#include "rack-fusion/rack-fusion.h"
#include "rig-sim/rig-sim.h"
#include "shaper/shaper.h"
#include "vehicle-gateway/vehicle-gateway.h"

/* ---- comparison --------------------------------------------------------------------------- */

typedef struct cmp_state {
    epsil_replay_result *res;
    double tol;
    int cycle_bad;
} cmp_state;

static epsil_replay_field *field_slot(epsil_replay_result *res, const char *topic, const char *field)
{
    for (size_t i = 0; i < res->nfields; i++)
        if (strcmp(res->fields[i].topic, topic) == 0 && strcmp(res->fields[i].field, field) == 0)
            return &res->fields[i];
    if (res->nfields == EPSIL_REPLAY_MAX_FIELDS)
        return NULL;
    epsil_replay_field *f = &res->fields[res->nfields++];
    memset(f, 0, sizeof *f);
    snprintf(f->topic, sizeof f->topic, "%s", topic);
    snprintf(f->field, sizeof f->field, "%s", field);
    return f;
}

/* The record of what the live step used (epsil_rig.idl, INPUTS_*): the shell's, not the step's. */
static int is_used_field(const char *name)
{
    return strcmp(name, "inputs_used_mask") == 0 || strcmp(name, "arm_count") == 0 || strcmp(name, "input_seq") == 0;
}

static double member_value(const epsil_rec_field *f, const void *row)
{
    const char *p = (const char *)row + f->offset;
    switch (f->kind) {
    case EPSIL_REC_U8: return (double)*(const uint8_t *)p;
    case EPSIL_REC_U32: { uint32_t v; memcpy(&v, p, sizeof v); return (double)v; }
    case EPSIL_REC_U64: { uint64_t v; memcpy(&v, p, sizeof v); return (double)v; }
    case EPSIL_REC_I64: { int64_t v; memcpy(&v, p, sizeof v); return (double)v; }
    case EPSIL_REC_F64: { double v; memcpy(&v, p, sizeof v); return v; }
    default: return 0.0;
    }
}

/* Compare a replayed sample with the recorded one (recorded NULL: not compared). */
static void compare(cmp_state *cs, epsil_rec_topic t, const void *replayed, const void *recorded)
{
    if (!recorded) {
        cs->res->skipped++;
        return;
    }
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    cs->res->compared++;
    for (size_t i = 0; i < ti->n_fields; i++) {
        const epsil_rec_field *f = &ti->fields[i];
        if (strcmp(f->name, "seq") == 0 || strcmp(f->name, "t_source_ns") == 0 || strcmp(f->name, "side") == 0 ||
            is_used_field(f->name) || f->kind == EPSIL_REC_STR || f->kind == EPSIL_REC_SUB)
            continue;
        double a = member_value(f, replayed), b = member_value(f, recorded);
        double d = (isnan(a) && isnan(b)) ? 0.0 : fabs(a - b);
        if (isnan(d))
            d = INFINITY;
        epsil_replay_field *slot = field_slot(cs->res, ti->name, f->name);
        if (!slot)
            continue;
        if (d > slot->max_abs_diff)
            slot->max_abs_diff = d;
        if (d > cs->tol) {
            slot->mismatches++;
            cs->cycle_bad = 1;
        }
    }
}

static void end_cycle(cmp_state *cs, uint64_t seq)
{
    cs->res->cycles++;
    if (cs->cycle_bad) {
        if (cs->res->mismatch_cycles == 0)
            cs->res->first_mismatch_seq = seq;
        cs->res->mismatch_cycles++;
    }
    cs->cycle_bad = 0;
}

/* The input of cycle seq, or (not NULL-able) the last one fed. */
static const void *input_hold(epsil_recording *r, epsil_rec_topic t, int side, uint64_t seq, const void **last,
                              epsil_replay_result *res)
{
    const void *p = epsil_recording_find(r, t, side, seq);
    if (p)
        *last = p;
    else if (*last)
        res->held_inputs++;
    return p ? p : *last;
}

static const void *input_or_null(epsil_recording *r, epsil_rec_topic t, int side, uint64_t seq,
                                 epsil_replay_result *res)
{
    const void *p = epsil_recording_find(r, t, side, seq);
    if (!p)
        res->null_inputs++;
    return p;
}

/* ---- per service -------------------------------------------------------------------------- */

/* Rows of topic t (side for keyed topics) in file order, a repeated or older seq dropped. */
typedef struct trigger_iter {
    epsil_rec_topic t;
    int side;
    size_t i;
    uint64_t prev;
    int have_prev;
} trigger_iter;

static const void *trigger_next(epsil_recording *r, trigger_iter *it)
{
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(it->t);
    while (it->i < r->n[it->t]) {
        const void *row = epsil_recording_row(r, it->t, it->i++);
        if (ti->key == EPSIL_REC_KEY_SIDE && *(const uint8_t *)row != it->side)
            continue;
        uint64_t s = epsil_rec_seq(ti, row);
        if (it->have_prev && s <= it->prev)
            continue;   /* repeated or old seq: the shell's input rejects it */
        it->prev = s;
        it->have_prev = 1;
        return row;
    }
    return NULL;
}


/* Input i of a step whose output's record is (mask, seq): the recorded sample of the cycle the
 * live step used, NULL where it had none (or the recording lacks it: counted missing). */
static const void *input_used(epsil_recording *r, epsil_rec_topic t, int side, uint32_t mask, const uint64_t *seq,
                              int i, epsil_replay_result *res)
{
    if (!(mask & (1u << i))) {
        res->null_inputs++;
        return NULL;
    }
    const void *p = epsil_recording_find(r, t, side, seq[i]);
    if (!p)
        res->missing_inputs++;
    return p;
}

static int filled(uint32_t mask)
{
    return (mask & epsil_INPUTS_FILLED) != 0;
}

/* Recordings without the record: the arm level and count the shell had by t_source_ns, from the
 * recorded RunControl (default_arm without any). */
typedef struct arm_by_time {
    size_t next;
    int armed;
    uint64_t count;
} arm_by_time;

static int arm_at(epsil_recording *r, arm_by_time *a, int64_t t_source_ns, int default_arm)
{
    const size_t n = r->n[EPSIL_REC_RUN_CONTROL];
    if (n == 0)
        return default_arm;
    for (; a->next < n; a->next++) {
        const epsil_RunControl *c = epsil_recording_row(r, EPSIL_REC_RUN_CONTROL, a->next);
        if (c->t_source_ns > t_source_ns)
            break;
        if (c->command == 1) {
            a->armed = 1;
            a->count++;
        } else if (c->command == 2 || c->command == 3) {
            a->armed = 0;
        }
    }
    return a->armed;
}

/* The n-th (from 1) RunControl arm of the recording, NULL if none. */
static const epsil_RunControl *nth_arm(epsil_recording *r, uint64_t n)
{
    uint64_t seen = 0;
    for (size_t i = 0; i < r->n[EPSIL_REC_RUN_CONTROL]; i++) {
        const epsil_RunControl *c = epsil_recording_row(r, EPSIL_REC_RUN_CONTROL, i);
        if (c->command == 1 && ++seen == n)
            return c;
    }
    return NULL;
}

/* The controllers' FSM states after their step k-1, where the live step had them (record bits
 * first, first + 1) or, without the record, where the recording has ActuatorCommand[k-1]. */
static void controller_states(epsil_recording *r, uint32_t mask, const uint64_t *seq, int first, uint64_t k,
                              int st[2])
{
    for (int i = 0; i < 2; i++) {
        st[i] = -1;
        if (k == 0 || (filled(mask) && !(mask & (1u << (first + i)))))
            continue;
        const epsil_ActuatorCommand *c =
            epsil_recording_find(r, EPSIL_REC_ACTUATOR_COMMAND, i, filled(mask) ? seq[first + i] : k - 1);
        st[i] = c ? c->fsm_state : -1;
    }
}

static int replay_fusion(epsil_recording *r, const epsil_params *p, cmp_state *cs, epsil_error *err)
{
    epsil_fusion *f = NULL;
    int rc = epsil_fusion_new(p, &f, err);
    if (rc < 0)
        return rc;
    trigger_iter it = { .t = EPSIL_REC_RACK_STATE };
    const epsil_RackState *rec;
    while (rc == 0 && (rec = trigger_next(r, &it))) {
        const uint64_t k = rec->seq;
        const epsil_RigSensors *sens;
        const epsil_ActuatorFeedback *fl, *fr;
        if (filled(rec->inputs_used_mask)) {
            sens = input_used(r, EPSIL_REC_RIG_SENSORS, 0, rec->inputs_used_mask, rec->input_seq, 0, cs->res);
            fl = input_used(r, EPSIL_REC_ACTUATOR_FEEDBACK, 0, rec->inputs_used_mask, rec->input_seq, 1, cs->res);
            fr = input_used(r, EPSIL_REC_ACTUATOR_FEEDBACK, 1, rec->inputs_used_mask, rec->input_seq, 2, cs->res);
        } else {
            sens = input_or_null(r, EPSIL_REC_RIG_SENSORS, 0, k, cs->res);
            fl = input_or_null(r, EPSIL_REC_ACTUATOR_FEEDBACK, 0, k, cs->res);
            fr = input_or_null(r, EPSIL_REC_ACTUATOR_FEEDBACK, 1, k, cs->res);
        }
        if (!sens) {
            rc = epsil_fail(err, -ENODATA, "%s: the RigSensors[%llu] that rack-fusion's step of cycle %llu used "
                            "is not in the recording", r->path, (unsigned long long)rec->input_seq[0],
                            (unsigned long long)k);
            break;
        }
        epsil_RackState rack;
        memset(&rack, 0, sizeof rack);
        rc = epsil_fusion_step(f, sens, fl, fr, &rack);
        if (rc < 0) {
            epsil_fail(err, rc, "rack-fusion step failed at seq %llu", (unsigned long long)k);
            break;
        }
        compare(cs, EPSIL_REC_RACK_STATE, &rack, rec);
        end_cycle(cs, k);
    }
    epsil_fusion_free(f);
    return rc;
}

/* The gateway over the run (epsil_gateway_session, as the service runs it): the arm's manoeuvre
 * built when the arm came in, the step given the arm as the shell had it and, in the lockstep
 * pre-roll, the controllers' states of k-1. */
static int replay_gateway(epsil_recording *r, const epsil_params *p, const char *manoeuvre, double duration_s,
                          const epsil_replay_opts *o, cmp_state *cs, epsil_error *err)
{
    epsil_gateway_session *g = NULL;
    int rc = epsil_gateway_session_new(p, manoeuvre, duration_s, o->lockstep, &g, err);
    if (rc < 0)
        return rc;
    epsil_DriverCommand drv0;
    memset(&drv0, 0, sizeof drv0);
    epsil_gateway_session_first_command(g, &drv0);
    compare(cs, EPSIL_REC_DRIVER_COMMAND, &drv0, epsil_recording_find(r, EPSIL_REC_DRIVER_COMMAND, 0, 0));
    trigger_iter it = { .t = EPSIL_REC_TIEROD_TARGET };
    const epsil_TieRodTarget *rec;
    const void *last_rack = NULL;
    arm_by_time abt = { 0 };
    uint64_t arms_loaded = 0;
    while (rc == 0 && (rec = trigger_next(r, &it))) {
        const uint64_t k = rec->seq;
        const uint32_t mask = rec->inputs_used_mask;
        const epsil_RackState *rack = filled(mask)
                                          ? input_used(r, EPSIL_REC_RACK_STATE, 0, mask, rec->input_seq, 0, cs->res)
                                          : input_hold(r, EPSIL_REC_RACK_STATE, 0, k, &last_rack, cs->res);
        if (!rack) {
            cs->res->skipped++;
            continue;
        }
        epsil_gateway_session_in in = { .rack = rack, .fsm_state = { -1, -1 } };
        uint64_t arms;
        if (filled(mask)) {
            in.armed = (mask & epsil_INPUTS_ARMED) != 0;
            arms = rec->arm_count;
        } else {
            in.armed = o->lockstep ? 1 : arm_at(r, &abt, rack->t_source_ns, o->default_arm);
            arms = o->lockstep ? 1 : abt.count;
        }
        const epsil_RunControl *arm = arms ? nth_arm(r, arms) : NULL;
        for (; arms_loaded < arms; arms_loaded++) { /* the shell builds an arm's manoeuvre on its arrival */
            const epsil_RunControl *a = nth_arm(r, arms_loaded + 1);
            epsil_error lerr = { 0 };
            if (a)
                epsil_gateway_session_load(g, a->manoeuvre, a->duration_s, &lerr);
        }
        in.manoeuvre = arm ? arm->manoeuvre : NULL;
        in.duration_s = arm ? arm->duration_s : 0.0;
        if (o->lockstep && epsil_gateway_session_wants_states(g))
            controller_states(r, mask, rec->input_seq, 1, k, in.fsm_state);
        epsil_TieRodTarget trt;
        epsil_VehicleState veh;
        epsil_DriverCommand drv;
        unsigned ev = 0;
        rc = epsil_gateway_session_step(g, &in, &trt, &veh, &drv, &ev);
        if (rc < 0) {
            epsil_fail(err, rc, "vehicle-gateway step failed at seq %llu", (unsigned long long)k);
            break;
        }
        compare(cs, EPSIL_REC_TIEROD_TARGET, &trt, rec);
        compare(cs, EPSIL_REC_VEHICLE_STATE, &veh, epsil_recording_find(r, EPSIL_REC_VEHICLE_STATE, 0, k));
        compare(cs, EPSIL_REC_DRIVER_COMMAND, &drv, epsil_recording_find(r, EPSIL_REC_DRIVER_COMMAND, 0, k + 1));
        end_cycle(cs, k);
    }
    epsil_gateway_session_free(g);
    return rc;
}

/* The shaper; under --lockstep with the shaper enabled, the pre-roll as the service tracks it. */
static int replay_shaper(epsil_recording *r, const epsil_params *p, const epsil_replay_opts *o, cmp_state *cs,
                         epsil_error *err)
{
    epsil_shaper *s = NULL;
    int rc = epsil_shaper_new(p, &s, err);
    if (rc < 0)
        return rc;
    const int track = o->lockstep && p->shaper.enabled;
    epsil_preroll pr;
    epsil_preroll_init(&pr, p->sim.dt_s);
    trigger_iter it = { .t = EPSIL_REC_TIEROD_COMMAND };
    const void *last_rack = NULL, *last_trt = NULL;
    const epsil_TieRodCommand *rec;
    while (rc == 0 && (rec = trigger_next(r, &it))) {
        const uint64_t k = rec->seq;
        const uint32_t mask = rec->inputs_used_mask;
        int preroll = 0;
        if (track && !pr.done) {
            int st[2];
            controller_states(r, mask, rec->input_seq, 2, k, st);
            preroll = !epsil_preroll_step(&pr, k, st[0], st[1]);
        }
        const epsil_TieRodTarget *trt;
        const epsil_RackState *rack = NULL;
        if (filled(mask)) {
            trt = input_used(r, EPSIL_REC_TIEROD_TARGET, 0, mask, rec->input_seq, 0, cs->res);
            if (!preroll)
                rack = input_used(r, EPSIL_REC_RACK_STATE, 0, mask, rec->input_seq, 1, cs->res);
        } else {
            trt = input_hold(r, EPSIL_REC_TIEROD_TARGET, 0, k, &last_trt, cs->res);
            rack = input_hold(r, EPSIL_REC_RACK_STATE, 0, k, &last_rack, cs->res);
            if (!rack && !preroll)
                trt = NULL;
        }
        if (!trt) {
            cs->res->skipped++;
            continue;
        }
        epsil_TieRodCommand cmd;
        memset(&cmd, 0, sizeof cmd);
        if (preroll)
            epsil_shaper_preroll(trt, &cmd);
        else
            rc = epsil_shaper_step(s, trt, rack, &cmd);
        if (rc < 0) {
            epsil_fail(err, rc, "shaper step failed at seq %llu", (unsigned long long)k);
            break;
        }
        compare(cs, EPSIL_REC_TIEROD_COMMAND, &cmd, rec);
        end_cycle(cs, k);
    }
    epsil_shaper_free(s);
    return rc;
}

/* A controller; its arm as the service presents it (epsil_actctl_arm_step). */
static int replay_actctl(epsil_recording *r, const epsil_params *p, int side, const epsil_replay_opts *o,
                         cmp_state *cs, epsil_error *err)
{
    epsil_actctl *c = NULL;
    int rc = epsil_actctl_new(p, side, &c, err);
    if (rc < 0)
        return rc;
    epsil_actctl_arm arm;
    epsil_actctl_arm_init(&arm, o->lockstep);
    arm_by_time abt = { 0 };
    trigger_iter it = { .t = EPSIL_REC_ACTUATOR_COMMAND, .side = side };
    const epsil_ActuatorCommand *rec;
    while (rc == 0 && (rec = trigger_next(r, &it))) {
        const uint64_t k = rec->seq;
        const uint32_t mask = rec->inputs_used_mask;
        epsil_actctl_inputs in = { 0 };
        int armed;
        uint64_t arms;
        if (filled(mask)) {
            in.fb = input_used(r, EPSIL_REC_ACTUATOR_FEEDBACK, side, mask, rec->input_seq, 0, cs->res);
            in.target = input_used(r, EPSIL_REC_TIEROD_COMMAND, 0, mask, rec->input_seq, 1, cs->res);
            in.rack = input_used(r, EPSIL_REC_RACK_STATE, 0, mask, rec->input_seq, 2, cs->res);
            armed = (mask & epsil_INPUTS_ARMED) != 0;
            arms = rec->arm_count;
        } else {
            in.fb = input_or_null(r, EPSIL_REC_ACTUATOR_FEEDBACK, side, k, cs->res);
            in.target = input_or_null(r, EPSIL_REC_TIEROD_COMMAND, 0, k, cs->res);
            in.rack = input_or_null(r, EPSIL_REC_RACK_STATE, 0, k, cs->res);
            armed = o->lockstep ? 1 : arm_at(r, &abt, in.fb ? in.fb->t_source_ns : rec->t_source_ns, o->default_arm);
            arms = r->n[EPSIL_REC_RUN_CONTROL] == 0 && armed ? 1 : abt.count;
        }
        in.arm = epsil_actctl_arm_step(&arm, armed, arms, &in);
        epsil_ActuatorCommand cmd;
        memset(&cmd, 0, sizeof cmd);
        rc = epsil_actctl_step(c, &in, &cmd);
        if (rc < 0) {
            epsil_fail(err, rc, "actuator-controller step failed at seq %llu", (unsigned long long)k);
            break;
        }
        compare(cs, EPSIL_REC_ACTUATOR_COMMAND, &cmd, rec);
        end_cycle(cs, k);
    }
    epsil_actctl_free(c);
    return rc;
}

/* Step k's commands (outputs k+1's record, or without it ActuatorCommand[k] and the newest
 * DriverCommand, the gateway's for k+1, held when missing). */
static void rigsim_inputs(epsil_recording *r, uint64_t k, const epsil_RigSensors *out, epsil_DriverCommand *drv_held,
                          const epsil_ActuatorCommand *cmd[2], const epsil_DriverCommand **drv, epsil_replay_result *res)
{
    if (out && filled(out->inputs_used_mask)) {
        for (int i = 0; i < 2; i++)
            cmd[i] = input_used(r, EPSIL_REC_ACTUATOR_COMMAND, i, out->inputs_used_mask, out->input_seq, i, res);
        *drv = input_used(r, EPSIL_REC_DRIVER_COMMAND, 0, out->inputs_used_mask, out->input_seq, 2, res);
        return;
    }
    for (int i = 0; i < 2; i++)
        cmd[i] = input_or_null(r, EPSIL_REC_ACTUATOR_COMMAND, i, k, res);
    const epsil_DriverCommand *d = epsil_recording_find(r, EPSIL_REC_DRIVER_COMMAND, 0, k + 1);
    if (d)
        *drv_held = *d;
    else
        res->held_inputs++;
    *drv = drv_held;
}

static int replay_rigsim(epsil_recording *r, const epsil_params *p, cmp_state *cs, epsil_error *err)
{
    const epsil_rec_topic out = EPSIL_REC_RIG_SENSORS;
    if (r->n[out] == 0)
        return epsil_fail(err, -ENODATA, "%s: no RigSensors recorded", r->path);
    const epsil_RigSensors *first = epsil_recording_row(r, out, 0);
    if (first->seq != 0)
        return epsil_fail(err, -EINVAL, "%s: rig-sim replay needs the run from cycle 0 (first RigSensors seq %llu)",
                          r->path, (unsigned long long)first->seq);
    epsil_rigsim *g = NULL;
    int rc = epsil_rigsim_new(p, &g, err);
    if (rc < 0)
        return rc;
    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    memset(&sens, 0, sizeof sens);
    memset(fb, 0, sizeof fb);
    epsil_rigsim_sample(g, &sens, fb);
    compare(cs, out, &sens, first);
    for (int s = 0; s < 2; s++)
        compare(cs, EPSIL_REC_ACTUATOR_FEEDBACK, &fb[s], epsil_recording_find(r, EPSIL_REC_ACTUATOR_FEEDBACK, s, 0));
    end_cycle(cs, 0);
    epsil_DriverCommand drv_held;
    memset(&drv_held, 0, sizeof drv_held);
    uint64_t seq_first = 0, seq_last = 0;
    epsil_recording_seq_range(r, out, 0, &seq_first, &seq_last);
    /* the plant steps every cycle, k -> k+1, whether or not the recorder got its output */
    for (uint64_t k = 0; k < seq_last && rc == 0; k++) {
        const epsil_RigSensors *rec = epsil_recording_find(r, out, 0, k + 1);
        const epsil_ActuatorCommand *cmd[2];
        const epsil_DriverCommand *drv;
        rigsim_inputs(r, k, rec, &drv_held, cmd, &drv, cs->res);
        rc = epsil_rigsim_step(g, cmd[0], cmd[1], drv, &sens, fb, err);
        if (rc < 0) {
            epsil_error_prefix(err, "rig-sim step at seq %llu: ", (unsigned long long)k);
            break;
        }
        compare(cs, out, &sens, rec);
        for (int s = 0; s < 2; s++)
            compare(cs, EPSIL_REC_ACTUATOR_FEEDBACK, &fb[s],
                    epsil_recording_find(r, EPSIL_REC_ACTUATOR_FEEDBACK, s, k + 1));
        end_cycle(cs, k + 1);
    }
    epsil_rigsim_free(g);
    return rc;
}

int epsil_replay_service(epsil_recording *r, const char *service, const epsil_params *p,
                         const epsil_replay_opts *opts, epsil_replay_result *res, epsil_error *err)
{
    memset(res, 0, sizeof *res);
    const epsil_replay_opts none = { 0 };
    const epsil_replay_opts *o = opts ? opts : &none;
    cmp_state cs = { .res = res, .tol = o->tolerance };
    if (strcmp(service, "rack-fusion") == 0)
        return replay_fusion(r, p, &cs, err);
    if (strcmp(service, "shaper") == 0)
        return replay_shaper(r, p, o, &cs, err);
    if (strcmp(service, "rig-sim") == 0)
        return replay_rigsim(r, p, &cs, err);
    if (strcmp(service, "actuator-controller:left") == 0 || strcmp(service, "actuator-controller:right") == 0)
        return replay_actctl(r, p, strstr(service, "right") ? 1 : 0, o, &cs, err);
    if (strcmp(service, "vehicle-gateway") == 0) {
        char man[128] = "";
        double dur = 0;
        if (o->manoeuvre) {
            snprintf(man, sizeof man, "%s", o->manoeuvre);
            dur = o->duration_s;
        } else if (epsil_recording_manoeuvre(r, man, sizeof man, &dur) < 0) {
            return epsil_fail(err, -ENOENT, "%s: no RunControl arm with a manoeuvre recorded: give --manoeuvre",
                              r->path);
        }
        return replay_gateway(r, p, man, dur, o, &cs, err);
    }
    return epsil_fail(err, -EINVAL, "unknown service '%s' (rack-fusion, vehicle-gateway, shaper, "
                      "actuator-controller:left|right, rig-sim)", service);
}
