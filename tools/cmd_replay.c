/* epsil replay RUN.h5 --service NAME: feed a service's recorded inputs to its pure step function
 * and compare with its recorded outputs field by field; --publish: republish the recording on
 * DDS at the recorded timing.
 *
 * Which cycles a service ran and which inputs it saw: its shell answers cycle k with outputs
 * stamped seq k, so the recorded outputs say when it stepped (a shell that missed its trigger
 * publishes nothing for k). The replay walks the service's recorded primary output in order (a
 * repeated seq dropped), steps once for each, feeding the inputs recorded with that seq. An
 * input the recording does not have for k was not there in the live run either: NULL where the
 * step accepts NULL (rack-fusion's inputs, the controllers' three, rig-sim's commands), else the
 * previous one (held, counted). rig-sim is the clock master and steps every cycle.
 * Limit: a companion input that reached the recorder but arrived too late at the service was
 * stale there and not here; the outputs do not say so (no stale mask in the IDL), such cycles
 * show up as mismatches.
 * seq, t_source_ns and side are the shell's, not the step's, and are not compared. */
#include <dds/dds.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "actuator-controller/actuator-controller.h"
#include "core/clock.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/service.h"
#include "rack-fusion/rack-fusion.h"
#include "rig-sim/rig-sim.h"
#include "shaper/shaper.h"
#include "tools/epsil.h"
#include "tools/replay.h"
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
            f->kind == EPSIL_REC_STR || f->kind == EPSIL_REC_SUB)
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
        const epsil_RigSensors *sens = input_or_null(r, EPSIL_REC_RIG_SENSORS, 0, k, cs->res);
        const epsil_ActuatorFeedback *fl = input_or_null(r, EPSIL_REC_ACTUATOR_FEEDBACK, 0, k, cs->res);
        const epsil_ActuatorFeedback *fr = input_or_null(r, EPSIL_REC_ACTUATOR_FEEDBACK, 1, k, cs->res);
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

static int replay_gateway(epsil_recording *r, const epsil_params *p, const char *manoeuvre, double duration_s,
                          int lockstep, cmp_state *cs, epsil_error *err)
{
    epsil_gateway *g = NULL;
    int rc = epsil_gateway_new(p, manoeuvre, duration_s, &g, err);
    if (rc < 0)
        return rc;
    epsil_DriverCommand drv0;
    memset(&drv0, 0, sizeof drv0);
    epsil_gateway_first_command(g, &drv0);
    compare(cs, EPSIL_REC_DRIVER_COMMAND, &drv0, epsil_recording_find(r, EPSIL_REC_DRIVER_COMMAND, 0, 0));
    trigger_iter it = { .t = EPSIL_REC_TIEROD_TARGET };
    const epsil_TieRodTarget *rec;
    const void *last_rack = NULL;
    epsil_preroll pr;
    epsil_preroll_init(&pr, p->sim.dt_s);
    int running = !lockstep, have_hold = 0;
    double hold_N[2] = { 0, 0 };
    while (rc == 0 && (rec = trigger_next(r, &it))) {
        const uint64_t k = rec->seq;
        const epsil_RackState *rack = input_hold(r, EPSIL_REC_RACK_STATE, 0, k, &last_rack, cs->res);
        if (!rack) {
            cs->res->skipped++;
            continue;
        }
        epsil_TieRodTarget trt;
        epsil_VehicleState veh;
        epsil_DriverCommand drv;
        memset(&trt, 0, sizeof trt);
        memset(&veh, 0, sizeof veh);
        memset(&drv, 0, sizeof drv);
        if (lockstep && !running) {
            if (!have_hold) {
                epsil_gateway_preroll_hold(p, manoeuvre, duration_s, rack, hold_N, NULL);
                have_hold = 1;
            }
            /* the controllers' states after their step k-1, as the shell reads them */
            int st[2] = { -1, -1 };
            for (int i = 0; k > 0 && i < 2; i++) {
                const epsil_ActuatorCommand *c = epsil_recording_find(r, EPSIL_REC_ACTUATOR_COMMAND, i, k - 1);
                st[i] = c ? c->fsm_state : -1;
            }
            running = epsil_preroll_step(&pr, k, st[0], st[1]);
        }
        if (lockstep && !running) {
            drv = drv0;
            trt.force_left_N = hold_N[0];
            trt.force_right_N = hold_N[1];
            compare(cs, EPSIL_REC_TIEROD_TARGET, &trt, rec);
            compare(cs, EPSIL_REC_VEHICLE_STATE, &veh, epsil_recording_find(r, EPSIL_REC_VEHICLE_STATE, 0, k));
            compare(cs, EPSIL_REC_DRIVER_COMMAND, &drv, epsil_recording_find(r, EPSIL_REC_DRIVER_COMMAND, 0, k + 1));
            end_cycle(cs, k);
            continue;
        }
        rc = epsil_gateway_step(g, rack, &trt, &veh, &drv);
        if (rc < 0) {
            epsil_fail(err, rc, "vehicle-gateway step failed at seq %llu", (unsigned long long)k);
            break;
        }
        compare(cs, EPSIL_REC_TIEROD_TARGET, &trt, rec);
        compare(cs, EPSIL_REC_VEHICLE_STATE, &veh, epsil_recording_find(r, EPSIL_REC_VEHICLE_STATE, 0, k));
        compare(cs, EPSIL_REC_DRIVER_COMMAND, &drv, epsil_recording_find(r, EPSIL_REC_DRIVER_COMMAND, 0, k + 1));
        end_cycle(cs, k);
    }
    epsil_gateway_free(g);
    return rc;
}

static int replay_shaper(epsil_recording *r, const epsil_params *p, cmp_state *cs, epsil_error *err)
{
    epsil_shaper *s = NULL;
    int rc = epsil_shaper_new(p, &s, err);
    if (rc < 0)
        return rc;
    trigger_iter it = { .t = EPSIL_REC_TIEROD_COMMAND };
    const void *last_rack = NULL, *last_trt = NULL;
    const epsil_TieRodCommand *rec;
    while (rc == 0 && (rec = trigger_next(r, &it))) {
        const uint64_t k = rec->seq;
        const epsil_TieRodTarget *trt = input_hold(r, EPSIL_REC_TIEROD_TARGET, 0, k, &last_trt, cs->res);
        const epsil_RackState *rack = input_hold(r, EPSIL_REC_RACK_STATE, 0, k, &last_rack, cs->res);
        if (!rack || !trt) {
            cs->res->skipped++;
            continue;
        }
        epsil_TieRodCommand cmd;
        memset(&cmd, 0, sizeof cmd);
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

/* Arm state the controller's shell derives from RunControl (dds/service.h): armed after an arm
 * command until a disarm; each new arm is presented as one disarmed cycle (an edge). Without
 * any RunControl in the recording the controllers count as armed from the start. */
typedef struct arm_tracker {
    size_t next;       /* next RunControl row to apply */
    int armed;
    uint64_t arm_count, arms_seen;
    int any;
} arm_tracker;

static int arm_at(epsil_recording *r, arm_tracker *a, int64_t t_source_ns, int default_arm)
{
    const size_t n = r->n[EPSIL_REC_RUN_CONTROL];
    if (n == 0)
        return default_arm;
    while (a->next < n) {
        const epsil_RunControl *c = epsil_recording_row(r, EPSIL_REC_RUN_CONTROL, a->next);
        if (c->t_source_ns > t_source_ns)
            break;
        if (c->command == 1) {
            a->armed = 1;
            a->arm_count++;
        } else if (c->command == 2 || c->command == 3) {
            a->armed = 0;
        }
        a->next++;
    }
    int arm = a->armed;
    if (a->arm_count != a->arms_seen) {
        a->arms_seen = a->arm_count;
        arm = 0;
    }
    return arm;
}

static int replay_actctl(epsil_recording *r, const epsil_params *p, int side, int default_arm, int lockstep,
                         cmp_state *cs, epsil_error *err)
{
    epsil_actctl *c = NULL;
    int rc = epsil_actctl_new(p, side, &c, err);
    if (rc < 0)
        return rc;
    arm_tracker arm = { 0 };
    trigger_iter it = { .t = EPSIL_REC_ACTUATOR_COMMAND, .side = side };
    const epsil_ActuatorCommand *rec;
    while (rc == 0 && (rec = trigger_next(r, &it))) {
        const uint64_t k = rec->seq;
        const epsil_ActuatorFeedback *fb = input_or_null(r, EPSIL_REC_ACTUATOR_FEEDBACK, side, k, cs->res);
        epsil_actctl_inputs in = {
            .target = input_or_null(r, EPSIL_REC_TIEROD_COMMAND, 0, k, cs->res),
            .rack = input_or_null(r, EPSIL_REC_RACK_STATE, 0, k, cs->res),
            .fb = fb,
            /* lockstep: armed from cycle 0, no edge cycle (rig-sim starts cycle 0 after the arm) */
            .arm = lockstep ? 1 : arm_at(r, &arm, fb ? fb->t_source_ns : rec->t_source_ns, default_arm),
        };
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
    epsil_DriverCommand drv;
    memset(&drv, 0, sizeof drv);
    uint64_t seq_first = 0, seq_last = 0;
    epsil_recording_seq_range(r, out, 0, &seq_first, &seq_last);
    /* the plant steps every cycle, k -> k+1, whether or not the recorder got its output */
    for (uint64_t k = 0; k < seq_last && rc == 0; k++) {
        const epsil_ActuatorCommand *cl = input_or_null(r, EPSIL_REC_ACTUATOR_COMMAND, 0, k, cs->res);
        const epsil_ActuatorCommand *cr = input_or_null(r, EPSIL_REC_ACTUATOR_COMMAND, 1, k, cs->res);
        const epsil_DriverCommand *d = epsil_recording_find(r, EPSIL_REC_DRIVER_COMMAND, 0, k + 1);
        if (d)
            drv = *d;   /* the shell uses the newest DriverCommand: the gateway's for k+1 */
        else
            cs->res->held_inputs++;
        rc = epsil_rigsim_step(g, cl, cr, &drv, &sens, fb, err);
        if (rc < 0) {
            epsil_error_prefix(err, "rig-sim step at seq %llu: ", (unsigned long long)k);
            break;
        }
        compare(cs, out, &sens, epsil_recording_find(r, out, 0, k + 1));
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
    cmp_state cs = { .res = res, .tol = opts ? opts->tolerance : 0.0 };
    const int default_arm = opts ? opts->default_arm : 0;
    if (strcmp(service, "rack-fusion") == 0)
        return replay_fusion(r, p, &cs, err);
    if (strcmp(service, "shaper") == 0)
        return replay_shaper(r, p, &cs, err);
    if (strcmp(service, "rig-sim") == 0)
        return replay_rigsim(r, p, &cs, err);
    if (strcmp(service, "actuator-controller:left") == 0 || strcmp(service, "actuator-controller:right") == 0)
        return replay_actctl(r, p, strstr(service, "right") ? 1 : 0, default_arm, opts && opts->lockstep, &cs, err);
    if (strcmp(service, "vehicle-gateway") == 0) {
        char man[128] = "";
        double dur = 0;
        if (opts && opts->manoeuvre) {
            snprintf(man, sizeof man, "%s", opts->manoeuvre);
            dur = opts->duration_s;
        } else if (epsil_recording_manoeuvre(r, man, sizeof man, &dur) < 0) {
            return epsil_fail(err, -ENOENT, "%s: no RunControl arm with a manoeuvre recorded: give --manoeuvre",
                              r->path);
        }
        return replay_gateway(r, p, man, dur, opts && opts->lockstep, &cs, err);
    }
    return epsil_fail(err, -EINVAL, "unknown service '%s' (rack-fusion, vehicle-gateway, shaper, "
                      "actuator-controller:left|right, rig-sim)", service);
}

/* ---- --publish ---------------------------------------------------------------------------- */

static int publish(epsil_recording *r, const char *profile, int domain, double speed, int keep_time, double loops,
                   int with_run_control, epsil_error *err)
{
    epsil_profile prof;
    int rc = epsil_profile_parse(profile, &prof, err);
    if (rc < 0)
        return rc;
    dds_entity_t pp = epsil_participant_create(prof, domain, err);
    if (pp < 0)
        return (int)pp;
    epsil_writers wr[EPSIL_REC_NTOPICS]; /* (a side-routed topic: one per side) */
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_topic_info *di = epsil_topic_find(epsil_rec_topic_get((epsil_rec_topic)t)->name);
        if (!di) {
            dds_delete(pp);
            return epsil_fail(err, -EINVAL, "topic %s unknown to dds/endpoint.h", epsil_rec_topic_get((epsil_rec_topic)t)->name);
        }
        if ((rc = epsil_writers_create(&wr[t], pp, prof, di->id, err)) < 0) {
            dds_delete(pp);
            return rc;
        }
    }
    uint64_t k0 = 0, k1 = 0;
    if (epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, -1, &k0, &k1) < 0) {
        dds_delete(pp);
        return epsil_fail(err, -ENODATA, "%s: no RigSensors recorded: nothing to pace the replay by", r->path);
    }
    /* give discovery a moment so the first cycles reach the tools */
    epsil_period per;
    const int64_t period_ns = (int64_t)llround(r->period_s * 1e9 / (speed > 0 ? speed : 1.0));
    uint64_t published = 0;
    for (double loop = 0; loop < loops && rc == 0; loop++) {
        size_t cur[EPSIL_REC_NTOPICS] = { 0 };
        epsil_period_init(&per, period_ns, epsil_now_ns() + 500000000LL);
        epsil_period_wait(&per);
        for (uint64_t k = k0; k <= k1; k++) {
            const epsil_RigSensors *rs = epsil_recording_find(r, EPSIL_REC_RIG_SENSORS, 0, k);
            const int64_t now = epsil_now_ns();
            for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
                const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
                const int by_time = t == EPSIL_REC_SERVICE_STATUS || t == EPSIL_REC_RUN_CONTROL;
                if (t == EPSIL_REC_RUN_CONTROL && !with_run_control)
                    continue;   /* a recorded stop would end the services on that domain */
                while (cur[t] < r->n[t]) {
                    const void *row = epsil_recording_row(r, (epsil_rec_topic)t, cur[t]);
                    if (by_time) {
                        int64_t ts;
                        memcpy(&ts, (const char *)row + ti->t_source_offset, sizeof ts);
                        if (!rs || ts > rs->t_source_ns)
                            break;
                    } else if (epsil_rec_seq(ti, row) > k) {
                        break;
                    }
                    unsigned char buf[sizeof(epsil_ServiceStatus)];
                    memcpy(buf, row, ti->size);
                    if (!keep_time)
                        memcpy(buf + ti->t_source_offset, &now, sizeof now);
                    epsil_writers_write(&wr[t], buf, ti->size);
                    published++;
                    cur[t]++;
                }
            }
            epsil_period_wait(&per);
        }
    }
    fprintf(stderr, "epsil replay: published %llu samples (cycles %llu..%llu), %llu late wake-ups\n",
            (unsigned long long)published, (unsigned long long)k0, (unsigned long long)k1,
            (unsigned long long)per.late);
    dds_delete(pp);
    return rc;
}

/* ---- command ------------------------------------------------------------------------------ */

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil replay RUN.h5 --service NAME [--tolerance X] [--params FILE]\n"
               "                    [--manoeuvre M [--duration S]] [--arm 0|1] [--lockstep] [--quiet]\n"
               "       epsil replay RUN.h5 --publish [--profile shm|net] [--domain N] [--speed F]\n"
               "                    [--loops N] [--keep-time] [--with-run-control]\n"
               "  NAME: rack-fusion, vehicle-gateway, shaper, actuator-controller:left|right, rig-sim.\n"
               "  Feeds the recorded inputs to the step function, compares with the recorded outputs;\n"
               "  prints per-field max |diff| and mismatching cycles; exit 0 only if identical (or\n"
               "  within --tolerance). Parameters: the file's config attribute unless --params.\n"
               "  --lockstep: the run was made with the services' --lockstep (armed from cycle 0, the pre-roll).\n"
               "  --publish: republish every recorded topic at the recorded period (for epsil monitor);\n"
               "  t_source_ns is restamped with the publish time unless --keep-time; RunControl is not\n"
               "  republished (a recorded stop would end live services) unless --with-run-control.\n");
}

int epsil_cmd_replay(int argc, char **argv)
{
    const char *in = NULL, *service = NULL, *params = NULL, *profile = "net";
    epsil_replay_opts o = { .tolerance = 0.0, .default_arm = 0 };   /* the shells start disarmed */
    int do_publish = 0, quiet = 0, keep_time = 0, domain = 0, with_run_control = 0;
    double speed = 1.0, loops = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "--publish") == 0) {
            do_publish = 1;
        } else if (strcmp(a, "--quiet") == 0) {
            quiet = 1;
        } else if (strcmp(a, "--keep-time") == 0) {
            keep_time = 1;
        } else if (strcmp(a, "--with-run-control") == 0) {
            with_run_control = 1;
        } else if (strcmp(a, "--lockstep") == 0) {
            o.lockstep = 1;
        } else if (a[0] == '-' && !v) {
            fprintf(stderr, "epsil replay: %s needs a value\n", a);
            return 2;
        } else if (strcmp(a, "--service") == 0) {
            service = argv[++i];
        } else if (strcmp(a, "--tolerance") == 0) {
            o.tolerance = atof(argv[++i]);
        } else if (strcmp(a, "--params") == 0) {
            params = argv[++i];
        } else if (strcmp(a, "--manoeuvre") == 0) {
            o.manoeuvre = argv[++i];
        } else if (strcmp(a, "--duration") == 0) {
            o.duration_s = atof(argv[++i]);
        } else if (strcmp(a, "--arm") == 0) {
            o.default_arm = atoi(argv[++i]) != 0;
        } else if (strcmp(a, "--profile") == 0) {
            profile = argv[++i];
        } else if (strcmp(a, "--domain") == 0) {
            domain = atoi(argv[++i]);
        } else if (strcmp(a, "--speed") == 0) {
            speed = atof(argv[++i]);
        } else if (strcmp(a, "--loops") == 0) {
            loops = atof(argv[++i]);
        } else if (a[0] != '-' && !in) {
            in = a;
        } else {
            fprintf(stderr, "epsil replay: unexpected argument '%s'\n", a);
            usage(stderr);
            return 2;
        }
    }
    if (!in || (!service && !do_publish)) {
        usage(stderr);
        return 2;
    }
    epsil_error err = { 0 };
    epsil_recording *r = NULL;
    if (epsil_recording_load(in, &r, &err) < 0) {
        fprintf(stderr, "epsil replay: %s\n", err.msg);
        return 1;
    }
    int rc;
    if (do_publish) {
        rc = publish(r, profile, domain, speed, keep_time, loops, with_run_control, &err);
        if (rc < 0)
            fprintf(stderr, "epsil replay: %s\n", err.msg);
        epsil_recording_free(r);
        return rc < 0 ? 1 : 0;
    }
    epsil_params p;
    rc = params ? (epsil_params_defaults(&p), epsil_params_load(&p, params, &err)) : epsil_recording_params(r, &p, &err);
    epsil_replay_result res;
    if (rc == 0)
        rc = epsil_replay_service(r, service, &p, &o, &res, &err);
    if (rc < 0) {
        fprintf(stderr, "epsil replay: %s\n", err.msg);
        epsil_recording_free(r);
        return 1;
    }
    uint64_t k_first = 0, k_last = 0;
    if (epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, -1, &k_first, &k_last) == 0 && k_first > 0)
        printf("warning: the recording starts at cycle %llu, not 0: the step starts from its initial state, "
               "not the live one (differences near the start are expected)\n", (unsigned long long)k_first);
    printf("replay %s on %s: %llu cycles, %llu outputs compared, %llu inputs fed NULL (stale), %llu held, "
           "%llu skipped; seq gaps in the recording: %llu\n",
           service, in, (unsigned long long)res.cycles, (unsigned long long)res.compared,
           (unsigned long long)res.null_inputs, (unsigned long long)res.held_inputs, (unsigned long long)res.skipped,
           (unsigned long long)r->seq_gaps_total);
    if (!quiet || res.mismatch_cycles)
        for (size_t i = 0; i < res.nfields; i++)
            printf("  %-16s %-22s max |diff| %-12.6g mismatches %llu\n", res.fields[i].topic, res.fields[i].field,
                   res.fields[i].max_abs_diff, (unsigned long long)res.fields[i].mismatches);
    const int ok = res.mismatch_cycles == 0 && res.compared > 0;
    if (res.mismatch_cycles)
        printf("mismatching cycles: %llu (first at seq %llu), tolerance %g: DIFFERENT\n",
               (unsigned long long)res.mismatch_cycles, (unsigned long long)res.first_mismatch_seq, o.tolerance);
    else if (res.compared == 0)
        printf("nothing to compare: the recording has no outputs of %s\n", service);
    else
        printf("mismatching cycles: 0 (tolerance %g): %s\n", o.tolerance, o.tolerance > 0 ? "WITHIN TOLERANCE" : "IDENTICAL");
    epsil_recording_free(r);
    return ok ? 0 : 1;
}
