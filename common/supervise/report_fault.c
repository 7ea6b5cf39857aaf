/* The outcome of a run's fault (supervise/report.h epsil_fault_outcome), from the statuses at its
 * start and end and from the recording. */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "core/params.h"
#include "supervise/report.h"
#include "supervise/stack.h"
#include "io/recording.h"

/* the misses of each control input between the statuses a and b (the fault's), with its samples,
 * cycles and seq gaps in that span */
static void add_miss_deltas(cJSON *arr, const epsil_status_set *a, const epsil_status_set *b)
{
    for (int i = 0; i < b->n; i++) {
        const epsil_ServiceStatus *sb = &b->st[i];
        if (strcmp(sb->service, "recorder") == 0)
            continue;
        const epsil_ServiceStatus *sa = epsil_status_set_find(a, sb->service, sb->instance);
        for (uint32_t j = 0; j < sb->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++) {
            const epsil_InputStatus *ib = &sb->inputs[j];
            uint64_t ma = 0, ca = 0, sma = 0, ga = 0;
            if (sa)
                for (uint32_t q = 0; q < sa->n_inputs && q < epsil_STATUS_MAX_INPUTS; q++)
                    if (strcmp(sa->inputs[q].topic, ib->topic) == 0) {
                        ma = sa->inputs[q].deadline_misses;
                        sma = sa->inputs[q].samples;
                        ga = sa->inputs[q].seq_gaps;
                    }
            ca = sa ? sa->cycles : 0;
            if (ib->deadline_misses < ma || sb->cycles < ca)
                continue; /* restarted service: its counters started again */
            uint64_t dm = ib->deadline_misses - ma;
            if (dm == 0)
                continue;
            char lab[48];
            epsil_status_label(sb, lab, sizeof lab);
            cJSON *o = cJSON_CreateObject();
            cJSON_AddStringToObject(o, "service", lab);
            cJSON_AddStringToObject(o, "input", ib->topic);
            cJSON_AddNumberToObject(o, "misses", (double)dm);
            cJSON_AddNumberToObject(o, "samples", (double)(ib->samples - (ib->samples >= sma ? sma : 0)));
            cJSON_AddNumberToObject(o, "cycles", (double)(sb->cycles - ca));
            cJSON_AddNumberToObject(o, "seq_gaps", (double)(ib->seq_gaps >= ga ? ib->seq_gaps - ga : 0));
            cJSON_AddItemToArray(arr, o);
        }
    }
}

/* One controller's commands around the fault (rig-sim's t_source_ns of cycle k). */
typedef struct side_track {
    double i_before, t_leave, t_zero, t_back;
    int state_before;
    int64_t first_after, next_after_nonzero;
    uint64_t seq_first_after, seq_zero, seq_leave, seq_before;
    uint64_t n_win;
} side_track;

static void track_side(const epsil_recording *r, const epsil_fault_times *ft, int side, side_track *s)
{
    memset(s, 0, sizeof *s);
    s->i_before = NAN;
    s->t_leave = s->t_zero = s->t_back = -1;
    s->state_before = -1;
    int64_t t_end_window = ft->undo_ns > 0 ? ft->undo_ns : INT64_MAX;
    for (size_t k = 0; k < r->n[EPSIL_REC_ACTUATOR_COMMAND]; k++) {
        const epsil_ActuatorCommand *c = epsil_recording_row(r, EPSIL_REC_ACTUATOR_COMMAND, k);
        if (c->side != side)
            continue;
        int64_t t = c->t_source_ns;
        if (t < ft->fault_ns) {
            s->i_before = c->current_cmd_A;
            s->state_before = c->fsm_state;
            s->seq_before = c->seq;
            continue;
        }
        if (ft->rearm_ns > 0 && t > ft->rearm_ns && c->fsm_state == 10 && s->t_back < 0)
            s->t_back = (double)(t - ft->rearm_ns) * 1e-3;
        if (t > t_end_window)
            continue;
        s->n_win++;
        if (!s->first_after) {
            s->first_after = t;
            s->seq_first_after = c->seq;
        }
        if (c->fsm_state != 10 && s->t_leave < 0) {
            s->t_leave = (double)(t - ft->fault_ns) * 1e-6;
            s->seq_leave = c->seq;
        }
        if (fabs(c->current_cmd_A) >= 1e-3)
            s->next_after_nonzero = 0;
        else if (!s->next_after_nonzero) {
            s->next_after_nonzero = t;
            s->seq_zero = c->seq;
        }
    }
    if (s->n_win && s->next_after_nonzero) /* zero from then on, to the end of the fault */
        s->t_zero = (double)(s->next_after_nonzero - ft->fault_ns) * 1e-6;
}

/* per side: the commands' state and current against time (rig-sim's t_source_ns of cycle k) */
static void add_controllers(cJSON *o, const epsil_recording *r, const epsil_fault_times *ft)
{
    cJSON *sides = cJSON_AddObjectToObject(o, "controllers");
    for (int side = 0; side < 2; side++) {
        side_track s;
        track_side(r, ft, side, &s);
        cJSON *so = cJSON_AddObjectToObject(sides, side ? "right" : "left");
        cJSON_AddNumberToObject(so, "current_before_A", s.i_before);
        cJSON_AddNumberToObject(so, "state_before", s.state_before); /* 10: the fault hit an active bench */
        cJSON_AddNumberToObject(so, "commands_during_fault", (double)s.n_win);
        cJSON_AddNumberToObject(so, "left_state10_after_ms", s.t_leave);
        cJSON_AddNumberToObject(so, "zero_current_after_ms", s.t_zero);
        /* cycles count from the last command before the fault (a hole in the file after it does
         * not hide them); the cycles the file lacks right after the fault are reported too */
        if (s.seq_before && s.seq_first_after > s.seq_before)
            cJSON_AddNumberToObject(so, "unrecorded_cycles_after_fault",
                                    (double)(s.seq_first_after - s.seq_before - 1));
        uint64_t first = s.seq_first_after;
        if (s.seq_before && s.seq_first_after > s.seq_before + 1) {
            /* a hole around the fault: the fault's cycle is at most the first recorded one less the
             * periods between the fault and it, and after the last recorded one before */
            uint64_t back = (uint64_t)((double)(s.first_after - ft->fault_ns) / (r->period_s * 1e9));
            uint64_t est = s.seq_first_after > back ? s.seq_first_after - back : 0;
            first = est > s.seq_before + 1 ? est : s.seq_before + 1;
        }
        /* the same in cycles (seq of the commands), which a stalled machine does not stretch */
        cJSON_AddNumberToObject(so, "left_state10_after_cycles",
                                s.t_leave >= 0 ? (double)(s.seq_leave - first) : -1.0);
        cJSON_AddNumberToObject(so, "zero_current_after_cycles", s.t_zero >= 0 ? (double)(s.seq_zero - first) : -1.0);
        cJSON_AddNumberToObject(so, "back_to_10_after_rearm_ms", s.t_back * 1e-3);
    }
}

/* the recorded topics whose rows follow the chain's cycles (not the statuses, not RunControl) */
static int cycle_topic(const epsil_rec_topic_info *ti)
{
    return ti->key != EPSIL_REC_KEY_SERVICE && strcmp(ti->name, "RunControl") != 0;
}

/* per topic the largest seq gap, and where it ended, seconds after the fault (negative: before) */
static void add_gaps(cJSON *ro, const epsil_recording *r, const epsil_fault_times *ft)
{
    cJSON *gaps = cJSON_AddObjectToObject(ro, "largest_gap_cycles");
    cJSON *gap_at = cJSON_AddObjectToObject(ro, "largest_gap_end_after_fault_s");
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        if (!cycle_topic(ti))
            continue;
        size_t side_off = 0;
        for (size_t q = 0; q < ti->n_fields; q++)
            if (strcmp(ti->fields[q].name, "side") == 0)
                side_off = ti->fields[q].offset;
        uint64_t prev[2] = { 0, 0 }, worst = 0;
        int64_t worst_t = 0;
        int have[2] = { 0, 0 };
        for (size_t k = 0; k < r->n[t]; k++) {
            const char *row = epsil_recording_row(r, (epsil_rec_topic)t, k);
            uint64_t seq;
            memcpy(&seq, row + ti->seq_offset, sizeof seq);
            int sd = ti->key == EPSIL_REC_KEY_SIDE ? (row[side_off] ? 1 : 0) : 0;
            if (have[sd] && seq > prev[sd] + 1 && seq - prev[sd] - 1 > worst) {
                worst = seq - prev[sd] - 1;
                memcpy(&worst_t, row + ti->t_source_offset, sizeof worst_t);
            }
            if (!have[sd] || seq > prev[sd])
                prev[sd] = seq;
            have[sd] = 1;
        }
        cJSON_AddNumberToObject(gaps, ti->name, (double)worst);
        if (worst)
            cJSON_AddNumberToObject(gap_at, ti->name, (double)(worst_t - ft->fault_ns) * 1e-9);
    }
}

/* the share of topic t's cycles missing from the file in [a, b) (NAN: no two rows there) */
static double missing_pct(const epsil_recording *r, int t, int64_t a, int64_t b)
{
    const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
    uint64_t lo = UINT64_MAX, hi = 0, cnt = 0;
    for (size_t k = 0; k < r->n[t]; k++) {
        const char *row = epsil_recording_row(r, (epsil_rec_topic)t, k);
        int64_t ts;
        uint64_t seq;
        memcpy(&ts, row + ti->t_source_offset, sizeof ts);
        memcpy(&seq, row + ti->seq_offset, sizeof seq);
        if (ts < a || ts >= b)
            continue;
        cnt++;
        if (seq < lo)
            lo = seq;
        if (seq > hi)
            hi = seq;
    }
    uint64_t inst = ti->key == EPSIL_REC_KEY_SIDE ? 2 : 1;
    return cnt > 0 && hi > lo ? 100.0 * (1.0 - (double)cnt / (double)((hi - lo + 1) * inst)) : NAN;
}

/* what the recorder kept: rows, the largest seq gap per topic, and the share of each topic's
 * cycles missing from the file, in the fault and in an equally long window just before it (what
 * the recorder received, so what crossed the links) */
static void add_recording(cJSON *o, const epsil_recording *r, const epsil_fault_times *ft)
{
    cJSON *ro = cJSON_AddObjectToObject(o, "recording");
    size_t rows = 0;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        rows += r->n[t];
    cJSON_AddNumberToObject(ro, "rows", (double)rows);
    cJSON_AddNumberToObject(ro, "seq_gaps_total", (double)r->seq_gaps_total);
    uint64_t first_seq = 0, last_seq = 0;
    if (epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, 0, &first_seq, &last_seq) == 0)
        cJSON_AddNumberToObject(ro, "first_rig_seq", (double)first_seq);
    add_gaps(ro, r, ft);
    if (ft->undo_ns <= ft->fault_ns)
        return;
    int64_t len = ft->undo_ns - ft->fault_ns;
    cJSON *lr = cJSON_AddObjectToObject(ro, "missing_pct_before_during");
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
        if (!cycle_topic(ti))
            continue;
        cJSON *pair = cJSON_CreateArray();
        cJSON_AddItemToArray(pair, cJSON_CreateNumber(missing_pct(r, t, ft->fault_ns - len, ft->fault_ns)));
        cJSON_AddItemToArray(pair, cJSON_CreateNumber(missing_pct(r, t, ft->fault_ns, ft->undo_ns)));
        cJSON_AddItemToObject(lr, ti->name, pair);
    }
}

cJSON *epsil_fault_outcome(const epsil_fault_spec *f, const char *config, const epsil_fault_times *ft,
                           const epsil_status_set *s_fault, const epsil_status_set *s_undo, const char *recording)
{
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "spec", f->text);
    cJSON_AddStringToObject(o, "kind", epsil_fault_kind_names[f->kind]);
    if (f->kind == EPSIL_FAULT_NETEM) {
        cJSON_AddStringToObject(o, "host", f->host);
        cJSON_AddNumberToObject(o, "delay_ms", f->delay_ms);
        cJSON_AddNumberToObject(o, "jitter_ms", f->jitter_ms);
        cJSON_AddNumberToObject(o, "loss_pct", f->loss_pct);
        cJSON_AddStringToObject(o, "method", f->method);
    } else
        cJSON_AddStringToObject(o, "service", epsil_svc_names[f->svc]);
    epsil_params p;
    epsil_params_defaults(&p);
    if (config)
        epsil_params_load(&p, config, NULL);
    cJSON_AddNumberToObject(o, "ramp_time_s", p.controller.ramp_time_s);
    cJSON_AddNumberToObject(o, "stale_limit_cycles", p.controller.stale_limit_cycles);
    cJSON_AddBoolToObject(o, "applied", ft->fault_ns > 0);
    cJSON_AddNumberToObject(o, "fault_for_s", ft->undo_ns > 0 ? (double)(ft->undo_ns - ft->fault_ns) * 1e-9 : -1);
    cJSON_AddNumberToObject(o, "rearms", ft->rearms);
    cJSON_AddNumberToObject(o, "rearms_before_fault", ft->pre_rearms);
    cJSON_AddNumberToObject(o, "recovered_after_s",
                            ft->recovered_ns > 0 ? (double)(ft->recovered_ns - ft->undo_ns) * 1e-9 : -1);
    cJSON *md = cJSON_AddArrayToObject(o, "misses_during_fault");
    add_miss_deltas(md, s_fault, s_undo);
    if (!recording || ft->fault_ns <= 0)
        return o;
    epsil_recording *r = NULL;
    epsil_error e = { 0 };
    if (epsil_recording_load(recording, &r, &e) < 0) {
        cJSON_AddStringToObject(o, "recording_error", e.msg);
        return o;
    }
    add_controllers(o, r, ft);
    add_recording(o, r, ft);
    epsil_recording_free(r);
    return o;
}
