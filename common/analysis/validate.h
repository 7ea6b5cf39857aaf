/* Validation of a model against repeated measured runs of one manoeuvre (epsil validate), in the
 * style of ISO 19364 / ISO 19365: the repeats define a tolerance band per channel, the model's
 * simulation must lie inside it, and the characteristic values (metrics) of the simulation must
 * lie within the repeats' spread. docs/validate.md explains it for the steering engineer.
 *
 * The steps (validate.c; every one pure: run tables in, numbers out):
 *  1. the runs: at least 2, one manoeuvre (metadata `manoeuvre`), the columns the model needs
 *     (epsil_validate_required_columns); anything else is refused naming the run.
 *  2. alignment: each run's time counted from its manoeuvre start (its first row: the lockstep's
 *     runs begin at the manoeuvre), shifted by the lag of its steering-wheel angle behind the
 *     first run's (cross-correlation) when asked or when a run is a recorder's (its first row is
 *     not the arm); all resampled (linear)
 *     onto the first run's step over the part of the manoeuvre every run covers.
 *  3. the band, per channel and sample i: mean m_i and sample standard deviation s_i of the
 *     repeats (its square averaged over +- spread_window_s), half-width h_i = max(h_min, k sqrt(s_i^2 + u^2)), u the sensor's 1-sigma
 *     uncertainty from [sensors] (a sensor error common to every repeat does not show in their
 *     spread), h_min = min_band_frac x the peak-to-peak range of the mean (the constant part of
 *     ISO 19364's bands). k = 2 by default (about 95 % of a normal spread).
 *  4. the simulation: the model of --params driven, like `epsil diagnose`'s steering level, by the
 *     mean run's measured inputs (steering-wheel angle, tie-rod forces, speed) predicts the
 *     steering-wheel torque and the rack position; per channel the share of samples with
 *     |sim - m_i| <= h_i, the RMS of sim - m and the RMS of the excess beyond the band edge over
 *     the samples outside it.
 *  5. the metrics (analysis/metrics.h, plus the torque at 0.1 g) of every repeat and of the
 *     simulation (simulated torque against the mean angle and lateral acceleration): mean, std,
 *     range of the repeats, whether the simulation lies within their spread mean +- k std, and
 *     the verdict: within mean +- max(metric_floor_frac |mean|, k sqrt(std^2 + u^2)), the band's
 *     form for one number (u: the torque sensor's for a torque, 0 for a gradient). Repeats
 *     that differ by sensor noise alone agree on a metric to a few 0.1 %, finer than the
 *     sensor can tell a torque or the analysis a slope.
 * Reports (validate_report.c): a table on a stream, JSON, PNG plots, a markdown report. */
#ifndef EPSIL_ANALYSIS_VALIDATE_H
#define EPSIL_ANALYSIS_VALIDATE_H

#include <stddef.h>
#include <stdio.h>

#include "analysis/metrics.h"
#include "core/error.h"
#include "core/params.h"
#include "io/runfile.h"

#define EPSIL_VAL_MAX_RUNS 64

/* The channels compared along time; the first two are simulated, the others are the model's
 * inputs (their band shows how alike the repeats were). */
enum {
    EPSIL_VAL_TORQUE = 0, /* sw_torque_Nm */
    EPSIL_VAL_RACK,       /* rack_pos_m */
    EPSIL_VAL_TIEROD_L,   /* tierod_force_left_N */
    EPSIL_VAL_TIEROD_R,   /* tierod_force_right_N */
    EPSIL_VAL_ANGLE,      /* sw_angle_rad */
    EPSIL_VAL_NCH
};
#define EPSIL_VAL_NSIM 2 /* channels the model predicts: the first two */
#define EPSIL_VAL_NMISS 5 /* stretches outside the band reported per channel */

/* The metrics compared. */
enum {
    EPSIL_VAL_M_GRADIENT = 0, /* on_centre_gradient_Nm_per_g */
    EPSIL_VAL_M_HYSTERESIS,   /* torque_hysteresis_0g_Nm (width of the torque loop at 0 g) */
    EPSIL_VAL_M_T01G,         /* torque_at_01g_Nm */
    EPSIL_VAL_M_T0G,          /* torque_at_0g_Nm */
    EPSIL_VAL_M_GRADIENT015,  /* gradient_015g_Nm_per_g */
    EPSIL_VAL_NMET
};

/* AUTO: ANGLE when a run is a recorder's (metadata seq0: it begins when every topic has started,
 * not at the arm), else START */
enum { EPSIL_VAL_ALIGN_START = 0, EPSIL_VAL_ALIGN_ANGLE = 1, EPSIL_VAL_ALIGN_AUTO = 2 };

extern const char *const epsil_validate_channel_names[EPSIL_VAL_NCH];
extern const char *const epsil_validate_metric_names[EPSIL_VAL_NMET];
/* Columns every run needs (NULL-terminated); lat_acc_mps2 (metrics) and tierod_perp_*_N (the
 * friction's perpendicular load) are used when every run has them. */
extern const char *const epsil_validate_required_columns[];

typedef struct epsil_validate_options {
    double k;               /* coverage factor of the band and of the metrics' spread: 2 */
    double min_band_frac;   /* band half-width floor / peak-to-peak range of the mean: 0.01 */
    double spread_window_s; /* > 0: s_i^2 averaged over +- this (a steadier estimate of the
                             * spread than 2..5 repeats give per sample): 0.02 s; 0: none */
    double metric_floor_frac; /* a metric's tolerance is at least this share of |mean|: 0.02 */
    double pass_pct;        /* a simulated channel passes with at least this share inside: 90 */
    double skip_s;          /* leave out the first skip_s seconds (start transient): 0 */
    int align;              /* EPSIL_VAL_ALIGN_AUTO (default), _START or _ANGLE */
    double max_shift_s;     /* ALIGN_ANGLE: largest lag searched: 2 s */
    const char *manoeuvre;  /* NULL: each run's metadata names it; else runs without the key are
                             * taken as this manoeuvre and any other name is refused */
    int nsub;               /* model sub-steps per sample: 10 (diagnose's) */
    double angle_cutoff_hz; /* zero-phase low-pass of the angle (and speed) input: 10 Hz */
    double force_cutoff_hz; /* of the tie-rod force inputs; 0 (default): an octave above the band
                             * where the repeats' mean force stands above the load cells' noise,
                             * 10-60 Hz, as diagnose sets it (epsil_band_corner_hz) */
    epsil_metrics_options metrics;
} epsil_validate_options;

void epsil_validate_defaults(epsil_validate_options *o);

typedef struct epsil_validate_channel {
    const char *name;        /* column name */
    const char *unit;        /* "N.m", "m", "N", "rad" */
    const char *suffix;      /* unit suffix of the JSON keys: "Nm", "m", "N", "rad" */
    int simulated;           /* 1: the model predicts it */
    double sensor_u;         /* u: the sensor's 1-sigma uncertainty */
    double floor;            /* h_min */
    double *mean, *std, *half; /* n each: m_i, s_i (after the spread window), h_i */
    double *run[EPSIL_VAL_MAX_RUNS]; /* each repeat on the grid */
    double *sim;             /* simulated channels: the prediction (n), else NULL */
    double inside_pct;       /* simulated: share of samples with |sim - m| <= h */
    double rmse;             /* RMS of sim - m */
    double rmse_outside;     /* RMS of |sim - m| - h over the samples outside (0: none) */
    double halfwidth_median, halfwidth_max; /* of h */
    double std_rms;          /* RMS over the samples of s_i: the repeats' spread */
    double repeat_inside_pct; /* each repeat against the band of the others' mean (mean over the
                               * repeats): what a real run scores, for comparison */
    int pass;                /* simulated: inside_pct >= pass_pct */
    /* simulated: the longest stretches outside the band, longest first (gaps of up to 10 ms
     * inside do not end a stretch): manoeuvre time, the largest excess |sim - m| - h */
    int nmiss;
    struct { double t0_s, t1_s, excess; } miss[EPSIL_VAL_NMISS];
    double miss_outside_pct; /* share of the samples outside that these stretches hold */
} epsil_validate_channel;

typedef struct epsil_validate_metric {
    const char *key, *name, *unit;
    double run[EPSIL_VAL_MAX_RUNS];
    int nvalid;              /* repeats with a finite value */
    double mean, std, min, max;
    double sim;
    double sensor_u;         /* the torque sensor's u for the metrics in N m, 0 for gradients */
    double spread;           /* k std: the repeats' spread */
    double tol;              /* max(metric_floor_frac |mean|, k sqrt(std^2 + sensor_u^2)) */
    int within_spread;       /* |sim - mean| <= spread */
    int within;              /* |sim - mean| <= tol: the verdict (0 when not finite) */
} epsil_validate_metric;

typedef struct epsil_validate_result {
    char manoeuvre[128];
    int nruns;
    char *run_names[EPSIL_VAL_MAX_RUNS];
    double run_start_s[EPSIL_VAL_MAX_RUNS]; /* first t_s of each run */
    double run_duration_s[EPSIL_VAL_MAX_RUNS];
    int align;                              /* the alignment used: _START or _ANGLE */
    double shift_s[EPSIL_VAL_MAX_RUNS];     /* alignment shift (ALIGN_ANGLE; 0 otherwise) */
    int durations_differ;                   /* the runs' durations differ by more than a step */
    int steps_differ;                       /* their sample steps differ: resampled */
    double t0_s, overlap_s;                 /* the compared part, in manoeuvre time */
    size_t n;                               /* samples of the grid */
    size_t i0;                              /* first sample compared (after skip_s) */
    double dt_s;
    double *t_s;                            /* n: manoeuvre time */
    epsil_validate_channel ch[EPSIL_VAL_NCH];
    double *lat_acc_mean;                   /* n, NULL without lat_acc_mps2 */
    double *speed_mean;                     /* n */
    int have_perp;
    int have_metrics;                       /* metrics computed (else metrics_note says why) */
    char metrics_note[320];
    epsil_validate_metric met[EPSIL_VAL_NMET];
    int pass;                               /* every simulated channel and metric passes */
    epsil_validate_options opt;
    char sim_note[256];                     /* the model's input filters, nsub */
} epsil_validate_result;

/* The whole comparison of nruns tables (names: how the report names them, e.g. their paths)
 * against model. On failure (negative errno, err names the run and the cause) nothing is left
 * allocated in res. */
int epsil_validate_runs(const epsil_run_table *const *runs, const char *const *names, int nruns,
                        const epsil_params *model, const epsil_validate_options *o,
                        epsil_validate_result *res, epsil_error *err);
void epsil_validate_result_free(epsil_validate_result *res);

/* ---- the building blocks (public for the tests) ---- */

/* Step 1 alone: the manoeuvre the runs share into manoeuvre (len bytes), or the refusal. */
int epsil_validate_check_runs(const epsil_run_table *const *runs, const char *const *names, int nruns,
                              const char *assumed, char *manoeuvre, size_t len, epsil_error *err);

/* Step 3: rep[r][i] (nrep >= 2 repeats of n samples) -> mean[i], std[i] (sample std, n - 1;
 * with hw > 0 the variance averaged over +- hw samples before the root), half[i] =
 * max(floor, k sqrt(std^2 + u^2)). */
int epsil_validate_band(const double *const *rep, int nrep, size_t n, double k, double u, double floor,
                        size_t hw, double *mean, double *std, double *half);

/* Step 4: share (%) of samples with |pred - mean| <= half; rmse (RMS of pred - mean) and
 * rmse_outside (RMS of the excess beyond the edge over the samples outside; 0 if none) optional. */
double epsil_validate_inside(const double *mean, const double *half, const double *pred, size_t n,
                             double *rmse, double *rmse_outside);

/* The torque at +-0.1 g (validate's addition to the metrics): on each branch of
 * epsil_metrics_branches a least-squares line of torque against lateral acceleration over
 * |ay - a| <= 0.03 g at a = +0.1 g and at a = -0.1 g; the value is half the difference T(+0.1 g) -
 * T(-0.1 g), averaged over the two branches (the offset at 0 g cancels). NaN when a window
 * holds fewer than o->min_points samples on a branch. */
double epsil_validate_torque_at_01g(const double *t_s, const double *sw_angle_rad, const double *sw_torque_Nm,
                                    const double *lat_acc_mps2, size_t n, const epsil_metrics_options *o);

/* ---- the simulation (validate_sim.c) ---- */

typedef struct epsil_validate_sim_input {
    size_t n;
    double dt_s;
    const double *sw_angle_rad;
    const double *tierod_force_sum_N; /* left + right, positive resists +x */
    const double *tierod_perp_sum_N;  /* NULL: none */
    const double *speed_mps;
    int nsub;                         /* <= 0: 10 */
    double angle_cutoff_hz, force_cutoff_hz; /* <= 0: 10, 60 */
} epsil_validate_sim_input;

/* The steering model of p, angle-driven as `epsil diagnose`'s steering level drives it: the
 * angle through a zero-phase low-pass, its rate and acceleration by central differences, the
 * forces low-passed, the model (model/steering.h) started at rest on the first angle and stepped
 * sample by sample with nsub sub-steps; [effects] delay_s lags its channel. Writes the
 * steering-wheel torque and the rack position (n each). -ERANGE when the simulation diverges. */
int epsil_validate_simulate(const epsil_params *p, const epsil_validate_sim_input *in, double *sw_torque_Nm,
                            double *rack_pos_m, epsil_error *err);

/* ---- reports (validate_report.c) ---- */

/* The summary table: the runs, per channel and metric the numbers and the verdict. */
void epsil_validate_print(FILE *f, const epsil_validate_result *r, const char *model);
/* JSON text (format "epsil-validate/1"; keys carry their units); caller frees; NULL: no memory. */
char *epsil_validate_json(const epsil_validate_result *r, const char *model);
int epsil_validate_write_json(const epsil_validate_result *r, const char *model, const char *path,
                              epsil_error *err);
/* PNG plots into dir (created if missing): validate_time.png (each channel: repeats' mean, band,
 * simulation), validate_residual.png (simulation - mean against +- the half-width),
 * validate_torque_angle.png and validate_torque_latacc.png (the loops). */
int epsil_validate_write_plots(const epsil_validate_result *r, const char *dir, epsil_error *err);
/* The markdown report dir/validate.md linking those plots (relative names), atomically. */
int epsil_validate_write_report(const epsil_validate_result *r, const char *model, const char *dir,
                                epsil_error *err);

#endif
