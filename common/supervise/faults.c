#include "supervise/faults.h"

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/clock.h"
#include "supervise/netns.h"
#include "supervise/stack.h"

const char *const epsil_fault_kind_names[] = { "none", "kill", "stop", "restart", "netem" };

/* netem's settings: delay=MS, jitter=MS, loss=PCT, at least one of them */
static int parse_netem(const char *spec, char *args, epsil_fault_spec *f, epsil_error *err)
{
    char *save = NULL;
    for (char *kv = args ? strtok_r(args, ",", &save) : NULL; kv; kv = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(kv, '=');
        char *end = NULL;
        double v = eq ? strtod(eq + 1, &end) : NAN;
        if (eq)
            *eq = 0;
        if (!eq || end == eq + 1 || (*end && strcmp(end, "ms") && strcmp(end, "%")) || !(v >= 0))
            return epsil_fail(err, -EINVAL, "--fault %s: '%s': expected delay=MS, jitter=MS or loss=PCT", spec, kv);
        if (strcmp(kv, "delay") == 0)
            f->delay_ms = v;
        else if (strcmp(kv, "jitter") == 0)
            f->jitter_ms = v;
        else if (strcmp(kv, "loss") == 0 && v <= 100)
            f->loss_pct = v;
        else
            return epsil_fail(err, -EINVAL, "--fault %s: unknown netem setting '%s' (delay, jitter, loss)", spec, kv);
    }
    if (f->delay_ms <= 0 && f->jitter_ms <= 0 && f->loss_pct <= 0)
        return epsil_fail(err, -EINVAL, "--fault %s: netem needs delay=, jitter= or loss=", spec);
    return 0;
}

int epsil_fault_parse(const char *spec, epsil_fault_spec *f, epsil_error *err)
{
    memset(f, 0, sizeof *f);
    snprintf(f->text, sizeof f->text, "%s", spec);
    char buf[160];
    snprintf(buf, sizeof buf, "%s", spec);
    char *kind = buf, *target = strchr(buf, ':');
    if (!target)
        return epsil_fail(err, -EINVAL, "--fault %s: expected KIND:TARGET (kill, stop, restart, netem)", spec);
    *target++ = 0;
    char *args = strchr(target, ':');
    if (args)
        *args++ = 0;
    for (int k = EPSIL_FAULT_KILL; k <= EPSIL_FAULT_NETEM; k++)
        if (strcmp(kind, epsil_fault_kind_names[k]) == 0)
            f->kind = k;
    if (f->kind == EPSIL_FAULT_NONE)
        return epsil_fail(err, -EINVAL, "--fault %s: unknown kind '%s' (kill, stop, restart, netem)", spec, kind);
    if (f->kind == EPSIL_FAULT_NETEM) {
        snprintf(f->host, sizeof f->host, "%s", target);
        return parse_netem(spec, args, f, err);
    }
    f->svc = epsil_svc_index(target);
    if (f->svc < 0 || args)
        return epsil_fail(err, -EINVAL, "--fault %s: unknown service '%s' (rig-sim, rack-fusion, vehicle-gateway, "
                          "shaper, actuator-controller-left, actuator-controller-right, recorder)", spec, target);
    return 0;
}

static int netem_apply(epsil_fault_spec *f, epsil_hosts *h, int undo, epsil_error *err)
{
    int hi = -1;
    for (int i = 0; h && i < h->n; i++)
        if (strcmp(h->host[i].name, f->host) == 0)
            hi = i;
    epsil_error e = { 0 };
    if (hi < 0 || epsil_netns_netem(h, hi, undo ? 0 : f->delay_ms, undo ? 0 : f->jitter_ms, undo ? 0 : f->loss_pct,
                                    f->method, sizeof f->method, &e) < 0) {
        fprintf(stderr, "epsil up: netem on %s: %s\n", f->host, hi < 0 ? "no such host" : e.msg);
        return epsil_fail(err, hi < 0 ? -ENOENT : e.code, "netem on %s: %s", f->host, hi < 0 ? "no such host" : e.msg);
    }
    return 0;
}

int epsil_fault_apply(epsil_fault_spec *f, epsil_stack *st, epsil_hosts *h, int undo, epsil_error *err)
{
    int rc = 0;
    switch (f->kind) {
    case EPSIL_FAULT_KILL:
    case EPSIL_FAULT_RESTART:
        /* the process ends (SIGKILL, or SIGTERM: a restart), and starts again at the end */
        if (!undo)
            epsil_stack_signal(st, f->svc, f->kind == EPSIL_FAULT_KILL ? SIGKILL : SIGTERM, 1);
        else
            rc = epsil_stack_restart(st, f->svc, err);
        break;
    case EPSIL_FAULT_STOP:
        epsil_stack_signal(st, f->svc, undo ? SIGCONT : SIGSTOP, !undo);
        break;
    case EPSIL_FAULT_NETEM:
        rc = netem_apply(f, h, undo, err);
        break;
    default: break;
    }
    if (rc < 0)
        return rc;
    fprintf(stderr, "\nepsil up: fault %s %s\n", f->text, undo ? "ended" : "injected");
    return 0;
}

void epsil_fault_run_init(epsil_fault_run *fr, epsil_fault_spec *spec, double at_s, double for_s,
                          const char *manoeuvre, epsil_status_set *s_fault, epsil_status_set *s_undo)
{
    memset(fr, 0, sizeof *fr);
    fr->spec = spec;
    fr->at_s = at_s;
    fr->for_s = for_s;
    fr->manoeuvre = manoeuvre;
    fr->phase = spec && spec->kind != EPSIL_FAULT_NONE ? 1 : 0;
    fr->s_fault = s_fault;
    fr->s_undo = s_undo;
}

/* a controller's last status, received after since_ns (side 0 left, 1 right) */
static const epsil_ServiceStatus *ctl(const epsil_stack *st, int side, int64_t since_ns)
{
    return epsil_stack_status_after(st, side ? EPSIL_SVC_CTL_R : EPSIL_SVC_CTL_L, since_ns);
}

static int both_at_10(const epsil_stack *st, int64_t since_ns)
{
    const epsil_ServiceStatus *l = ctl(st, 0, since_ns), *r = ctl(st, 1, since_ns);
    return l && r && l->state == 10 && r->state == 10;
}

/* phase 1: inject into an active bench: both controllers at 10 in their last status, else re-arm
 * them first (a loaded machine can drop them on its own) */
static int step_pending(epsil_fault_run *fr, epsil_stack *st, epsil_hosts *h, int64_t now, epsil_error *err)
{
    if (both_at_10(st, now - 1500000000LL) && now - fr->pre_arm_ns > 1500000000LL) {
        *fr->s_fault = *epsil_stack_statuses(st);
        int rc = epsil_fault_apply(fr->spec, st, h, 0, err);
        if (rc < 0)
            return rc;
        fr->t.fault_ns = epsil_now_ns();
        fr->phase = 2;
    } else if (now - fr->pre_arm_ns > 4000000000LL) {
        fprintf(stderr, "\nepsil up: controllers not at 10 before the fault: re-arming\n");
        epsil_stack_rearm(st, fr->manoeuvre);
        fr->pre_arm_ns = epsil_now_ns();
        fr->t.pre_rearms++;
    }
    return 0;
}

/* phase 3: restarted services report first; then one status of each controller decides */
static void step_ended(epsil_fault_run *fr, epsil_stack *st, int64_t now)
{
    const int kind = fr->spec->kind, restarted = kind == EPSIL_FAULT_KILL || kind == EPSIL_FAULT_RESTART;
    if (restarted && !epsil_stack_status_after(st, fr->spec->svc, fr->t.undo_ns))
        return;
    if (!ctl(st, 0, fr->t.undo_ns + 100000000LL) || !ctl(st, 1, fr->t.undo_ns + 100000000LL))
        return;
    /* a restart is over at once (kill, then start): its misses are the ones until the new
     * gateway reports, which the 1 Hz statuses see, not the instant of the undo */
    if (kind == EPSIL_FAULT_RESTART)
        *fr->s_undo = *epsil_stack_statuses(st);
    if (both_at_10(st, fr->t.undo_ns + 100000000LL) && !restarted) {
        fr->t.recovered_ns = now; /* rode it out: nothing to re-arm */
        fr->phase = 5;
    } else {
        epsil_stack_rearm(st, fr->manoeuvre);
        fr->t.rearm_ns = epsil_now_ns();
        fr->t.rearms++;
        fr->phase = 4;
    }
}

int epsil_fault_step(epsil_fault_run *fr, epsil_stack *st, epsil_hosts *h, int64_t t_arm_ns, int64_t now,
                     epsil_error *err)
{
    int rc = 0;
    if (fr->phase == 1 && now >= t_arm_ns + (int64_t)(fr->at_s * 1e9)) {
        rc = step_pending(fr, st, h, now, err);
    } else if (fr->phase == 2 && (fr->spec->kind == EPSIL_FAULT_RESTART ? epsil_stack_exited(st, fr->spec->svc)
                                                                        : now >= fr->t.fault_ns + (int64_t)(fr->for_s * 1e9))) {
        *fr->s_undo = *epsil_stack_statuses(st);
        if ((rc = epsil_fault_apply(fr->spec, st, h, 1, err)) == 0) {
            fr->t.undo_ns = epsil_now_ns();
            fr->phase = 3;
        }
    } else if (fr->phase == 3) {
        step_ended(fr, st, now);
    } else if (fr->phase == 4) {
        if (both_at_10(st, fr->t.rearm_ns)) {
            fr->t.recovered_ns = now;
            fr->phase = 5;
            fprintf(stderr, "\nepsil up: both controllers back at 10, %.2f s after the fault ended\n",
                    (double)(now - fr->t.undo_ns) * 1e-9);
        } else if (now - fr->t.rearm_ns > 4000000000LL) {
            epsil_stack_rearm(st, fr->manoeuvre);
            fr->t.rearm_ns = epsil_now_ns();
            fr->t.rearms++;
        }
    }
    return rc;
}

void epsil_fault_close(epsil_fault_run *fr, epsil_stack *st, epsil_hosts *h)
{
    if (fr->phase != 2)
        return;
    *fr->s_undo = *epsil_stack_statuses(st);
    if (fr->spec->kind == EPSIL_FAULT_STOP || fr->spec->kind == EPSIL_FAULT_NETEM)
        epsil_fault_apply(fr->spec, st, h, 1, NULL);
    fr->t.undo_ns = epsil_now_ns();
}
