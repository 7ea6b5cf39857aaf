/* ServiceStatus: filled from a service's counters and its monitor, published once a second. */
#ifndef EPSIL_DDS_STATUS_H
#define EPSIL_DDS_STATUS_H

#include <stdint.h>

#include "dds/monitor.h"
#include "epsil_health.h"

typedef struct epsil_status_counters {
    uint64_t cycles;       /* cycles stepped */
    uint64_t overruns;     /* cycles whose processing exceeded the period */
    uint64_t late_cycles;  /* rig-sim: commands for k not there before k+1 */
    uint64_t timer_late;   /* rig-sim: wake-ups more than a period late */
    uint8_t state;         /* FSM state (controllers) or EPSIL_SVC_STATE_* */
} epsil_status_counters;

/* Process CPU time (user + system, s) and resident set (MB: anonymous + file pages, without the
 * shared-memory pool iceoryx maps into every participant). */
double epsil_cpu_time_s(void);
double epsil_rss_MB(void);

/* Fill st: identity, counters, the monitor's rows (latency percentiles in us), resources. */
void epsil_status_fill(epsil_ServiceStatus *st, const char *service, uint8_t instance, uint64_t seq, int64_t now_ns,
                       const epsil_status_counters *c, const epsil_monitor *m, double cpu_us_per_cycle,
                       double uptime_s);

/* One-line text form for logs: "cycles=.. misses=.. state=.." */
void epsil_status_format(const epsil_ServiceStatus *st, char *out, unsigned outlen);

/* The newest ServiceStatus of every (service, instance) seen: for epsil up / monitor. */
#define EPSIL_STATUS_SET_MAX 24
typedef struct epsil_status_set {
    int n;
    epsil_ServiceStatus st[EPSIL_STATUS_SET_MAX];
    int64_t rx_ns[EPSIL_STATUS_SET_MAX];   /* CLOCK_MONOTONIC at reception */
    uint64_t received[EPSIL_STATUS_SET_MAX];
} epsil_status_set;

void epsil_status_set_init(epsil_status_set *set);
/* Take every pending ServiceStatus from reader into the set. Returns the number taken. */
int epsil_status_set_poll(epsil_status_set *set, int reader, int64_t now_ns);
/* instance < 0: any instance of that service. */
const epsil_ServiceStatus *epsil_status_set_find(const epsil_status_set *set, const char *service, int instance);
int epsil_status_set_index(const epsil_status_set *set, const char *service, int instance);

#endif
