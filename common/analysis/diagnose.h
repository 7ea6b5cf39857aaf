/* epsil diagnose (docs/design.md "Measured runs, simulation error and diagnose"): what a model gets
 * wrong on a measured run, the cause from a catalogue of effects, and the gain. One engine, two
 * levels:
 *  - steering: the steering model driven by the run's inputs (th1, tie-rod forces, speed) predicts
 *    T_sw and x (diagnose_steering.c);
 *  - actuator: the actuator model driven by the recorded drive currents and rod positions
 *    predicts what each load cell measures (diagnose_actuator.c).
 * At each level the residual's structure ranks the catalogue, the plausible effects are fitted
 * on the first part of the run and kept, greedily and up to three, when they cut the
 * noise-weighted error on the held-out rest significantly; what stays unexplained is described.
 * Pure library: run in, findings out; the writers at the end put a result into files. */
#ifndef EPSIL_ANALYSIS_DIAGNOSE_H
#define EPSIL_ANALYSIS_DIAGNOSE_H

#include <stddef.h>
#include <stdio.h>

#include "core/error.h"
#include "core/params.h"
#include "io/runfile.h"

/* ---- what both levels give ---------------------------------------------------------------- */

enum { EPSIL_DIAG_STEERING = 0, EPSIL_DIAG_ACTUATOR = 1 }; /* levels */

#define EPSIL_DIAG_NCH 2          /* channels compared, at either level */
#define EPSIL_DIAG_NVAR 6         /* variables the residual is correlated with */
#define EPSIL_DIAG_NPLOT 4        /* of them, plotted against the residual */
#define EPSIL_DIAG_MAX_EFFECTS 24 /* room above the larger catalogue */
#define EPSIL_DIAG_MAX_FINDINGS 3
#define EPSIL_DIAG_MAX_PARAMS 3
#define EPSIL_DIAG_MAX_ALT 2

typedef struct epsil_diag_finding {
    int effect;                          /* index in the level's catalogue */
    int nparams;
    const char *param_names[EPSIL_DIAG_MAX_PARAMS];
    double params[EPSIL_DIAG_MAX_PARAMS];
    char channel[32];                    /* an effect on one channel (delay): which, else "" */
    double rmse_heldout_before[EPSIL_DIAG_NCH];
    double rmse_heldout_after[EPSIL_DIAG_NCH];
    double gain_pct;                     /* cut of the noise-weighted held-out rmse */
    /* identifiability (diagnose_ci.c): 95 % interval of each parameter (params' units), the
     * primary parameter as the model has it; not determined when its interval holds that value,
     * needs: the manoeuvre that would determine it (NULL: no intervals computed) */
    double ci_lo[EPSIL_DIAG_MAX_PARAMS], ci_hi[EPSIL_DIAG_MAX_PARAMS];
    double model_value;
    int determined;
    const char *needs;
    /* candidates the held-out part does not tell apart from this one (their held-out scores
     * within one parameter's Occam charge, as many parameters, plausible): effect, primary
     * parameter (reported convention), held-out gain */
    int nalt;
    int alt_effect[EPSIL_DIAG_MAX_ALT];
    double alt_param[EPSIL_DIAG_MAX_ALT];
    double alt_gain_pct[EPSIL_DIAG_MAX_ALT];
    /* what the fit compared: the outputs over time, or (a ringing run, steering level) their
     * spectra, gain_pct then the cut of the log-spectral distance, ring_hz where the model
     * with the finding rings, the interval from the spectral distance */
    int basis;
    double ring_hz;
} epsil_diag_finding;

#define EPSIL_DIAG_BASIS_TIME 0
#define EPSIL_DIAG_BASIS_SPECTRUM 1

/* One ranking entry: the share of the fit-part cost the effect is predicted to explain. */
typedef struct epsil_diag_rank {
    int effect;
    double explained;
} epsil_diag_rank;

typedef struct epsil_diag_structure {
    double rmse[EPSIL_DIAG_NCH];
    double noise[EPSIL_DIAG_NCH];          /* noise floor of each channel ([sensors]) */
    double corr[EPSIL_DIAG_NCH][EPSIL_DIAG_NVAR];
    int top_var[EPSIL_DIAG_NCH];
    double dominant_freq_hz[EPSIL_DIAG_NCH];
    double lag_s[EPSIL_DIAG_NCH];          /* lag of the measured channel behind the model */
    double periodic_period_m;              /* actuator: best rod-position period of the residual */
    double periodic_amplitude_N;
    char hint[160];                        /* actuator: what the structure suggests, in words */
} epsil_diag_structure;

/* What no catalogue effect explains (diagnose_unexplained.c), on the held-out part of the final
 * residual: the verdict and the residual's signature per channel against the regressors
 * epsil_diag_sig_names (position, speed, force, the channel's own model output, |v| v, the
 * direction of motion, the direction times |force|, time, the rate of the channel's model
 * output; then a hidden rack force as the channel sees it: the model's response of the channel
 * to a unit rack force times position, speed, |v| v and the direction of motion). */
#define EPSIL_DIAG_NSIG 13
enum { EPSIL_DIAG_SIG_POS, EPSIL_DIAG_SIG_SPEED, EPSIL_DIAG_SIG_FORCE, EPSIL_DIAG_SIG_OUTPUT,
       EPSIL_DIAG_SIG_SPEED_SQ, EPSIL_DIAG_SIG_DIRECTION, EPSIL_DIAG_SIG_DIRECTION_LOAD,
       EPSIL_DIAG_SIG_TIME, EPSIL_DIAG_SIG_OUTPUT_RATE, EPSIL_DIAG_SIG_HF_POS,
       EPSIL_DIAG_SIG_HF_SPEED, EPSIL_DIAG_SIG_HF_SPEED_SQ, EPSIL_DIAG_SIG_HF_DIRECTION };
#define EPSIL_DIAG_NSIG_MOTION 9 /* the first ones: the joint test of r2 (the rest: hidden_*) */
extern const char *const epsil_diag_sig_names[EPSIL_DIAG_NSIG];
#define EPSIL_DIAG_MAX_REJECTED 8

typedef struct epsil_diag_signature {
    double rmse, excess;        /* held-out rmse, and over the noise floor */
    double band_cut_hz;         /* the structure band: below this (zero-phase low-pass) */
    double band_excess;         /* rms in the band over what white noise at the floor leaves there */
    double peak_hz, band_lo_hz, band_hi_hz; /* in-band spectrum: peak, 25 % and 75 % of the power */
    double drift_share;         /* share of the in-band power below 0.05 Hz (offset, drift) */
    double coef[EPSIL_DIAG_NSIG];  /* least-squares slope of the in-band residual on each alone */
    double corr[EPSIL_DIAG_NSIG];  /* its correlation with each */
    double phase_deg[EPSIL_DIAG_NSIG]; /* phase of the residual against each at peak_hz (lead +) */
    double loop_pos, loop_speed;   /* hysteresis: sum r dx / sum |dx| (half the loop's height, in
                                    * channel units), the same against the speed */
    double loop_pos_norm, loop_speed_norm; /* over the in-band rms */
    double friction_part, damping_part; /* r = a sign(v) + b |v| v fitted: the rms of each part
                                    * (signed as a, b): a friction or a damping law? */
    double r2;                     /* share of the in-band variance the regressors explain jointly */
    double structured_excess;      /* band_excess x sqrt(r2): the explained part over white noise's */
    int follows;                   /* the regressor it follows best (|corr|, of the first
                                    * EPSIL_DIAG_NSIG_MOTION) */
    /* a hidden rack force: the share of the in-band variance the hidden_force regressors
     * explain beyond what the findings took (the final model's prediction less the model's as
     * given: a catalogue effect bent to stand in for the force), its part over white noise's
     * (as structured_excess), the law that explains most of it (EPSIL_DIAG_SIG_HF_*) and its
     * coefficient fitted with the findings' part (HF_POS: N/m, a spring's k) */
    double r2_hidden, hidden_excess, hidden_coef;
    int hidden_law;
} epsil_diag_signature;

/* A fit left out because its parameter hit or left the effect's plausible range. */
typedef struct epsil_diag_rejected {
    int effect, param;
    double value, lo, hi;
} epsil_diag_rejected;

typedef struct epsil_diag_unexplained {
    int assessed;            /* the level gives a verdict (steering) */
    int significant;         /* structure no catalogue effect explains is left */
    int channel;             /* the channel it is on (the more structured one) */
    double excess;           /* noise-weighted held-out rmse over the floor */
    double band_excess;      /* the larger channel's band_excess */
    epsil_diag_signature sig[EPSIL_DIAG_NCH];
    int nrejected;
    epsil_diag_rejected rejected[EPSIL_DIAG_MAX_REJECTED];
    /* an oscillation above the manoeuvres' band the model does not make (a loop ringing):
     * channel (-1: none), frequency, its rms and its share of what is left over the noise */
    int ring_channel;
    double ring_hz, ring_rms, ring_share;
    /* the one-parameter catalogue effect whose spectrum matches the ring (the first finding,
     * basis spectrum; -1: none), whether the model rings there itself, and whether the
     * signatures alone flag what is left */
    int ring_effect;
    int ring_in_model;       /* the model as given rings there too (phases apart) */
    int flagged_signature;
    char hint[320];          /* the signature in plain words */
} epsil_diag_unexplained;

typedef struct epsil_diag_result {
    int level;                             /* EPSIL_DIAG_STEERING or EPSIL_DIAG_ACTUATOR */
    double baseline_rmse[EPSIL_DIAG_NCH];  /* whole run (actuator: in band), model as given */
    double baseline_rmse_raw[EPSIL_DIAG_NCH]; /* actuator: unfiltered load cell vs the model */
    double noise[EPSIL_DIAG_NCH];
    int nfindings;
    epsil_diag_finding findings[EPSIL_DIAG_MAX_FINDINGS];
    epsil_diag_rank rank[EPSIL_DIAG_MAX_EFFECTS]; /* first round's ranking, best first */
    int nrank;
    epsil_diag_structure before, after;    /* residual structure, whole run */
    epsil_params extended;                 /* model + findings: complete parameter set */
    size_t n_fit;                          /* samples of the fit part */
    int nsims;                             /* steering: simulations run (cost) */
    double angle_cutoff_hz, force_cutoff_hz; /* steering: input low-passes used */
    double band_hz;                        /* actuator: residual band */
    double controller_mass_eq_kg, model_mass_kg, found_mass_kg; /* actuator: inertia
                                            * compensation check (found: NaN without a mass) */
    /* keep_series (owned, n each): time, residual before/after per channel, and per channel
     * the variables the level plots the residual against (NULL where it plots none) */
    size_t n;
    double *t_s, *res_before[EPSIL_DIAG_NCH], *res_after[EPSIL_DIAG_NCH];
    double *plot_var[EPSIL_DIAG_NCH][EPSIL_DIAG_NPLOT];
    /* keep_series and a ringing run whose cause the spectra name (steering): the ring channel's
     * Welch spectra in dB from 0 to three times the ring, ring_nf bins (owned): the run's, the
     * model as given's, the model with the cause's */
    size_t ring_nf;
    double *ring_f_hz, *ring_psd_db[3];
    epsil_diag_unexplained unexplained;    /* the verdict on what is left (steering level) */
} epsil_diag_result;

void epsil_diag_result_free(epsil_diag_result *res);
/* JSON per docs/design.md ({"level": ..., "baseline", "findings", "unexplained", "ranking"}; cJSON
 * text, the caller frees it with free()). */
char *epsil_diag_result_json(const epsil_diag_result *res);
/* Human summary. */
void epsil_diag_result_print(const epsil_diag_result *res, FILE *f);
/* Share of the noise-weighted held-out rmse all findings cut (0 without findings). */
double epsil_diag_result_cut_pct(const epsil_diag_result *res);

/* The result's files: the JSON, the extended model (complete parameter file), PNG plots
 * (residual before/after per channel, residual vs the level's variables, spectrum) in dir, a
 * markdown report linking them (plots: their directory or NULL). 0 or negative errno. */
int epsil_diag_write_json(const epsil_diag_result *res, const char *path, epsil_error *err);
int epsil_diag_write_extended(const epsil_diag_result *res, const char *path, epsil_error *err);
int epsil_diag_write_plots(const epsil_diag_result *res, const char *dir, epsil_error *err);
int epsil_diag_write_report(const epsil_diag_result *res, const char *run, const char *model,
                            const char *plots, const char *path, epsil_error *err);
/* The extended model's default path next to the JSON: NAME.json -> NAME.params.ini. */
void epsil_diag_default_params_path(const char *json_path, char *buf, size_t len);

/* Pearson correlation of a and b on [i0, i1) (0 when either is constant). */
double epsil_diag_corr(const double *a, const double *b, size_t i0, size_t i1);
/* Magnitude of the DFT of x (n samples, step dt, mean removed, Hann window: the amplitude of a
 * sine) at nf frequencies from 0 to the Nyquist limit into freq_hz/mag. */
void epsil_diag_spectrum(const double *x, size_t n, double dt_s, size_t nf, double *freq_hz,
                         double *mag);

/* ---- steering level ------------------------------------------------------------------------ */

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
    EPSIL_FX_ACTIVE_DAMPING,  /* the EPS controller's active damping on the pinion speed ([assist] damping_Nms_per_rad) */
    EPSIL_FX_ACTIVE_RETURN,   /* the EPS controller's active return towards centre ([assist] return_Nm_per_rad) */
    EPSIL_FX_RACK_VISCOUS_DAMPING, /* extra viscous rack damping ([effects] rack_damping_Ns_per_m) */
    EPSIL_FX_TORQUE_SENSOR_GAIN,   /* the torque sensor's gain ([effects] torque_sensor_gain) */
    EPSIL_FX_COUNT
} epsil_diag_effect;

const char *epsil_diag_effect_name(int effect);    /* "none" if unknown */
/* Steering effects the level's signals cannot tell apart: the EPS's active damping on the pinion
 * speed (d, N m s/rad) and a viscous rack damping (c, N s/m) are one law at the rack,
 * d = d_model + c rp^2. 1 when a and b are such a pair (or equal); *vb = b's parameter that a's
 * value va amounts to, for `model`. */
int epsil_diag_equivalent(const epsil_params *model, int a, double va, int b, double *vb);
int epsil_diag_effect_from_name(const char *name); /* -1 if unknown */

/* Output channels compared at the steering level. */
enum { EPSIL_DIAG_CH_TORQUE = 0, EPSIL_DIAG_CH_RACK = 1 };
extern const char *const epsil_diag_channel_names[EPSIL_DIAG_NCH]; /* sw_torque_Nm, rack_pos_m */

enum { EPSIL_DIAG_VAR_POS, EPSIL_DIAG_VAR_SPEED, EPSIL_DIAG_VAR_ACC, EPSIL_DIAG_VAR_FORCE,
       EPSIL_DIAG_VAR_DIRECTION, EPSIL_DIAG_VAR_TORQUE_RATE };
extern const char *const epsil_diag_var_names[EPSIL_DIAG_NVAR];

/* A run as column arrays (n samples, uniform step). Perp columns may be NULL (F_perp = 0). */
typedef struct epsil_diag_run {
    size_t n;
    const double *t_s;
    const double *sw_angle_rad, *sw_torque_Nm, *rack_pos_m;
    const double *tierod_force_left_N, *tierod_force_right_N, *vehicle_speed_mps;
    const double *tierod_perp_left_N, *tierod_perp_right_N;
    const size_t *row_line; /* file line of each sample for messages (NULL: sample indices) */
} epsil_diag_run;

/* The run format's steering-level columns of a table (docs/design.md): a missing or misnamed column
 * (wrong unit suffix) is an error naming it; then epsil_run_check. The run points into t. */
int epsil_diag_run_from_table(const epsil_run_table *t, epsil_diag_run *r, epsil_error *err);

/* Validate: finite values (names column and line/sample), strictly increasing uniform time
 * (within 1 %), at least min_duration_s long. Returns 0 or negative errno. */
int epsil_diag_run_check(const epsil_diag_run *run, double min_duration_s, epsil_error *err);

typedef struct epsil_diag_options {
    double fit_fraction;     /* first part used for fitting (0.6) */
    double min_gain_pct;     /* held-out cut needed to accept a finding (10) */
    double min_excess;       /* weighted held-out RMSE before must exceed the noise floor by this (1.15) */
    int max_findings;        /* <= EPSIL_DIAG_MAX_FINDINGS (3) */
    int max_candidates;      /* candidates fitted per round (6) */
    int nsub;                /* friction sub-steps of the final simulations (10 per 1 ms) */
    int fit_decimation;      /* fit simulations use a step of this many samples (1: none) */
    double min_duration_s;   /* shortest accepted run (5) */
    int keep_series;         /* keep residual series in the result (for plots) */
    double angle_cutoff_hz;  /* zero-phase low-pass of the wheel angle (0: 10 Hz) */
    double force_cutoff_hz;  /* zero-phase low-pass of the tie-rod forces (0: an octave above
                              * the record's band over the load cells' noise, 10-60 Hz) */
    int verbose;             /* progress on stderr */
} epsil_diag_options;

void epsil_diag_options_default(epsil_diag_options *o);

/* Diagnose `run` against `model` at the steering level. Fills res (free with
 * epsil_diag_result_free). Returns 0, or negative errno with err naming the column/key. */
int epsil_diagnose_steering(const epsil_params *model, const epsil_diag_run *run,
                            const epsil_diag_options *opt, epsil_diag_result *res,
                            epsil_error *err);

/* ---- actuator level ------------------------------------------------------------------------ */

/* Effect catalogue, actuator level (actuator_friction: an extension of docs/design.md's three
 * actuator effects, thesis ch. 4: the eq. 15 friction is the dominant feed-forward term). */
enum { EPSIL_AFX_ACTUATOR_MASS = 0, EPSIL_AFX_FORCE_CONSTANT, EPSIL_AFX_ACTUATOR_RIPPLE,
       EPSIL_AFX_ACTUATOR_FRICTION, EPSIL_AFX_COUNT };
const char *epsil_dact_effect_name(int effect);     /* "none" if unknown */
int epsil_dact_effect_from_name(const char *name);  /* -1 if unknown */

/* Channels: the two load cells. */
enum { EPSIL_DACT_LEFT = 0, EPSIL_DACT_RIGHT = 1, EPSIL_DACT_NCH = EPSIL_DIAG_NCH };
extern const char *const epsil_dact_channel_names[EPSIL_DIAG_NCH]; /* tierod_force_{left,right}_N */

enum { EPSIL_DACT_VAR_POS, EPSIL_DACT_VAR_SPEED, EPSIL_DACT_VAR_ACC, EPSIL_DACT_VAR_CURRENT,
       EPSIL_DACT_VAR_DIRECTION, EPSIL_DACT_VAR_PERIODIC }; /* periodic: |corr| with the best
                                                             * sin/cos of the rod position */
extern const char *const epsil_dact_var_names[EPSIL_DIAG_NVAR];

/* Columns the actuator level needs (NULL-terminated). */
extern const char *const epsil_dact_required_columns[];

typedef struct epsil_dact_run {
    size_t n;
    const double *t_s;
    const double *current_A[EPSIL_DIAG_NCH];      /* current_left_A, current_right_A */
    const double *act_pos_m[EPSIL_DIAG_NCH];      /* act_pos_left_m, act_pos_right_m */
    const double *tierod_force_N[EPSIL_DIAG_NCH]; /* tierod_force_left_N, tierod_force_right_N */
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

#define EPSIL_DACT_MAX_FINDINGS EPSIL_DIAG_MAX_FINDINGS
#define EPSIL_DACT_MAX_PARAMS 2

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

/* Diagnose `run` against `model` ([actuator], [effects] actuator_ripple_*, [rig], [sensors];
 * [truth] is not read: the model is what the run is compared against). Fills res (free with
 * epsil_diag_result_free); the findings' parameters are the final joint fit of all of them.
 * Returns 0 or negative errno, err naming the column/line/key. */
int epsil_diagnose_actuator(const epsil_params *model, const epsil_dact_run *run,
                            const epsil_dact_options *opt, epsil_diag_result *res,
                            epsil_error *err);

#endif
