/* Path-following driver for a lap of a track (model/track.h), [driver] parameters.
 *
 * Speed profile (planned once): v_lim(s) = min(speed_max, sqrt(lat_acc_max / |kappa(s)|)), then
 * a backward pass with the braking limit (v_i^2 <= v_{i+1}^2 + 2 brake_max ds) and a forward
 * pass with the acceleration limit, repeated around the closed line until periodic. The speed
 * command is the profile at the vehicle's nearest centre-line point.
 *
 * Steering (each cycle):
 *   preview distance Lp = max(min_preview_m, preview_s u); target T = centre line at s + Lp;
 *   e = lateral position of T in the vehicle's body frame (heading; not the course angle,
 *       whose fast sideslip response at speed would feed back with the wrong sign)
 *       minus the lateral offset an arc of the path's mean curvature kappa_m over [s, s+Lp]
 *       would give (kappa_m Lp^2 / 2): zero when the car runs on the line along it;
 *   feed-forward: delta_ff = (L + K u^2) kappa(s + ff_preview_s u)  (linear steady state);
 *   sw_target = delta_ff / rw_per_sw + (k_pp + gain_rad_per_m) e, with the pure-pursuit gain
 *   k_pp = pursuit_gain 2 (L + K u^2) / (Lp^2 rw_per_sw) (the arc through the preview point has
 *   curvature 2 e / Lp^2; a constant gain alone cannot suit 10 and 40 m/s);
 *   sw command = sw_target rate-limited to max_sw_rate, then smoothed by a critically damped
 *   second-order filter of robot_bandwidth_hz (consistent angle, rate and acceleration; its rate
 *   never exceeds the limit). */
#ifndef EPSIL_MODEL_DRIVER_H
#define EPSIL_MODEL_DRIVER_H

#include "core/error.h"
#include "core/params.h"
#include "model/track.h"

typedef struct epsil_driver epsil_driver;

typedef struct epsil_driver_vehicle {
    double L_m, K_rad_per_mps2, rw_per_sw;
} epsil_driver_vehicle;

typedef struct epsil_driver_out {
    double sw_angle_rad, sw_rate_rad_per_s, sw_acc_rad_per_s2;
    double speed_mps;          /* speed command */
    double s_m;                /* nearest centre-line arc length (wrapped) */
    double lateral_m;          /* signed offset from the centre line, + left */
    double preview_error_m;
    double laps;               /* completed distance / length */
} epsil_driver_out;

/* The track is borrowed (must outlive the driver). */
int epsil_driver_new(const epsil_driver_params *dp, const epsil_track *trk,
                     const epsil_driver_vehicle *veh, epsil_driver **ret, epsil_error *err);
void epsil_driver_free(epsil_driver *d);

/* Planned speed at arc length s, and the planned lap time (integral of ds / v). */
double epsil_driver_speed_at(const epsil_driver *d, double s_m);
double epsil_driver_lap_time(const epsil_driver *d);

/* Start pose on the line at s = 0: position, heading and speed. */
void epsil_driver_start(const epsil_driver *d, double *x_m, double *y_m, double *yaw_rad,
                        double *speed_mps);

/* Reset to the start: sw angle held at sw0. */
void epsil_driver_reset(epsil_driver *d, double sw0_rad);

/* Command for the vehicle state (pose, lateral velocity, speed) after dt since the last call
 * (dt = 0: evaluate without advancing the rate limiter / filter, e.g. the first command). */
void epsil_driver_step(epsil_driver *d, double x_m, double y_m, double yaw_rad, double vy_mps,
                       double u_mps, double dt_s, epsil_driver_out *out);

#endif
