/* CVODE integration of the bench plant. See rig-sim_extra.h. */
#include "rig-sim/rig-sim_extra.h"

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
    int initialized;
    long nfe_done, nst_done; /* counts of integrations before the last ReInit */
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

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *ud)
{
    epsil_bench_cvode *c = ud;
    epsil_bench_deriv(c->m, t, N_VGetArrayPointer(y), c->in, N_VGetArrayPointer(ydot), NULL);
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
    if (c->initialized) {
        CVodeGetNumRhsEvals(c->mem, &nf);
        CVodeGetNumLinRhsEvals(c->mem, &nfl);
        CVodeGetNumSteps(c->mem, &ns);
    }
    *nfe = nf + nfl;
    *nst = ns;
}

int epsil_bench_cvode_step(epsil_bench_cvode *c, double *y, const epsil_bench_input *in, double t0,
                           double dt, epsil_bench_output *out, epsil_error *err)
{
    long nfe, nst;
    count(c, &nfe, &nst);
    c->nfe_done += nfe;
    c->nst_done += nst;
    double *yv = N_VGetArrayPointer(c->y);
    for (int i = 0; i < EPSIL_BENCH_NSTATE; i++)
        yv[i] = y[i];
    c->in = in;
    if (CVodeReInit(c->mem, t0, c->y) != CV_SUCCESS)
        return epsil_fail(err, -EINVAL, "rig-sim: CVodeReInit failed at t=%g s", t0);
    c->initialized = 1;
    double tend = t0 + dt;
    CVodeSetStopTime(c->mem, tend);
    sunrealtype tret = t0;
    int flag = CV_SUCCESS;
    while (tret < tend) {
        flag = CVode(c->mem, tend, c->y, &tret, CV_NORMAL);
        if (flag < 0) {
            char *name = CVodeGetReturnFlagName(flag); /* allocated by CVODE */
            int rc = epsil_fail(err, -EIO, "rig-sim: CVODE failed at t=%.9g s: %s (%s) ([sim] "
                                "integrator=cvode; try integrator=fixed or looser cvode_rtol)",
                                (double)tret, name ? name : "?", c->last_msg);
            free(name);
            return rc;
        }
        if (flag == CV_TSTOP_RETURN)
            break;
    }
    for (int i = 0; i < EPSIL_BENCH_NSTATE; i++)
        y[i] = yv[i];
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
