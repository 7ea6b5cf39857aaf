#include "core/histogram.h"

#include <math.h>
#include <string.h>

/* bucket i covers [edge(i-1), edge(i)), edge(i) = 1000 ns * 10^(i/32): 32 buckets a decade
 * (7.5 % resolution), bucket 0 holds everything below 1 us. */
static double edge_ns(int i) { return 1000.0 * pow(10.0, i / 32.0); }

void epsil_hist_reset(epsil_histogram *h)
{
    memset(h, 0, sizeof *h);
    h->min_ns = INT64_MAX;
}

void epsil_hist_add(epsil_histogram *h, int64_t v)
{
    if (v < 0)
        v = 0;
    int i = 0;
    if (v >= 1000) {
        i = 1 + (int)floor(32.0 * log10((double)v / 1000.0));
        if (i >= EPSIL_HIST_BUCKETS)
            i = EPSIL_HIST_BUCKETS - 1;
    }
    h->bucket[i]++;
    h->count++;
    h->sum_ns += (double)v;
    if (v > h->max_ns)
        h->max_ns = v;
    if (v < h->min_ns)
        h->min_ns = v;
}

void epsil_hist_merge(epsil_histogram *into, const epsil_histogram *from)
{
    for (int i = 0; i < EPSIL_HIST_BUCKETS; i++)
        into->bucket[i] += from->bucket[i];
    into->count += from->count;
    into->sum_ns += from->sum_ns;
    if (from->max_ns > into->max_ns)
        into->max_ns = from->max_ns;
    if (from->min_ns < into->min_ns)
        into->min_ns = from->min_ns;
}

int64_t epsil_hist_quantile(const epsil_histogram *h, double q)
{
    if (h->count == 0)
        return 0;
    uint64_t target = (uint64_t)ceil(q * (double)h->count);
    if (target < 1)
        target = 1;
    uint64_t acc = 0;
    for (int i = 0; i < EPSIL_HIST_BUCKETS; i++) {
        acc += h->bucket[i];
        if (acc >= target) {
            int64_t e = i == 0 ? 1000 : (int64_t)edge_ns(i);
            return e < h->max_ns ? e : h->max_ns;
        }
    }
    return h->max_ns;
}
