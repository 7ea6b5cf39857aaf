/* epsil diagnose, actuator level (DESIGN.md "Measured runs, simulation error and diagnose"):
 * the actuator model driven by a run's recorded drive currents and rod positions predicts what
 * each load cell measures; the residual's structure ranks the actuator catalogue
 * (actuator_mass, force_constant, actuator_ripple, actuator_friction), the candidates are fitted
 * on the first part
 * of the run and kept, greedily and up to three, when they cut the error on the held-out rest
 * significantly. Pure library (no file I/O) plus a generator of actuator-level test runs.
 *
 * Model, per side (thesis eq. 17, model/bench.h, all along the rod stroke s):
 *   M s'' = k_act i + A sin(2 pi s / P) - F_fric(s', z) - F_chain / eta - F_stop
 *   m_side q'' = F_chain - F_lc         (q: tie-rod end, p(s): rocker output)
 * solved for the load-cell force:
 *   F_lc = eta(s) (k_act i + A sin(2 pi s / P) - F_fric(s', z) - F_stop(s, s') - M s'') - m_side q''
 *   q'' = p(s)'' - F_lc'' / k_chain       (the chain deflection, F_chain ~ F_lc)
 * with eta, p of the rocker (eq. 1, model/rig.h), the LuGre-type actuator friction of
 * model/actuator.h integrated along the measured rod speed (its unknown initial state fitted
 * per side), the current averaged like the acceleration estimate over the drive's held command
 * ([actuator] current_tau_s), M = [actuator] mass_kg, k_act =
 * [actuator] k_act_N_per_A, A, P = [effects] actuator_ripple_*. The terms are formed at a wide
 * band (speeds and accelerations from the encoder position low-passed at >= 150 Hz), then each
 * passes one zero-phase low-pass at band_hz, like the measured load-cell force: the residual is
 * compared in the band 0..band_hz (noise floor from [sensors]: load cell, current, encoder
 * resolution through those filters). Findings map to the extended model as: actuator_mass ->
 * [actuator] mass_kg += delta_mass_kg (the rod's translating mass, both sides; the controller's
 * [controller] mass_eq_kg is left as it is and compared in the result), force_constant ->
 * [actuator] k_act_N_per_A, actuator_ripple -> [effects] actuator_ripple_amplitude_N/_period_m
 * (phase 0, as rig-sim applies it), actuator_friction (scale) -> [actuator] Fc_N, Fs_N,
 * visc_Ns_per_m, quad_Ns2_per_m2 each multiplied by scale (vs_m_per_s, sigma0, sigma1 kept), the
 * way rig-sim applies [truth] act_friction_scale (model/bench.c). The friction scale c enters the
 * bristle law nonlinearly (z' = v - sigma0 |v| z / (c g)): it is fitted by Gauss-Newton steps, each
 * a linear least squares on the friction force's derivative in c, the others staying linear.
 * actuator_friction is an extension of DESIGN.md's three actuator effects (thesis ch. 4: the
 * eq. 15 friction is the dominant feed-forward term). */
#ifndef EPSIL_ANALYSIS_DIAGNOSE_ACTUATOR_H
#define EPSIL_ANALYSIS_DIAGNOSE_ACTUATOR_H

#include <stddef.h>
#include <stdio.h>

#include "core/error.h"
#include "core/params.h"
#include "io/runfile.h"

/* Effect catalogue, actuator level. */
enum { EPSIL_AFX_ACTUATOR_MASS = 0, EPSIL_AFX_FORCE_CONSTANT, EPSIL_AFX_ACTUATOR_RIPPLE,
       EPSIL_AFX_ACTUATOR_FRICTION, EPSIL_AFX_COUNT };
const char *epsil_dact_effect_name(int effect);     /* "none" if unknown */
int epsil_dact_effect_from_name(const char *name);  /* -1 if unknown */

/* Channels: the two load cells. */
enum { EPSIL_DACT_LEFT = 0, EPSIL_DACT_RIGHT = 1, EPSIL_DACT_NCH = 2 };
extern const char *const epsil_dact_channel_names[EPSIL_DACT_NCH]; /* tierod_force_{left,right}_N */

/* Columns the actuator level needs (NULL-terminated). */
extern const char *const epsil_dact_required_columns[];

typedef struct epsil_dact_run {
    size_t n;
    const double *t_s;
    const double *current_A[EPSIL_DACT_NCH];      /* current_left_A, current_right_A */
    const double *act_pos_m[EPSIL_DACT_NCH];      /* act_pos_left_m, act_pos_right_m */
    const double *tierod_force_N[EPSIL_DACT_NCH]; /* tierod_force_left_N, tierod_force_right_N */
    const size_t *row_line; /* file line of each sample for messages (NULL: row numbers) */
    const char *source;     /* file name for messages (NULL: "run") */
} epsil_dact_run;

/* Views of a run table's actuator columns. A missing column is named (with a same-stem column
 * of another unit when there is one); a non-finite value names its column and line. */
int epsil_dact_run_from_table(const epsil_run_table *t, epsil_dact_run *run, epsil_error *err);
/* Finite values, strictly increasing uniform time (1 %), duration, plausible units for the
 * model (|i| within 1.5 x i_max + margin, |s| within 1.5 x stroke). */
int epsil_dact_run_check(const epsil_dact_run *run, const epsil_params *model,
                         double min_duration_s, epsil_error *err);

#define EPSIL_DACT_MAX_FINDINGS 3
#define EPSIL_DACT_MAX_PARAMS 2

typedef struct epsil_dact_finding {
    int effect;
    int nparams;
    const char *param_names[EPSIL_DACT_MAX_PARAMS];
    double params[EPSIL_DACT_MAX_PARAMS];    /* final joint fit of all findings */
    double rmse_heldout_before[EPSIL_DACT_NCH];
    double rmse_heldout_after[EPSIL_DACT_NCH];
    double gain_pct;                         /* cut of the noise-weighted held-out rmse */
} epsil_dact_finding;

typedef struct epsil_dact_options {
    double fit_fraction;   /* 0.6 */
    double min_gain_pct;   /* 10 */
    double min_excess;     /* held-out weighted rmse must exceed the noise floor by this (1.15) */
    int max_findings;      /* <= 3 */
    double band_hz;        /* residual band and derivative filter (40 Hz) */
    double min_duration_s; /* 5 */
    double period_min_m, period_max_m; /* ripple period search (1 mm .. 50 mm) */
    int keep_series;
    int verbose;
} epsil_dact_options;
void epsil_dact_options_default(epsil_dact_options *o);

enum { EPSIL_DACT_VAR_POS, EPSIL_DACT_VAR_SPEED, EPSIL_DACT_VAR_ACC, EPSIL_DACT_VAR_CURRENT,
       EPSIL_DACT_VAR_DIRECTION, EPSIL_DACT_VAR_PERIODIC, EPSIL_DACT_NVAR };
extern const char *const epsil_dact_var_names[EPSIL_DACT_NVAR];

typedef struct epsil_dact_structure {
    double rmse[EPSIL_DACT_NCH];
    double noise[EPSIL_DACT_NCH];
    double corr[EPSIL_DACT_NCH][EPSIL_DACT_NVAR]; /* periodic: |corr| with the best sin/cos of s */
    int top_var[EPSIL_DACT_NCH];
    double dominant_freq_hz[EPSIL_DACT_NCH];
    double lag_s[EPSIL_DACT_NCH];           /* lag of the measured force behind the model's */
    double periodic_period_m;               /* best position period of the residual (both sides) */
    double periodic_amplitude_N;
    char hint[160];                         /* what the structure suggests, in words */
} epsil_dact_structure;

typedef struct epsil_dact_rank {
    int effect;
    double explained; /* share of the fit-part weighted cost the effect alone explains */
} epsil_dact_rank;

typedef struct epsil_dact_result {
    double baseline_rmse[EPSIL_DACT_NCH];   /* whole run, in band */
    double baseline_rmse_raw[EPSIL_DACT_NCH]; /* whole run, unfiltered load cell vs model */
    double noise[EPSIL_DACT_NCH];
    double band_hz;
    int nfindings;
    epsil_dact_finding findings[EPSIL_DACT_MAX_FINDINGS];
    epsil_dact_rank rank[EPSIL_AFX_COUNT];
    int nrank;
    epsil_dact_structure before, after;
    epsil_params extended;   /* model + findings: complete parameter set */
    double controller_mass_eq_kg, model_mass_kg, found_mass_kg; /* inertia compensation check */
    size_t n_fit;
    /* keep_series (owned, n each): time, residual before/after per side, the variables */
    size_t n;
    double *t_s, *res_before[EPSIL_DACT_NCH], *res_after[EPSIL_DACT_NCH];
    double *pos_m[EPSIL_DACT_NCH], *vel_mps[EPSIL_DACT_NCH], *acc_mps2[EPSIL_DACT_NCH];
    double *cur_A[EPSIL_DACT_NCH];
} epsil_dact_result;

/* Diagnose `run` against `model` ([actuator], [effects] actuator_ripple_*, [rig], [sensors];
 * [truth] is not read: the model is what the run is compared against). Fills res (free with
 * epsil_dact_result_free). Returns 0 or negative errno, err naming the column/line/key. */
int epsil_diagnose_actuator(const epsil_params *model, const epsil_dact_run *run,
                            const epsil_dact_options *opt, epsil_dact_result *res,
                            epsil_error *err);
void epsil_dact_result_free(epsil_dact_result *res);
char *epsil_dact_result_json(const epsil_dact_result *res); /* {"level":"actuator",...}; free() */
void epsil_dact_result_print(const epsil_dact_result *res, FILE *f);

/* ---- generator of actuator-level runs ------------------------------------------------------
 * Truth = base + hidden effects (seeded magnitudes). The bench plant of model/bench.h (rockers,
 * chain, load cells, the real EPS driven by the steering robot) runs with the truth actuator;
 * the drives get open-loop currents from a vehicle-like law (preload + K x + c v per side, plus
 * a seeded current dither) computed with the base force constant; the rack follows a seeded
 * multisine or sweep. Sensors as rig-sim (appendix D): load cell noise, current noise, encoder
 * resolution, laser/angle/torque noise. */
enum { EPSIL_DACT_GEN_MULTISINE = 0, EPSIL_DACT_GEN_SWEEP = 1, EPSIL_DACT_GEN_NMAN = 2 };
#define EPSIL_DACT_GEN_RANDOM (-1)
#define EPSIL_DACT_GEN_NONE (-2)

typedef struct epsil_dact_gen_config {
    unsigned long seed;
    double duration_s;     /* 20 */
    int effect[2];         /* EPSIL_AFX_*, EPSIL_DACT_GEN_RANDOM or EPSIL_DACT_GEN_NONE */
    int manoeuvre;         /* EPSIL_DACT_GEN_* or EPSIL_DACT_GEN_RANDOM */
    int noise;             /* sensor noise and resolution (1) */
    int nsub;              /* plant sub-steps per 1 ms sample (10) */
} epsil_dact_gen_config;
void epsil_dact_gen_config_default(epsil_dact_gen_config *c);

typedef struct epsil_dact_gen_effect {
    int effect;
    int nparams;
    double params[EPSIL_DACT_MAX_PARAMS]; /* reporting convention of the findings */
} epsil_dact_gen_effect;

typedef struct epsil_dact_gen_run {
    epsil_run_table *table; /* the run (DESIGN.md columns), owned */
    epsil_dact_run run;     /* views into table */
    epsil_params truth;
    int neffects;
    epsil_dact_gen_effect effects[2];
    int manoeuvre;
} epsil_dact_gen_run;

int epsil_dact_gen_make(const epsil_params *base, const epsil_dact_gen_config *cfg,
                        epsil_dact_gen_run *out, epsil_error *err);
void epsil_dact_gen_free(epsil_dact_gen_run *g);
/* Relative error of finding parameter j vs the truth: mass, force constant and friction scale
 * relative to the truth's deviation from the base (delta; scale: from 1), ripple
 * amplitude/period relative to the value. */
double epsil_dact_param_error(const epsil_dact_gen_effect *truth, const epsil_params *base,
                              const epsil_dact_finding *f, int j);

#endif
