#include "dds/status.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <unistd.h>

#include <dds/dds.h>

#include "dds/endpoint.h"

double epsil_cpu_time_s(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0)
        return 0.0;
    return (double)ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + (double)ru.ru_stime.tv_sec +
           ru.ru_stime.tv_usec * 1e-6;
}

/* The process's own resident memory: RssAnon + RssFile from /proc/self/status, without RssShmem
 * (under shm the iceoryx pool RouDi maps into every participant shows up there: counting it would
 * charge each service with the whole host's shared pool). Falls back to statm's resident size. */
double epsil_rss_MB(void)
{
    FILE *f = fopen("/proc/self/status", "r");
    if (f) {
        char line[256];
        long anon_kB = -1, file_kB = -1;
        while (fgets(line, sizeof line, f)) {
            if (strncmp(line, "RssAnon:", 8) == 0)
                anon_kB = atol(line + 8);
            else if (strncmp(line, "RssFile:", 8) == 0)
                file_kB = atol(line + 8);
        }
        fclose(f);
        if (anon_kB >= 0 && file_kB >= 0)
            return (double)(anon_kB + file_kB) / 1024.0;
    }
    f = fopen("/proc/self/statm", "r");
    if (!f)
        return 0.0;
    long pages_total = 0, pages_rss = 0;
    int n = fscanf(f, "%ld %ld", &pages_total, &pages_rss);
    fclose(f);
    if (n != 2)
        return 0.0;
    return (double)pages_rss * (double)sysconf(_SC_PAGESIZE) / (1024.0 * 1024.0);
}

void epsil_status_fill(epsil_ServiceStatus *st, const char *service, uint8_t instance, uint64_t seq, int64_t now_ns,
                       const epsil_status_counters *c, const epsil_monitor *m, double cpu_us_per_cycle,
                       double uptime_s)
{
    memset(st, 0, sizeof *st);
    snprintf(st->service, sizeof st->service, "%s", service);
    st->instance = instance;
    st->seq = seq;
    st->t_source_ns = now_ns;
    st->cycles = c->cycles;
    st->overruns = c->overruns;
    st->late_cycles = c->late_cycles;
    st->timer_late = c->timer_late;
    st->state = c->state;
    st->cpu_us_per_cycle = cpu_us_per_cycle;
    st->rss_MB = epsil_rss_MB();
    st->uptime_s = uptime_s;
    int n = m ? m->n : 0;
    if (n > epsil_STATUS_MAX_INPUTS)
        n = epsil_STATUS_MAX_INPUTS;
    st->n_inputs = (uint32_t)n;
    for (int i = 0; i < n; i++) {
        const epsil_mon_input *in = &m->in[i];
        epsil_InputStatus *o = &st->inputs[i];
        snprintf(o->topic, sizeof o->topic, "%s", in->topic);
        o->samples = in->samples;
        o->deadline_misses = in->deadline_misses;
        o->dds_deadline_misses = in->dds_deadline_misses;
        o->seq_gaps = in->seq_gaps;
        o->rejected = in->rejected;
        o->latency_p50_us = (double)epsil_hist_quantile(&in->latency, 0.50) * 1e-3;
        o->latency_p99_us = (double)epsil_hist_quantile(&in->latency, 0.99) * 1e-3;
        o->latency_max_us = in->latency.count ? (double)in->latency.max_ns * 1e-3 : 0.0;
        o->hop_p50_us = (double)epsil_hist_quantile(&in->hop, 0.50) * 1e-3;
        o->hop_p99_us = (double)epsil_hist_quantile(&in->hop, 0.99) * 1e-3;
        o->hop_max_us = in->hop.count ? (double)in->hop.max_ns * 1e-3 : 0.0;
    }
}

void epsil_status_format(const epsil_ServiceStatus *st, char *out, unsigned outlen)
{
    unsigned long long misses = 0, dds = 0, gaps = 0;
    for (uint32_t i = 0; i < st->n_inputs && i < epsil_STATUS_MAX_INPUTS; i++) {
        misses += st->inputs[i].deadline_misses;
        dds += st->inputs[i].dds_deadline_misses;
        gaps += st->inputs[i].seq_gaps;
    }
    snprintf(out, outlen, "cycles=%llu misses=%llu dds_misses=%llu gaps=%llu overruns=%llu late=%llu state=%u "
             "cpu=%.1fus/cycle rss=%.1fMB",
             (unsigned long long)st->cycles, misses, dds, gaps, (unsigned long long)st->overruns,
             (unsigned long long)st->late_cycles, (unsigned)st->state, st->cpu_us_per_cycle, st->rss_MB);
}

void epsil_status_set_init(epsil_status_set *set)
{
    memset(set, 0, sizeof *set);
}

int epsil_status_set_index(const epsil_status_set *set, const char *service, int instance)
{
    for (int i = 0; i < set->n; i++)
        if (strcmp(set->st[i].service, service) == 0 && (instance < 0 || set->st[i].instance == instance))
            return i;
    return -1;
}

const epsil_ServiceStatus *epsil_status_set_find(const epsil_status_set *set, const char *service, int instance)
{
    int i = epsil_status_set_index(set, service, instance);
    return i < 0 ? NULL : &set->st[i];
}

int epsil_status_set_poll(epsil_status_set *set, int reader, int64_t now_ns)
{
    int taken = 0;
    void *ptrs[8] = { 0 };
    dds_sample_info_t infos[8];
    dds_return_t n;
    while ((n = dds_take(reader, ptrs, infos, 8, 8)) > 0) {
        for (int k = 0; k < n; k++) {
            if (!infos[k].valid_data)
                continue;
            const epsil_ServiceStatus *st = ptrs[k];
            int i = epsil_status_set_index(set, st->service, st->instance);
            if (i < 0) {
                if (set->n >= EPSIL_STATUS_SET_MAX)
                    continue;
                i = set->n++;
            } else if (st->seq < set->st[i].seq && st->uptime_s >= set->st[i].uptime_s) {
                continue; /* older sample of the same process */
            }
            set->st[i] = *st;
            set->rx_ns[i] = now_ns;
            set->received[i]++;
            taken++;
        }
        dds_return_loan(reader, ptrs, n);
        if (n < 8)
            break;
    }
    return taken;
}
