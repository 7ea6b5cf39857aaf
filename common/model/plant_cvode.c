/* CVODE integration of the bench plant. See plant_cvode.h. */
#include "model/plant_cvode.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

struct epsil_bench_cvode {
    const epsil_bench_model *m;
    const epsil_bench_input *in;
    SUNContext ctx;
    void *mem;
    N_Vector y, atol;
    SUNMatrix A;
    SUNLinearSolver LS;
    int initialized;         /* CVODE holds a valid history ending at t_end with state y_end */
    double t_end;
    double y_end[EPSIL_BENCH_NSTATE];
    long nfe_done, nst_done; /* counts of integrations before the last ReInit */
    long n_reinit;           /* restarts (CVodeReInit); CVODE counters reset at each */
    double t0, i0[2], ic[2]; /* period start, drive currents then, limited commands */
    char last_msg[200];      /* CVODE's last error message (kept, not printed) */
};

static void err_handler(int code, const char *module, const char *function, char *msg, void *ud)
{
    (void)code;
    epsil_bench_cvode *c = ud;
    snprintf(c->last_msg, sizeof c->last_msg, "%s/%s: %s", module, function, msg);
}

/* typical magnitude of each state, scales the absolute tolerance */
static const double state_scale[EPSIL_BENCH_SIDE0] = {1.0, 10.0, 1.0, 10.0, 1e-3, 10.0};
static const double side_scale[EPSIL_BENCH_NSIDE] = {0.1, 1.0, 0.1, 1.0, 1e-3, 10.0};

/* The drive current loop i' = (sat(i_cmd) - i) / tau is linear with the command held over the
 * period: its exact solution i(t) = ic + (i0 - ic) exp(-(t - t0) / tau) is what the rest of the
 * plant sees (the current's own components are carried along but never read, nor error
 * controlled: the fast current transient after each command step would otherwise set CVODE's
 * step size every period). */
static double current_at(const epsil_bench_cvode *c, int i, double t)
{
    return c->ic[i] + (c->i0[i] - c->ic[i]) * exp(-(t - c->t0) / c->m->act[i].current_tau_s);
}

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *ud)
{
    epsil_bench_cvode *c = ud;
    double yl[EPSIL_BENCH_NSTATE];
    const double *yv = N_VGetArrayPointer(y);
    for (int i = 0; i < EPSIL_BENCH_NSTATE; i++)
        yl[i] = yv[i];
    for (int i = 0; i < 2; i++)
        yl[EPSIL_BENCH_IDX(i, EPSIL_BENCH_I)] = current_at(c, i, t);
    double *dy = N_VGetArrayPointer(ydot);
    epsil_bench_deriv(c->m, t, yl, c->in, dy, NULL);
    return 0;
}

void epsil_bench_cvode_free(epsil_bench_cvode *c)
{
    if (!c)
        return;
    if (c->mem)
        CVodeFree(&c->mem);
    if (c->LS)
        SUNLinSolFree(c->LS);
    if (c->A)
        SUNMatDestroy(c->A);
    if (c->y)
        N_VDestroy(c->y);
    if (c->atol)
        N_VDestroy(c->atol);
    if (c->ctx)
        SUNContext_Free(&c->ctx);
    free(c);
}

int epsil_bench_cvode_new(const epsil_bench_model *m, double rtol, double atol, double max_step_s,
                          epsil_bench_cvode **ret, epsil_error *err)
{
    *ret = NULL;
    epsil_bench_cvode *c = calloc(1, sizeof *c);
    if (!c)
        return epsil_fail(err, -ENOMEM, "rig-sim: out of memory for the CVODE integrator");
    c->m = m;
    if (SUNContext_Create(NULL, &c->ctx) != 0)
        goto fail;
    c->y = N_VNew_Serial(EPSIL_BENCH_NSTATE, c->ctx);
    c->atol = N_VNew_Serial(EPSIL_BENCH_NSTATE, c->ctx);
    if (!c->y || !c->atol)
        goto fail;
    double *y = N_VGetArrayPointer(c->y), *at = N_VGetArrayPointer(c->atol);
    for (int i = 0; i < EPSIL_BENCH_NSTATE; i++) {
        y[i] = 0.0;
        at[i] = atol * (i < EPSIL_BENCH_SIDE0 ? state_scale[i]
                                               : side_scale[(i - EPSIL_BENCH_SIDE0) % EPSIL_BENCH_NSIDE]);
        if (i >= EPSIL_BENCH_SIDE0 && (i - EPSIL_BENCH_SIDE0) % EPSIL_BENCH_NSIDE == EPSIL_BENCH_I)
            at[i] = 1e6; /* the current is solved exactly (rhs), its component is not used */
    }
    c->mem = CVodeCreate(CV_BDF, c->ctx);
    if (!c->mem)
        goto fail;
    CVodeSetErrHandlerFn(c->mem, err_handler, c);
    if (CVodeInit(c->mem, rhs, 0.0, c->y) != CV_SUCCESS)
        goto fail;
    if (CVodeSetUserData(c->mem, c) != CV_SUCCESS)
        goto fail;
    if (CVodeSVtolerances(c->mem, rtol, c->atol) != CV_SUCCESS)
        goto fail;
    c->A = SUNDenseMatrix(EPSIL_BENCH_NSTATE, EPSIL_BENCH_NSTATE, c->ctx);
    c->LS = SUNLinSol_Dense(c->y, c->A, c->ctx);
    if (!c->A || !c->LS || CVodeSetLinearSolver(c->mem, c->LS, c->A) != CV_SUCCESS)
        goto fail;
    if (max_step_s > 0.0 && CVodeSetMaxStep(c->mem, max_step_s) != CV_SUCCESS)
        goto fail;
    CVodeSetMaxNumSteps(c->mem, 100000);
    *ret = c;
    return 0;
fail:
    epsil_bench_cvode_free(c);
    return epsil_fail(err, -EINVAL, "rig-sim: CVODE set-up failed ([sim] cvode_rtol=%g cvode_atol=%g)",
                      rtol, atol);
}

static void count(epsil_bench_cvode *c, long *nfe, long *nst)
{
    long nf = 0, nfl = 0, ns = 0;
    if (c->n_reinit > 0) {
        CVodeGetNumRhsEvals(c->mem, &nf);
        CVodeGetNumLinRhsEvals(c->mem, &nfl);
        CVodeGetNumSteps(c->mem, &ns);
    }
    *nfe = nf + nfl;
    *nst = ns;
}

/* Does the caller's state continue the integration (same time, same state)? With the ideal robot
 * the wheel angle and rate are not read by the right-hand side (they follow the reference and
 * are overwritten after each period), so they do not count. */
static int continues(const epsil_bench_cvode *c, const double *y, double t0, double dt)
{
    /* t0 as the caller computes it (k dt) may differ from the last t0 + dt by rounding */
    if (!c->initialized || !(fabs(t0 - c->t_end) <= 1e-6 * dt))
        return 0;
    int ideal = c->m->robot_wn_rad_per_s <= 0.0;
    for (int i = 0; i < EPSIL_BENCH_NSTATE; i++) {
        if (ideal && (i == EPSIL_BENCH_TH1 || i == EPSIL_BENCH_W1))
            continue;
        if (i >= EPSIL_BENCH_SIDE0 && (i - EPSIL_BENCH_SIDE0) % EPSIL_BENCH_NSIDE == EPSIL_BENCH_I)
            continue; /* not CVODE state: each period starts from the caller's current (i0) */
        if (y[i] != c->y_end[i])
            return 0;
    }
    return 1;
}

/* CVodeReInit from the caller's state y at t0 (counters of the finished segment kept). */
static int restart(epsil_bench_cvode *c, const double *y, double t0, epsil_error *err)
{
    double *yv = N_VGetArrayPointer(c->y);
    long nfe, nst;
    count(c, &nfe, &nst);
    c->nfe_done += nfe;
    c->nst_done += nst;
    for (int i = 0; i < EPSIL_BENCH_NSTATE; i++)
        yv[i] = y[i];
    if (CVodeReInit(c->mem, t0, c->y) != CV_SUCCESS)
        return epsil_fail(err, -EINVAL, "rig-sim: CVodeReInit failed at t=%g s", t0);
    c->n_reinit++;
    return 0;
}

int epsil_bench_cvode_step(epsil_bench_cvode *c, double *y, const epsil_bench_input *in, double t0,
                           double dt, epsil_bench_output *out, epsil_error *err)
{
    double *yv = N_VGetArrayPointer(c->y);
    c->in = in;
    /* The commands are held over a period and change at its boundaries: the current command
     * enters only i' (the current is a lagged state) and the robot reference only w1', so the
     * solution stays continuous and only its derivative has a kink there. Each period stops
     * exactly at its boundary (CVodeSetStopTime: no step straddles a kink) and the next one
     * continues from CVODE's history (order, step size, Jacobian) under its error test; a
     * restart (CVodeReInit) only when the state was not left by the previous period (first
     * call, a failure, a caller that moved the state or the time). */
    int restarted = 0;
    if (!continues(c, y, t0, dt)) {
        if (restart(c, y, t0, err) < 0)
            return err ? err->code : -EINVAL;
        restarted = 1;
    }
    c->t0 = t0;
    for (int i = 0; i < 2; i++) {
        c->i0[i] = y[EPSIL_BENCH_IDX(i, EPSIL_BENCH_I)];
        c->ic[i] = epsil_actuator_current_limit(&c->m->act[i], in->i_cmd_A[i]);
    }
    c->initialized = 0; /* until this period succeeds */
    double tend = t0 + dt;
    for (;;) {
        CVodeSetStopTime(c->mem, tend);
        sunrealtype tret = t0;
        int flag = CV_SUCCESS;
        while (tret < tend) {
            flag = CVode(c->mem, tend, c->y, &tret, CV_NORMAL);
            if (flag < 0 || flag == CV_TSTOP_RETURN)
                break;
        }
        if (flag >= 0)
            break;
        /* A continued history can be wrong for the new period (a drive trip, a re-arm: a
         * large kink): restart once from the period's start state before giving up. */
        if (!restarted) {
            if (restart(c, y, t0, err) < 0)
                return err ? err->code : -EINVAL;
            restarted = 1;
            continue;
        }
        char *name = CVodeGetReturnFlagName(flag); /* allocated by CVODE */
        int rc = epsil_fail(err, -EIO, "rig-sim: CVODE failed at t=%.9g s: %s (%s) ([sim] "
                            "integrator=cvode; try integrator=fixed or looser cvode_rtol)",
                            (double)tret, name ? name : "?", c->last_msg);
        free(name);
        return rc;
    }
    for (int i = 0; i < EPSIL_BENCH_NSTATE; i++)
        y[i] = c->y_end[i] = yv[i];
    for (int i = 0; i < 2; i++)
        y[EPSIL_BENCH_IDX(i, EPSIL_BENCH_I)] = c->ic[i] + (c->i0[i] - c->ic[i]) * exp(-dt / c->m->act[i].current_tau_s);
    c->t_end = tend;
    c->initialized = 1;
    if (c->m->robot_wn_rad_per_s <= 0.0) {
        double tau = tend - in->t_ref_s;
        y[EPSIL_BENCH_TH1] = in->sw_ref_rad + in->sw_ref_rate_rad_per_s * tau + 0.5 * in->sw_ref_acc_rad_per_s2 * tau * tau;
        y[EPSIL_BENCH_W1] = in->sw_ref_rate_rad_per_s + in->sw_ref_acc_rad_per_s2 * tau;
    }
    if (out)
        epsil_bench_deriv(c->m, tend, y, in, NULL, out);
    return 0;
}

long epsil_bench_cvode_nfevals(const epsil_bench_cvode *c)
{
    long nfe, nst;
    count((epsil_bench_cvode *)c, &nfe, &nst);
    return c->nfe_done + nfe;
}

long epsil_bench_cvode_nsteps(const epsil_bench_cvode *c)
{
    long nfe, nst;
    count((epsil_bench_cvode *)c, &nfe, &nst);
    return c->nst_done + nst;
}
