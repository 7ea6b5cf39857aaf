#include "dds/service.h"

#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <time.h>
#include <unistd.h>

#include "core/clock.h"
#include "core/log.h"
#include "core/notify.h"
#include "epsil_rig.h"

static void usage(FILE *f, const char *name, unsigned opts)
{
    fprintf(f, "usage: epsil-%s [--config FILE] [--profile shm|net] [--domain N]%s%s%s [--rt-priority N] [--cpu N] [--lockstep]\n",
            name, opts & EPSIL_SVC_OPT_SIDE ? " --side left|right" : "",
            opts & EPSIL_SVC_OPT_MANOEUVRE ? " [--manoeuvre NAME] [--duration S]" : "",
            opts & EPSIL_SVC_OPT_OUT ? " --out FILE.h5" : "");
    fprintf(f, "  --config FILE    parameters (INI) over the defaults (epsil params)\n"
               "  --profile P      shm: iceoryx zero-copy (RouDi must run), net: UDP (default shm)\n"
               "  --domain N       DDS domain id (default 0)\n"
               "  --lockstep       deterministic: rig-sim steps when the commands of the cycle are in\n"
               "                   (bounded 5 s), no clock pacing; same answer as epsil sim\n"
               "  --stop-fd N, --ready-fd N  (epsil-compose) stop when fd N is readable instead of on\n"
               "                   SIGTERM/SIGINT; write 1 to eventfd N once ready\n"
               "Logs go to stderr; SIGTERM/SIGINT or a RunControl stop end the service.\n");
}

int epsil_svc_parse(int argc, char **argv, const char *name, unsigned opts, epsil_svc_args *a)
{
    memset(a, 0, sizeof *a);
    a->profile = "shm";
    a->side = -1;
    a->manoeuvre = "ramp_steer";
    a->cpu = -1;
    a->stop_fd = a->ready_fd = -1;
    static const struct option lo[] = {
        { "config", required_argument, 0, 'c' },   { "profile", required_argument, 0, 'p' },
        { "domain", required_argument, 0, 'd' },   { "side", required_argument, 0, 's' },
        { "manoeuvre", required_argument, 0, 'm' }, { "duration", required_argument, 0, 't' },
        { "out", required_argument, 0, 'o' },      { "rt-priority", required_argument, 0, 'r' },
        { "cpu", required_argument, 0, 'u' },      { "help", no_argument, 0, 'h' },
        { "lockstep", no_argument, 0, 'L' },        { "stop-fd", required_argument, 0, 'S' },
        { "ready-fd", required_argument, 0, 'R' },
        { 0, 0, 0, 0 },
    };
    optind = 1;
    int c;
    char *end;
    while ((c = getopt_long(argc, argv, "c:p:d:s:m:t:o:r:u:h", lo, NULL)) != -1) {
        switch (c) {
        case 'c': a->config = optarg; break;
        case 'p': a->profile = optarg; break;
        case 'd':
            a->domain = (int)strtol(optarg, &end, 10);
            if (*end || a->domain < 0 || a->domain > 232) {
                fprintf(stderr, "epsil-%s: --domain %s: expected an integer 0..232\n", name, optarg);
                return 2;
            }
            break;
        case 's':
            if (!(opts & EPSIL_SVC_OPT_SIDE))
                goto bad;
            if (strcmp(optarg, "left") == 0)
                a->side = 0;
            else if (strcmp(optarg, "right") == 0)
                a->side = 1;
            else {
                fprintf(stderr, "epsil-%s: --side %s: expected left or right\n", name, optarg);
                return 2;
            }
            break;
        case 'm':
            if (!(opts & EPSIL_SVC_OPT_MANOEUVRE))
                goto bad;
            a->manoeuvre = optarg;
            break;
        case 't':
            if (!(opts & EPSIL_SVC_OPT_MANOEUVRE))
                goto bad;
            a->duration_s = strtod(optarg, &end);
            if (*end) {
                fprintf(stderr, "epsil-%s: --duration %s: expected seconds\n", name, optarg);
                return 2;
            }
            break;
        case 'o':
            if (!(opts & EPSIL_SVC_OPT_OUT))
                goto bad;
            a->out = optarg;
            break;
        case 'r': a->rt_priority = atoi(optarg); break;
        case 'u': a->cpu = atoi(optarg); break;
        case 'L': a->lockstep = 1; break;
        case 'S':
        case 'R': {
            long fd = strtol(optarg, &end, 10);
            if (*end || end == optarg || fd < 0 || fd > 65535) {
                fprintf(stderr, "epsil-%s: --%s %s: expected a file descriptor\n", name, c == 'S' ? "stop-fd" : "ready-fd",
                        optarg);
                return 2;
            }
            *(c == 'S' ? &a->stop_fd : &a->ready_fd) = (int)fd;
            break;
        }
        case 'h': usage(stdout, name, opts); return 1;
        default: goto bad;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "epsil-%s: unexpected argument '%s'\n", name, argv[optind]);
        goto bad;
    }
    if ((opts & EPSIL_SVC_OPT_SIDE) && a->side < 0) {
        fprintf(stderr, "epsil-%s: --side left|right is required\n", name);
        goto bad;
    }
    if ((opts & EPSIL_SVC_OPT_OUT) && !a->out) {
        fprintf(stderr, "epsil-%s: --out FILE is required\n", name);
        goto bad;
    }
    return 0;
bad:
    usage(stderr, name, opts);
    return 2;
}

static void cycle_kick(void *arg);

/* On Cyclone's thread: a RunControl sample came; the next poll takes it (a poll without one
 * makes no DDS call for it). */
static void on_run_control(dds_entity_t reader, void *arg)
{
    (void)reader;
    atomic_store(&((epsil_svc *)arg)->rc_arrived, 1);
}

int epsil_svc_init(epsil_svc *s, const char *name, int instance, const epsil_svc_args *a, epsil_error *err)
{
    memset(s, 0, sizeof *s);
    snprintf(s->name, sizeof s->name, "%s", name);
    s->instance = (uint8_t)(instance < 0 ? 0 : instance);
    s->domain = a->domain;
    s->lockstep = a->lockstep;
    s->sigfd = -1;
    s->stop_fd = a->stop_fd;
    s->ready_fd = a->ready_fd;
    atomic_init(&s->rc_arrived, 1); /* take whatever is there at the first poll */
    s->pp = s->rc_reader = s->status_writer = 0;
    s->t_start_ns = epsil_now_ns();
    epsil_monitor_init(&s->mon);
    epsil_wake_init(&s->wake);
    pthread_mutexattr_t ma;
    pthread_mutexattr_init(&ma);
    pthread_mutexattr_settype(&ma, PTHREAD_MUTEX_RECURSIVE);
    pthread_mutex_init(&s->cycle_lock, &ma);
    pthread_mutexattr_destroy(&ma);
    atomic_init(&s->cycle_again, 0);
    atomic_init(&s->exec_on, 0);
    s->wake.on_arrival = cycle_kick;
    s->wake.on_arrival_arg = s;
    int rc = epsil_profile_parse(a->profile, &s->profile, err);
    if (rc < 0)
        return rc;
    epsil_params_defaults(&s->params);
    if (a->config && (rc = epsil_params_load(&s->params, a->config, err)) < 0)
        return rc;
    if ((rc = epsil_dds_naming_apply(s->params.dds.ros2_names, err)) < 0) /* before any topic */
        return rc;
    s->period_ns = (int64_t)(s->params.sim.dt_s * 1e9 + 0.5);
    /* the companion deadlines are fractions of a period: the default 50 us slack would blur them */
    prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
    /* block before DDS starts its threads so they inherit the mask and signals reach the fd */
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    if (pthread_sigmask(SIG_BLOCK, &set, NULL) != 0)
        return epsil_fail(err, -errno, "pthread_sigmask: %s", strerror(errno));
    if (s->stop_fd < 0) { /* (with --stop-fd the process that hosts us takes the signals) */
        s->sigfd = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
        if (s->sigfd < 0)
            return epsil_fail(err, -errno, "signalfd: %s", strerror(errno));
    }
    if (a->rt_priority > 0 || a->cpu >= 0) {
        int r = epsil_rt_setup(a->rt_priority, a->cpu);
        if (r < 0)
            epsil_warn(s->name, "real-time set-up (priority %d, cpu %d) failed: %s; running without", a->rt_priority,
                       a->cpu, strerror(-r));
    }
    s->pp = epsil_participant_create_xml(s->profile, s->domain, a->dds_xml, err);
    if (s->pp < 0)
        return s->pp;
    s->rc_reader = epsil_reader_create(s->pp, s->profile, EPSIL_T_RUN_CONTROL, err);
    if (s->rc_reader < 0)
        return s->rc_reader;
    dds_listener_t *l = dds_create_listener(s);
    dds_lset_data_available(l, on_run_control);
    dds_return_t lr = dds_set_listener(s->rc_reader, l);
    dds_delete_listener(l);
    if (lr != DDS_RETCODE_OK)
        return epsil_fail(err, -EIO, "dds_set_listener RunControl: %s", dds_strretcode(lr));
    s->status_writer = epsil_writer_create(s->pp, s->profile, EPSIL_T_SERVICE_STATUS, err);
    if (s->status_writer < 0)
        return s->status_writer;
    s->counters.state = EPSIL_SVC_STATE_WAITING;
    s->cpu_last_s = epsil_cpu_time_s();
    return 0;
}

int epsil_svc_input(epsil_svc *s, epsil_input *in, epsil_topic_id id, int only_key, epsil_error *err)
{
    /* (the monitor's rows bound the inputs: -ENOSPC "monitor full" from epsil_input_open) */
    return epsil_input_open(in, s->pp, s->profile, id, only_key, &s->mon, s->period_ns, &s->wake, err);
}

dds_entity_t epsil_svc_writer(epsil_svc *s, epsil_topic_id id, epsil_error *err)
{
    dds_entity_t w = epsil_writer_create(s->pp, s->profile, id, err);
    if (w > 0)
        epsil_svc_watch_writer(s, w);
    return w;
}

void epsil_svc_watch_writer(epsil_svc *s, dds_entity_t w)
{
    const int max = (int)(sizeof s->out_writers / sizeof s->out_writers[0]);
    if (w > 0 && s->n_out_writers < max)
        s->out_writers[s->n_out_writers++] = w;
}

/* 1 if writer w has a matched reader of the recorder (its user data), 0 if not, < 0 on error. */
static int recorder_matched(dds_entity_t w)
{
    dds_instance_handle_t ih[32];
    dds_return_t n = dds_get_matched_subscriptions(w, ih, 32);
    if (n < 0)
        return (int)n;
    int found = 0;
    for (dds_return_t i = 0; i < n && i < 32 && !found; i++) {
        dds_builtintopic_endpoint_t *ep = dds_get_matched_subscription_data(w, ih[i]);
        if (!ep)
            continue;
        void *ud = NULL;
        size_t sz = 0;
        if (ep->qos && dds_qget_userdata(ep->qos, &ud, &sz) && ud && sz == sizeof EPSIL_RECORDER_USERDATA - 1 &&
            memcmp(ud, EPSIL_RECORDER_USERDATA, sz) == 0)
            found = 1;
        dds_free(ud);
        dds_builtintopic_free_endpoint(ep);
    }
    return found;
}

static const char *writer_topic(dds_entity_t w, char *buf, size_t n)
{
    dds_entity_t t = dds_get_topic(w);
    if (t < 0 || dds_get_name(t, buf, n) < 0)
        snprintf(buf, n, "writer %d", (int)w);
    return buf;
}

int epsil_svc_wait_recorder(epsil_svc *s, epsil_error *err)
{
    const double expect_s = s->params.dds.recorder_expect_s;
    if (expect_s <= 0 || s->n_out_writers == 0)
        return 0;
    const int64_t t0 = epsil_now_ns();
    int64_t until = t0 + (int64_t)(expect_s * 1e9);
    int seen = 0;
    int64_t armed_at = 0;
    for (;;) {
        int n_matched = 0, missing = -1;
        for (int i = 0; i < s->n_out_writers; i++) {
            if (recorder_matched(s->out_writers[i]) > 0)
                n_matched++;
            else if (missing < 0)
                missing = i;
        }
        if (n_matched > 0 && !seen) { /* a recorder is there: every writer must match it */
            seen = 1;
            until = epsil_now_ns() + (int64_t)(s->params.dds.recorder_wait_s * 1e9);
        }
        if (missing < 0) {
            /* the writer has matched the reader; the reader's own match of the writer (the other
             * half of the discovery, until which it drops the writer's samples) follows */
            int64_t settle = epsil_now_ns() + EPSIL_RECORDER_MATCH_SETTLE_NS;
            while (epsil_now_ns() < settle && epsil_svc_poll(s))
                epsil_nap(5000000LL);
            epsil_info(s->name, "every writer matched by the recorder after %.2f s", (double)(epsil_now_ns() - t0) * 1e-9);
            return 0;
        }
        if (!epsil_svc_poll(s))
            return 0;
        if (!seen && s->armed && !armed_at) { /* epsil up arms once every service, a recorder */
            armed_at = epsil_now_ns();     /* included, is ready: none by then, soon after, is none */
            if (armed_at + EPSIL_RECORDER_ARM_GRACE_NS < until)
                until = armed_at + EPSIL_RECORDER_ARM_GRACE_NS;
        }
        if (epsil_now_ns() >= until) {
            char topic[64];
            if (!seen) {
                epsil_info(s->name, "no recorder on its writers after %.2f s%s: running without",
                           (double)(epsil_now_ns() - t0) * 1e-9, armed_at ? " (armed)" : "");
                return 0;
            }
            return epsil_fail(err, -ETIMEDOUT,
                              "%s: writer of %s has no recorder match after %.1f s ([dds] recorder_wait_s; %d of %d "
                              "writers matched)", s->name, writer_topic(s->out_writers[missing], topic, sizeof topic),
                              s->params.dds.recorder_wait_s, n_matched, s->n_out_writers);
        }
        epsil_nap(5000000LL);
    }
}

void epsil_svc_publish_status(epsil_svc *s)
{
    if (s->status_fn) {
        s->status_fn(s, s->status_arg);
        return;
    }
    int64_t now = epsil_now_ns();
    double cpu = epsil_cpu_time_s();
    uint64_t dc = s->counters.cycles - s->cycles_last;
    if (dc > 0)
        s->cpu_us_per_cycle = (cpu - s->cpu_last_s) * 1e6 / (double)dc;
    s->cpu_last_s = cpu;
    s->cycles_last = s->counters.cycles;
    epsil_ServiceStatus st;
    epsil_wake_lock(&s->wake);
    epsil_status_fill(&st, s->name, s->instance, s->status_seq++, now, &s->counters, &s->mon, s->cpu_us_per_cycle,
                      (double)(now - s->t_start_ns) * 1e-9);
    epsil_wake_unlock(&s->wake);
    if (s->status_writer > 0)
        epsil_write(s->status_writer, &st, sizeof st);
    char line[256];
    epsil_status_format(&st, line, sizeof line);
    epsil_notify_status(line);
}

void epsil_svc_ready(epsil_svc *s)
{
    if (s->ready_fd >= 0) { /* hosted (epsil-compose): the host tells systemd once all are ready */
        uint64_t one = 1;
        if (write(s->ready_fd, &one, sizeof one) != (ssize_t)sizeof one)
            epsil_warn(s->name, "ready fd %d: %s", s->ready_fd, strerror(errno));
    } else {
        epsil_notify_ready();
    }
    epsil_info(s->name, "ready (profile %s, domain %d, period %.3f ms)", epsil_profile_name(s->profile), s->domain,
               (double)s->period_ns * 1e-6);
    epsil_svc_publish_status(s);
    s->next_status_ns = epsil_now_ns() + 1000000000LL;
}

static void poll_signals(epsil_svc *s)
{
    if (s->stop_fd >= 0) { /* readable once the host process stops (never read: it stays so) */
        struct pollfd pf = { .fd = s->stop_fd, .events = POLLIN };
        if (poll(&pf, 1, 0) > 0 && !s->stop) {
            epsil_info(s->name, "stop from the hosting process: stopping");
            s->stop = 1;
        }
        return;
    }
    struct signalfd_siginfo si;
    while (read(s->sigfd, &si, sizeof si) == (ssize_t)sizeof si) {
        if (!s->stop)
            epsil_info(s->name, "signal %u: stopping", si.ssi_signo);
        s->stop = 1;
        s->signals++;
    }
}

static void poll_run_control(epsil_svc *s)
{
    if (!atomic_exchange(&s->rc_arrived, 0))
        return;
    epsil_RunControl rc;
    void *ptrs[1] = { &rc };
    dds_sample_info_t info;
    while (dds_take(s->rc_reader, ptrs, &info, 1, 1) == 1) {
        if (!info.valid_data)
            continue;
        if (s->on_run_control)
            s->on_run_control(s, s->on_run_control_arg, &rc);
        s->rc = rc;
        switch (rc.command) {
        case EPSIL_RC_ARM:
            if (s->arm_count == 0) { /* a run's statistics start at its first arm */
                epsil_wake_lock(&s->wake);
                epsil_monitor_reset_stats(&s->mon);
                epsil_wake_unlock(&s->wake);
                s->counters.cycles = s->counters.overruns = s->counters.late_cycles = s->counters.timer_late = 0;
                s->cycles_last = 0;
                s->cpu_last_s = epsil_cpu_time_s();
                s->stats_reset = 1;
            }
            s->armed = 1;
            s->arm_count++;
            epsil_info(s->name, "run control: arm (manoeuvre '%s', %.1f s)", rc.manoeuvre, rc.duration_s);
            break;
        case EPSIL_RC_DISARM:
            s->armed = 0;
            epsil_info(s->name, "run control: disarm");
            break;
        case EPSIL_RC_STOP:
            if (!s->stop)
                epsil_info(s->name, "run control: stop");
            s->stop = 1;
            break;
        default:
            break;
        }
    }
}

int epsil_svc_poll(epsil_svc *s)
{
    pthread_mutex_lock(&s->cycle_lock);
    poll_signals(s);
    poll_run_control(s);
    int64_t now = epsil_now_ns();
    epsil_wake_lock(&s->wake);
    epsil_monitor_check(&s->mon, now);
    epsil_wake_unlock(&s->wake);
    if (now >= s->next_status_ns) {
        epsil_svc_publish_status(s);
        epsil_notify_watchdog();
        s->next_status_ns += 1000000000LL;
        if (s->next_status_ns < now)
            s->next_status_ns = now + 1000000000LL;
    }
    int go = !s->stop;
    pthread_mutex_unlock(&s->cycle_lock);
    return go;
}

void epsil_svc_fini(epsil_svc *s)
{
    epsil_notify_stopping();
    if (s->pp > 0) {
        epsil_svc_publish_status(s);
        char line[256];
        epsil_ServiceStatus st;
        epsil_wake_lock(&s->wake);
        epsil_status_fill(&st, s->name, s->instance, s->status_seq, epsil_now_ns(), &s->counters, &s->mon,
                          s->cpu_us_per_cycle, (double)(epsil_now_ns() - s->t_start_ns) * 1e-9);
        epsil_wake_unlock(&s->wake);
        epsil_status_format(&st, line, sizeof line);
        epsil_info(s->name, "exit: %s", line);
        /* the last status must be taken before the unregister of our deletion reaches the readers
         * (takes skip not-alive instances, see EPSIL_TAKE_MASK): wait for the acks, then a while */
        dds_wait_for_acks(s->status_writer, DDS_MSECS(500));
        epsil_nap(250000000LL);
        dds_delete(s->pp);
        s->pp = 0;
    }

    if (s->sigfd >= 0)
        close(s->sigfd);
    s->sigfd = -1;
}

int64_t epsil_svc_companion_deadline(const epsil_svc *s, int64_t t_source_ns, double fraction)
{
    int64_t now = epsil_now_ns();
    if (s->lockstep)
        return now + EPSIL_LOCKSTEP_WAIT_NS;
    int64_t budget = (int64_t)(fraction * (double)s->period_ns);
    int64_t age = now - t_source_ns;
    if (age >= 0 && age < s->period_ns)
        return t_source_ns + budget;
    return now + budget / 4;
}

const void *epsil_svc_wait_trigger(epsil_svc *s, epsil_input *in, int key)
{
    for (;;) {
        int64_t now = epsil_now_ns();
        if (now >= s->next_poll_ns) {
            if (!epsil_svc_poll(s))
                return NULL;
            s->next_poll_ns = now + s->period_ns;
        }
        epsil_input_poll(in, now);
        const void *x = epsil_input_take_new(in, key);
        if (x)
            return x;
        /* blocks on the arrival; wakes once a period for signals, RunControl and the status */
        epsil_input *one[1] = { in };
        epsil_inputs_block(one, 1, s->next_poll_ns - now);
    }
}

int epsil_svc_wait_armed(epsil_svc *s, int64_t timeout_ns)
{
    int64_t until = epsil_now_ns() + timeout_ns;
    while (!s->armed && !s->stop && epsil_now_ns() < until) {
        epsil_svc_poll(s);
        if (!s->armed)
            epsil_nap(1000000LL);
    }
    return s->armed;
}

void epsil_svc_controller_states(epsil_svc *s, epsil_input *acmd, uint64_t k, int state[2])
{
    (void)s;
    state[0] = state[1] = -1;
    if (k == 0)
        return;
    epsil_input *one[1] = { acmd };
    epsil_inputs_wait(one, 1, k - 1, epsil_now_ns() + EPSIL_LOCKSTEP_WAIT_NS);
    for (int i = 0; i < 2; i++) {
        const epsil_ActuatorCommand *c = epsil_input_get(acmd, i, k - 1);
        state[i] = c ? c->fsm_state : -1;
    }
}

void epsil_svc_used_begin(const epsil_svc *s, uint32_t *mask, uint32_t *arm_count, uint64_t *seq)
{
    *mask = epsil_INPUTS_FILLED | (s->armed ? epsil_INPUTS_ARMED : 0);
    *arm_count = (uint32_t)s->arm_count;
    memset(seq, 0, epsil_INPUTS_MAX * sizeof *seq);
}

void epsil_svc_used_input(uint32_t *mask, uint64_t *seq, int i, epsil_topic_id id, const void *x)
{
    if (!x || i < 0 || i >= epsil_INPUTS_MAX)
        return;
    *mask |= 1u << i;
    seq[i] = epsil_sample_seq(id, x);
}

/* --- the cycle executor --------------------------------------------------------------------- */

/* One cycle and its counts: cycles, and an overrun when it took longer than a period. */
static int run_cycle(epsil_svc *s, const epsil_cycle_spec *c, const void *trigger)
{
    int64_t t0 = epsil_now_ns();
    int rc = c->fn(s, c->ctx, trigger);
    if (rc < 0)
        return rc;
    s->counters.cycles++;
    if (!s->lockstep && epsil_now_ns() - t0 > s->period_ns) /* (lockstep cycles wait by design) */
        s->counters.overruns++;
    return 0;
}

/* Run every cycle that is ready: its trigger sample is in and so are its companions, or their
 * deadline has passed. cycle_lock held. */
static void run_ready(epsil_svc *s)
{
    const epsil_cycle_spec *c = s->spec;
    while (atomic_load(&s->exec_on) && !s->stop && s->cycle_rc == 0) {
        const void *x = epsil_input_peek_new(c->trigger, c->key);
        if (!x)
            return;
        uint64_t k = epsil_sample_seq(c->trigger->topic, x);
        /* the deadline is fixed when the trigger is first seen (for another host's stamp it is
         * relative to that moment, dds/service.h) */
        const int64_t deadline = s->have_pending && s->pending_seq == k
                                     ? s->pending_deadline_ns
                                     : epsil_svc_companion_deadline(s, epsil_sample_t_source(c->trigger->topic, x),
                                                                    c->fraction);
        int all = 1;
        for (int i = 0; i < c->n_comps && all; i++)
            all = epsil_input_has_all(c->comps[i], k);
        if (!all) {
            s->have_pending = 1;
            s->pending_seq = k;
            s->pending_deadline_ns = deadline;
            if (epsil_now_ns() < deadline)
                return;
        }
        x = epsil_input_take_new(c->trigger, c->key);
        s->next_deadline_ns = deadline + s->period_ns;
        s->have_pending = 0;
        int rc = run_cycle(s, c, x);
        if (rc < 0) {
            s->cycle_rc = rc;
            s->stop = 1;
        }
    }
}

/* On the listener's thread after an arrival (epsil_wake.on_arrival). The lock is only tried: a
 * listener never waits for the service, and whoever holds the lock sees cycle_again and runs
 * the cycle when it lets go. */
static void cycle_kick(void *arg)
{
    epsil_svc *s = arg;
    if (!atomic_load(&s->exec_on))
        return;
    atomic_store(&s->cycle_again, 1);
    while (atomic_load(&s->cycle_again)) {
        if (pthread_mutex_trylock(&s->cycle_lock) != 0)
            return;
        while (atomic_exchange(&s->cycle_again, 0))
            run_ready(s);
        pthread_mutex_unlock(&s->cycle_lock);
    }
}

static int run_on_thread(epsil_svc *s, const epsil_cycle_spec *c)
{
    for (;;) {
        const void *x = epsil_svc_wait_trigger(s, c->trigger, c->key);
        if (!x)
            break;
        if (c->n_comps > 0)
            epsil_inputs_wait((epsil_input *const *)c->comps, c->n_comps, epsil_sample_seq(c->trigger->topic, x),
                              epsil_svc_companion_deadline(s, epsil_sample_t_source(c->trigger->topic, x), c->fraction));
        pthread_mutex_lock(&s->cycle_lock);
        if (c->wait_arm && s->lockstep && !s->armed) /* (the arm's first cycle, as in the sim) */
            epsil_svc_wait_armed(s, EPSIL_LOCKSTEP_WAIT_NS);
        int rc = run_cycle(s, c, x);
        pthread_mutex_unlock(&s->cycle_lock);
        if (rc < 0) {
            s->cycle_rc = rc;
            break;
        }
    }
    return s->cycle_rc;
}

int epsil_svc_run(epsil_svc *s, const epsil_cycle_spec *c)
{
    s->spec = c;
    s->cycle_rc = 0;
    s->have_pending = 0;
    s->next_deadline_ns = 0;
    epsil_error err = { 0 };
    if ((s->cycle_rc = epsil_svc_wait_recorder(s, &err)) < 0) {
        epsil_errorf(s->name, "%s", err.msg);
        return s->cycle_rc;
    }
    if (s->lockstep || !s->params.dds.step_on_arrival)
        return run_on_thread(s, c);
    atomic_store(&s->exec_on, 1);
    cycle_kick(s); /* what arrived before */
    for (;;) {
        int go = epsil_svc_poll(s); /* (takes the lock itself, recursively) */
        pthread_mutex_lock(&s->cycle_lock);
        run_ready(s); /* the cycles whose companion deadline passed, and any left to this thread */
        /* once a period, at the moment the next cycle's companions are due: if one is late then,
         * the cycle runs on time without any wake-up from the listener */
        int64_t now = epsil_now_ns();
        int64_t wake_at = now + s->period_ns;
        if (s->have_pending && s->pending_deadline_ns < wake_at)
            wake_at = s->pending_deadline_ns;
        else if (s->next_deadline_ns > now && s->next_deadline_ns < wake_at)
            wake_at = s->next_deadline_ns;
        go = go && !s->stop && s->cycle_rc == 0;
        pthread_mutex_unlock(&s->cycle_lock);
        if (atomic_load(&s->cycle_again))
            cycle_kick(s);
        if (!go)
            break;
        if (wake_at > now) {
            struct timespec ts = { .tv_sec = wake_at / 1000000000LL, .tv_nsec = wake_at % 1000000000LL };
            clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
        }
    }
    atomic_store(&s->exec_on, 0);
    pthread_mutex_lock(&s->cycle_lock); /* a cycle under way on a listener ends first */
    pthread_mutex_unlock(&s->cycle_lock);
    return s->cycle_rc;
}

/* --- the clock master's executor -------------------------------------------------------------- */

/* --lockstep: wait (bounded) until every input has its samples of cycle k + lead, polling the
 * service once a period meanwhile. */
static void lockstep_wait_inputs(epsil_svc *s, const epsil_clock_spec *c, uint64_t k)
{
    int64_t until = epsil_now_ns() + EPSIL_LOCKSTEP_WAIT_NS, next_svc = epsil_now_ns() + s->period_ns;
    for (;;) {
        int64_t now = epsil_now_ns();
        for (int i = 0; i < c->n_ins; i++)
            epsil_input_poll(c->ins[i], now);
        int all = 1;
        for (int i = 0; i < c->n_ins && all; i++)
            all = epsil_input_has_all(c->ins[i], k + c->lead[i]);
        if (all || now >= until)
            break;
        if (now >= next_svc) {
            if (!epsil_svc_poll(s))
                break;
            next_svc = now + s->period_ns;
        }
        epsil_inputs_block(c->ins, c->n_ins, next_svc - now);
    }
}

/* --lockstep: cycle 0 starts once armed, and once the arm had time to reach every service. */
static void lockstep_wait_arm(epsil_svc *s)
{
    epsil_info(s->name, "lockstep: waiting for the arm");
    while (!s->armed && epsil_svc_poll(s))
        epsil_nap(1000000LL);
    int64_t until = epsil_now_ns() + EPSIL_LOCKSTEP_ARM_SETTLE_NS;
    while (epsil_now_ns() < until && epsil_svc_poll(s))
        epsil_nap(1000000LL);
    epsil_info(s->name, "lockstep: armed, cycle 0");
}

int epsil_svc_run_clock(epsil_svc *s, const epsil_clock_spec *c)
{
    if (s->lockstep)
        lockstep_wait_arm(s);
    epsil_error err = { 0 };
    int wrc = epsil_svc_wait_recorder(s, &err);
    if (wrc < 0) {
        epsil_errorf(s->name, "%s", err.msg);
        return wrc;
    }
    s->counters.state = EPSIL_SVC_STATE_RUNNING;
    epsil_period per;
    epsil_period_init(&per, s->period_ns, epsil_now_ns());
    uint64_t k = 0, timer_late_base = 0;
    int rc = c->start ? c->start(s, c->ctx, 0) : 0;
    while (rc == 0 && epsil_svc_poll(s)) {
        if (s->lockstep) {
            lockstep_wait_inputs(s, c, k);
            if (s->stop)
                break;
        } else {
            epsil_period_wait(&per); /* (the inputs' listeners stamp their arrival: no watch) */
        }
        int64_t t0 = epsil_now_ns();
        for (int i = 0; i < c->n_ins; i++)
            epsil_input_poll(c->ins[i], t0);
        if ((rc = c->fn(s, c->ctx, k)) < 0)
            break;
        k++;
        s->counters.cycles++;
        if (s->stats_reset) { /* first arm: the run's statistics start here */
            timer_late_base = per.late;
            s->stats_reset = 0;
        }
        s->counters.timer_late = per.late - timer_late_base;
        if (epsil_now_ns() - t0 > s->period_ns)
            s->counters.overruns++;
    }
    return rc;
}
