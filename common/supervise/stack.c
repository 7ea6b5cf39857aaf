#include "supervise/stack.h"

#include <errno.h>
#include <limits.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/service.h"
#include "supervise/netns.h"

const char *const epsil_svc_names[EPSIL_SVC_N] = {
    "rig-sim", "rack-fusion", "vehicle-gateway", "shaper", "actuator-controller-left", "actuator-controller-right",
    "recorder",
};

/* each service's build directory, and how its ServiceStatus names it */
static const struct {
    const char *dir, *service;
    int instance;
} spec[EPSIL_SVC_N] = {
    { "rig-sim", "rig-sim", 0 },
    { "rack-fusion", "rack-fusion", 0 },
    { "vehicle-gateway", "vehicle-gateway", 0 },
    { "shaper", "shaper", 0 },
    { "actuator-controller", "actuator-controller", 0 },
    { "actuator-controller", "actuator-controller", 1 },
    { "recorder", "recorder", 0 },
};

typedef struct stack_child {
    int present;     /* runs in this stack (the recorder only when recording) */
    int faulted;     /* its process ended on purpose (a fault): no failure */
    int host;        /* with hosts: its host's index, else -1 */
    int leader;      /* the service whose process runs it: itself, or its compose process's first */
    char label[40];  /* its process's log stem */
    char exe[PATH_MAX];
} stack_child;

struct epsil_stack {
    epsil_stack_opts o;
    char services_dir[PATH_MAX];
    char run_dir[PATH_MAX];
    char compose_exe[PATH_MAX];
    stack_child ch[EPSIL_SVC_N];
    epsil_proc proc[EPSIL_SVC_N]; /* by leader: the process of each leader */
    epsil_profile prof;
    pid_t roudi;
    dds_entity_t pp, w_rc, r_st;
    uint64_t rc_seq;
    char dom[16], dur[32], prio[16];
    int died;
    epsil_status_set set;
};

int epsil_svc_index(const char *name)
{
    for (int i = 0; i < EPSIL_SVC_N; i++)
        if (strcmp(epsil_svc_names[i], name) == 0)
            return i;
    return -1;
}

/* Say a line on stderr as "WHO: ..." when the stack has a voice. */
static void say(const epsil_stack *st, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void say(const epsil_stack *st, const char *fmt, ...)
{
    if (!st->o.who)
        return;
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "%s: ", st->o.who);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

/* A failure: into err, and said. Returns code. */
static int fail(const epsil_stack *st, epsil_error *err, int code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static int fail(const epsil_stack *st, epsil_error *err, int code, const char *fmt, ...)
{
    char msg[sizeof err->msg];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    say(st, "%s", msg);
    return epsil_fail(err, code, "%s", msg);
}

/* A failure whose cause is in a log: said with the log's last lines ("WHO: MSG:" and the tail). */
static int fail_log(const epsil_stack *st, epsil_error *err, int code, const char *log, int lines, const char *fmt,
                    ...) __attribute__((format(printf, 6, 7)));
static int fail_log(const epsil_stack *st, epsil_error *err, int code, const char *log, int lines, const char *fmt,
                    ...)
{
    char msg[sizeof err->msg];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (st->o.who) {
        fprintf(stderr, "%s: %s:\n", st->o.who, msg);
        epsil_log_tail(stderr, log, lines);
    }
    return epsil_fail(err, code, "%s", msg);
}

static void log_path(const epsil_stack *st, int i, char *out, size_t n)
{
    snprintf(out, n, "%s/%s.log", st->run_dir, st->ch[i].label);
}

void epsil_stack_log_tail(const epsil_stack *st, int svc, int lines)
{
    char log[PATH_MAX + 64];
    log_path(st, epsil_stack_leader(st, svc), log, sizeof log);
    epsil_log_tail(stderr, log, lines);
}

/* with compose: one process per host (one host: one process), led by its first service that
 * starts with the chain (rig-sim only leads a process of its own) */
static void place_compose(epsil_stack *st)
{
    stack_child *ch = st->ch;
    for (int i = 0; i < EPSIL_SVC_RECORDER; i++) {
        int lead = -1;
        for (int j = 0; j < EPSIL_SVC_RECORDER && lead < 0; j++)
            if (j != EPSIL_SVC_RIG && ch[j].host == ch[i].host)
                lead = j;
        ch[i].leader = lead >= 0 ? lead : EPSIL_SVC_RIG;
    }
    for (int i = 0; i < EPSIL_SVC_RECORDER; i++)
        if (ch[i].leader == i) {
            if (st->o.hosts && ch[i].host >= 0)
                snprintf(ch[i].label, sizeof ch[i].label, "compose-%s", st->o.hosts->host[ch[i].host].name);
            else
                snprintf(ch[i].label, sizeof ch[i].label, "compose");
        }
}

static int find_exes(epsil_stack *st, epsil_error *err)
{
    for (int i = 0; i < EPSIL_SVC_N; i++) {
        stack_child *c = &st->ch[i];
        c->host = st->o.hosts ? epsil_hosts_find(st->o.hosts, epsil_svc_names[i]) : -1;
        c->leader = i;
        snprintf(c->label, sizeof c->label, "%s", epsil_svc_names[i]);
        if (i == EPSIL_SVC_RECORDER && !st->o.record)
            continue;
        if (epsil_service_exe(st->services_dir, spec[i].dir, c->exe, sizeof c->exe) < 0)
            return fail(st, err, -ENOENT, "epsil-%s not found in %s (build it first)", spec[i].dir, st->services_dir);
        c->present = 1;
    }
    if (st->o.compose) {
        if (epsil_service_exe(st->services_dir, "compose", st->compose_exe, sizeof st->compose_exe) < 0)
            return fail(st, err, -ENOENT, "--compose: epsil-compose not found in %s (build it first)",
                        st->services_dir);
        place_compose(st);
    }
    return 0;
}

int epsil_stack_new(const epsil_stack_opts *o, epsil_stack **out, epsil_error *err)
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
    st->died = -1;
    epsil_status_set_init(&st->set);
    snprintf(st->run_dir, sizeof st->run_dir, "%s", o->run_dir ? o->run_dir : ".");
    snprintf(st->dom, sizeof st->dom, "%d", o->domain);
    snprintf(st->dur, sizeof st->dur, "%g", o->duration_s);
    snprintf(st->prio, sizeof st->prio, "%d", o->rt_priority);
    int rc = epsil_profile_parse(st->o.profile, &st->prof, err);
    if (rc == 0 && (rc = epsil_mkdir_p(st->run_dir)) < 0)
        fail(st, err, rc, "cannot create %s: %s", st->run_dir, strerror(-rc));
    if (rc == 0 && o->services_dir)
        snprintf(st->services_dir, sizeof st->services_dir, "%s", o->services_dir);
    else if (rc == 0 && (rc = epsil_services_dir(st->services_dir, sizeof st->services_dir)) < 0)
        fail(st, err, rc, "service executables not found next to this program (set EPSIL_SERVICES_DIR)");
    if (rc == 0)
        rc = find_exes(st, err);
    if (rc < 0) {
        free(st);
        return rc;
    }
    *out = st;
    return 0;
}

pid_t epsil_roudi_start(const char *run_dir, int append, epsil_error *err)
{
    if (epsil_roudi_running())
        return 0; /* someone else's: used, left alone */
    char deploy[PATH_MAX], toml[PATH_MAX + 16], log[PATH_MAX + 16];
    snprintf(log, sizeof log, "%s/iox-roudi.log", run_dir);
    char *argv_r[4] = { "/usr/bin/iox-roudi", NULL, NULL, NULL };
    if (epsil_deploy_dir(deploy, sizeof deploy, NULL) == 0) {
        snprintf(toml, sizeof toml, "%s/roudi.toml", deploy);
        if (access(toml, R_OK) == 0) {
            argv_r[1] = "-c";
            argv_r[2] = toml;
        }
    }
    pid_t pid = epsil_spawn(argv_r, &(epsil_spawn_opts){ .log = log, .append = append });
    int64_t until = epsil_now_ns() + 10000000000LL;
    while (pid > 0 && !epsil_roudi_running() && epsil_now_ns() < until) {
        int s;
        if (waitpid(pid, &s, WNOHANG) == pid) {
            pid = 0;
            break;
        }
        epsil_nap(20000000LL);
    }
    if (!epsil_roudi_running()) {
        if (pid > 0)
            epsil_child_stop(pid, SIGTERM, 2000000000LL, NULL);
        return epsil_fail(err, -EHOSTDOWN, "iox-roudi did not come up (log %s)", log);
    }
    return pid;
}

int epsil_stack_open(epsil_stack *st, epsil_error *err)
{
    if (st->prof == EPSIL_PROFILE_SHM) {
        if (epsil_roudi_running())
            say(st, "an iox-roudi is already running: using it (not stopped afterwards)");
        epsil_error e = { 0 };
        st->roudi = epsil_roudi_start(st->run_dir, 0, &e);
        if (st->roudi < 0) {
            char log[PATH_MAX + 16];
            snprintf(log, sizeof log, "%s/iox-roudi.log", st->run_dir);
            st->roudi = 0;
            return fail_log(st, err, e.code, log, 10, "%s", e.msg);
        }
    }
    if (st->o.rt_priority > 0) { /* our DDS threads must keep up with FIFO services (statuses, acks) */
        int prio = st->o.rt_priority > 1 ? st->o.rt_priority - 1 : 1;
        struct sched_param sp = { .sched_priority = prio };
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
            say(st, "SCHED_FIFO %d for itself: %s (continuing)", prio, strerror(errno));
    }
    /* our own participant only carries RunControl and ServiceStatus (UDP under both profiles):
     * the net configuration keeps this process off iceoryx (no RouDi client to outlive RouDi);
     * every service applies its own profile's configuration */
    epsil_error e = { 0 };
    st->pp = epsil_participant_create(EPSIL_PROFILE_NET, st->o.domain, &e);
    if (st->pp < 0) {
        st->pp = 0;
        return fail(st, err, e.code ? e.code : -EIO, "%s", e.msg);
    }
    st->w_rc = epsil_writer_create(st->pp, st->prof, EPSIL_T_RUN_CONTROL, &e);
    st->r_st = epsil_reader_create(st->pp, st->prof, EPSIL_T_SERVICE_STATUS, &e);
    if (st->w_rc < 0 || st->r_st < 0) {
        st->w_rc = st->w_rc < 0 ? 0 : st->w_rc;
        st->r_st = st->r_st < 0 ? 0 : st->r_st;
        return fail(st, err, -EIO, "%s", e.msg);
    }
    return 0;
}

/* The command line of leader i's process: in its host's namespace, the recorder under chrt. */
static int command_line(epsil_stack *st, int i, char **av, int max, char *rec_prio, size_t rec_prio_n)
{
    const epsil_stack_opts *o = &st->o;
    const stack_child *c = &st->ch[i];
    int n = 0;
    if (o->hosts) { /* the service runs in its host's namespace */
        av[n++] = "/usr/sbin/ip";
        av[n++] = "netns";
        av[n++] = "exec";
        av[n++] = (char *)o->hosts->host[c->host].ns;
    }
    if (o->rt_priority > 0 && i == EPSIL_SVC_RECORDER && access("/usr/bin/chrt", X_OK) == 0) {
        /* the recorder has no --rt-priority: chrt, below the chain, so that it keeps up with
         * its 9 kHz of samples on a loaded machine instead of dropping them */
        snprintf(rec_prio, rec_prio_n, "%d", o->rt_priority > 5 ? o->rt_priority - 5 : 1);
        av[n++] = "/usr/bin/chrt";
        av[n++] = "-f";
        av[n++] = rec_prio;
    }
    const int composite = o->compose && c->leader == i && i != EPSIL_SVC_RECORDER;
    const int control = i != EPSIL_SVC_RECORDER;
    const int runs_gateway = i == EPSIL_SVC_GATEWAY || (composite && st->ch[EPSIL_SVC_GATEWAY].leader == i);
    epsil_svc_cmd cmd = {
        .exe = composite ? st->compose_exe : c->exe,
        .profile = o->profile,
        .domain = st->dom,
        .config = o->config,
        .rt_priority = control && o->rt_priority > 0 ? st->prio : NULL,
        .lockstep = control && o->lockstep,
        .cpu = control ? o->cpu : NULL,
        .side = composite ? NULL : i == EPSIL_SVC_CTL_L ? "left" : i == EPSIL_SVC_CTL_R ? "right" : NULL,
        .manoeuvre = runs_gateway ? o->manoeuvre : NULL,
        .duration = runs_gateway && o->duration_s > 0 ? st->dur : NULL,
        .out = i == EPSIL_SVC_RECORDER ? o->record : NULL,
    };
    if (composite) /* the services it hosts (epsil-compose starts rig-sim, the clock master, last) */
        for (int j = 0; j < EPSIL_SVC_RECORDER; j++)
            if (st->ch[j].present && st->ch[j].leader == i)
                cmd.hosted[cmd.n_hosted++] = epsil_svc_names[j];
    return epsil_svc_cmd_argv(&cmd, av, n, max);
}

static int start_child(epsil_stack *st, int i, int restart, epsil_error *err)
{
    stack_child *c = &st->ch[i];
    char *av[40], rec_prio[16];
    if (command_line(st, i, av, (int)(sizeof av / sizeof av[0]), rec_prio, sizeof rec_prio) < 0)
        return fail(st, err, -E2BIG, "%s: command line too long", c->label);
    char log[PATH_MAX + 64];
    log_path(st, i, log, sizeof log);
    if (restart) {
        FILE *f = fopen(log, "a");
        if (f) {
            fprintf(f, "---- %s: restarting %s ----\n", st->o.who ? st->o.who : "epsil", c->label);
            fclose(f);
        }
    }
    epsil_proc *p = &st->proc[i];
    *p = (epsil_proc){ 0 };
    epsil_spawn_opts so = {
        .log = log,
        .append = restart,
        .env_name = "EPSIL_DDS_CONFIG",
        .env_value = st->o.hosts && st->o.dds_config ? st->o.dds_config[c->host] : NULL,
    };
    p->pid = epsil_spawn(av, &so);
    if (p->pid < 0) {
        int e = errno;
        p->pid = 0;
        return fail(st, err, -e, "fork %s: %s", c->label, strerror(e));
    }
    return 0;
}

int epsil_stack_launch(epsil_stack *st, unsigned mask, epsil_error *err)
{
    for (int i = 0; i < EPSIL_SVC_N; i++) {
        if (!(mask & (1u << i)) || !st->ch[i].present || st->ch[i].leader != i)
            continue; /* (with compose: its process starts it, or has started it) */
        int rc = start_child(st, i, 0, err);
        if (rc < 0)
            return rc;
    }
    return 0;
}

static void take_statuses(epsil_stack *st)
{
    if (st->r_st > 0)
        epsil_status_set_poll(&st->set, st->r_st, epsil_now_ns());
}

/* a service's process ended during the start-up: said with its log's tail */
static int exited_at_start(epsil_stack *st, int i, epsil_error *err)
{
    const int ws = st->proc[st->ch[i].leader].status;
    char how[48], log[PATH_MAX + 64];
    if (WIFSIGNALED(ws))
        snprintf(how, sizeof how, "killed by signal %d (%s)", WTERMSIG(ws), strsignal(WTERMSIG(ws)));
    else
        snprintf(how, sizeof how, "exit status %d", WIFEXITED(ws) ? WEXITSTATUS(ws) : -1);
    log_path(st, st->ch[i].leader, log, sizeof log);
    return fail_log(st, err, -ECHILD, log, 12, "%s exited during start-up, %s (log %s)", st->ch[st->ch[i].leader].label,
                    how, log);
}

static int not_ready(epsil_stack *st, unsigned mask, int64_t since_ns, const char *what, epsil_error *err)
{
    char names[400] = "";
    size_t k = 0;
    for (int i = 0; i < EPSIL_SVC_N && k < sizeof names; i++)
        if ((mask & (1u << i)) && st->ch[i].present && !epsil_stack_status_after(st, i, since_ns))
            k += (size_t)snprintf(names + k, sizeof names - k, " %s", epsil_svc_names[i]);
    return fail(st, err, -ETIMEDOUT, "%s not ready after %.0f s:%s (logs in %s)", what, st->o.ready_timeout_s, names,
                st->run_dir);
}

int epsil_stack_wait_ready(epsil_stack *st, unsigned mask, int64_t since_ns, const char *what, int sigfd,
                           epsil_error *err)
{
    int64_t until = epsil_now_ns() + (int64_t)(st->o.ready_timeout_s * 1e9);
    for (;;) {
        take_statuses(st);
        epsil_proc_reap(st->proc, EPSIL_SVC_N);
        int ready = 1;
        for (int i = 0; i < EPSIL_SVC_N; i++) {
            if (!(mask & (1u << i)) || !st->ch[i].present)
                continue;
            if (st->proc[st->ch[i].leader].exited)
                return exited_at_start(st, i, err);
            if (!epsil_stack_status_after(st, i, since_ns))
                ready = 0;
        }
        if (ready)
            return 0;
        if (epsil_signals_take(sigfd))
            return epsil_fail(err, -EINTR, "interrupted");
        if (epsil_now_ns() > until)
            return not_ready(st, mask, since_ns, what, err);
        epsil_nap(20000000LL);
    }
}

int epsil_stack_start(const epsil_stack_opts *o, epsil_stack **out, epsil_error *err)
{
    epsil_stack *st = NULL;
    int rc = epsil_stack_new(o, &st, err);
    if (rc < 0)
        return rc;
    if ((rc = epsil_stack_open(st, err)) == 0 && (rc = epsil_stack_launch(st, EPSIL_SVC_ALL, err)) == 0)
        rc = epsil_stack_wait_ready(st, EPSIL_SVC_ALL, 0, "the services", -1, err);
    if (rc < 0) {
        epsil_stack_stop(st, NULL);
        epsil_stack_free(st);
        return rc;
    }
    *out = st;
    return 0;
}

static void write_rc(epsil_stack *st, int command, const char *manoeuvre, double duration_s)
{
    if (st->w_rc <= 0)
        return;
    epsil_RunControl rc;
    memset(&rc, 0, sizeof rc);
    rc.seq = st->rc_seq++;
    rc.t_source_ns = epsil_now_ns();
    rc.command = (uint8_t)command;
    snprintf(rc.manoeuvre, sizeof rc.manoeuvre, "%s", manoeuvre ? manoeuvre : "");
    rc.duration_s = duration_s;
    epsil_write(st->w_rc, &rc, sizeof rc);
}

int epsil_stack_arm(epsil_stack *st, const char *manoeuvre, double duration_s)
{
    write_rc(st, EPSIL_RC_ARM, manoeuvre, duration_s);
    return 0;
}

void epsil_stack_rearm(epsil_stack *st, const char *manoeuvre)
{
    write_rc(st, EPSIL_RC_DISARM, manoeuvre, 0.0);
    epsil_nap(50000000LL);
    write_rc(st, EPSIL_RC_ARM, manoeuvre, 0.0);
}

int epsil_stack_poll(epsil_stack *st, epsil_error *err)
{
    take_statuses(st);
    epsil_proc_reap(st->proc, EPSIL_SVC_N);
    st->died = -1;
    for (int i = 0; i < EPSIL_SVC_N && st->died < 0; i++)
        if (st->ch[i].present && st->ch[i].leader == i && st->proc[i].exited && !st->ch[i].faulted)
            st->died = i;
    if (st->died < 0)
        return 0;
    char log[PATH_MAX + 64];
    log_path(st, st->died, log, sizeof log);
    return epsil_fail(err, -ECHILD, "%s died during the run (log %s)", st->ch[st->died].label, log);
}

int epsil_stack_died(const epsil_stack *st)
{
    return st->died;
}

const epsil_status_set *epsil_stack_statuses(const epsil_stack *st)
{
    return &st->set;
}

const epsil_ServiceStatus *epsil_stack_status_after(const epsil_stack *st, int svc, int64_t since_ns)
{
    int k = epsil_status_set_index(&st->set, spec[svc].service, spec[svc].instance);
    return k >= 0 && st->set.rx_ns[k] > since_ns ? &st->set.st[k] : NULL;
}

int epsil_stack_exe(const epsil_stack *st, const char *name, char *out, size_t outlen)
{
    return epsil_service_exe(st->services_dir, name, out, outlen);
}

int epsil_stack_present(const epsil_stack *st, int svc)
{
    return svc >= 0 && svc < EPSIL_SVC_N && st->ch[svc].present;
}

int epsil_stack_leader(const epsil_stack *st, int svc)
{
    return st->ch[svc].leader;
}

const char *epsil_stack_label(const epsil_stack *st, int svc)
{
    return st->ch[st->ch[svc].leader].label;
}

int epsil_stack_signal(epsil_stack *st, int svc, int sig, int faulted)
{
    int l = st->ch[svc].leader;
    st->ch[l].faulted = faulted;
    if (st->proc[l].pid <= 0 || st->proc[l].exited)
        return -ESRCH; /* (a reaped pid may be another process's by now) */
    kill(st->proc[l].pid, sig);
    return 0;
}

int epsil_stack_exited(const epsil_stack *st, int svc)
{
    return st->proc[st->ch[svc].leader].exited;
}

int epsil_stack_restart(epsil_stack *st, int svc, epsil_error *err)
{
    int l = st->ch[svc].leader;
    epsil_proc *p = &st->proc[l];
    int s;
    if (p->pid > 0 && !p->exited && waitpid(p->pid, &s, 0) == p->pid)
        p->exited = 1;
    int rc = start_child(st, l, 1, err);
    if (rc == 0)
        st->ch[l].faulted = 0;
    return rc;
}

typedef struct shutdown_tick {
    epsil_stack *st;
    int sigfd;
} shutdown_tick;

static int on_shutdown_tick(void *arg)
{
    shutdown_tick *t = arg;
    take_statuses(t->st);
    return epsil_signals_take(t->sigfd);
}

/* Every process that ended otherwise than with status 0 (a faulted one aside), said. */
static int check_exits(epsil_stack *st, epsil_error *err)
{
    int rc = 0;
    for (int i = 0; i < EPSIL_SVC_N; i++) {
        const epsil_proc *p = &st->proc[i];
        if (p->pid <= 0 || !p->exited || st->ch[i].faulted || (WIFEXITED(p->status) && WEXITSTATUS(p->status) == 0))
            continue;
        char log[PATH_MAX + 64];
        log_path(st, i, log, sizeof log);
        rc = fail(st, err, -ECHILD, "%s ended with %s %d (log %s)", st->ch[i].label,
                  WIFSIGNALED(p->status) ? "signal" : "status",
                  WIFSIGNALED(p->status) ? WTERMSIG(p->status) : WEXITSTATUS(p->status), log);
    }
    return rc;
}

int epsil_stack_shutdown(epsil_stack *st, int graceful, int sigfd, epsil_error *err)
{
    if (!st)
        return 0;
    epsil_proc_signal(st->proc, EPSIL_SVC_N, SIGCONT); /* a SIGSTOPped service must see the stop */
    graceful = graceful && st->w_rc > 0;
    if (graceful) /* RunControl first (services publish a last status), then signals */
        write_rc(st, EPSIL_RC_STOP, st->o.manoeuvre, st->o.duration_s);
    char note[64];
    snprintf(note, sizeof note, "%s: services still running after SIGTERM: SIGKILL", st->o.who ? st->o.who : "");
    shutdown_tick tick = { st, sigfd };
    epsil_proc_end(st->proc, EPSIL_SVC_N, graceful ? 3000000000LL : 0, 8000000000LL, on_shutdown_tick, &tick,
                   st->o.who ? note : NULL);
    epsil_nap(100000000LL);
    take_statuses(st);
    int rc = check_exits(st, err);
    for (int i = 0; i < EPSIL_SVC_N; i++)
        st->proc[i].pid = 0;
    if (st->pp > 0)
        dds_delete(st->pp);
    st->pp = st->w_rc = st->r_st = 0;
    if (st->roudi > 0) {
        epsil_child_stop(st->roudi, SIGTERM, 5000000000LL, NULL);
        st->roudi = 0;
    }
    return rc;
}

int epsil_stack_stop(epsil_stack *st, epsil_error *err)
{
    return epsil_stack_shutdown(st, 1, -1, err);
}

void epsil_stack_free(epsil_stack *st)
{
    free(st);
}
