/* Monotonic clock and a periodic loop paced with clock_nanosleep(CLOCK_MONOTONIC). */
#ifndef EPSIL_CORE_CLOCK_H
#define EPSIL_CORE_CLOCK_H

#include <stdint.h>

int64_t epsil_now_ns(void); /* CLOCK_MONOTONIC */
int64_t epsil_realtime_ns(void);

typedef struct epsil_period {
    int64_t period_ns;
    int64_t next_ns;        /* absolute deadline of the next wake-up */
    uint64_t cycles;
    uint64_t late;          /* wake-ups later than one period after their deadline */
    uint64_t missed;        /* whole periods those late wake-ups left without a cycle (a wake-up
                             * 13.4 ms late: 13), the unit a deadline monitor counts in */
    int64_t max_late_ns;
} epsil_period;

void epsil_period_init(epsil_period *p, int64_t period_ns, int64_t start_ns);
/* Sleep until the next deadline; returns how late the wake-up was (ns, >= 0).
 * Missed deadlines are not replayed: the schedule skips forward, and the wake-up counts late. */
int64_t epsil_period_wait(epsil_period *p);

/* Optional real-time set-up: SCHED_FIFO priority (0 = leave) and CPU pin (-1 = leave).
 * Returns 0 or negative errno. */
int epsil_rt_setup(int fifo_priority, int cpu);

#endif
