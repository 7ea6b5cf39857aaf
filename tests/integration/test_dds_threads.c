/* The scheduling of Cyclone's threads in a real-time service: in a process at SCHED_FIFO
 * (--rt-priority), every thread Cyclone starts for a participant inherits the process's class
 * and priority. The receive threads must (a sample is taken and its cycle stepped there); the
 * timed-event thread `tev` (deadline checks, heartbeats, acknowledgements) too. Moved to
 * timeshare in a trial (Cyclone's Threads/Thread[@name=tev]/Scheduling), four alternating
 * ten-minute three-host runs showed no difference beyond the runs' spread (docs/timing.md), so
 * the simpler setting stays. This guards it: a Threads setting layered into the profile would
 * show here.
 *
 * Usage: test_dds_threads [--domain N] (EPSIL_DEPLOY_DIR names deploy/). Skips (77) where the
 * process may not use SCHED_FIFO. */
#include <dirent.h>
#include <errno.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/clock.h"
#include "dds/profile.h"

#define FIFO_PRIORITY 10

static int failures;

static void check(int ok, const char *what)
{
    printf("%s: %s\n", ok ? "ok  " : "FAIL", what);
    if (!ok)
        failures++;
}

int main(int argc, char **argv)
{
    int domain = 79;
    for (int i = 1; i + 1 < argc; i++)
        if (strcmp(argv[i], "--domain") == 0)
            domain = atoi(argv[i + 1]);
    int r = epsil_rt_setup(FIFO_PRIORITY, -1);
    if (r < 0) {
        printf("skip: SCHED_FIFO %d not permitted here (%s)\n", FIFO_PRIORITY, strerror(-r));
        return 77;
    }
    epsil_error err = { 0 };
    dds_entity_t pp = epsil_participant_create(EPSIL_PROFILE_NET, domain, &err);
    if (pp < 0) {
        printf("FAIL: participant: %s\n", err.msg);
        return 1;
    }
    int n = 0, n_fifo = 0, n_tev = 0, n_recv = 0;
    DIR *d = opendir("/proc/self/task");
    struct dirent *e;
    while (d && (e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        char path[300], comm[64] = "";
        snprintf(path, sizeof path, "/proc/self/task/%s/comm", e->d_name);
        FILE *f = fopen(path, "r");
        if (!f)
            continue;
        if (fgets(comm, sizeof comm, f))
            comm[strcspn(comm, "\n")] = 0;
        fclose(f);
        pid_t tid = (pid_t)atoi(e->d_name);
        int policy = sched_getscheduler(tid);
        struct sched_param sp = { 0 };
        sched_getparam(tid, &sp);
        printf("  thread %-16s policy %s priority %d\n", comm,
               policy == SCHED_FIFO ? "FIFO" : policy == SCHED_OTHER ? "OTHER" : "other", sp.sched_priority);
        n++;
        n_fifo += policy == SCHED_FIFO && sp.sched_priority == FIFO_PRIORITY;
        n_tev += strcmp(comm, "tev") == 0;
        n_recv += strncmp(comm, "recv", 4) == 0;
    }
    if (d)
        closedir(d);
    check(n_tev == 1 && n_recv >= 1, "the participant's timed-event and receive threads are there");
    check(n > 1 && n_fifo == n, "every thread runs SCHED_FIFO at the process's priority");
    dds_delete(pp);
    return failures ? 1 : 0;
}
