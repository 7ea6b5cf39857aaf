/* epsil diagnose, steering level (DESIGN.md "Measured runs, simulation error and diagnose"):
 * simulate the steering model driven by a run's inputs (th1, tie-rod forces, speed -> T_sw, x),
 * analyse the residual's structure, rank the catalogue's effects, fit the plausible ones on the
 * first part of the run, keep those whose gain on the held-out rest is significant (greedy, up
 * to three), and say what stays unexplained. Pure library: run in, findings out, no file I/O. */
#ifndef EPSIL_ANALYSIS_DIAGNOSE_H
#define EPSIL_ANALYSIS_DIAGNOSE_H

#include <stddef.h>
#include <stdio.h>

#include "core/error.h"
#include "core/params.h"
#include "io/runfile.h"

/* Effect catalogue, steering level (the order is the catalogue's). */
typedef enum epsil_diag_effect {
    EPSIL_FX_ASSIST_LAG = 0,
    EPSIL_FX_ASSIST_GAIN,
    EPSIL_FX_RACK_INERTIA,
    EPSIL_FX_COLUMN_INERTIA,
    EPSIL_FX_COULOMB_FRICTION,
    EPSIL_FX_STICTION,
    EPSIL_FX_LOAD_FRICTION,
    EPSIL_FX_POSITION_RIPPLE,
    EPSIL_FX_TORSION_STIFFNESS,
    EPSIL_FX_BACKLASH,
    EPSIL_FX_DELAY,
    EPSIL_FX_PRESLIDING,
    EPSIL_FX_DIRECTION_ASYMMETRY,
    EPSIL_FX_FRICTION_SCALE,  /* the EPS's friction as a whole: rack Fc, Fs, sigma2, column Tc */
    EPSIL_FX_INERTIA_SCALE,   /* the EPS's inertia as a whole: I1 and I2 */
    EPSIL_FX_COUNT
} epsil_diag_effect;

const char *epsil_diag_effect_name(int effect);
int epsil_diag_effect_from_name(const char *name); /* -1 if unknown */

/* Output channels compared at the steering level. */
enum { EPSIL_DIAG_CH_TORQUE = 0, EPSIL_DIAG_CH_RACK = 1, EPSIL_DIAG_NCH = 2 };
extern const char *const epsil_diag_channel_names[EPSIL_DIAG_NCH]; /* sw_torque_Nm, rack_pos_m */

/* A run as column arrays (n samples, uniform step). Perp columns may be NULL (F_perp = 0). */
typedef struct epsil_diag_run {
    size_t n;
    const double *t_s;
    const double *sw_angle_rad, *sw_torque_Nm, *rack_pos_m;
    const double *tierod_force_left_N, *tierod_force_right_N, *vehicle_speed_mps;
    const double *tierod_perp_left_N, *tierod_perp_right_N;
    const size_t *row_line; /* file line of each sample for messages (NULL: sample indices) */
} epsil_diag_run;

/* The run format's steering-level columns of a table (DESIGN.md): a missing or misnamed column
 * (wrong unit suffix) is an error naming it; then epsil_run_check. The run points into t. */
int epsil_diag_run_from_table(const epsil_run_table *t, epsil_diag_run *r, epsil_error *err);

/* Validate: finite values (names column and line/sample), strictly increasing uniform time
 * (within 1 %), at least min_duration_s long. Returns 0 or negative errno. */
int epsil_diag_run_check(const epsil_diag_run *run, double min_duration_s, epsil_error *err);

#define EPSIL_DIAG_MAX_FINDINGS 3
#define EPSIL_DIAG_MAX_PARAMS 3

typedef struct epsil_diag_finding {
    int effect;                          /* epsil_diag_effect */
    int nparams;
    const char *param_names[EPSIL_DIAG_MAX_PARAMS];
    double params[EPSIL_DIAG_MAX_PARAMS];
    char channel[32];                    /* delay only: the lagging channel */
    double rmse_heldout_before[EPSIL_DIAG_NCH];
    double rmse_heldout_after[EPSIL_DIAG_NCH];
    double gain_pct;                     /* cut of the noise-weighted held-out RMSE */
} epsil_diag_finding;

typedef struct epsil_diag_options {
    double fit_fraction;     /* first part used for fitting (0.6) */
    double min_gain_pct;     /* held-out cut needed to accept a finding (10) */
    double min_excess;       /* weighted held-out RMSE before must exceed the noise floor by this factor (1.15) */
    int max_findings;        /* <= EPSIL_DIAG_MAX_FINDINGS (3) */
    int max_candidates;      /* candidates fitted per round (6) */
    int nsub;                /* friction sub-steps of the final simulations (10 per 1 ms) */
    int fit_decimation;      /* fit simulations use a step of this many samples (1: none) */
    double min_duration_s;   /* shortest accepted run (5) */
    int keep_series;         /* keep residual series in the result (for plots) */
    double angle_cutoff_hz;  /* zero-phase low-pass of the wheel angle (0: 10 Hz) */
    double force_cutoff_hz;  /* zero-phase low-pass of the tie-rod forces (0: 60 Hz) */
    int verbose;             /* progress on stderr */
} epsil_diag_options;

void epsil_diag_options_default(epsil_diag_options *o);

/* One ranking entry: the effect's Gauss-Newton predicted share of the fit-part residual. */
typedef struct epsil_diag_rank {
    int effect;
    double explained;        /* predicted drop of the weighted cost, fraction of the cost */
} epsil_diag_rank;

/* Correlation of the residual with the run's variables. */
enum { EPSIL_DIAG_VAR_POS, EPSIL_DIAG_VAR_SPEED, EPSIL_DIAG_VAR_ACC, EPSIL_DIAG_VAR_FORCE,
       EPSIL_DIAG_VAR_DIRECTION, EPSIL_DIAG_VAR_TORQUE_RATE, EPSIL_DIAG_NVAR };
extern const char *const epsil_diag_var_names[EPSIL_DIAG_NVAR];

typedef struct epsil_diag_structure {
    double rmse[EPSIL_DIAG_NCH];
    double noise[EPSIL_DIAG_NCH];          /* noise floor of each channel ([sensors]) */
    double corr[EPSIL_DIAG_NCH][EPSIL_DIAG_NVAR];
    double dominant_freq_hz[EPSIL_DIAG_NCH];
    double lag_s[EPSIL_DIAG_NCH];          /* lag of measured behind simulated (cross-correlation) */
    int top_var[EPSIL_DIAG_NCH];
} epsil_diag_structure;

typedef struct epsil_diag_result {
    double baseline_rmse[EPSIL_DIAG_NCH];  /* whole run, model as given */
    double noise[EPSIL_DIAG_NCH];
    int nfindings;
    epsil_diag_finding findings[EPSIL_DIAG_MAX_FINDINGS];
    epsil_diag_structure before, after;    /* residual structure, whole run */
    epsil_diag_rank rank[EPSIL_FX_COUNT];  /* first round's ranking, best first */
    int nrank;
    epsil_params extended;                 /* model + findings: complete parameter set */
    int nsims;                             /* simulations run (cost) */
    size_t n_fit;                          /* samples of the fit part */
    double angle_cutoff_hz, force_cutoff_hz; /* input low-passes used */
    /* keep_series: residual before/after per channel and the variables (n each, owned) */
    size_t n;
    double *res_before[EPSIL_DIAG_NCH], *res_after[EPSIL_DIAG_NCH];
    double *t_s, *x_m, *v_mps, *a_mps2, *F_rack_N;
} epsil_diag_result;

/* Diagnose `run` against `model` at the steering level. Fills res (free with
 * epsil_diag_result_free). Returns 0, or negative errno with err naming the column/key. */
int epsil_diagnose_steering(const epsil_params *model, const epsil_diag_run *run,
                            const epsil_diag_options *opt, epsil_diag_result *res,
                            epsil_error *err);
void epsil_diag_result_free(epsil_diag_result *res);

/* JSON per DESIGN.md (cJSON text, caller frees with free()). */
char *epsil_diag_result_json(const epsil_diag_result *res);
/* Human summary. */
void epsil_diag_result_print(const epsil_diag_result *res, FILE *f);

/* Pearson correlation of a and b on [i0, i1) (0 when either is constant), shared by both
 * levels. */
double epsil_diag_corr(const double *a, const double *b, size_t i0, size_t i1);

/* Spectrum helper used for the report: magnitude of the DFT of x (n samples, step dt) at
 * nf frequencies from 0 to the Nyquist limit, mean removed. freq/mag hold nf values. */
void epsil_diag_spectrum(const double *x, size_t n, double dt_s, size_t nf, double *freq_hz,
                         double *mag);

#endif
