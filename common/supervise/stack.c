#include "supervise/stack.h"

#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <limits.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/service.h"

/* ST_COMPOSE: with opts.compose, the process that hosts rig-sim .. the controllers (which then
 * have no process of their own: present, for their statuses, but never spawned) */
enum { ST_RIG, ST_FUSION, ST_GATEWAY, ST_SHAPER, ST_CTL_L, ST_CTL_R, ST_RECORDER, ST_COMPOSE, ST_N };

static const struct {
    const char *dir, *service;
    int instance;
    const char *label;
} spec[ST_N] = {
    { "rig-sim", "rig-sim", 0, "rig-sim" },
    { "rack-fusion", "rack-fusion", 0, "rack-fusion" },
    { "vehicle-gateway", "vehicle-gateway", 0, "vehicle-gateway" },
    { "shaper", "shaper", 0, "shaper" },
    { "actuator-controller", "actuator-controller", 0, "actuator-controller-left" },
    { "actuator-controller", "actuator-controller", 1, "actuator-controller-right" },
    { "recorder", "recorder", 0, "recorder" },
    { "compose", NULL, 0, "compose" },
};

typedef struct stack_child {
    pid_t pid;
    int exited, status, present;
    char exe[PATH_MAX];
} stack_child;

struct epsil_stack {
    epsil_stack_opts o;
    char services_dir[PATH_MAX];
    char run_dir[PATH_MAX];
    stack_child ch[ST_N];
    pid_t roudi;
    dds_entity_t pp, w_rc, r_st;
    uint64_t rc_seq;
    epsil_status_set set;
};

pid_t epsil_stack_spawn(char *const argv[], const char *log, const char *env_name, const char *env_value, int append)
{
    pid_t pid = fork();
    if (pid != 0)
        return pid;
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, NULL);
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (env_name && env_value)
        setenv(env_name, env_value, 1);
    /* Debian's libhdf5 links libcurl-gnutls, whose GnuTLS initialises itself in a library
     * constructor (crypto back-ends, p11-kit modules) although no service uses TLS: 0.85 MB of
     * the recorder's RSS. Unless the caller chose otherwise */
    setenv("GNUTLS_NO_IMPLICIT_INIT", "1", 0);
    int fd = open(log, O_WRONLY | O_CREAT | (append ? O_APPEND : O_TRUNC) | O_CLOEXEC, 0644);
    if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
    }
    int nul = open("/dev/null", O_RDONLY);
    if (nul >= 0)
        dup2(nul, 0);
    execv(argv[0], argv);
    _exit(127);
}

int epsil_svc_cmd_argv(const epsil_svc_cmd *c, char **av, int n, int max)
{
    const char *opt[][2] = {
        { "--profile", c->profile }, { "--domain", c->domain },       { "--config", c->config },
        { "--rt-priority", c->rt_priority }, { "--cpu", c->cpu },     { "--side", c->side },
        { "--manoeuvre", c->manoeuvre }, { "--duration", c->duration }, { "--out", c->out },
    };
    int need = 1 + (c->lockstep ? 1 : 0) + c->n_hosted + 1;
    for (size_t i = 0; i < sizeof opt / sizeof opt[0]; i++)
        need += opt[i][1] ? 2 : 0;
    if (n < 0 || c->n_hosted < 0 || c->n_hosted > (int)(sizeof c->hosted / sizeof c->hosted[0]) || n + need > max)
        return -E2BIG;
    av[n++] = (char *)c->exe;
    for (size_t i = 0; i < sizeof opt / sizeof opt[0]; i++)
        if (opt[i][1]) {
            av[n++] = (char *)opt[i][0];
            av[n++] = (char *)opt[i][1];
        }
    if (c->lockstep)
        av[n++] = "--lockstep";
    for (int i = 0; i < c->n_hosted; i++)
        av[n++] = (char *)c->hosted[i];
    av[n] = NULL;
    return n;
}

static int find_services_dir(char *out, size_t n)
{
    const char *env = getenv("EPSIL_SERVICES_DIR");
    if (env && *env) {
        snprintf(out, n, "%s", env);
        return 0;
    }
    char self[PATH_MAX];
    ssize_t len = readlink("/proc/self/exe", self, sizeof self - 1);
    if (len <= 0)
        return -errno;
    self[len] = 0;
    char *dir = dirname(self);
    /* build tree: BUILD/tools/epsil, BUILD/tests/X/Y; installed: side by side */
    const char *cand[] = { "%s/../services", "%s/../../services", "%s" };
    for (size_t i = 0; i < sizeof cand / sizeof cand[0]; i++) {
        char probe[PATH_MAX + 64];
        snprintf(out, n, cand[i], dir);
        snprintf(probe, sizeof probe, "%s/rig-sim/epsil-rig-sim", out);
        if (access(probe, X_OK) == 0)
            return 0;
        snprintf(probe, sizeof probe, "%s/epsil-rig-sim", out);
        if (access(probe, X_OK) == 0)
            return 0;
    }
    return -ENOENT;
}

int epsil_stack_exe(const epsil_stack *st, const char *name, char *out, size_t outlen)
{
    snprintf(out, outlen, "%s/%s/epsil-%s", st->services_dir, name, name);
    if (access(out, X_OK) == 0)
        return 0;
    snprintf(out, outlen, "%s/epsil-%s", st->services_dir, name);
    return access(out, X_OK) == 0 ? 0 : -ENOENT;
}

int epsil_mkdir_p(const char *path)
{
    char tmp[PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s", path);
    for (char *p = tmp + 1; *p; p++) {
        if (*p == '/') {
            *p = 0;
            if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
                return -errno;
            *p = '/';
        }
    }
    if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
        return -errno;
    return 0;
}

static void reap(epsil_stack *st)
{
    for (int i = 0; i < ST_N; i++) {
        stack_child *c = &st->ch[i];
        if (c->pid <= 0 || c->exited)
            continue;
        int s;
        if (waitpid(c->pid, &s, WNOHANG) == c->pid) {
            c->exited = 1;
            c->status = s;
        }
    }
}

static void write_rc(epsil_stack *st, int command, const char *manoeuvre, double duration_s)
{
    epsil_RunControl rc;
    memset(&rc, 0, sizeof rc);
    rc.seq = st->rc_seq++;
    rc.t_source_ns = epsil_now_ns();
    rc.command = (uint8_t)command;
    snprintf(rc.manoeuvre, sizeof rc.manoeuvre, "%s", manoeuvre ? manoeuvre : "");
    rc.duration_s = duration_s;
    epsil_write(st->w_rc, &rc, sizeof rc);
}

static int start_roudi(epsil_stack *st, epsil_error *err)
{
    if (epsil_roudi_running())
        return 0; /* someone else's: used, left alone */
    char deploy[PATH_MAX], toml[PATH_MAX + 16], log[PATH_MAX + 16];
    snprintf(log, sizeof log, "%s/iox-roudi.log", st->run_dir);
    char *argv_r[4] = { "/usr/bin/iox-roudi", NULL, NULL, NULL };
    if (epsil_deploy_dir(deploy, sizeof deploy, NULL) == 0) {
        snprintf(toml, sizeof toml, "%s/roudi.toml", deploy);
        if (access(toml, R_OK) == 0) {
            argv_r[1] = "-c";
            argv_r[2] = toml;
        }
    }
    st->roudi = epsil_stack_spawn(argv_r, log, NULL, NULL, 1);
    int64_t until = epsil_now_ns() + 10000000000LL;
    while (!epsil_roudi_running() && epsil_now_ns() < until) {
        int s;
        if (waitpid(st->roudi, &s, WNOHANG) == st->roudi) {
            st->roudi = 0;
            break;
        }
        epsil_nap(20000000LL);
    }
    if (!epsil_roudi_running())
        return epsil_fail(err, -EHOSTDOWN, "iox-roudi did not come up (log %s)", log);
    return 0;
}

int epsil_stack_start(const epsil_stack_opts *o, epsil_stack **out, epsil_error *err)
{
    *out = NULL;
    epsil_stack *st = calloc(1, sizeof *st);
    if (!st)
        return epsil_fail(err, -ENOMEM, "out of memory");
    st->o = *o;
    if (!st->o.profile)
        st->o.profile = "shm";
    if (st->o.ready_timeout_s <= 0)
        st->o.ready_timeout_s = 30.0;
    st->rc_seq = 1;
    epsil_status_set_init(&st->set);
    snprintf(st->run_dir, sizeof st->run_dir, "%s", o->run_dir ? o->run_dir : ".");
    epsil_profile prof;
    int rc = epsil_profile_parse(st->o.profile, &prof, err);
    if (rc < 0)
        goto fail;
    if ((rc = epsil_mkdir_p(st->run_dir)) < 0) {
        epsil_fail(err, rc, "cannot create %s: %s", st->run_dir, strerror(-rc));
        goto fail;
    }
    if (o->services_dir)
        snprintf(st->services_dir, sizeof st->services_dir, "%s", o->services_dir);
    else if ((rc = find_services_dir(st->services_dir, sizeof st->services_dir)) < 0) {
        epsil_fail(err, rc, "service executables not found next to this program (set EPSIL_SERVICES_DIR)");
        goto fail;
    }
    for (int i = 0; i < ST_N; i++) {
        if ((i == ST_RECORDER && !o->record) || (i == ST_COMPOSE && !o->compose))
            continue;
        if (epsil_stack_exe(st, spec[i].dir, st->ch[i].exe, sizeof st->ch[i].exe) < 0) {
            rc = epsil_fail(err, -ENOENT, "epsil-%s not found in %s (build it first)", spec[i].dir, st->services_dir);
            goto fail;
        }
        st->ch[i].present = 1;
    }
    if (prof == EPSIL_PROFILE_SHM && (rc = start_roudi(st, err)) < 0)
        goto fail;
    if (o->rt_priority > 0) { /* our DDS threads must keep up with FIFO services (statuses, acks) */
        struct sched_param sp = { .sched_priority = o->rt_priority > 1 ? o->rt_priority - 1 : 1 };
        sched_setscheduler(0, SCHED_FIFO, &sp);
    }
    /* RunControl and ServiceStatus travel over UDP under both profiles (dds/qos.h): a net
     * participant keeps this process off iceoryx */
    st->pp = epsil_participant_create(EPSIL_PROFILE_NET, o->domain, err);
    if (st->pp < 0) {
        rc = st->pp;
        st->pp = 0;
        goto fail;
    }
    st->w_rc = epsil_writer_create(st->pp, prof, EPSIL_T_RUN_CONTROL, err);
    st->r_st = epsil_reader_create(st->pp, prof, EPSIL_T_SERVICE_STATUS, err);
    if (st->w_rc < 0 || st->r_st < 0) {
        rc = -EIO;
        goto fail;
    }
    char dom[16], dur[32], prio[16];
    snprintf(dom, sizeof dom, "%d", o->domain);
    snprintf(dur, sizeof dur, "%g", o->duration_s);
    snprintf(prio, sizeof prio, "%d", o->rt_priority);
    for (int i = 0; i < ST_N; i++) {
        if (!st->ch[i].present || (o->compose && i < ST_RECORDER))
            continue;
        const int control = i != ST_RECORDER;
        epsil_svc_cmd c = {
            .exe = st->ch[i].exe,
            .profile = st->o.profile,
            .domain = dom,
            .config = o->config,
            .rt_priority = control && o->rt_priority > 0 ? prio : NULL,
            .lockstep = control && o->lockstep,
            .cpu = control ? o->cpu : NULL,
            .side = i == ST_CTL_L ? "left" : i == ST_CTL_R ? "right" : NULL,
            .manoeuvre = i == ST_GATEWAY || i == ST_COMPOSE ? o->manoeuvre : NULL,
            .duration = (i == ST_GATEWAY || i == ST_COMPOSE) && o->duration_s > 0 ? dur : NULL,
            .out = i == ST_RECORDER ? o->record : NULL,
        };
        if (i == ST_COMPOSE)
            for (int k = ST_RIG; k < ST_RECORDER; k++)
                c.hosted[c.n_hosted++] = spec[k].label;
        char *av[32];
        if (epsil_svc_cmd_argv(&c, av, 0, 32) < 0) {
            rc = epsil_fail(err, -E2BIG, "%s: command line too long", spec[i].label);
            goto fail;
        }
        char log[PATH_MAX + 64];
        snprintf(log, sizeof log, "%s/%s.log", st->run_dir, spec[i].label);
        unlink(log);
        st->ch[i].pid = epsil_stack_spawn(av, log, NULL, NULL, 1);
        if (st->ch[i].pid < 0) {
            rc = epsil_fail(err, -errno, "fork %s: %s", spec[i].label, strerror(errno));
            goto fail;
        }
    }
    int64_t until = epsil_now_ns() + (int64_t)(st->o.ready_timeout_s * 1e9);
    for (;;) {
        epsil_status_set_poll(&st->set, st->r_st, epsil_now_ns());
        reap(st);
        int ready = 1;
        for (int i = 0; i < ST_N; i++) {
            if (!st->ch[i].present)
                continue;
            if (st->ch[i].exited) {
                const int ws = st->ch[i].status;
                char how[48];
                if (WIFSIGNALED(ws))
                    snprintf(how, sizeof how, "killed by signal %d (%s)", WTERMSIG(ws), strsignal(WTERMSIG(ws)));
                else
                    snprintf(how, sizeof how, "exit status %d", WIFEXITED(ws) ? WEXITSTATUS(ws) : -1);
                rc = epsil_fail(err, -ECHILD, "%s exited during start-up, %s (log %s/%s.log)", spec[i].label, how,
                                st->run_dir, spec[i].label);
                goto fail;
            }
            if (spec[i].service && !epsil_status_set_find(&st->set, spec[i].service, spec[i].instance))
                ready = 0;
        }
        if (ready)
            break;
        if (epsil_now_ns() > until) {
            rc = epsil_fail(err, -ETIMEDOUT, "services not ready after %.0f s (logs in %s)", st->o.ready_timeout_s,
                            st->run_dir);
            goto fail;
        }
        epsil_nap(50000000LL);
    }
    *out = st;
    return 0;
fail:
    epsil_stack_stop(st, NULL);
    epsil_stack_free(st);
    return rc < 0 ? rc : -EIO;
}

int epsil_stack_arm(epsil_stack *st, const char *manoeuvre, double duration_s)
{
    write_rc(st, EPSIL_RC_ARM, manoeuvre, duration_s);
    return 0;
}

int epsil_stack_poll(epsil_stack *st, epsil_error *err)
{
    if (st->r_st > 0)
        epsil_status_set_poll(&st->set, st->r_st, epsil_now_ns());
    reap(st);
    for (int i = 0; i < ST_N; i++)
        if (st->ch[i].present && st->ch[i].exited)
            return epsil_fail(err, -ECHILD, "%s died during the run (log %s/%s.log)", spec[i].label, st->run_dir,
                              spec[i].label);
    return 0;
}

const epsil_status_set *epsil_stack_statuses(const epsil_stack *st)
{
    return &st->set;
}

static int all_exited(const epsil_stack *st)
{
    for (int i = 0; i < ST_N; i++)
        if (st->ch[i].pid > 0 && !st->ch[i].exited)
            return 0;
    return 1;
}

static void signal_all(epsil_stack *st, int sig)
{
    for (int i = 0; i < ST_N; i++)
        if (st->ch[i].pid > 0 && !st->ch[i].exited)
            kill(st->ch[i].pid, sig);
}

int epsil_stack_stop(epsil_stack *st, epsil_error *err)
{
    if (!st)
        return 0;
    if (st->w_rc > 0)
        write_rc(st, EPSIL_RC_STOP, st->o.manoeuvre, st->o.duration_s);
    int64_t t0 = epsil_now_ns();
    int termed = 0, killed = 0;
    while (!all_exited(st)) {
        reap(st);
        if (st->r_st > 0)
            epsil_status_set_poll(&st->set, st->r_st, epsil_now_ns());
        int64_t el = epsil_now_ns() - t0;
        if (!termed && (el > 3000000000LL || st->w_rc <= 0)) {
            signal_all(st, SIGTERM);
            termed = 1;
        }
        if (!killed && el > 8000000000LL) {
            signal_all(st, SIGKILL);
            killed = 1;
        }
        epsil_nap(20000000LL);
    }
    epsil_nap(100000000LL);
    if (st->r_st > 0)
        epsil_status_set_poll(&st->set, st->r_st, epsil_now_ns());
    int rc = 0;
    for (int i = 0; i < ST_N; i++) {
        stack_child *c = &st->ch[i];
        if (c->pid > 0 && c->exited && !(WIFEXITED(c->status) && WEXITSTATUS(c->status) == 0)) {
            if (rc == 0)
                epsil_fail(err, -ECHILD, "%s ended with %s %d (log %s/%s.log)", spec[i].label,
                           WIFSIGNALED(c->status) ? "signal" : "status",
                           WIFSIGNALED(c->status) ? WTERMSIG(c->status) : WEXITSTATUS(c->status), st->run_dir,
                           spec[i].label);
            rc = -ECHILD;
        }
        c->pid = 0;
    }
    if (st->pp > 0)
        dds_delete(st->pp);
    st->pp = st->w_rc = st->r_st = 0;
    if (st->roudi > 0) {
        epsil_child_stop(st->roudi, SIGTERM, 5000000000LL, NULL);
        st->roudi = 0;
    }
    return rc;
}

int epsil_child_stop(pid_t pid, int sig, int64_t timeout_ns, int *status)
{
    int st = 0;
    if (sig)
        kill(pid, sig);
    int64_t until = epsil_now_ns() + timeout_ns;
    for (;;) {
        pid_t r = waitpid(pid, &st, WNOHANG);
        if (r == pid || (r < 0 && errno == ECHILD)) {
            if (status)
                *status = st;
            return 1;
        }
        if (epsil_now_ns() > until)
            break;
        epsil_nap(10000000LL);
    }
    kill(pid, SIGKILL);
    waitpid(pid, &st, 0);
    if (status)
        *status = st;
    return 0;
}

void epsil_stack_free(epsil_stack *st)
{
    free(st);
}

static volatile sig_atomic_t bare_stop; /* the floor's child processes only (epsil_floor_fork) */

static void bare_on_term(int sig)
{
    (void)sig;
    bare_stop = 1;
}

long epsil_cpu_parse(const char *s)
{
    char *end = NULL;
    errno = 0;
    long c = strtol(s, &end, 10);
    return end != s && !*end && errno == 0 && c >= 0 && c < sysconf(_SC_NPROCESSORS_ONLN) ? c : -1;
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
