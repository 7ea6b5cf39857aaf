#include "recorder/recorder.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    int64_t *rx;        /* receive time per row */
    size_t n, cap;
} rec_buffer;

typedef struct rec_slot {
    uint64_t key;       /* side, or hash of service + instance */
    epsil_rec_instance inst;
    int have_status;    /* ServiceStatus: prev holds the instance's previous sample */
    epsil_ServiceStatus prev;
} rec_slot;

struct epsil_recorder {
    size_t block_rows;
    rec_buffer buf[EPSIL_REC_NTOPICS];
    rec_slot slots[EPSIL_REC_NTOPICS][EPSIL_REC_MAX_INSTANCES];
    size_t n_slots[EPSIL_REC_NTOPICS];
    epsil_rec_gap_row *gaps;   /* the loss table of the last epsil_recorder_pending */
    size_t gaps_cap;
    epsil_rec_event *events;   /* every event so far */
    size_t n_events, cap_events, events_written;
    int armed;                 /* an arm seen and no disarm or stop since: a drop to 0 is a trip */
    char manoeuvre[64];
};

static const epsil_rec_topic_info *topic(int t)
{
    return epsil_rec_topic_get((epsil_rec_topic)t);
}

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
        r->buf[t].rows = malloc(block_rows * topic(t)->size);
        r->buf[t].rx = malloc(block_rows * sizeof(int64_t));
        if (!r->buf[t].rows || !r->buf[t].rx) {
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
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        free(r->buf[t].rows);
        free(r->buf[t].rx);
    }
    free(r->gaps);
    free(r->events);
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
    const epsil_rec_topic_info *ti = topic(t);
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

static epsil_rec_event *new_event(epsil_recorder *r, const char *kind, int64_t t_src, int64_t rx, uint64_t cycle)
{
    if (r->n_events == r->cap_events) {
        size_t cap = r->cap_events ? 2 * r->cap_events : 64;
        epsil_rec_event *e = realloc(r->events, cap * sizeof *e);
        if (!e)
            return NULL;
        r->events = e;
        r->cap_events = cap;
    }
    epsil_rec_event *e = &r->events[r->n_events++];
    memset(e, 0, sizeof *e);
    snprintf(e->kind, sizeof e->kind, "%s", kind);
    e->t_source_ns = t_src;
    e->t_receive_ns = rx;
    e->cycle = cycle;
    return e;
}

static int run_control_event(epsil_recorder *r, const epsil_RunControl *rc, int64_t rx)
{
    static const char *const kinds[] = { "command", "arm", "disarm", "stop" };
    const char *kind = rc->command < 4 ? kinds[rc->command] : "command";
    epsil_rec_event *e = new_event(r, kind, rc->t_source_ns, rx, rc->seq);
    if (!e)
        return -ENOMEM;
    snprintf(e->service, sizeof e->service, "RunControl");
    e->to_state = rc->command;
    snprintf(e->manoeuvre, sizeof e->manoeuvre, "%.63s", rc->manoeuvre);
    if (rc->command == 1) {
        snprintf(r->manoeuvre, sizeof r->manoeuvre, "%.63s", rc->manoeuvre);
        r->armed = 1;
    } else if (rc->command == 2 || rc->command == 3) {
        r->armed = 0;
    }
    return 0;
}

/* The input of a tripping service whose misses, gaps or rejections grew most since its previous
 * status ("" if none grew). */
static void trip_input(const epsil_ServiceStatus *prev, const epsil_ServiceStatus *st, char *out, size_t len)
{
    uint64_t best = 0;
    out[0] = 0;
    for (uint32_t i = 0; i < st->n_inputs && i < epsil_STATUS_MAX_INPUTS; i++) {
        const epsil_InputStatus *a = &st->inputs[i];
        uint64_t now = a->deadline_misses + a->seq_gaps + a->rejected, was = 0;
        for (uint32_t j = 0; j < prev->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++)
            if (strcmp(prev->inputs[j].topic, a->topic) == 0)
                was = prev->inputs[j].deadline_misses + prev->inputs[j].seq_gaps + prev->inputs[j].rejected;
        if (now > was && now - was > best) {
            best = now - was;
            snprintf(out, len, "%.31s", a->topic);
        }
    }
}

static int status_event(epsil_recorder *r, rec_slot *sl, const epsil_ServiceStatus *st, int64_t rx)
{
    int rc = 0;
    if (sl->have_status && sl->prev.state != st->state) {
        int trip = r->armed && sl->prev.state > 0 && st->state == 0;
        epsil_rec_event *e = new_event(r, trip ? "trip" : "state", st->t_source_ns, rx, st->cycles);
        if (!e)
            return -ENOMEM;
        snprintf(e->service, sizeof e->service, "%.31s", st->service);
        e->instance = st->instance;
        e->from_state = sl->prev.state;
        e->to_state = st->state;
        snprintf(e->manoeuvre, sizeof e->manoeuvre, "%s", r->manoeuvre);
        if (trip)
            trip_input(&sl->prev, st, e->input, sizeof e->input);
    }
    sl->prev = *st;
    sl->have_status = 1;
    return rc;
}

int epsil_recorder_add_rx(epsil_recorder *r, epsil_rec_topic t, const void *sample, int64_t rx_ns)
{
    if ((int)t < 0 || t >= EPSIL_REC_NTOPICS)
        return -EINVAL;
    rec_buffer *b = &r->buf[t];
    const size_t sz = topic(t)->size;
    if (b->n == b->cap) {
        size_t cap = b->cap * 2;
        unsigned char *p = realloc(b->rows, cap * sz);
        if (!p)
            return -ENOMEM;
        b->rows = p;
        int64_t *q = realloc(b->rx, cap * sizeof *q);
        if (!q)
            return -ENOMEM;
        b->rx = q;
        b->cap = cap;
    }
    memcpy(b->rows + b->n * sz, sample, sz);
    b->rx[b->n] = rx_ns;
    b->n++;
    rec_slot *sl = slot_for(r, t, sample);
    epsil_seq_counter_add(&sl->inst.c, epsil_rec_seq(topic(t), sample));
    int rc = 0;
    if (t == EPSIL_REC_RUN_CONTROL)
        rc = run_control_event(r, sample, rx_ns);
    else if (t == EPSIL_REC_SERVICE_STATUS)
        rc = status_event(r, sl, sample, rx_ns);
    if (rc < 0)
        return rc;
    return b->n >= r->block_rows ? 1 : 0;
}

int epsil_recorder_add(epsil_recorder *r, epsil_rec_topic t, const void *sample)
{
    return epsil_recorder_add_rx(r, t, sample, 0);
}

const int64_t *epsil_recorder_rx(const epsil_recorder *r, epsil_rec_topic t)
{
    return r->buf[t].rx;
}

int epsil_recorder_flush_topic(epsil_recorder *r, epsil_rec_h5 *h, epsil_rec_topic t, epsil_error *err)
{
    rec_buffer *b = &r->buf[t];
    int rc = epsil_rec_h5_append(h, t, b->rows, b->n, err);
    if (rc == 0)
        rc = epsil_rec_h5_append_rx(h, t, b->rx, b->n, err);
    b->n = 0;
    return rc;
}

const epsil_rec_event *epsil_recorder_events(const epsil_recorder *r, size_t *n)
{
    *n = r->n_events;
    return r->events;
}

const char *epsil_recorder_manoeuvre(const epsil_recorder *r)
{
    return r->manoeuvre;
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

void epsil_recorder_clear_all(epsil_recorder *r)
{
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        r->buf[t].n = 0;
}

static void gap_row(epsil_rec_gap_row *g, const epsil_rec_instance *inst)
{
    memset(g, 0, sizeof *g);
    snprintf(g->topic, sizeof g->topic, "%s", topic(inst->topic)->name);
    snprintf(g->instance, sizeof g->instance, "%s", inst->instance);
    g->received = inst->c.received;
    g->gaps = inst->c.gaps;
    g->gap_events = inst->c.gap_events;
    g->duplicates = inst->c.duplicates;
    g->late = inst->c.late;
    g->restarts = inst->c.restarts;
    g->first_seq = inst->c.first_seq;
    g->last_seq = inst->c.last_seq;
}

int epsil_recorder_pending(epsil_recorder *r, epsil_rec_pending *p)
{
    size_t n = 0;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        n += r->n_slots[t];
    if (n > r->gaps_cap) {
        epsil_rec_gap_row *g = realloc(r->gaps, n * sizeof *g);
        if (!g)
            return -ENOMEM;
        r->gaps = g;
        r->gaps_cap = n;
    }
    size_t k = 0;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        p->rows[t] = r->buf[t].rows;
        p->rx[t] = r->buf[t].rx;
        p->n[t] = r->buf[t].n;
        for (size_t i = 0; i < r->n_slots[t]; i++)
            gap_row(&r->gaps[k++], &r->slots[t][i].inst);
    }
    p->gaps = r->gaps;
    p->n_gaps = n;
    p->events = r->events + r->events_written;
    p->n_events = r->n_events - r->events_written;
    r->events_written = r->n_events;   /* the checkpoint writes them */
    return 0;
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
        snprintf(in->topic, sizeof in->topic, "%s", topic(t)->name);
        in->samples = c.received;
        in->seq_gaps = c.gaps;
        in->rejected = c.duplicates + c.late + c.restarts;
    }
}
