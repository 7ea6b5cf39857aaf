/* The actuator level's inside (not public), shared by its two halves: diagnose_actuator.c (the
 * catalogue, the run, the level's interface to the engine) and diagnose_actuator_fit.c (the
 * model prepared on a run, its fits). The model and the method: diagnose_actuator.c. */
#ifndef EPSIL_ANALYSIS_DIAGNOSE_ACTUATOR_H
#define EPSIL_ANALYSIS_DIAGNOSE_ACTUATOR_H

#include "analysis/diagnose_level.h"
#include "model/actuator.h"

extern const epsil_dx_effect epsil_dxa_effects[EPSIL_AFX_COUNT];

/* The model's parameters on a run */
typedef struct theta {
    double k, M, A, P;
    double c;       /* actuator friction scale (Fc, Fs, visc, quad together; 1 = the model's) */
    double z0[2];   /* initial bristle state per side (nuisance) */
} theta;

typedef struct prep {
    size_t n, i0, i1, nfit;
    double dt;
    double *s[2], *v[2], *a[2], *cur[2], *F[2], *eta[2];
    double *Ak[2], *Am[2], *rest[2], *Z[2];
    double *sw[2];         /* rod position, wide band (model nonlinearities) */
    double *vw[2];         /* rod speed, wide band (the friction's argument) */
    double *Ff[2], *dFf[2]; /* LP(-eta F_fric) at scale fr_c (z0 = 0) and its derivative in the scale */
    double fr_c;           /* scale the friction columns and Z hold (< 0: none yet) */
    epsil_actuator_model am; /* the model's actuator (nominal friction) */
    double *rip[2];        /* LP(eta sin(2 pi s_w / rip_P)): the ripple basis at rip_P */
    double rip_P;
    double *work;          /* n scratch */
    double fc, fw;         /* residual band, wide band */
    double sigma[2], wgt[2];
    double z_prior;        /* weight of the prior z0 = 0 (1 / (breakaway / sigma0)^2) */
    double span_m;
    theta th0;
    double *buf;
} prep;


enum { B_K = 1u << EPSIL_AFX_FORCE_CONSTANT, B_M = 1u << EPSIL_AFX_ACTUATOR_MASS,
       B_R = 1u << EPSIL_AFX_ACTUATOR_RIPPLE, B_F = 1u << EPSIL_AFX_ACTUATOR_FRICTION };


/* the model's load-cell force (band-filtered); the ripple basis must be cached at t->P */
static inline double epsil_dxa_predict(const prep *pp, int c, size_t i, const theta *t)
{
    double f = t->k * pp->Ak[c][i] + t->M * pp->Am[c][i] + pp->rest[c][i] + t->z0[c] * pp->Z[c][i] +
               pp->Ff[c][i] + (t->c - pp->fr_c) * pp->dFf[c][i]; /* exact: epsil_dxa_ensure() */
    if (t->A != 0.0)
        f += t->A * pp->rip[c][i];
    return f;
}

/* The run prepared for the model's prediction at band_hz (prep_free: also after a failure). */
int epsil_dxa_prep_run(prep *pp, const epsil_params *model, const epsil_dact_run *run,
                       const epsil_dact_options *opt, epsil_error *err);
void epsil_dxa_prep_free(prep *p);
/* the ripple and friction columns at t (cached) */
void epsil_dxa_ensure(prep *pp, const theta *t);
/* per-channel rmse over [a, b), the noise-weighted one on the fit part */
void epsil_dxa_rmse(prep *pp, const theta *t, size_t a, size_t b, double *rmse);
double epsil_dxa_fit_cost(prep *pp, const theta *t);
/* Linear least squares on the fit part for the effects in S (B_*), iterated in the friction
 * scale when S holds it: 0, or -1 when singular. */
int epsil_dxa_fit_gn(prep *pp, unsigned S, theta *t);
/* Fit the set S jointly (from the values in t0; effects outside S keep them): 0 or -1. */
int epsil_dxa_fit_set(prep *pp, unsigned S, const theta *t0, const epsil_dact_options *opt,
                      theta *out);
/* The best ripple period of the residual at t on [a, b): the share of the weighted residual
 * it explains, *Pbest and its amplitude *Abest. */
double epsil_dxa_ripple_scan(prep *pp, const theta *t, size_t a, size_t b, double Pmin,
                             double Pmax, double *Pbest, double *Abest);
/* every value within the catalogue's plausible range */
int epsil_dxa_theta_valid(const theta *t);
/* the extended model: P with the effects in S as t has them */
void epsil_dxa_set_extended(epsil_params *P, const theta *t, unsigned S);

#endif
