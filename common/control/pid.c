#include "control/pid.h"

#include <errno.h>
#include <math.h>

int epsil_pid_init(epsil_pid *pid, const epsil_pid_config *cfg)
{
    if (!pid || !cfg || !(cfg->dt_s > 0.0) || !(cfg->out_min <= cfg->out_max) || !(cfg->kp >= 0.0) ||
        !(cfg->ki >= 0.0) || !(cfg->kd >= 0.0) || !isfinite(cfg->d_filter_hz) || !isfinite(cfg->tt_s))
        return -EINVAL;
    pid->cfg = *cfg;
    epsil_pid_reset(pid);
    return 0;
}

void epsil_pid_reset(epsil_pid *pid)
{
    pid->integ = 0.0;
    pid->d = 0.0;
    pid->e_prev = 0.0;
    pid->have_prev = 0;
    pid->p_last = pid->u_unsat_last = pid->u_last = 0.0;
    pid->saturated = 0;
}

static double clampd(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

double epsil_pid_step(epsil_pid *pid, double e, double u_ff)
{
    const epsil_pid_config *c = &pid->cfg;
    const double dt = c->dt_s;

    /* derivative: D(s) = kd s / (1 + s Td), backward Euler; no kick on the first sample */
    double de = pid->have_prev ? (e - pid->e_prev) : 0.0;
    if (c->kd > 0.0) {
        double td = c->d_filter_hz > 0.0 ? 1.0 / (2.0 * M_PI * c->d_filter_hz) : 0.0;
        pid->d = (td * pid->d + c->kd * de) / (td + dt);
    } else {
        pid->d = 0.0;
    }
    pid->e_prev = e;
    pid->have_prev = 1;

    double p = c->kp * e;
    double u = u_ff + p + pid->integ + pid->d;
    double us = clampd(u, c->out_min, c->out_max);

    /* integral update for the next sample */
    double di = c->ki * e * dt;
    switch (c->aw) {
    case EPSIL_PID_AW_NONE:
        pid->integ += di;
        break;
    case EPSIL_PID_AW_CONDITIONAL:
        /* integrate unless saturated and the error drives further into the limit */
        if (!((u > c->out_max && e > 0.0) || (u < c->out_min && e < 0.0)))
            pid->integ += di;
        break;
    case EPSIL_PID_AW_BACKCALC: {
        if (c->ki == 0.0)
            break; /* no integrator, nothing to unwind */
        double tt = c->tt_s;
        if (!(tt > 0.0)) {
            /* Astrom's rule Tt = sqrt(Ti Td), Ti = kp/ki, Td = kd/kp; fall back to Ti */
            double ti = (c->ki > 0.0 && c->kp > 0.0) ? c->kp / c->ki : 10.0 * dt;
            double tdd = (c->kp > 0.0) ? c->kd / c->kp : 0.0;
            tt = tdd > 0.0 ? sqrt(ti * tdd) : ti;
            if (tt < dt)
                tt = dt;
        }
        pid->integ += di + dt * (us - u) / tt;
        break;
    }
    }

    pid->p_last = p;
    pid->u_unsat_last = u;
    pid->u_last = us;
    pid->saturated = (us != u);
    return us;
}
