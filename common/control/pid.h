/* PID of thesis eq. 16, u = Kp e + Ki int(e) + Kd de/dt, discretised at a fixed period:
 *   P: Kp e_k
 *   I: forward Euler, with anti-windup (conditional integration or back-calculation)
 *   D: Kd s / (1 + s Td) e with Td = 1 / (2 pi f_d), backward Euler (filtered derivative)
 * The output u = u_ff + P + I + D is saturated to [out_min, out_max]; u_ff is a bias from the
 * caller (the feed-forward) so that the anti-windup sees the real saturation.
 * Public state struct (embeddable), _init/_reset/_step. Pure: no globals, no I/O. */
#ifndef EPSIL_CONTROL_PID_H
#define EPSIL_CONTROL_PID_H

typedef enum epsil_pid_antiwindup {
    EPSIL_PID_AW_NONE = 0,        /* plain integration (for comparison) */
    EPSIL_PID_AW_CONDITIONAL = 1, /* hold the integral while saturated and e pushes further */
    EPSIL_PID_AW_BACKCALC = 2,    /* integral += dt (Ki e + (u_sat - u) / Tt) */
} epsil_pid_antiwindup;

typedef struct epsil_pid_config {
    double kp;            /* output per error unit */
    double ki;            /* output per error unit and second */
    double kd;            /* output per error unit per second */
    double d_filter_hz;   /* derivative low-pass cut-off (<= 0: unfiltered) */
    double dt_s;          /* period */
    double out_min, out_max;
    epsil_pid_antiwindup aw;
    double tt_s;          /* back-calculation tracking time constant (<= 0: sqrt(Td_i*Td) rule) */
} epsil_pid_config;

typedef struct epsil_pid {
    epsil_pid_config cfg;
    double integ;     /* integral term (output units) */
    double d;         /* filtered derivative term (output units) */
    double e_prev;
    int have_prev;
    double p_last, u_unsat_last, u_last;
    int saturated;
} epsil_pid;

/* Returns 0 or -EINVAL (dt <= 0, out_min > out_max, negative gains, non-finite values). */
int epsil_pid_init(epsil_pid *pid, const epsil_pid_config *cfg);
void epsil_pid_reset(epsil_pid *pid);
/* Error e = set point - measurement; returns the saturated output. */
double epsil_pid_step(epsil_pid *pid, double e, double u_ff);

#endif
