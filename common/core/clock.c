#include "core/clock.h"

#include <errno.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

static int64_t ts_ns(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

int64_t epsil_now_ns(void) { return ts_ns(CLOCK_MONOTONIC); }
int64_t epsil_realtime_ns(void) { return ts_ns(CLOCK_REALTIME); }

void epsil_period_init(epsil_period *p, int64_t period_ns, int64_t start_ns)
{
    p->period_ns = period_ns;
    p->next_ns = start_ns + period_ns;
    p->cycles = 0;
    p->late = 0;
    p->missed = 0;
    p->max_late_ns = 0;
}

int64_t epsil_period_wait(epsil_period *p)
{
    struct timespec ts = { .tv_sec = p->next_ns / 1000000000LL, .tv_nsec = p->next_ns % 1000000000LL };
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
    int64_t now = epsil_now_ns();
    int64_t late = now - p->next_ns;
    if (late < 0)
        late = 0;
    if (late > p->period_ns) {
        p->late++;
        p->missed += (uint64_t)(late / p->period_ns);
    }
    if (late > p->max_late_ns)
        p->max_late_ns = late;
    p->cycles++;
    p->next_ns += p->period_ns;
    if (now - p->next_ns > p->period_ns) /* fell behind by more than a period: skip ahead */
        p->next_ns = now + p->period_ns - (now - p->next_ns) % p->period_ns;
    return late;
}

int epsil_rt_setup(int fifo_priority, int cpu)
{
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0)
            return -errno;
    }
    if (fifo_priority > 0) {
        struct sched_param sp = { .sched_priority = fifo_priority };
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
            return -errno;
        /* lock pages as they are touched: locking every mapping up front (Cyclone's thread
         * stacks, the iceoryx segment) made each service's RSS 85 MB */
        mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT);
    }
    return 0;
}
