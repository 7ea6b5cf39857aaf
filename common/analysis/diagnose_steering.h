/* The steering level's inside (not public), shared by its two halves: diagnose_steering.c (the
 * catalogue, the run and its inputs, the simulation, the effects' parameters, the level's
 * interface to the engine) and diagnose_steering_fit.c (ranking and fitting the candidates on
 * the fit part). */
#ifndef EPSIL_ANALYSIS_DIAGNOSE_STEERING_H
#define EPSIL_ANALYSIS_DIAGNOSE_STEERING_H

#include <math.h>

#include "analysis/diagnose_level.h"

extern const epsil_dx_effect epsil_dxs_effects[EPSIL_FX_COUNT];

/* The prepared run: the model's inputs, the measured outputs, the noise floor. */
typedef struct epsil_dxs_prep {
    size_t n, n_fit;
    double dt;
    double *th1, *w1, *a1, *F, *Fp, *spd; /* model inputs */
    const double *y[EPSIL_DIAG_NCH];      /* measured outputs */
    double sigma[EPSIL_DIAG_NCH], wgt[EPSIL_DIAG_NCH];
    int have_perp;
    int nsub, decim;
    int nsims;
    double angle_cutoff_hz, force_cutoff_hz; /* low-passes applied to the angle, the forces */
    const epsil_params *orig;             /* the model as given (deltas refer to it) */
    double sigma_sensor[EPSIL_DIAG_NCH];  /* the output sensors' own noise */
    double sigma_guess[EPSIL_DIAG_NCH];   /* the fixed guess of the angle noise in the torque */
    double sigma_prop[EPSIL_DIAG_NCH];    /* the input sensors' noise through the model */
    double sigma_eiv[EPSIL_DIAG_NCH];     /* the floor the floor test reads: sqrt(sensor^2 +
                                           * prop^2) (sigma, the weights' floor, keeps the fixed
                                           * guess of the angle noise in the torque) */
} epsil_dxs_prep;


typedef struct epsil_dxs_sim {
    double *y[EPSIL_DIAG_NCH];
    double *v, *a; /* optional (full runs) */
    size_t n;      /* samples simulated: 0 .. n-1 */
    int stride;
} epsil_dxs_sim;

int epsil_dxs_sim_alloc(epsil_dxs_sim *s, size_t n, int with_va);
void epsil_dxs_sim_free(epsil_dxs_sim *s);

/* Simulate samples 0 .. n_end-1 with a step of `stride` samples (outputs at multiples of
 * stride). Fails with -ERANGE when the simulation diverges. */
int epsil_dxs_simulate(epsil_dxs_prep *pp, const epsil_params *p, size_t n_end, int stride,
                       epsil_dxs_sim *o, epsil_error *err);

/* Realisations of the input sensors' noise (errors in variables): inputs prepared as pp's, with
 * a seeded draw of the angle sensor's noise and resolution and of the load cells' noise added
 * before the same low-passes. */
#define EPSIL_DXS_NEIV 4
typedef struct epsil_dxs_eiv {
    epsil_dxs_prep in[EPSIL_DXS_NEIV]; /* th1, w1, a1, F, Fp own; the rest pp's */
    double *y[EPSIL_DIAG_NCH];         /* the measured outputs with the bias the input noise
                                        * brings to the model's (the level's targets) */
    double *g[EPSIL_DXS_NEIV][EPSIL_DIAG_NCH]; /* the last spread's outputs per realisation */
} epsil_dxs_eiv;

int epsil_dxs_eiv_prepare(epsil_dxs_eiv *v, const epsil_dxs_prep *pp, const epsil_diag_run *run,
                          const epsil_sensors_params *se);
void epsil_dxs_eiv_free(epsil_dxs_eiv *v);
/* The input sensors' noise in p's prediction over [i0, i1) per channel (nominal: p driven by the
 * recorded inputs; work: scratch): its random part (rand) and the bias the noise brings where the
 * model's response to it is not linear (bias), either NULL. 0, -ENOMEM or -ERANGE. */
int epsil_dxs_eiv_spread(epsil_dxs_eiv *v, epsil_dxs_prep *pp, const epsil_params *p,
                         const epsil_dxs_sim *nominal, epsil_dxs_sim *work, size_t i0, size_t i1,
                         double *rand, double *bias, double *const *bs);
/* The floor test's targets at p into v->y: the measured outputs plus p's input-noise bias,
 * low-passed at fc_hz; rand, bias as epsil_dxs_eiv_spread gives them. 0 or negative errno. */
int epsil_dxs_eiv_targets(epsil_dxs_eiv *v, epsil_dxs_prep *pp, const epsil_params *p,
                          const epsil_dxs_sim *nominal, epsil_dxs_sim *work, double fc_hz,
                          double *rand, double *bias);
/* p's residual over the whole run driven by realisation k (cached: the last spread's outputs
 * are p's). 0 or -1. */
int epsil_dxs_eiv_residual(epsil_dxs_eiv *v, epsil_dxs_prep *pp, const epsil_params *p, int k,
                           int cached, epsil_dxs_sim *work, double *const *res);

/* the channel a delay lags (-1: none) */
int epsil_dxs_delay_channel(const epsil_params *p);

/* Prediction of channel c at sample i: the simulated output, lagged by the model's delay. */
static inline double epsil_dxs_pred_at(const epsil_dxs_sim *o, int c, size_t i, int dch,
                                       double dsamp)
{
    if (c != dch)
        return o->y[c][i];
    double u = (double)i - dsamp;
    if (u <= 0.0)
        return o->y[c][0];
    size_t k = (size_t)u;
    double f = u - (double)k;
    if (k + 1 >= o->n)
        return o->y[c][o->n - 1];
    return o->y[c][k] * (1.0 - f) + o->y[c][k + 1] * f;
}

/* Noise-weighted cost over samples [i0, i1) with the given stride against the targets y (_on) or
 * pp->y; rmse per channel optional. */
double epsil_dxs_cost_on(const epsil_dxs_prep *pp, const double *const *y, const epsil_params *p,
                         const epsil_dxs_sim *o, size_t i0, size_t i1, int stride, double *rmse);
double epsil_dxs_cost(const epsil_dxs_prep *pp, const epsil_params *p, const epsil_dxs_sim *o,
                      size_t i0, size_t i1, int stride, double *rmse);

/* An effect's parameters in the fit space u (log for scale-like parameters): the plausible
 * bounds and sensitivity steps at p (some are relative to the model), the values, the model
 * with them set (clipped to the bounds), the values as reported (actual; deltas where the
 * name says so). */
void epsil_dxs_vars(int e, const epsil_params *p, const epsil_params *orig, epsil_dx_param *v);
void epsil_dxs_get(int e, const epsil_params *p, const epsil_params *orig, double *u);
void epsil_dxs_set(int e, const epsil_params *p, const epsil_params *orig, const double *u,
                   epsil_params *q);
void epsil_dxs_report(int e, const epsil_params *p, const epsil_params *orig, double *val);

/* A ringing run's cause from the spectra (diagnose_steering_ring.c): the one-parameter effect
 * that, set into P, makes the model ring on channel ch like the measured output near ring_hz.
 * 1 with f filled (basis spectrum, alternatives) and *u its value in the fit space, 2 when P
 * rings there itself, 0 when none does, negative errno. With spec (4 arrays of
 * EPSIL_DXS_RING_NBINS, or NULL) and a cause: the frequencies and the spectra in dB (the run's,
 * P's, with the cause) into spec, *nspec the bins up to three times the ring. */
#define EPSIL_DXS_RING_NBINS 513
int epsil_dxs_ring_match(epsil_dxs_prep *pp, epsil_dxs_sim *work, const epsil_params *P, int ch,
                         double ring_hz, epsil_diag_finding *f, double *u, double *const *spec,
                         size_t *nspec);

/* The fit part: samples [0, nfit) simulated at a step of `stride` samples. */
typedef struct epsil_dxs_fit {
    epsil_dxs_prep *pp;
    size_t nfit;
    int stride;
    epsil_dxs_sim base;            /* current model on the fit part */
    epsil_dxs_sim work;            /* scratch */
    double *r[EPSIL_DIAG_NCH];     /* current residual on the fit part */
    double *S[4][EPSIL_DIAG_NCH];  /* sensitivities scratch */
    double J0;
    double x_range;                /* rack travel on the fit part */
    epsil_error *err;
} epsil_dxs_fit;

int epsil_dxs_fit_alloc(epsil_dxs_fit *c, size_t n);
void epsil_dxs_fit_free(epsil_dxs_fit *c);
/* the current model: its fit-part simulation, cost J0 and residual */
int epsil_dxs_set_base(epsil_dxs_fit *c, const epsil_params *p);

/* Rank the effects not excluded at p (c's base at p; xsim the simulated rack position). */
void epsil_dxs_rank(epsil_dxs_fit *c, const epsil_params *p, const int *excluded,
                    const double *xsim, epsil_dx_cand *cands, int *ncand);
/* Fit candidate k on the fit part from p into q (cost J); c's base is left at p. */
void epsil_dxs_fit_candidate(epsil_dxs_fit *c, const epsil_dx_cand *k, const epsil_params *p,
                             epsil_params *q, double *J);
/* The one-parameter fit of effect e from p (bracket from the first-order step beta). */
void epsil_dxs_fit_1d(epsil_dxs_fit *c, int e, const epsil_params *p, double beta,
                      epsil_params *best, double *Jb);
/* effects a later round may refit alone: one parameter, and not the delay (its channel is a
 * discrete choice fitted with it) */
int epsil_dxs_refittable(int e);

#endif
