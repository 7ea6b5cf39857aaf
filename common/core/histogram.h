/* Latency histogram: log-spaced buckets from 1 us to ~10 s, percentiles without storing samples. */
#ifndef EPSIL_CORE_HISTOGRAM_H
#define EPSIL_CORE_HISTOGRAM_H

#include <stdint.h>

#define EPSIL_HIST_BUCKETS 256

typedef struct epsil_histogram {
    uint64_t count;
    int64_t max_ns;
    int64_t min_ns;
    double sum_ns;
    uint64_t bucket[EPSIL_HIST_BUCKETS];
} epsil_histogram;

void epsil_hist_reset(epsil_histogram *h);
void epsil_hist_add(epsil_histogram *h, int64_t value_ns);
void epsil_hist_merge(epsil_histogram *into, const epsil_histogram *from);
/* q in [0,1]; returns the upper edge of the bucket holding the q-quantile (ns), 0 if empty. */
int64_t epsil_hist_quantile(const epsil_histogram *h, double q);

#endif
