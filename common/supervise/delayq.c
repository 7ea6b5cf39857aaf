#include "supervise/delayq.h"

#include <math.h>
#include <stdlib.h>

#include "core/rng.h"

struct epsil_delayq {
    epsil_delayq_cfg cfg;
    epsil_rng rng;       /* xoshiro256** state */
    uint64_t next_seq;
    epsil_delayq_pkt *heap;
    size_t n;
};

epsil_delayq *epsil_delayq_new(const epsil_delayq_cfg *cfg, epsil_error *err)
{
    if (cfg->delay_ns < 0 || cfg->jitter_ns < 0) {
        epsil_fail(err, -EINVAL, "delay queue: delay %lld ns and jitter %lld ns must be >= 0",
                   (long long)cfg->delay_ns, (long long)cfg->jitter_ns);
        return NULL;
    }
    if (!(cfg->loss >= 0.0 && cfg->loss <= 1.0)) {
        epsil_fail(err, -EINVAL, "delay queue: loss probability %g is not in [0, 1]", cfg->loss);
        return NULL;
    }
    if (cfg->capacity == 0 || cfg->capacity > ((size_t)1 << 26)) {
        epsil_fail(err, -EINVAL, "delay queue: capacity %zu packets is not in [1, 2^26]", cfg->capacity);
        return NULL;
    }
    epsil_delayq *q = calloc(1, sizeof *q);
    if (q)
        q->heap = malloc(cfg->capacity * sizeof *q->heap);
    if (!q || !q->heap) {
        free(q);
        epsil_fail(err, -ENOMEM, "delay queue: no memory for %zu packets", cfg->capacity);
        return NULL;
    }
    q->cfg = *cfg;
    epsil_rng_seed(&q->rng, cfg->seed);
    return q;
}

void epsil_delayq_free(epsil_delayq *q)
{
    if (!q)
        return;
    free(q->heap);
    free(q);
}

static int earlier(const epsil_delayq_pkt *a, const epsil_delayq_pkt *b)
{
    return a->release_ns < b->release_ns || (a->release_ns == b->release_ns && a->seq < b->seq);
}

int epsil_delayq_push(epsil_delayq *q, uint32_t id, int64_t arrival_ns, epsil_delayq_pkt *out, epsil_error *err)
{
    if (q->n >= q->cfg.capacity)
        return epsil_fail(err, -ENOBUFS, "delay queue full: %zu packets held (its capacity)", q->cfg.capacity);
    epsil_delayq_pkt p = { .id = id, .arrival_ns = arrival_ns, .seq = q->next_seq++ };
    /* loss first, then the jitter: a lost packet draws no jitter (as netem decides loss first) */
    if (q->cfg.loss > 0 && epsil_rng_unit(&q->rng) < q->cfg.loss) {
        p.lost = 1;
        p.release_ns = arrival_ns;
    } else {
        int64_t j = 0;
        if (q->cfg.jitter_ns > 0)
            j = llround((double)q->cfg.jitter_ns * (2.0 * epsil_rng_unit(&q->rng) - 1.0));
        p.release_ns = arrival_ns + q->cfg.delay_ns + j;
        if (p.release_ns < arrival_ns)
            p.release_ns = arrival_ns;
    }
    size_t i = q->n++;
    while (i > 0) { /* sift up */
        size_t parent = (i - 1) / 2;
        if (!earlier(&p, &q->heap[parent]))
            break;
        q->heap[i] = q->heap[parent];
        i = parent;
    }
    q->heap[i] = p;
    if (out)
        *out = p;
    return 0;
}

int64_t epsil_delayq_next_release_ns(const epsil_delayq *q)
{
    return q->n ? q->heap[0].release_ns : INT64_MAX;
}

static void pop_top(epsil_delayq *q, epsil_delayq_pkt *out)
{
    *out = q->heap[0];
    epsil_delayq_pkt last = q->heap[--q->n];
    size_t i = 0;
    for (;;) { /* sift the last one down from the root */
        size_t c = 2 * i + 1;
        if (c >= q->n)
            break;
        if (c + 1 < q->n && earlier(&q->heap[c + 1], &q->heap[c]))
            c++;
        if (!earlier(&q->heap[c], &last))
            break;
        q->heap[i] = q->heap[c];
        i = c;
    }
    if (q->n)
        q->heap[i] = last;
}

size_t epsil_delayq_pop_due(epsil_delayq *q, int64_t now_ns, epsil_delayq_pkt *out, size_t max)
{
    size_t k = 0;
    while (k < max && q->n && q->heap[0].release_ns <= now_ns)
        pop_top(q, &out[k++]);
    return k;
}

size_t epsil_delayq_len(const epsil_delayq *q)
{
    return q->n;
}
