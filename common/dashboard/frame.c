/* The dashboard's pure part: decimation into min/max display bins, eq. 19 pairing, verdict,
 * per-topic rows, the JSON frame (dashboard/frame.h). */
#include "dashboard/frame.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const channel_names[EPSIL_DASH_NCH] = {
    "sw_angle_rad",    "sw_torque_Nm",     "rack_pos_m", "speed_mps",  "lat_acc_mps2",
    "target_left_N",   "loadcell_left_N",  "target_right_N", "loadcell_right_N",
    "eq19_left",       "eq19_right",       "fsm_left",   "fsm_right",
};

const char *epsil_dash_channel_name(int ch)
{
    return ch >= 0 && ch < EPSIL_DASH_NCH ? channel_names[ch] : NULL;
}

static void bin_reset(epsil_dash_bin *b, uint64_t index)
{
    memset(b, 0, sizeof *b);
    b->index = index;
}

int epsil_dash_decim_init(epsil_dash_decim *d, uint32_t cycles_per_bin, uint32_t lag_bins, size_t history_bins)
{
    memset(d, 0, sizeof *d);
    if (cycles_per_bin < 1 || lag_bins >= EPSIL_DASH_OPEN || history_bins < 1)
        return -EINVAL;
    d->hist = calloc(history_bins, sizeof *d->hist);
    if (!d->hist)
        return -ENOMEM;
    d->cycles_per_bin = cycles_per_bin;
    d->lag_bins = lag_bins;
    d->hist_cap = history_bins;
    return 0;
}

void epsil_dash_decim_free(epsil_dash_decim *d)
{
    free(d->hist);
    d->hist = NULL;
    d->hist_cap = d->hist_n = 0;
}

static int bin_empty(const epsil_dash_bin *b)
{
    for (int c = 0; c < EPSIL_DASH_NCH; c++)
        if (b->n[c])
            return 0;
    return 1;
}

/* Close the oldest open bin: into the ring if it holds anything, its slot reopened further on. */
static void close_oldest(epsil_dash_decim *d)
{
    epsil_dash_bin *b = &d->open[d->next_close % EPSIL_DASH_OPEN];
    if (b->index == d->next_close && !bin_empty(b)) {
        size_t at = (d->hist_head + d->hist_n) % d->hist_cap;
        d->hist[at] = *b;
        if (d->hist_n < d->hist_cap)
            d->hist_n++;
        else
            d->hist_head = (d->hist_head + 1) % d->hist_cap;
        d->closed++;
    }
    d->next_close++;
    bin_reset(b, d->next_close + EPSIL_DASH_OPEN - 1);
}

int epsil_dash_decim_add(epsil_dash_decim *d, int ch, uint64_t seq, double v)
{
    if (ch < 0 || ch >= EPSIL_DASH_NCH || !isfinite(v))
        return -EINVAL;
    uint64_t idx = seq / d->cycles_per_bin;
    if (!d->started) {
        d->started = 1;
        d->next_close = idx >= d->lag_bins ? idx - d->lag_bins : 0; /* channels behind the first */
        d->newest = idx;
        for (uint64_t k = 0; k < EPSIL_DASH_OPEN; k++)
            bin_reset(&d->open[(d->next_close + k) % EPSIL_DASH_OPEN], d->next_close + k);
    }
    if (idx < d->next_close && idx + EPSIL_DASH_RESTART_BINS >= d->next_close) {
        d->late++;
        return 0;
    }
    /* a jump far ahead (a long gap) or far back (a restarted clock master): close what is open,
     * start there */
    if (idx >= d->next_close + 4 * EPSIL_DASH_OPEN || idx < d->next_close) {
        epsil_dash_decim_close_all(d);
        d->next_close = idx;
        d->newest = idx;
        for (uint64_t k = 0; k < EPSIL_DASH_OPEN; k++)
            bin_reset(&d->open[(idx + k) % EPSIL_DASH_OPEN], idx + k);
    }
    while (idx >= d->next_close + EPSIL_DASH_OPEN)
        close_oldest(d);
    epsil_dash_bin *b = &d->open[idx % EPSIL_DASH_OPEN];
    if (b->n[ch] == 0 || v < b->lo[ch] || (v == b->lo[ch] && seq < b->lo_seq[ch])) {
        b->lo[ch] = v;
        b->lo_seq[ch] = seq;
    }
    if (b->n[ch] == 0 || v > b->hi[ch] || (v == b->hi[ch] && seq < b->hi_seq[ch])) {
        b->hi[ch] = v;
        b->hi_seq[ch] = seq;
    }
    if (b->n[ch] == 0 || seq >= b->last_seq[ch]) {
        b->last[ch] = v;
        b->last_seq[ch] = seq;
    }
    b->n[ch]++;
    d->samples++;
    if (idx > d->newest)
        d->newest = idx;
    while (d->next_close + d->lag_bins < d->newest)
        close_oldest(d);
    return 1;
}

void epsil_dash_decim_close_all(epsil_dash_decim *d)
{
    if (!d->started)
        return;
    while (d->next_close <= d->newest)
        close_oldest(d);
}

const epsil_dash_bin *epsil_dash_decim_hist(const epsil_dash_decim *d, size_t i)
{
    return i < d->hist_n ? &d->hist[(d->hist_head + i) % d->hist_cap] : NULL;
}

size_t epsil_dash_decim_hist_after(const epsil_dash_decim *d, uint64_t after)
{
    /* the ring holds the bins closed as numbers closed - hist_n + 1 ... closed */
    uint64_t first = d->closed - d->hist_n; /* count before the oldest kept */
    if (after <= first)
        return 0;
    if (after >= d->closed)
        return d->hist_n;
    return (size_t)(after - first);
}

void epsil_dash_eq19_init(epsil_dash_eq19 *q)
{
    memset(q, 0, sizeof *q);
}

int epsil_dash_eq19_add(epsil_dash_eq19 *q, int which, uint64_t seq, double v, double *e)
{
    if ((which != 0 && which != 1) || !isfinite(v))
        return 0;
    if (which == 0 && fabs(v) > q->max_abs_target)
        q->max_abs_target = fabs(v);
    size_t s = (size_t)(seq % EPSIL_DASH_EQ19_SLOTS);
    int other = 1 - which;
    if (q->have[other][s] && q->seq[other][s] == seq) {
        q->have[other][s] = 0;
        if (!(q->max_abs_target > 0))
            return 0;
        double target = which == 0 ? v : q->val[0][s];
        double load = which == 1 ? v : q->val[1][s];
        *e = (target - load) / q->max_abs_target;
        return 1;
    }
    q->val[which][s] = v;
    q->seq[which][s] = seq;
    q->have[which][s] = 1;
    return 0;
}

void epsil_dash_verdict_init(epsil_dash_verdict *v)
{
    memset(v, 0, sizeof *v);
    v->trip_side = -1;
}

/* The input of controller `side` whose deadline misses + seq gaps grew most since its previous
 * status ("" if none grew); then keep this status's counts as the previous ones. */
static void grown_input(epsil_dash_verdict *v, int side, const epsil_ServiceStatus *st, char *out, size_t outlen)
{
    uint64_t best = 0;
    out[0] = 0;
    uint32_t n = st->n_inputs < epsil_STATUS_MAX_INPUTS ? st->n_inputs : epsil_STATUS_MAX_INPUTS;
    for (uint32_t j = 0; j < n; j++) {
        const epsil_InputStatus *in = &st->inputs[j];
        uint64_t now = in->deadline_misses + in->seq_gaps, before = 0;
        for (uint32_t p = 0; p < v->n_prev[side]; p++)
            if (strcmp(v->prev_topic[side][p], in->topic) == 0)
                before = v->prev_miss[side][p];
        if (now > before && now - before > best) {
            best = now - before;
            snprintf(out, outlen, "%s", in->topic);
        }
    }
    v->n_prev[side] = n;
    for (uint32_t j = 0; j < n; j++) {
        snprintf(v->prev_topic[side][j], sizeof v->prev_topic[side][j], "%s", st->inputs[j].topic);
        v->prev_miss[side][j] = st->inputs[j].deadline_misses + st->inputs[j].seq_gaps;
    }
}

/* A side's state changes; leaving 10 while armed is a trip. */
static void set_state(epsil_dash_verdict *v, int side, int state, double uptime_s)
{
    int before = v->have[side] ? v->state[side] : -1;
    v->have[side] = 1;
    v->state[side] = state;
    if (before == 10 && state != 10 && v->arm_given == 1) {
        v->trips++;
        v->tripped = 1;
        v->trip_side = side;
        v->trip_input[0] = 0;
        v->input_pending[side] = 1;
        v->trip_uptime_s = uptime_s;
    }
    if (v->tripped && v->have[0] && v->have[1] && v->state[0] == 10 && v->state[1] == 10)
        v->tripped = 0; /* re-armed: the trip stays counted and named */
}

void epsil_dash_verdict_status(epsil_dash_verdict *v, const epsil_ServiceStatus *st)
{
    if (strcmp(st->service, "actuator-controller") != 0 || st->instance > 1)
        return;
    int side = st->instance;
    char grown[32];
    grown_input(v, side, st, grown, sizeof grown);
    if (!v->have_fsm[side])
        set_state(v, side, st->state, st->uptime_s);
    /* the input of the trip: misses grown over the status before it and this one */
    if (v->input_pending[side]) {
        if (v->trip_side == side)
            snprintf(v->trip_input, sizeof v->trip_input, "%s", grown);
        v->input_pending[side] = 0;
    }
}

void epsil_dash_verdict_fsm(epsil_dash_verdict *v, int side, int state)
{
    if (side < 0 || side > 1)
        return;
    v->have_fsm[side] = 1;
    set_state(v, side, state, 0.0);
}

void epsil_dash_verdict_command(epsil_dash_verdict *v, int command)
{
    if (command >= 1 && command <= 3)
        v->arm_given = command;
}

const char *epsil_dash_verdict_state(const epsil_dash_verdict *v)
{
    if (v->tripped)
        return "tripped";
    if (v->arm_given == 2 || v->arm_given == 3)
        return "disarmed";
    if (!v->have[0] && !v->have[1])
        return "waiting";
    if (v->have[0] && v->have[1] && v->state[0] == 10 && v->state[1] == 10)
        return "armed";
    if (v->arm_given == 1)
        return "arming";
    return "idle";
}

size_t epsil_dash_topics(const epsil_ServiceStatus *st, size_t n, epsil_dash_topic_row *rows, size_t max)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        uint32_t ni = st[i].n_inputs < epsil_STATUS_MAX_INPUTS ? st[i].n_inputs : epsil_STATUS_MAX_INPUTS;
        for (uint32_t j = 0; j < ni; j++) {
            const epsil_InputStatus *in = &st[i].inputs[j];
            size_t r = 0;
            while (r < k && strcmp(rows[r].topic, in->topic) != 0)
                r++;
            if (r == k) {
                if (k == max)
                    continue;
                memset(&rows[k], 0, sizeof rows[k]);
                snprintf(rows[k].topic, sizeof rows[k].topic, "%s", in->topic);
                k++;
            }
            rows[r].samples += in->samples;
            rows[r].misses += in->deadline_misses;
            rows[r].gaps += in->seq_gaps;
            rows[r].p50_us = fmax(rows[r].p50_us, in->latency_p50_us);
            rows[r].p99_us = fmax(rows[r].p99_us, in->latency_p99_us);
            rows[r].max_us = fmax(rows[r].max_us, in->latency_max_us);
        }
    }
    return k;
}

/* A double that reads back bit for bit: cJSON prints 15 digits when they come back within an
 * epsilon, which is not the same number (0.1 + 0.2 came back as 0.3). null if not finite. */
static cJSON *exact(double x)
{
    if (!isfinite(x))
        return cJSON_CreateNull();
    char buf[40];
    snprintf(buf, sizeof buf, "%.17g", x);
    return cJSON_CreateRaw(buf);
}

/* an array of one number per channel of the bin, null where the channel has no sample */
static cJSON *per_channel(const epsil_dash_bin *b, int what)
{
    cJSON *a = cJSON_CreateArray();
    for (int c = 0; c < EPSIL_DASH_NCH; c++) {
        double x = what == 0 ? (double)b->n[c]
                 : what == 1 ? b->lo[c]
                 : what == 2 ? b->hi[c]
                 : what == 3 ? (double)b->lo_seq[c] : (double)b->hi_seq[c];
        cJSON_AddItemToArray(a, what == 0 || b->n[c] ? (what == 1 || what == 2 ? exact(x) : cJSON_CreateNumber(x))
                                                     : cJSON_CreateNull());
    }
    return a;
}

static void add_bins(cJSON *o, const epsil_dash_frame *f)
{
    cJSON *bins = cJSON_AddArrayToObject(o, "bins");
    for (size_t i = 0; i < f->nbins; i++) {
        const epsil_dash_bin *b = f->bins[i];
        cJSON *bo = cJSON_CreateObject();
        uint64_t seq0 = b->index * f->cycles_per_bin;
        cJSON_AddNumberToObject(bo, "bin", (double)b->index);
        cJSON_AddNumberToObject(bo, "seq", (double)seq0);
        cJSON_AddItemToObject(bo, "t_s", exact((double)seq0 * f->period_s));
        cJSON_AddItemToObject(bo, "n", per_channel(b, 0));
        cJSON_AddItemToObject(bo, "lo", per_channel(b, 1));
        cJSON_AddItemToObject(bo, "hi", per_channel(b, 2));
        cJSON_AddItemToObject(bo, "lo_seq", per_channel(b, 3));
        cJSON_AddItemToObject(bo, "hi_seq", per_channel(b, 4));
        cJSON_AddItemToArray(bins, bo);
    }
}

static void add_verdict(cJSON *o, const epsil_dash_frame *f)
{
    cJSON *vo = cJSON_AddObjectToObject(o, "verdict");
    const epsil_dash_verdict *v = f->verdict;
    cJSON_AddStringToObject(vo, "state", v ? epsil_dash_verdict_state(v) : "waiting");
    cJSON *fsm = cJSON_AddArrayToObject(vo, "fsm");
    for (int s = 0; s < 2; s++)
        cJSON_AddItemToArray(fsm, v && v->have[s] ? cJSON_CreateNumber(v->state[s]) : cJSON_CreateNull());
    cJSON_AddNumberToObject(vo, "trips", v ? (double)v->trips : 0);
    cJSON_AddBoolToObject(vo, "tripped", v && v->tripped);
    if (v && v->trip_side >= 0) {
        cJSON_AddStringToObject(vo, "trip_side", v->trip_side ? "right" : "left");
        if (v->trip_input[0])
            cJSON_AddStringToObject(vo, "trip_input", v->trip_input);
        else
            cJSON_AddNullToObject(vo, "trip_input");
    } else {
        cJSON_AddNullToObject(vo, "trip_side");
        cJSON_AddNullToObject(vo, "trip_input");
    }
    cJSON_AddNumberToObject(vo, "misses", (double)f->misses_total);
}

static void add_topics_run(cJSON *o, const epsil_dash_frame *f)
{
    cJSON *ta = cJSON_AddArrayToObject(o, "topics");
    for (size_t i = 0; i < f->ntopics; i++) {
        const epsil_dash_topic_row *r = &f->topics[i];
        cJSON *to = cJSON_CreateObject();
        cJSON_AddStringToObject(to, "topic", r->topic);
        cJSON_AddNumberToObject(to, "samples", (double)r->samples);
        cJSON_AddNumberToObject(to, "misses", (double)r->misses);
        cJSON_AddNumberToObject(to, "gaps", (double)r->gaps);
        cJSON_AddItemToObject(to, "p50_us", exact(r->p50_us));
        cJSON_AddItemToObject(to, "p99_us", exact(r->p99_us));
        cJSON_AddItemToObject(to, "max_us", exact(r->max_us));
        cJSON_AddItemToArray(ta, to);
    }
    cJSON_AddNumberToObject(o, "snap_count", (double)f->snap_count);
    cJSON *sh = cJSON_AddArrayToObject(o, "status_history");
    for (size_t i = 0; i < f->nsnaps; i++) {
        const epsil_dash_status_snap *sn = f->snaps[i];
        cJSON *so = cJSON_CreateObject(), *st = cJSON_CreateArray();
        cJSON_AddItemToObject(so, "t_s", exact(sn->t_s));
        for (size_t k = 0; k < sn->n && k < EPSIL_DASH_MAX_TOPICS; k++) {
            cJSON *to = cJSON_CreateObject();
            cJSON_AddStringToObject(to, "topic", sn->rows[k].topic);
            cJSON_AddNumberToObject(to, "misses", (double)sn->rows[k].misses);
            cJSON_AddItemToObject(to, "p99_us", exact(sn->rows[k].p99_us));
            cJSON_AddItemToArray(st, to);
        }
        cJSON_AddItemToObject(so, "topics", st);
        cJSON_AddItemToArray(sh, so);
    }
    cJSON *ro = cJSON_AddObjectToObject(o, "run");
    cJSON_AddStringToObject(ro, "state", f->run_state ? f->run_state : "waiting");
    cJSON *la = cJSON_AddArrayToObject(ro, "links");
    for (size_t i = 0; i < f->nlinks; i++) {
        cJSON *lo = cJSON_CreateObject();
        cJSON_AddStringToObject(lo, "name", f->links[i].name);
        cJSON_AddStringToObject(lo, "href", f->links[i].href);
        cJSON_AddItemToArray(la, lo);
    }
}

char *epsil_dash_frame_json(const epsil_dash_frame *f)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    cJSON_AddNumberToObject(o, "frame", (double)f->frame);
    cJSON_AddNumberToObject(o, "period_s", f->period_s);
    cJSON_AddNumberToObject(o, "cycles_per_bin", f->cycles_per_bin);
    cJSON_AddNumberToObject(o, "closed", (double)f->closed);
    cJSON *names = cJSON_AddArrayToObject(o, "channels");
    for (int c = 0; c < EPSIL_DASH_NCH; c++)
        cJSON_AddItemToArray(names, cJSON_CreateString(channel_names[c]));
    add_bins(o, f);
    cJSON *lo = cJSON_AddObjectToObject(o, "latest");
    cJSON *ls = cJSON_AddArrayToObject(lo, "seq"), *lv = cJSON_AddArrayToObject(lo, "v");
    for (int c = 0; c < EPSIL_DASH_NCH; c++) {
        int have = f->latest && f->latest->have[c];
        cJSON_AddItemToArray(ls, have ? cJSON_CreateNumber((double)f->latest->seq[c]) : cJSON_CreateNull());
        cJSON_AddItemToArray(lv, have ? exact(f->latest->v[c]) : cJSON_CreateNull());
    }
    add_verdict(o, f);
    cJSON_AddNumberToObject(o, "late_samples", (double)f->late_samples);
    add_topics_run(o, f);
    char *s = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return s;
}
