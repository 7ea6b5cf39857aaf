/* The bare loop: a 1 kHz clock_nanosleep(CLOCK_MONOTONIC) loop in a child process, in the
 * services' class and on their CPU, the floor of every timing figure (supervise/floor.h). */
#include "supervise/floor.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"

static volatile sig_atomic_t bare_stop; /* the floor's child processes only (epsil_floor_fork) */

static void bare_on_term(int sig)
{
    (void)sig;
    bare_stop = 1;
}

pid_t epsil_floor_fork(int *rfd, int *wfd)
{
    int fds[2];
    if (pipe(fds) != 0)
        return -errno;
    pid_t pid = fork();
    if (pid < 0) {
        int e = errno;
        close(fds[0]);
        close(fds[1]);
        return -e;
    }
    if (pid != 0) {
        close(fds[1]);
        *rfd = fds[0];
        return pid;
    }
    close(fds[0]);
    *wfd = fds[1];
    /* SIGTERM (the finish call, or the parent's death) ends the measurement early: the counts so
     * far are still written, so a run stopped with ^C reports its floor at once */
    struct sigaction sa = { .sa_handler = bare_on_term };
    sigemptyset(&sa.sa_mask);
    sigaction(SIGTERM, &sa, NULL);
    sigset_t term;
    sigemptyset(&term);
    sigaddset(&term, SIGTERM);
    sigprocmask(SIG_UNBLOCK, &term, NULL); /* epsil up blocks it for its signalfd: the fork inherits that */
    signal(SIGPIPE, SIG_IGN);
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    return 0;
}

int epsil_floor_stopped(void)
{
    return bare_stop != 0;
}

pid_t epsil_bare_loop_start(double duration_s, int fifo, int cpu, int *rfd)
{
    int wfd = -1;
    pid_t pid = epsil_floor_fork(rfd, &wfd);
    if (pid != 0)
        return pid;
    /* where the services run and how: their CPU (--cpu), class and memory locking */
    epsil_rt_setup(fifo, cpu);
    epsil_period per;
    int64_t t0 = epsil_now_ns();
    epsil_period_init(&per, 1000000LL, t0);
    int64_t end = t0 + (int64_t)(duration_s * 1e9);
    while (!bare_stop && epsil_now_ns() < end)
        epsil_period_wait(&per);
    epsil_bare_result r = { per.cycles, per.late, per.missed, (double)per.max_late_ns * 1e-3 };
    ssize_t w = write(wfd, &r, sizeof r);
    _exit(w == (ssize_t)sizeof r ? 0 : 1);
}

int epsil_bare_loop_finish(pid_t pid, int rfd, epsil_bare_result *r)
{
    memset(r, 0, sizeof *r);
    int st;
    kill(pid, SIGTERM); /* the run has ended (or was stopped): so has the loop's measurement */
    waitpid(pid, &st, 0);
    ssize_t n = read(rfd, r, sizeof *r);
    close(rfd);
    return n == (ssize_t)sizeof *r ? 0 : -1;
}

double epsil_bare_floor_rate(const epsil_bare_result *r)
{
    if (!r->cycles)
        return NAN;
    return fmax((double)r->missed, 1.0) / (double)(r->cycles + r->missed);
}
