#include "dds/monitor.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

void epsil_monitor_init(epsil_monitor *m)
{
    memset(m, 0, sizeof *m);
}

int epsil_monitor_add(epsil_monitor *m, const char *topic, int64_t period_ns, int64_t tolerance_ns)
{
    if (m->n >= EPSIL_MON_MAX_INPUTS)
        return -ENOSPC;
    epsil_mon_input *in = &m->in[m->n];
    memset(in, 0, sizeof *in);
    snprintf(in->topic, sizeof in->topic, "%s", topic);
    in->period_ns = period_ns;
    in->tolerance_ns = tolerance_ns < 0 ? EPSIL_MON_TOLERANCE_NS : tolerance_ns;
    epsil_hist_reset(&in->latency);
    epsil_hist_reset(&in->hop);
    return m->n++;
}

int epsil_monitor_arrival(epsil_monitor *m, int idx, uint64_t seq, int64_t t_source_ns, int64_t now_ns)
{
    epsil_mon_input *in = &m->in[idx];
    if (in->have_seq && seq + EPSIL_MON_RESTART_SEQS < in->last_seq)
        in->have_seq = 0; /* the source restarted its count (e.g. a new rig-sim): start over */
    if (in->have_seq && seq <= in->last_seq) {
        in->rejected++;
        return 0;
    }
    /* a late arrival still counted its miss(es) in epsil_monitor_check; settle them first */
    epsil_monitor_check(m, now_ns);
    if (in->have_seq && seq > in->last_seq + 1) {
        uint64_t lost = seq - in->last_seq - 1;
        in->seq_gaps += lost;
        if (lost > in->silent_misses) /* each lost cycle is a miss, counted once */
            in->deadline_misses += lost - in->silent_misses;
    }
    in->silent_misses = 0;
    in->last_seq = seq;
    in->have_seq = 1;
    in->samples++;
    int64_t lat = now_ns - t_source_ns;
    epsil_hist_add(&in->latency, lat < 0 ? 0 : lat);
    in->next_deadline_ns = now_ns + in->period_ns + in->tolerance_ns;
    return 1;
}

void epsil_monitor_hop(epsil_monitor *m, int idx, int64_t hop_ns)
{
    epsil_hist_add(&m->in[idx].hop, hop_ns < 0 ? 0 : hop_ns);
}

void epsil_monitor_reject(epsil_monitor *m, int idx)
{
    m->in[idx].rejected++;
}

void epsil_monitor_check(epsil_monitor *m, int64_t now_ns)
{
    for (int i = 0; i < m->n; i++) {
        epsil_mon_input *in = &m->in[i];
        if (in->next_deadline_ns == 0 || now_ns <= in->next_deadline_ns)
            continue;
        uint64_t k = 1 + (uint64_t)((now_ns - in->next_deadline_ns) / in->period_ns);
        in->deadline_misses += k;
        in->silent_misses += k;
        in->next_deadline_ns += (int64_t)k * in->period_ns;
    }
}

void epsil_monitor_dds_misses(epsil_monitor *m, int idx, uint64_t count)
{
    m->in[idx].dds_deadline_misses += count;
}

uint64_t epsil_monitor_total_misses(const epsil_monitor *m)
{
    uint64_t n = 0;
    for (int i = 0; i < m->n; i++)
        n += m->in[i].deadline_misses;
    return n;
}

void epsil_monitor_reset_stats(epsil_monitor *m)
{
    for (int i = 0; i < m->n; i++) {
        epsil_mon_input *in = &m->in[i];
        in->samples = in->deadline_misses = in->dds_deadline_misses = in->seq_gaps = in->rejected = 0;
        epsil_hist_reset(&in->latency);
        epsil_hist_reset(&in->hop);
    }
}
