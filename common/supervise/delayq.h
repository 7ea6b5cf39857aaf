/* A packet delay queue: what netem does to a packet's send time, without the qdisc. Each packet
 * (an id and its arrival time) gets a release time = arrival + delay + a jitter drawn uniform in
 * [-jitter, +jitter] (netem's default without a distribution table), clamped to >= arrival, or is
 * marked lost with probability loss (then due at once, at its arrival). Packets are held in a
 * binary min-heap by release time (ties in arrival order, so zero jitter keeps FIFO order; with
 * jitter packets are reordered, as netem reorders them). The RNG (xoshiro256**, seeded by
 * splitmix64) lives in the queue: the same seed and arrivals give the same releases.
 * Pure: no clocks, the caller passes every time (ns on one clock, e.g. CLOCK_MONOTONIC). */
#ifndef EPSIL_SUPERVISE_DELAYQ_H
#define EPSIL_SUPERVISE_DELAYQ_H

#include <stddef.h>
#include <stdint.h>

#include "core/error.h"

typedef struct epsil_delayq_cfg {
    int64_t delay_ns;    /* >= 0 */
    int64_t jitter_ns;   /* >= 0: uniform in [-jitter, +jitter] */
    double loss;         /* probability in [0, 1] */
    uint64_t seed;
    size_t capacity;     /* packets held at most (> 0) */
} epsil_delayq_cfg;

typedef struct epsil_delayq_pkt {
    uint32_t id;
    int lost;            /* 1: drop it (due at its arrival) */
    int64_t arrival_ns, release_ns;
    uint64_t seq;        /* push order, the tie-breaker */
} epsil_delayq_pkt;

typedef struct epsil_delayq epsil_delayq;

/* NULL with err filled (-EINVAL naming the bad setting, -ENOMEM). */
epsil_delayq *epsil_delayq_new(const epsil_delayq_cfg *cfg, epsil_error *err);
void epsil_delayq_free(epsil_delayq *q);

/* Queue packet id arrived at arrival_ns; *out (may be NULL) gets its fate. 0, or -ENOBUFS when
 * capacity packets are already held (the packet is not queued; err names the capacity). */
int epsil_delayq_push(epsil_delayq *q, uint32_t id, int64_t arrival_ns, epsil_delayq_pkt *out, epsil_error *err);

/* Release time of the earliest held packet, INT64_MAX when none is held. */
int64_t epsil_delayq_next_release_ns(const epsil_delayq *q);

/* Move up to max packets with release_ns <= now_ns into out, earliest first. Returns how many. */
size_t epsil_delayq_pop_due(epsil_delayq *q, int64_t now_ns, epsil_delayq_pkt *out, size_t max);

/* Packets held. */
size_t epsil_delayq_len(const epsil_delayq *q);

#endif
