/* Rocker correction (thesis 2.3, eq. 1, fig. 29): the actuator pushes the tie rod through a
 * rocker; the tie-rod force per unit rod force (transmission factor eta, model/rig.h:
 * eta = R torque_factor(theta) / (r_out cos theta)) changes as the rocker turns, so the
 * tie-rod force target is divided by eta at the present rocker angle, obtained from the measured
 * rod stroke by inverting eq. 1. By virtual work the rod speed is eta times the tie-rod-end
 * speed in the push direction (rig.h: push = towards -x of the rack, p = -x_rack).
 * Thin layer over model/rig.h (helper C1's kinematics), so plant and controller share eq. 1. */
#ifndef EPSIL_CONTROL_ROCKER_CORRECTION_H
#define EPSIL_CONTROL_ROCKER_CORRECTION_H

#include "core/error.h"
#include "core/params.h"
#include "model/rig.h"

typedef struct epsil_rocker {
    epsil_rig_geom g;
    double eta_min;   /* floor of eta (never divide by ~0 outside the valid stroke) */
} epsil_rocker;

/* Returns 0 or -EINVAL (geometry invalid, err names the [rig] keys). */
int epsil_rocker_init(epsil_rocker *r, const epsil_rig_params *rig, epsil_error *err);
/* Rocker angle for a rod stroke (inverse of eq. 1). */
double epsil_rocker_angle(const epsil_rocker *r, double stroke_m);
/* Transmission factor eta = F_tierod / F_rod at rod stroke X (stroke clamped to +-stroke_max). */
double epsil_rocker_factor(const epsil_rocker *r, double stroke_m);
/* Rod force giving tie-rod force F at rod stroke X: F / eta. */
double epsil_rocker_correct(const epsil_rocker *r, double F_tierod_N, double stroke_m);

#endif
