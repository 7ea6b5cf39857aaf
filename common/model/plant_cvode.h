/* CVODE (SUNDIALS 6, BDF, dense direct linear solver with difference-quotient Jacobian)
 * integration of the bench plant of model/bench.h, one control period at a time: the commands
 * are held over the period, so each period starts with CVodeReInit (the RHS is discontinuous at
 * period boundaries) and stops exactly at the boundary (CVodeSetStopTime). Absolute tolerance
 * per state = atol x a state scale (rad, m, N m, A ... see plant_cvode.c). */
#ifndef EPSIL_MODEL_PLANT_CVODE_H
#define EPSIL_MODEL_PLANT_CVODE_H

#include "core/error.h"
#include "model/bench.h"

typedef struct epsil_bench_cvode epsil_bench_cvode;

/* m must outlive the integrator. max_step_s <= 0: no limit. */
int epsil_bench_cvode_new(const epsil_bench_model *m, double rtol, double atol, double max_step_s,
                          epsil_bench_cvode **ret, epsil_error *err);
void epsil_bench_cvode_free(epsil_bench_cvode *c);

/* Integrate y from t0 to t0 + dt with the input held. out (may be NULL) at t0 + dt. */
int epsil_bench_cvode_step(epsil_bench_cvode *c, double *y, const epsil_bench_input *in, double t0,
                           double dt, epsil_bench_output *out, epsil_error *err);

/* RHS evaluations so far (integration + finite-difference Jacobian), steps taken. */
long epsil_bench_cvode_nfevals(const epsil_bench_cvode *c);
long epsil_bench_cvode_nsteps(const epsil_bench_cvode *c);

#endif
