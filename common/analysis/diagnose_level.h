/* The inside of epsil diagnose (not public). A level (steering, actuator) is made of tables -
 * its catalogue (effects with parameters and plausible ranges, channels, the variables the
 * residual is correlated with), its structure-analysis and selection settings, its report
 * (diagnose_report.c) - and a solver behind one interface (epsil_dx_solver). The engine
 * (diagnose.c) runs the rounds over any level: residual structure, ranking, candidate fits,
 * held-out scores, greedy acceptance; the shared numerics (diagnose_fit.c: linear solve,
 * Gauss-Newton, golden section, period scan, weighted rmse) serve the levels' solvers. */
#ifndef EPSIL_ANALYSIS_DIAGNOSE_LEVEL_H
#define EPSIL_ANALYSIS_DIAGNOSE_LEVEL_H

#include <stddef.h>

#include "analysis/diagnose.h"

/* ---- the tables ---------------------------------------------------------------------------- */

typedef struct epsil_dx_param {
    const char *name; /* as reported */
    double lo, hi;    /* plausible range (steering: of the value fitted, log bounds where logsp;
                       * actuator: of the model value the finding sets) */
    double du;        /* steering: sensitivity step in the fit space */
    int logsp;        /* steering: the fit space is the log of the value */
} epsil_dx_param;

typedef struct epsil_dx_effect {
    const char *name;
    int np;
    epsil_dx_param p[EPSIL_DIAG_MAX_PARAMS];
} epsil_dx_effect;

/* A ranked candidate: the share of the fit-part cost the effect is predicted to explain and
 * what its fit starts from. */
typedef struct epsil_dx_cand {
    int effect;
    double explained;
    double step;     /* first-order step of the primary parameter in the fit space */
    int channel;     /* an effect on one channel (delay): which; -1 none */
    double period_m; /* a periodic effect: the scanned period */
} epsil_dx_cand;

/* What the structure analysis reads of a model's prediction (arrays the level owns). */
typedef struct epsil_dx_signals {
    size_t n, a, b;                                /* samples; scored on [a, b) */
    double dt;
    const double *t_s;                             /* time (kept with the series) */
    double *res[EPSIL_DIAG_NCH];                   /* measured - model, n each */
    const double *lag_y[EPSIL_DIAG_NCH];           /* the lag of lag_y behind lag_m */
    const double *lag_m[EPSIL_DIAG_NCH];
    const double *var[EPSIL_DIAG_NCH][EPSIL_DIAG_NVAR]; /* correlates (NULL: the level's own);
                                                    * the first EPSIL_DIAG_NPLOT are plotted */
    const double *sens_force[EPSIL_DIAG_NCH];      /* the model's response of each channel to a
                                                    * unit constant rack force, n each */
    const double *taken[EPSIL_DIAG_NCH];           /* the model's prediction less the model's as
                                                    * given (what the findings took), n each
                                                    * (both NULL: none; the unexplained verdict
                                                    * sets them from the solver's hidden_force) */
} epsil_dx_signals;

/* A level is made of these tables. */

typedef struct epsil_dx_catalogue {
    int neffects;
    const epsil_dx_effect *effects;
    const char *const *channels;
    const char *const *vars;
    const char *const *why;   /* per variable, what a residual correlating with it suggests,
                               * then what a lag does (NULL: no description) */
    int plot_channels;        /* the residual of the first this many channels is plotted
                               * against the variables */
} epsil_dx_catalogue;

typedef struct epsil_dx_analysis {
    double lag_max_s;         /* the lag is searched within +- this */
    double lag_coarse_dt;     /* at a finer step than this, every other lag */
    int lag_fixed_window;     /* every lag scored on one window (else each on its overlap) */
    double spectrum_block_s;  /* block means before the spectrum (0: none) */
    size_t spectrum_nf;       /* frequencies of the spectrum (0: every bin) */
    double spectrum_floor;    /* magnitude a dominant frequency must exceed */
} epsil_dx_analysis;

typedef struct epsil_dx_selection {
    double occam;             /* held-out log mean square each extra parameter must cut */
    double refit_gain_pct;    /* extra held-out gain for each earlier finding refitted */
    double min_explained;     /* candidates predicted to explain less are not fitted */
    int rank_once;            /* each effect alone ranked once before the rounds (else each
                               * round ranks at the model as it stands, and traces it) */
} epsil_dx_selection;

/* The solver interface (lv: the level's state; models are model_size bytes). */
typedef struct epsil_dx_solver {
    size_t model_size;
    /* Rank the effects not excluded at model m into c (any order): 0 or negative errno. */
    int (*rank)(void *lv, const void *m, const int *excluded, epsil_dx_cand *c, int *nc,
                epsil_error *err);
    /* Fit candidate k from the current model m into out (fit-part cost J): 0, or < 0 when it
     * leaves nothing to score. */
    int (*fit)(void *lv, const epsil_dx_cand *k, const void *m, void *out, double *J);
    /* Held-out rmse per channel of m (current: m is the model the rounds stand at). */
    int (*heldout)(void *lv, const void *m, int current, double *rmse);
    /* Optional: refit the earlier findings of res with effect e in m (from the current model
     * cur); J the fit-part cost, refitted[j] which findings moved. */
    void (*refit)(void *lv, const void *cur, const epsil_diag_result *res, int e, void *m,
                  double *J, int *refitted);
    /* Optional: before a later round, refit the findings standing in cur. */
    void (*polish)(void *lv, void *cur, epsil_diag_result *res);
    /* The parameters (and channel) of finding f as model m has them. */
    void (*report)(void *lv, const void *m, epsil_diag_finding *f);
    /* m, with effect e in, becomes the current model: 0 or negative errno. */
    int (*accept)(void *lv, int e, const void *m, epsil_error *err);
    /* The residual signals of m (the current model). */
    int (*signals)(void *lv, const void *m, epsil_dx_signals *s);
    /* Optional: what the level adds to the structure of m (before top_var is chosen). */
    void (*structure)(void *lv, const void *m, epsil_diag_structure *st);
    /* The closing figures and the extended model of m. */
    void (*finish)(void *lv, const void *m, epsil_diag_result *res);
    /* Verbose: the fit of k into m described (without the held-out part). */
    void (*describe)(void *lv, const epsil_dx_cand *k, const void *m, double J, char *buf,
                     size_t len);
    /* Optional: 1 when finding f's parameters lie inside the effect's plausible range, else 0
     * with why set (a fit that hits or leaves it is no finding: diagnose_unexplained.c). */
    int (*plausible)(void *lv, const epsil_diag_finding *f, epsil_diag_rejected *why);
    /* Optional, the unexplained verdict's hidden-force regressors over the whole run, per
     * channel into [c][0 .. n): the response of m (the current model) to a unit constant rack
     * force (sens), and m's prediction less the model's as given (taken). 0, or < 0: none. */
    int (*hidden_force)(void *lv, const void *m, double *const *sens, double *const *taken);
} epsil_dx_solver;

/* Optional hooks of a level whose model is driven by measured inputs (errors in variables). */
typedef struct epsil_dx_eiv {
    /* The held-out rmse per channel of m (the current model) once what the input sensors' noise
     * does to its prediction is taken out: what the floor test (min_excess) reads. 0, or < 0:
     * the plain held-out rmse stands. */
    int (*excess)(void *lv, const void *m, double *rmse);
    /* The residual of m over the whole run (as signals gives it) with the model driven by
     * realisation k of the input sensors' noise: 0, or < 0 when there is no realisation k. */
    int (*perturbed)(void *lv, const void *m, int k, double *const *res);
    /* What the input sensors' noise does to m's prediction over the whole run (the bias B(t),
     * low-passed as the floor test reads it) per channel into out[c][0 .. n): the residual
     * less it is what the model leaves (the unexplained verdict reads that). 0, or < 0: none. */
    int (*bias)(void *lv, const void *m, double *const *out);
} epsil_dx_eiv;

typedef struct epsil_dx_report epsil_dx_report; /* what the writer does differently (diagnose_report.c) */
extern const epsil_dx_report epsil_dx_report_steering, epsil_dx_report_actuator;

typedef struct epsil_dx_level {
    const char *name;  /* JSON "level" */
    const char *trace; /* prefix of the verbose lines */
    const epsil_dx_catalogue *cat;
    const epsil_dx_analysis *an;
    const epsil_dx_selection *sel;
    const epsil_dx_solver *sol;
    const epsil_dx_report *writer;
} epsil_dx_level;

extern const epsil_dx_level epsil_dx_steering, epsil_dx_actuator;
const epsil_dx_level *epsil_dx_level_of(int level);
/* The errors-in-variables hooks of level L (NULL: none). */
const epsil_dx_eiv *epsil_dx_eiv_of(const epsil_dx_level *L);

/* The rounds' settings, from the level's options. */
typedef struct epsil_dx_policy {
    double min_gain_pct, min_excess;
    int max_findings, max_candidates, keep_series, verbose;
} epsil_dx_policy;

/* res cleared for a diagnosis at level (EPSIL_DIAG_STEERING, EPSIL_DIAG_ACTUATOR). */
void epsil_dx_begin(epsil_diag_result *res, int level);
/* Diagnose with level L from its state lv and the model as given (model: model_size bytes,
 * left at the extended model). res: begun, baseline and noise set by the level. 0 or negative
 * errno. */
int epsil_dx_run(const epsil_dx_level *L, void *lv, const epsil_dx_policy *pol, void *model,
                 epsil_diag_result *res, epsil_error *err);

/* ---- what is left unexplained (diagnose_unexplained.c) -------------------------------------- */

/* The plausible range of the steering catalogue's parameters (reported convention, relative to
 * the model as given where the effect is): 1 inside, 0 with why set. */
int epsil_dxs_plausible(const epsil_params *model, const epsil_diag_finding *f,
                        epsil_diag_rejected *why);
/* The verdict on model m's final residual into res->unexplained (levels with a plausible
 * range only; res->n_fit set: the held-out part is scored). 0 or -ENOMEM. */
int epsil_dx_unexplained(const epsil_dx_level *L, void *lv, const void *m, epsil_diag_result *res);
/* A rejected fit recorded (one entry per effect, the latest kept). */
void epsil_dx_note_rejected(epsil_diag_result *res, const epsil_diag_rejected *why);

/* ---- shared numerics (diagnose_fit.c) ------------------------------------------------------ */

#define EPSIL_DX_MAXP 6

/* A x = b (n <= EPSIL_DX_MAXP) by elimination with partial pivoting, A and b kept: 0, or -1
 * when singular or the solution is not finite. */
int epsil_dx_solve(int n, const double A[][EPSIL_DX_MAXP], const double *b, double *x);
/* The same on a row-major A with the given row stride (n <= max(EPSIL_DX_CIQ, EPSIL_DX_MAXP));
 * rel_tol > 0: -1 also when a pivot falls below rel_tol times the largest diagonal (0: only a
 * vanishing pivot). */
int epsil_dx_solve_strided(int n, int stride, const double *A, const double *b, double *x, double rel_tol);

/* Gauss-Newton from the level's point: linearise gives the normal equations A x = g at the
 * point, trial the cost of the point x leads to (the level maps x: a step, or a value where the
 * model is linear in it), accept takes that trial point, done says it has converged. With
 * damping (lambda > 0, Levenberg-Marquardt) a trial is taken only when it lowers the cost (up
 * to 4 tries, the damping raised), and the fit stops at an iteration that finds none; without,
 * every step is taken. */
typedef struct epsil_dx_gn {
    int np, iters;
    double lambda;
    void *ctx;
    int (*linearise)(void *ctx, double A[][EPSIL_DX_MAXP], double *g);
    int (*trial)(void *ctx, const double *x, double *J);
    void (*accept)(void *ctx, double J);
    int (*done)(void *ctx); /* NULL: never */
} epsil_dx_gn;
/* J: the cost at the start, then at the end. 0, or -1 when a solve or a trial fails. */
int epsil_dx_gauss_newton(const epsil_dx_gn *p, double *J);

/* Golden-section minimum of f on [*a, *b] in n evaluations; [*a, *b] is left at the final
 * bracket, *fbest the least value; returns its abscissa. */
double epsil_dx_golden(double (*f)(void *ctx, double x), void *ctx, double *a, double *b, int n,
                       double *fbest);

/* Scan of a period: over a grid of periods P, the least-squares pair (a, b) of a sin + b cos
 * regressors (project: their normal equations at P) and the cost it explains, a b1 + b b2. */
typedef struct epsil_dx_scan {
    double pmin, pmax;
    int npts;      /* > 0: npts log-spaced periods; 0: P grows by P / (8 span) (at most 6000) */
    double span;
    double det_tol; /* normal equations with det <= det_tol A11 A22 are skipped */
    void *ctx;
    void (*project)(void *ctx, double P, double N[5]); /* A11, A12, A22, b1, b2 */
} epsil_dx_scan;
/* Returns the best explained cost (0: none); *P (left as given when none) and *amp its period
 * and amplitude hypot(a, b). */
double epsil_dx_scan_period(const epsil_dx_scan *s, double *P, double *amp);

/* sqrt(sum_c rmse_c^2 wgt_c / NCH): the rmse in units of the noise floor (wgt = 1 / noise^2). */
double epsil_dx_wrmse(const double *rmse, const double *wgt);

/* ---- identifiability (diagnose_ci.c) ------------------------------------------------------- */

#define EPSIL_DX_CIQ (EPSIL_DIAG_MAX_FINDINGS * EPSIL_DIAG_MAX_PARAMS)

/* The findings' 95 % intervals (ci_lo, ci_hi in the params' convention), their model values,
 * determined flags and needs texts, from the level's predictions of perturbed models near m,
 * the final (extended) model; m0 the model as given (model_size bytes each). Steering: first
 * up to two Gauss-Newton steps of all the findings' parameters to the optimum of the fit part's
 * cost at the full rate, each kept when that cost drops (m, the findings' values and
 * res->extended move with them; the held-out figures stay those of the rounds). The level's
 * current model is m again at the end. 0 or negative errno. */
int epsil_dx_intervals(const epsil_dx_level *L, void *lv, const void *m0, void *m,
                       epsil_diag_result *res, int verbose);
/* The manoeuvre that would determine effect (level EPSIL_DIAG_*), in words ("" if unknown). */
const char *epsil_dx_needs(int level, int effect);

/* The statistics behind the intervals, on given sensitivities and residuals. */
typedef struct epsil_dx_ci_data {
    int np;                                        /* parameters, <= EPSIL_DX_CIQ */
    size_t n;                                      /* samples (>= 64) */
    const double *S[EPSIL_DX_CIQ][EPSIL_DIAG_NCH]; /* d prediction / d u_k per channel (NULL: 0) */
    const double *r[EPSIL_DIAG_NCH];               /* residual at the estimate (NULL: unused) */
    double w[EPSIL_DIAG_NCH];                      /* channel weights (1 / noise floor^2) */
    int nboot;                                     /* bootstrap replicates (0: none) */
    unsigned long seed;
} epsil_dx_ci_data;

typedef struct epsil_dx_ci_stats {
    double A[EPSIL_DX_CIQ][EPSIL_DX_CIQ]; /* sum_c w_c sum_i S_k S_l */
    double se[EPSIL_DX_CIQ];   /* sandwich standard error A^-1 B A^-1 (INFINITY: A singular) */
    double inflation[EPSIL_DX_CIQ]; /* its variance / the white noise-floor figure (A^-1)_kk */
    double boot_lo[EPSIL_DX_CIQ], boot_hi[EPSIL_DX_CIQ]; /* bootstrap 95 % about the estimate */
    double step[EPSIL_DX_CIQ]; /* Gauss-Newton step from the estimate to the residual's optimum */
    size_t block;              /* block length in samples */
} epsil_dx_ci_stats;

/* Standard errors (Gauss-Newton sandwich with the score's block covariance) and the moving-block
 * bootstrap's 95 % offsets. 0, -EINVAL (np or n out of range) or -ENOMEM. */
int epsil_dx_ci_stats_of(const epsil_dx_ci_data *d, epsil_dx_ci_stats *st);

/* ---- shared run checks (diagnose.c) -------------------------------------------------------- */

/* One column of a run to check: finite everywhere, |v| <= lim where lim > 0 (hint: the likely
 * unit mix-up). Columns of one group are checked row by row together, groups in order. */
typedef struct epsil_dx_column {
    const char *name;
    const double *v;
    double lim;
    const char *hint;
    int group;
} epsil_dx_column;

typedef struct epsil_dx_runcheck {
    size_t n;
    const epsil_dx_column *cols;
    int ncols;
    /* where sample i of column `name` is, for messages ("column 'x', line 5") */
    void (*place)(const void *run, const char *name, size_t i, char *buf, size_t len);
    const void *run;
    const char *nan_text, *inf_text; /* after the place of a value that is not finite */
    double min_duration_s, max_step_s;
    const char *who;                 /* "diagnose needs", in the duration message */
    const char *max_step_text;       /* "at most 0.01 s" */
} epsil_dx_runcheck;
/* Finite values, the limits, strictly increasing uniform time (1 %), the duration and the step
 * (n >= 2). 0 or -EINVAL naming the column and place. */
int epsil_dx_check_run(const epsil_dx_runcheck *c, const double *t_s, epsil_error *err);
/* The first part alone: finite values and the limits. */
int epsil_dx_check_values(const epsil_dx_runcheck *c, epsil_error *err);

/* A required column absent from t: named, with a same-stem column of another unit when there is
 * one; unit_note and missing_note follow the standard texts. Returns -EINVAL. */
int epsil_dx_missing_column(const epsil_run_table *t, const char *name, const char *unit_note,
                            const char *missing_note, epsil_error *err);

#endif
