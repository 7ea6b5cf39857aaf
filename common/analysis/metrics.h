/* On-centre metrics of a weave (or ramp) run (thesis ch. 1 and 5.3, ISO 13674-1). Pure: arrays in,
 * numbers out.
 *
 * The run is split into two branches by the sign of the steering-wheel rate (samples slower than
 * rate_frac x the largest rate, i.e. the turning points, are left out): "left-to-right" (rate > 0)
 * and "right-to-left" (rate < 0). Each quantity is a least-squares line per branch over a window,
 * evaluated per branch; the reported value is the mean of the two branches, the hysteresis the
 * difference (branch rate > 0 minus branch rate < 0, absolute value). g = 9.80665 m/s^2.
 *
 *  torque_at_0g_Nm          torque vs lateral acceleration, |ay| <= feel_window (0.5 m/s^2):
 *                           mean of the branch intercepts at ay = 0 (torque offset)
 *  torque_hysteresis_0g_Nm  |difference of the branch intercepts| (width of the loop at 0 g)
 *  on_centre_gradient_Nm_per_g  on-centre feel: mean branch slope over |ay| <= feel_window (the
 *                           thesis' "torque gradient among +-0.5 g" is read as ISO 13674-1's
 *                           gradient at 0 g, here within +-0.5 m/s^2), in N m per g
 *  gradient_015g_Nm_per_g   mean branch slope over |ay| <= 0.15 g
 *  torque_linearity         gradient_015g / on_centre_gradient (thesis: ratio of the gradient
 *                           between +-0.15 g to the on-centre feel; 1 = linear)
 *  returnability_ay_mps2    lateral acceleration at zero torque: branch lines of ay vs torque
 *                           over |T| <= 20 % of max|T|, mean of the intercepts (thesis: lateral
 *                           acceleration left at zero hand-wheel torque); its hysteresis too
 *  angle_at_0T_deg          steering angle at zero torque (same window), mean of the branches;
 *  deadband_deg             |difference| of the two branches' angles at zero torque (the angle the
 *                           wheel travels with no torque change: torque-vs-angle loop width)
 *  torque_stiffness_Nm_per_deg  effective torque stiffness: torque vs angle slope within +-20 % of
 *                           the largest steering angle (thesis: "between +-20 % of the maximum
 *                           steering input"), mean of the branches
 *  sensitivity_g_per_100deg steering sensitivity: ay vs angle slope within |ay| <= 0.2 g, mean of
 *                           the branches, in g per 100 deg; sens_angle_02g_deg: the steering angle
 *                           enclosed by +-0.2 g (0.4 g / slope)
 *  angle_hysteresis_0g_deg  |difference| of the branches' angles at ay = 0 (ay vs angle loop)
 * A quantity whose window holds fewer than min_points samples on a branch is NaN (valid = 0). */
#ifndef EPSIL_ANALYSIS_METRICS_H
#define EPSIL_ANALYSIS_METRICS_H

#include <stddef.h>

#include <stdio.h>

#include "core/error.h"
#include "io/runfile.h"

#define EPSIL_G_MPS2 9.80665

typedef struct epsil_metrics_options {
    double feel_window_mps2;  /* 0.5 */
    double lin_window_g;      /* 0.15 */
    double sens_window_g;     /* 0.2 */
    double stiff_frac;        /* 0.2 of the largest steering angle */
    double zero_torque_frac;  /* 0.2 of the largest torque */
    double rate_frac;         /* 0.1 of the largest steering rate */
    double rate_window_s;     /* 0.05: centred difference for the steering rate */
    size_t min_points;        /* 20 */
} epsil_metrics_options;

void epsil_metrics_defaults(epsil_metrics_options *o);

typedef struct epsil_metrics_line {
    double slope, intercept;  /* per branch: [0] rate > 0, [1] rate < 0 */
    size_t n;
} epsil_metrics_line;

typedef struct epsil_metrics {
    double torque_at_0g_Nm, torque_hysteresis_0g_Nm;
    double on_centre_gradient_Nm_per_g, gradient_015g_Nm_per_g, torque_linearity;
    double returnability_ay_mps2, returnability_ay_hysteresis_mps2;
    double angle_at_0T_deg, deadband_deg;
    double torque_stiffness_Nm_per_deg;
    double sensitivity_g_per_100deg, sens_angle_02g_deg;
    double angle_hysteresis_0g_deg;
    /* branch fits: T(ay) feel, T(ay) 0.15 g, ay(T), angle(T), T(angle), ay(angle) */
    epsil_metrics_line feel[2], lin[2], ret_ay[2], ret_angle[2], stiff[2], sens[2];
    double ay_max_mps2, angle_max_deg, torque_max_Nm, speed_mean_mps;
    size_t n, n_branch[2];
} epsil_metrics;

/* t_s uniform; all arrays n long. Fails (-EINVAL, naming the cause) on non-finite values,
 * non-increasing time, fewer than 100 samples, or a steering angle that does not move both ways. */
int epsil_metrics_compute(const double *t_s, const double *sw_angle_rad, const double *sw_torque_Nm,
                          const double *lat_acc_mps2, const double *speed_mps, size_t n,
                          const epsil_metrics_options *o, epsil_metrics *m, epsil_error *err);

/* branch of each sample (+1, -1, 0 excluded) as used by epsil_metrics_compute (for plots). */
int epsil_metrics_branches(const double *t_s, const double *sw_angle_rad, size_t n,
                           const epsil_metrics_options *o, signed char *branch);

/* Columns a run needs (NULL-terminated; vehicle_speed_mps is optional), for epsil_run_validate. */
extern const char *const epsil_metrics_columns[];

/* On a run table: the rows of the first skip_s seconds dropped (in place), then
 * epsil_metrics_compute on its columns. */
int epsil_metrics_table(epsil_run_table *t, double skip_s, const epsil_metrics_options *o, epsil_metrics *m,
                        epsil_error *err);

/* ---- reports (metrics_report.c) ---- */

/* The table: a header naming the run and its ranges, one line per number. */
void epsil_metrics_print(FILE *f, const epsil_metrics *m, const epsil_metrics_options *o, const char *run);
/* JSON text {"run", "metrics", "definitions", "options", "run_ranges"}; caller frees; NULL when out
 * of memory. */
char *epsil_metrics_json(const epsil_metrics *m, const epsil_metrics_options *o, const char *run);
/* The JSON to path (atomically; "-" stdout). */
int epsil_metrics_write_json(const epsil_metrics *m, const epsil_metrics_options *o, const char *run,
                             const char *path, epsil_error *err);
/* PNG plots of the (skipped) table t into dir (created if missing), each branch with its fit:
 * torque_vs_latacc.png, latacc_vs_angle.png, torque_vs_angle.png. */
int epsil_metrics_plots(const epsil_run_table *t, const epsil_metrics_options *o, const epsil_metrics *m,
                        const char *dir, epsil_error *err);

#endif
