/* `epsil bench sim` part: error vs work of the bench plant integrators.
 * epsil_bench_integrators runs the bench plant (defaults, [truth] applied) 2 s on a weave-like
 * input (steering robot sine + current commands on both actuators) with CVODE at several
 * tolerances and the fixed step at 0.2/0.1/0.05 ms, against a fixed 0.01 ms reference; prints
 * max abs rack position and load-cell force error, RHS evaluations, CPU and wall time and plant
 * periods per second, then the rig-sim step rate of both integrators. */
#include "tools/bench.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "core/params.h"
#include "model/bench.h"
#include "rig-sim/rig-sim.h"
#include "model/plant_cvode.h"

#define BS_DT 1e-3
#define BS_N 2000 /* periods: 2 s */

static void bs_input(double t, epsil_bench_input *in)
{
    double A = 0.6, w = 2 * M_PI * 1.5;
    memset(in, 0, sizeof *in);
    in->sw_ref_rad = A * sin(w * t);
    in->sw_ref_rate_rad_per_s = A * w * cos(w * t);
    in->sw_ref_acc_rad_per_s2 = -A * w * w * sin(w * t);
    in->t_ref_s = t;
    in->i_cmd_A[0] = 0.3 + 0.8 * sin(2 * M_PI * 0.7 * t);
    in->i_cmd_A[1] = 0.2 - 0.6 * sin(2 * M_PI * 1.1 * t);
    in->speed_mps = 15.0;
}

static double bs_clock(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double bs_now(void) { return bs_clock(CLOCK_MONOTONIC); }
static double bs_cpu(void) { return bs_clock(CLOCK_PROCESS_CPUTIME_ID); }

/* nsub > 0: fixed step; else CVODE with rtol. x, F: BS_N samples of rack position and left+right
 * load-cell forces. */
static int bs_run(const epsil_bench_model *m, int nsub, double rtol, double *x, double *F,
                  long *nfe, double *wall_s, double *cpu_s, epsil_error *err)
{
    double y[EPSIL_BENCH_NSTATE];
    epsil_bench_state_init(y);
    epsil_bench_cvode *cv = NULL;
    if (nsub <= 0) {
        int rc = epsil_bench_cvode_new(m, rtol, rtol * 1e-3, BS_DT, &cv, err);
        if (rc < 0)
            return rc;
    }
    long nf = 0;
    double t0 = bs_now(), c0 = bs_cpu();
    for (int k = 0; k < BS_N; k++) {
        epsil_bench_input in;
        epsil_bench_output o;
        bs_input((k + 1) * BS_DT, &in);
        if (cv) {
            int rc = epsil_bench_cvode_step(cv, y, &in, k * BS_DT, BS_DT, &o, err);
            if (rc < 0) {
                epsil_bench_cvode_free(cv);
                return rc;
            }
        } else {
            nf += epsil_bench_step_fixed(m, y, &in, k * BS_DT, BS_DT, nsub, &o);
        }
        x[k] = o.st.x_m;
        F[2 * k] = o.tierod_force_N[0];
        F[2 * k + 1] = o.tierod_force_N[1];
    }
    *wall_s = bs_now() - t0;
    *cpu_s = bs_cpu() - c0;
    if (cv) {
        nf = epsil_bench_cvode_nfevals(cv);
        epsil_bench_cvode_free(cv);
    }
    *nfe = nf;
    return 0;
}

static int bs_rigsim_rate(FILE *out, const char *integrator)
{
    epsil_params p;
    epsil_params_defaults(&p);
    snprintf(p.sim.integrator, sizeof p.sim.integrator, "%s", integrator);
    epsil_rigsim *r = NULL;
    epsil_error err = {0};
    int rc = epsil_rigsim_new(&p, &r, &err);
    if (rc < 0) {
        fprintf(out, "rig-sim: %s\n", err.msg);
        return rc;
    }
    double t0 = bs_now(), c0 = bs_cpu();
    for (int k = 0; k < BS_N; k++) {
        epsil_bench_input in;
        bs_input((k + 1) * BS_DT, &in);
        epsil_DriverCommand d = {.sw_angle_rad = in.sw_ref_rad, .sw_rate_rad_per_s = in.sw_ref_rate_rad_per_s,
                                 .sw_acc_rad_per_s2 = in.sw_ref_acc_rad_per_s2, .vehicle_speed_mps = in.speed_mps};
        epsil_ActuatorCommand c0 = {.side = 0, .current_cmd_A = in.i_cmd_A[0]};
        epsil_ActuatorCommand c1 = {.side = 1, .current_cmd_A = in.i_cmd_A[1]};
        epsil_RigSensors s;
        epsil_ActuatorFeedback fb[2];
        rc = epsil_rigsim_step(r, &c0, &c1, &d, &s, fb, &err);
        if (rc < 0) {
            fprintf(out, "rig-sim: %s\n", err.msg);
            epsil_rigsim_free(r);
            return rc;
        }
    }
    double wall = bs_now() - t0, cpu = bs_cpu() - c0;
    fprintf(out, "rig-sim step (%s, sensors included): %.0f steps/s of CPU, %.0f of wall "
            "(%.1f us CPU per 1 ms period)\n", integrator, BS_N / cpu, BS_N / wall, 1e6 * cpu / BS_N);
    epsil_rigsim_free(r);
    return 0;
}

int epsil_bench_integrators(FILE *out)
{
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_bench_model m;
    epsil_error err = {0};
    int rc = epsil_bench_model_from_params(&m, &p, 1, &err);
    if (rc < 0) {
        fprintf(out, "bench sim: %s\n", err.msg);
        return rc;
    }
    double *xr = malloc(sizeof(double) * BS_N * 6);
    if (!xr)
        return -ENOMEM;
    double *Fr = xr + BS_N, *x = xr + 3 * BS_N, *F = xr + 4 * BS_N;
    long nfe;
    double wall, cpu;
    rc = bs_run(&m, 100, 0, xr, Fr, &nfe, &wall, &cpu, &err);
    if (rc < 0)
        goto done;
    double xpk = 0, Fpk = 0;
    for (int k = 0; k < BS_N; k++) {
        xpk = fmax(xpk, fabs(xr[k]));
        Fpk = fmax(Fpk, fmax(fabs(Fr[2 * k]), fabs(Fr[2 * k + 1])));
    }
    fprintf(out, "bench plant, 2 s weave (robot 0.6 rad at 1.5 Hz, currents on both units), [truth] applied\n");
    fprintf(out, "reference: fixed 0.01 ms (%ld RHS, %.3f s CPU); peaks |x| %.3g m, |F_lc| %.4g N\n",
            nfe, cpu, xpk, Fpk);
    fprintf(out, "%-18s %11s %11s %10s %9s %9s %11s\n", "integrator", "max|dx| m", "max|dF| N",
            "RHS evals", "cpu ms", "wall ms", "periods/s");
    struct { int nsub; double rtol; const char *name; } rows[] = {
        {5, 0, "fixed 0.2 ms"}, {10, 0, "fixed 0.1 ms"}, {20, 0, "fixed 0.05 ms"},
        {0, 1e-4, "cvode rtol 1e-4"}, {0, 1e-5, "cvode rtol 1e-5"}, {0, 1e-6, "cvode rtol 1e-6"},
        {0, 1e-7, "cvode rtol 1e-7"}, {0, 1e-8, "cvode rtol 1e-8"},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; i++) {
        rc = bs_run(&m, rows[i].nsub, rows[i].rtol, x, F, &nfe, &wall, &cpu, &err);
        if (rc < 0) {
            fprintf(out, "%-18s failed: %s\n", rows[i].name, err.msg);
            err.code = 0;
            err.msg[0] = 0;
            continue;
        }
        double ex = 0, ef = 0;
        for (int k = 0; k < BS_N; k++) {
            ex = fmax(ex, fabs(x[k] - xr[k]));
            ef = fmax(ef, fmax(fabs(F[2 * k] - Fr[2 * k]), fabs(F[2 * k + 1] - Fr[2 * k + 1])));
        }
        fprintf(out, "%-18s %11.3g %11.3g %10ld %9.1f %9.1f %11.0f\n", rows[i].name, ex, ef, nfe,
                1e3 * cpu, 1e3 * wall, BS_N / cpu);
    }
    fprintf(out, "(cvode: BDF, dense direct solver, difference-quotient Jacobian, atol = 1e-3 rtol x state "
                 "scale, re-initialised only after a state jump, the drive current solved exactly per period; periods/s of CPU time)\n");
    rc = bs_rigsim_rate(out, "fixed");
    if (rc == 0)
        rc = bs_rigsim_rate(out, "cvode");
done:
    if (rc < 0 && err.msg[0])
        fprintf(out, "bench sim: %s\n", err.msg);
    free(xr);
    return rc;
}
