#include "supervise/up.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "core/clock.h"
#include "core/params.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "io/progress.h"
#include "io/recording.h"
#include "supervise/netns.h"
#include "supervise/report.h"
#include "supervise/runlock.h"
#include "supervise/stack.h"
#include "supervise/verdict.h"
#include "vehicle-gateway/vehicle-gateway.h"

#define WHO "epsil up"

struct epsil_up {
    epsil_up_opts o;           /* with the defaults filled in */
    double duration;
    char run_dir[PATH_MAX];
    char rec_path[PATH_MAX + 16];
    int with_recorder;
    epsil_hosts hosts;
    int use_hosts, saved_ns;
    char dds_cfg[EPSIL_HOSTS_MAX][PATH_MAX + 32];
    const char *dds_cfgp[EPSIL_HOSTS_MAX];
    char *env_before;          /* EPSIL_DDS_CONFIG before a hosts run set it (restored) */
    int env_had;
    epsil_stack *st;
    int sigfd;
    sigset_t old_mask;
    int rc, interrupted;
    double run_s;
    epsil_fault_run fr;
    epsil_status_set s_fault, s_undo;
    pid_t bare_pid, chain_pid;
    int bare_fd, chain_fd;
    epsil_up_floor floor;
    epsil_runlock lock;
    int refused;
    char refused_why[400];
    int64_t t_arm_ns;
    int armed;
};

/* the layout being run, for the atexit cleanup (one `epsil up` run at a time per process) */
static epsil_hosts *g_layout;
static void layout_atexit(void)
{
    if (g_layout)
        epsil_netns_destroy(g_layout);
}

void epsil_up_opts_init(epsil_up_opts *o)
{
    memset(o, 0, sizeof *o);
    o->manoeuvre = "ramp_steer";
    o->domain = -1;
    o->ready_timeout_s = 30.0;
    o->fault_at_s = -1.0;
    o->fault_for_s = 2.0;
    o->max_miss_ratio = -1.0;
    o->settle_cycles = -1;
}

/* Manoeuvre duration from the gateway step (10 s for a manoeuvre without an end). */
static double manoeuvre_duration(const char *config, const char *manoeuvre)
{
    epsil_params p;
    epsil_error err = { 0 };
    epsil_params_defaults(&p);
    if (config && epsil_params_load(&p, config, &err) < 0)
        return -1.0;
    epsil_gateway *g = NULL;
    if (epsil_gateway_new(&p, manoeuvre, 0.0, &g, &err) < 0) {
        fprintf(stderr, WHO ": manoeuvre '%s': %s\n", manoeuvre, err.msg);
        return -1.0;
    }
    double d = epsil_gateway_duration(g);
    epsil_gateway_free(g);
    return d > 0 ? d : 10.0;
}

/* The options that need the hosts file: the profile (net), a netem fault's host. 0 or 2. */
static int check_hosts(epsil_up *u)
{
    epsil_up_opts *o = &u->o;
    epsil_error err = { 0 };
    if (o->hosts) {
        if (epsil_hosts_load(o->hosts, &u->hosts, &err) < 0) {
            fprintf(stderr, WHO ": %s\n", err.msg);
            return 2;
        }
        if (o->profile && strcmp(o->profile, "shm") == 0) {
            fprintf(stderr, WHO ": --hosts runs the net profile (UDP between the hosts), not shm\n");
            return 2;
        }
        if (!o->profile)
            o->profile = "net";
        u->use_hosts = 1;
    }
    if (!o->profile)
        o->profile = "shm";
    if (o->fault.kind == EPSIL_FAULT_NETEM && !o->hosts) {
        fprintf(stderr, WHO ": --fault netem needs --hosts (a host's link to delay or drop)\n");
        return 2;
    }
    if (o->fault.kind == EPSIL_FAULT_NETEM) {
        int found = 0;
        for (int i = 0; i < u->hosts.n; i++)
            found |= strcmp(u->hosts.host[i].name, o->fault.host) == 0;
        if (!found) {
            fprintf(stderr, WHO ": --fault %s: no host '%s' in %s\n", o->fault.text, o->fault.host, o->hosts);
            return 2;
        }
    }
    return 0;
}

/* The recorder runs when it is built, wanted, and (on a layout) placed. */
static void choose_recorder(epsil_up *u)
{
    char dir[PATH_MAX], exe[PATH_MAX + 64];
    int built = epsil_services_dir(dir, sizeof dir) == 0 && epsil_service_exe(dir, "recorder", exe, sizeof exe) == 0;
    u->with_recorder = built && !u->o.no_recorder;
    if (!built)
        fprintf(stderr, WHO ": epsil-recorder not built: running without a recording\n");
    if (u->with_recorder && u->use_hosts && epsil_hosts_find(&u->hosts, "recorder") < 0) {
        fprintf(stderr, WHO ": %s places no recorder: running without a recording\n", u->o.hosts);
        u->with_recorder = 0;
    }
}

static int make_stack(epsil_up *u)
{
    const epsil_up_opts *o = &u->o;
    for (int i = 0; i < EPSIL_HOSTS_MAX; i++)
        u->dds_cfgp[i] = u->dds_cfg[i];
    epsil_stack_opts so = {
        .profile = o->profile, .domain = o->domain, .config = o->config, .manoeuvre = o->manoeuvre,
        .duration_s = u->duration, .rt_priority = o->rt_priority, .cpu = o->cpu, .compose = o->compose,
        .run_dir = u->run_dir, .record = u->with_recorder ? u->rec_path : NULL, .ready_timeout_s = o->ready_timeout_s,
        .hosts = u->use_hosts ? &u->hosts : NULL, .dds_config = u->dds_cfgp, .who = WHO,
    };
    epsil_error err = { 0 };
    if (epsil_stack_new(&so, &u->st, &err) < 0)
        return 1;
    if (o->fault.kind && o->fault.kind != EPSIL_FAULT_NETEM && !epsil_stack_present(u->st, o->fault.svc)) {
        fprintf(stderr, WHO ": --fault %s: that service is not running\n", o->fault.text);
        return 2;
    }
    return 0;
}

/* Everything checked before anything starts: 0, 1 or 2. */
static int setup(epsil_up *u)
{
    epsil_up_opts *o = &u->o;
    int rc = check_hosts(u);
    if (rc)
        return rc;
    epsil_error err = { 0 };
    epsil_profile prof;
    if (epsil_profile_parse(o->profile, &prof, &err) < 0) {
        fprintf(stderr, WHO ": %s\n", err.msg);
        return 2;
    }
    epsil_params p;
    epsil_params_defaults(&p);
    if (o->config && epsil_params_load(&p, o->config, &err) < 0) {
        fprintf(stderr, WHO ": %s\n", err.msg);
        return 1;
    }
    /* [dds] ros2_names: this process's topics (RunControl, ServiceStatus) as the services' */
    if (epsil_dds_naming_apply(p.dds.ros2_names, &err) < 0) {
        fprintf(stderr, WHO ": %s\n", err.msg);
        return 1;
    }
    if (o->domain < 0)
        o->domain = 20 + (int)(getpid() % 200);
    u->duration = o->duration_s > 0 ? o->duration_s : manoeuvre_duration(o->config, o->manoeuvre);
    if (u->duration <= 0)
        return 1;
    if (o->fault.kind && o->fault_at_s < 0)
        o->fault_at_s = u->duration / 3.0;
    if (o->run_dir)
        snprintf(u->run_dir, sizeof u->run_dir, "%s", o->run_dir);
    else { /* run directory: logs + recording */
        time_t now = time(NULL);
        struct tm tm;
        localtime_r(&now, &tm);
        char stamp[32];
        strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
        snprintf(u->run_dir, sizeof u->run_dir, "runs/up-%s", stamp);
    }
    if ((rc = epsil_mkdir_p(u->run_dir)) < 0) {
        fprintf(stderr, WHO ": cannot create %s: %s\n", u->run_dir, strerror(-rc));
        return 1;
    }
    snprintf(u->rec_path, sizeof u->rec_path, "%s/recording.h5", u->run_dir);
    choose_recorder(u);
    return make_stack(u);
}

/* The namespaces, one Cyclone configuration per host, and this process (the monitor) on the
 * monitor's host; the atexit handler removes the namespaces whatever happens. 0 or 1. */
static int layout_up(epsil_up *u)
{
    epsil_hosts *h = &u->hosts;
    epsil_error err = { 0 };
    char tag[16];
    snprintf(tag, sizeof tag, "%d", (int)getpid());
    static int atexit_set;
    g_layout = h;
    if (!atexit_set)
        atexit_set = atexit(layout_atexit) == 0;
    if (epsil_netns_create(h, tag, &err) < 0) {
        fprintf(stderr, WHO ": network namespaces: %s\n", err.msg);
        return 1;
    }
    for (int i = 0; i < h->n; i++) {
        snprintf(u->dds_cfg[i], sizeof u->dds_cfg[i], "%s/cyclonedds-%s.xml", u->run_dir, h->host[i].name);
        if (u->dds_cfg[i][0] != '/') { /* the services run elsewhere: an absolute path */
            char cwd[PATH_MAX], rel[PATH_MAX + 32];
            snprintf(rel, sizeof rel, "%s", u->dds_cfg[i]);
            if (getcwd(cwd, sizeof cwd))
                snprintf(u->dds_cfg[i], sizeof u->dds_cfg[i], "%s/%s", cwd, rel);
        }
        if (epsil_netns_write_cyclone(h, i, u->dds_cfg[i], &err) < 0) {
            fprintf(stderr, WHO ": %s\n", err.msg);
            return 1;
        }
        printf("  host %-8s %-12s netns %-20s:", h->host[i].name, h->host[i].address, h->host[i].ns);
        for (int j = 0; j < h->host[i].n_services; j++)
            printf(" %s", h->host[i].services[j]);
        printf("\n");
    }
    fflush(stdout);
    int mon = epsil_hosts_find(h, "monitor");
    if (mon < 0)
        mon = epsil_hosts_find(h, "recorder") >= 0 ? epsil_hosts_find(h, "recorder") : 0;
    if (epsil_netns_enter(h->host[mon].ns, &u->saved_ns, &err) < 0) {
        fprintf(stderr, WHO ": %s\n", err.msg);
        return 1;
    }
    const char *before = getenv("EPSIL_DDS_CONFIG");
    u->env_had = before != NULL;
    u->env_before = before ? strdup(before) : NULL;
    setenv("EPSIL_DDS_CONFIG", u->dds_cfg[mon], 1);
    return 0;
}

/* start: the recorder first and wait until it reports (its readers are up), then the chain
 * without rig-sim, then rig-sim (the clock master) last, so the recording starts with the run's
 * first cycles (the environment carries the profile's Cyclone configuration). 0, 1 or 130. */
static int start_in_order(epsil_up *u)
{
    unsigned groups[3] = { 1u << EPSIL_SVC_RECORDER, 0, 1u << EPSIL_SVC_RIG };
    for (int i = 0; i < EPSIL_SVC_N; i++)
        if (i != EPSIL_SVC_RECORDER && i != EPSIL_SVC_RIG)
            groups[1] |= 1u << i;
    static const char *const what[3] = { "the recorder", "the services", "rig-sim" };
    epsil_error err = { 0 };
    for (int g = 0; g < 3; g++) {
        int any = 0;
        for (int i = 0; i < EPSIL_SVC_N; i++)
            any |= (groups[g] & (1u << i)) && epsil_stack_present(u->st, i);
        if (!any)
            continue;
        if (epsil_stack_launch(u->st, groups[g], &err) < 0)
            return 1;
        int w = epsil_stack_wait_ready(u->st, groups[g], 0, what[g], u->sigfd, &err);
        if (w == -EINTR)
            u->interrupted = 1;
        if (w < 0)
            return w == -EINTR ? 130 : 1;
    }
    return 0;
}

/* The recorder receives the chain (its readers matched every writer) before the arm. 0 or 130. */
static int wait_recorder(epsil_up *u)
{
    static const char *const need[] = { "RigSensors", "ActuatorFeedback", "RackState", "TieRodTarget",
                                        "TieRodCommand", "ActuatorCommand", "DriverCommand" };
    int64_t until = epsil_now_ns() + (int64_t)(u->o.ready_timeout_s * 1e9);
    int ok = 0;
    while (!ok && epsil_now_ns() < until) {
        if (epsil_signals_take(u->sigfd)) {
            u->interrupted = 1;
            return 130;
        }
        epsil_stack_poll(u->st, NULL);
        const epsil_status_set *set = epsil_stack_statuses(u->st);
        ok = 1;
        for (size_t q = 0; q < sizeof need / sizeof need[0]; q++) {
            int seen = 0;
            for (int part = 0; part < 2; part++) {
                const epsil_ServiceStatus *st = epsil_status_set_find(set, "recorder", part);
                for (uint32_t j = 0; st && j < st->n_inputs && j < epsil_STATUS_MAX_INPUTS; j++)
                    if (strcmp(st->inputs[j].topic, need[q]) == 0 && st->inputs[j].samples > 0)
                        seen = 1;
            }
            ok &= seen;
        }
        if (!ok)
            epsil_nap(50000000LL);
    }
    if (!ok)
        fprintf(stderr, WHO ": the recorder does not receive every chain topic yet: arming anyway\n");
    return 0;
}

/* The floors beside the armed run: the bare loop, and with floor 2 the bare chain as long as the
 * services' (rig-sim ... controller, rig-sim), on a hosts layout on its route by UDP between the
 * namespaces (a stage per process: per host with compose). Not by default: its processes add
 * load (a three-host run here is near two CPUs). */
static void floors_start(epsil_up *u)
{
    const epsil_up_opts *o = &u->o;
    int fifo = o->rt_priority, cpu = o->cpu ? atoi(o->cpu) : -1;
    u->bare_pid = epsil_bare_loop_start(u->duration, fifo, cpu, &u->bare_fd);
    if (o->floor != 2)
        return;
    epsil_bare_route rt;
    int stages = o->hosts ? epsil_bare_route_hosts(&u->hosts, o->compose, &rt) : 6;
    if (stages < 2)
        fprintf(stderr, WHO ": --floor-chain: %s runs the whole chain in one process: no bare chain\n", o->hosts);
    u->chain_pid = stages < 2 ? -EINVAL
                              : epsil_bare_chain_start(u->duration, fifo, cpu, stages, o->hosts ? &rt : NULL, &u->chain_fd);
}

static void progress_line(epsil_progress *pg, const epsil_stack *st, double el, int final)
{
    const epsil_status_set *set = epsil_stack_statuses(st);
    epsil_up_totals t;
    epsil_up_totals_sum(set, &t);
    if (final) {
        epsil_progress_finish(pg, "cycles %llu  misses %llu", (unsigned long long)t.cycles,
                              (unsigned long long)t.misses);
        return;
    }
    const epsil_ServiceStatus *l = epsil_status_set_find(set, "actuator-controller", 0);
    const epsil_ServiceStatus *r = epsil_status_set_find(set, "actuator-controller", 1);
    epsil_progress_update(pg, el, "cycles %llu  misses %llu  late %llu  FSM L%u R%u", (unsigned long long)t.cycles,
                          (unsigned long long)t.misses, (unsigned long long)t.late, l ? (unsigned)l->state : 0u,
                          r ? (unsigned)r->state : 0u);
}

/* Arm and run for the duration: the fault's schedule, a service that dies, Ctrl-C. 0, 1 or 130. */
static int run_armed(epsil_up *u)
{
    const epsil_up_opts *o = &u->o;
    epsil_stack_arm(u->st, o->manoeuvre, u->duration);
    int64_t t_arm = epsil_now_ns();
    u->t_arm_ns = t_arm;
    u->armed = 1;
    if (o->floor)
        floors_start(u);
    int64_t t_end = t_arm + (int64_t)(u->duration * 1e9);
    epsil_fault_run_init(&u->fr, &u->o.fault, o->fault_at_s, o->fault_for_s, o->manoeuvre, &u->s_fault, &u->s_undo);
    epsil_progress *pg = epsil_progress_new(stderr, "up", u->duration);
    int rc = 0;
    epsil_error err = { 0 };
    while (epsil_now_ns() < t_end) {
        epsil_nap(20000000LL);
        int64_t now = epsil_now_ns();
        epsil_stack_poll(u->st, NULL);
        if (epsil_fault_step(&u->fr, u->st, &u->hosts, t_arm, now, &err) < 0) {
            rc = 1;
            break;
        }
        if (epsil_stack_poll(u->st, &err) < 0) { /* not a process the fault ended */
            if (pg) {
                epsil_progress_free(pg);
                pg = NULL;
                fputc('\n', stderr);
            }
            fprintf(stderr, WHO ": %s:\n", err.msg);
            epsil_stack_log_tail(u->st, epsil_stack_died(u->st), 12);
            rc = 1;
            break;
        }
        if (epsil_signals_take(u->sigfd)) {
            u->interrupted = 1;
            rc = 130;
            break;
        }
        if (pg)
            progress_line(pg, u->st, (double)(now - t_arm) * 1e-9, 0);
    }
    epsil_fault_close(&u->fr, u->st, &u->hosts); /* the run ended inside the fault: end it */
    u->run_s = (double)(epsil_now_ns() - t_arm) * 1e-9;
    if (pg && rc == 0) {
        progress_line(pg, u->st, u->run_s, 1);
    } else if (pg) { /* stopped early: the line says where, not 100 % */
        epsil_progress_free(pg);
        epsil_up_totals t;
        epsil_up_totals_sum(epsil_stack_statuses(u->st), &t);
        fprintf(stderr, "up  %.1f s of %.1f s  %.1f %%  %s at cycle %llu\n", u->run_s, u->duration,
                100.0 * u->run_s / u->duration, rc == 130 ? "interrupted" : "stopped", (unsigned long long)t.cycles);
    }
    return rc;
}

static void debug_statuses(const epsil_status_set *set)
{
    for (int i = 0; i < set->n; i++)
        fprintf(stderr, "debug: %s/%u seq %llu state %u cycles %llu received %llu\n", set->st[i].service,
                set->st[i].instance, (unsigned long long)set->st[i].seq, set->st[i].state,
                (unsigned long long)set->st[i].cycles, (unsigned long long)set->received[i]);
}

/* Stop everything (RunControl stop after a complete run, SIGTERM at once otherwise), leave and
 * remove the namespaces, take the floors' results. */
static void finish(epsil_up *u)
{
    epsil_error err = { 0 };
    if (epsil_stack_shutdown(u->st, u->rc == 0, u->sigfd, &err) < 0 && !u->rc)
        u->rc = 1;
    if (getenv("EPSIL_UP_DEBUG"))
        debug_statuses(epsil_stack_statuses(u->st));
    if (u->use_hosts) {
        epsil_netns_leave(&u->saved_ns);
        epsil_netns_destroy(&u->hosts);
        g_layout = NULL;
        if (u->env_had)
            setenv("EPSIL_DDS_CONFIG", u->env_before, 1);
        else
            unsetenv("EPSIL_DDS_CONFIG");
    }
    if (u->bare_pid > 0) {
        epsil_up_floor *fl = &u->floor;
        fl->chain_tried = u->chain_pid > 0;
        fl->chain_rc = u->chain_pid > 0 ? epsil_bare_chain_finish(u->chain_pid, u->chain_fd, &fl->chain) : -1;
        fl->loop_rc = epsil_bare_loop_finish(u->bare_pid, u->bare_fd, &fl->loop);
    }
}

/* One run per host (shm: its RouDi) and domain: the lock, and no RouDi this run did not start.
 * 0, or 6 (refused, said) with u->refused. */
static int take_lock(epsil_up *u)
{
    int rc = epsil_runlock_take(u->o.lock_dir, u->o.profile, u->o.domain, &u->lock, u->refused_why,
                                sizeof u->refused_why);
    if (rc == 0 && strcmp(u->o.profile, "shm") == 0 && epsil_roudi_running()) {
        snprintf(u->refused_why, sizeof u->refused_why,
                 "an iox-roudi runs that no epsil up started (no run holds the lock): a shm run shares it with "
                 "whatever uses it; stop it first");
        epsil_runlock_release(&u->lock);
        rc = -EBUSY;
    }
    if (rc == 0)
        return 0;
    fprintf(stderr, WHO ": refused: %s\n", u->refused_why);
    u->refused = 1;
    u->rc = EPSIL_EXIT_REFUSED;
    return u->rc;
}

int epsil_up_run(const epsil_up_opts *o, epsil_up **out)
{
    *out = NULL;
    epsil_up *u = calloc(1, sizeof *u);
    if (!u)
        return 1;
    u->o = *o;
    u->sigfd = -1;
    u->saved_ns = -1;
    u->bare_pid = u->chain_pid = -1;
    u->bare_fd = u->chain_fd = -1;
    epsil_status_set_init(&u->s_fault);
    epsil_status_set_init(&u->s_undo);
    u->lock.fd[0] = u->lock.fd[1] = -1;
    int rc = setup(u);
    if (rc) {
        epsil_stack_free(u->st);
        free(u);
        return rc;
    }
    if (take_lock(u)) {
        *out = u;
        return u->rc;
    }
    /* Ctrl-C / SIGTERM: handled through a signalfd so the run is always cleaned up */
    u->sigfd = epsil_signals_open(&u->old_mask);
    printf(WHO ": profile %s, domain %d, manoeuvre %s, %.1f s, run dir %s%s%s\n", u->o.profile, u->o.domain,
           u->o.manoeuvre, u->duration, u->run_dir, u->o.hosts ? ", hosts " : "", u->o.hosts ? u->o.hosts : "");
    fflush(stdout);
    epsil_error err = { 0 };
    if (u->use_hosts && layout_up(u))
        u->rc = 1;
    else if (epsil_stack_open(u->st, &err) < 0)
        u->rc = 1;
    else if ((u->rc = start_in_order(u)) == 0 && (!u->with_recorder || (u->rc = wait_recorder(u)) == 0))
        u->rc = run_armed(u);
    finish(u);
    epsil_runlock_release(&u->lock);
    *out = u;
    return u->rc;
}

/* The compose processes and the services each one runs. */
static void print_compose(const epsil_stack *st)
{
    for (int i = 0; i < EPSIL_SVC_RECORDER; i++) {
        if (epsil_stack_leader(st, i) != i || !epsil_stack_present(st, i))
            continue;
        printf("  %s (one process): ", epsil_stack_label(st, i));
        for (int j = 0; j < EPSIL_SVC_RECORDER; j++)
            if (epsil_stack_leader(st, j) == i && epsil_stack_present(st, j))
                printf("%s ", epsil_svc_names[j]);
        printf("- their cpu and rss above are the process's\n");
    }
}

/* What the verdict judges (supervise/verdict.h); worst: the worst input's name. */
static void verdict_inputs(epsil_up *u, const char *recording, char *worst, size_t nw, epsil_verdict_in *in)
{
    epsil_verdict_in_init(in);
    const epsil_status_set *set = u->st ? epsil_stack_statuses(u->st) : NULL;
    in->set = set && set->n > 0 ? set : NULL;
    in->refused = u->refused;
    in->refused_why = u->refused_why;
    in->interrupted = u->interrupted || u->rc == 130;
    in->error = u->rc != 0 && !in->interrupted && !u->refused;
    in->armed_s = u->run_s;
    in->planned_s = u->duration;
    in->allow_trip = u->o.allow_trip || u->o.fault.kind != EPSIL_FAULT_NONE;
    in->n_trips = u->refused || !u->st ? 0 : epsil_up_read_trips(u->st, u->run_dir, recording, u->t_arm_ns, in->trips,
                                                                    EPSIL_VERDICT_MAX_TRIPS);
    in->max_miss_ratio = u->o.max_miss_ratio >= 0 ? u->o.max_miss_ratio : u->o.floor ? 1.5 : 0.0;
    in->floor_measured = u->bare_pid > 0 && u->floor.loop_rc == 0 && in->set;
    worst[0] = '\0';
    if (in->floor_measured)
        in->worst_ratio = epsil_up_worst_ratio(set, &u->floor, worst, nw);
    in->worst_input = worst;
}

/* The summary (an armed run with statuses) into *root. */
static void report_summary(epsil_up *u, const char *recording, cJSON **root)
{
    const epsil_status_set *set = epsil_stack_statuses(u->st);
    epsil_up_summary s = {
        .set = set, .profile = u->o.profile, .domain = u->o.domain, .run_s = u->run_s,
        .recording = recording, .hosts = u->o.hosts,
    };
    epsil_up_totals_sum(set, &s.totals);
    epsil_analyze_result ar, as;
    char note[600], snote[600];
    s.ar = epsil_up_force_tracking(s.recording, &ar, note, sizeof note);
    s.ar_note = note;
    int settle = u->o.settle_cycles >= 0 ? u->o.settle_cycles : EPSIL_UP_SETTLE_CYCLES;
    s.ar_settled = s.ar ? epsil_up_force_settled(s.recording, settle, &as, &s.window, snote, sizeof snote) : NULL;
    s.settled_note = snote;
    epsil_up_print_summary(stdout, &s);
    if (u->o.compose)
        print_compose(u->st);
    cJSON *fj = cJSON_CreateObject();
    cJSON_AddBoolToObject(fj, "compose", u->o.compose);
    if (u->bare_pid > 0)
        epsil_up_floor_report(stdout, fj, set, &u->floor, u->o.hosts ? &u->hosts : NULL, u->o.compose);
    if (s.recording)
        epsil_up_recording_report(stdout, fj, s.recording);
    if (u->o.fault.kind) {
        cJSON *f1 = epsil_fault_outcome(&u->o.fault, u->o.config, &u->fr.t, &u->s_fault, &u->s_undo, s.recording);
        char *txt = cJSON_Print(f1);
        if (txt)
            printf("  fault: %s\n", txt);
        free(txt);
        cJSON_AddItemToObject(fj, "fault", f1);
    }
    *root = epsil_up_summary_json(&s, fj);
}

int epsil_up_report(epsil_up *u, cJSON **json)
{
    if (json)
        *json = NULL;
    const epsil_status_set *set = u->st ? epsil_stack_statuses(u->st) : NULL;
    const char *recording = u->with_recorder && access(u->rec_path, R_OK) == 0 ? u->rec_path : NULL;
    cJSON *root = NULL;
    if (!u->refused && set && set->n > 0 && u->run_s > 0)
        report_summary(u, recording, &root);
    if (!root) { /* refused, or stopped before the arm: the verdict alone */
        root = cJSON_CreateObject();
        cJSON_AddStringToObject(root, "profile", u->o.profile ? u->o.profile : "?");
        cJSON_AddNumberToObject(root, "domain", u->o.domain);
    }
    char worst[96];
    epsil_verdict_in in;
    verdict_inputs(u, recording, worst, sizeof worst, &in);
    epsil_verdict v;
    epsil_verdict_decide(&in, &v);
    printf("  ");
    epsil_verdict_print(stdout, &v);
    fflush(stdout);
    epsil_verdict_to_json(root, &v, &in);
    int rc = epsil_verdict_exit(v.kind);
    if (u->o.json && epsil_up_write_json(u->o.json, root) < 0 && rc == EPSIL_EXIT_PASS)
        rc = EPSIL_EXIT_ERROR;
    if (json)
        *json = root;
    else
        cJSON_Delete(root);
    if (u->interrupted)
        fprintf(stderr, WHO ": interrupted, everything stopped\n");
    return rc;
}

void epsil_up_free(epsil_up *u)
{
    if (!u)
        return;
    if (u->sigfd >= 0)
        epsil_signals_close(u->sigfd, &u->old_mask);
    epsil_runlock_release(&u->lock);
    epsil_stack_free(u->st);
    free(u->env_before);
    free(u);
}
