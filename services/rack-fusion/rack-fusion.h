/* rack-fusion step: rack position, speed and acceleration from the rack laser and the two
 * actuator encoders (through the rocker kinematics), Kalman filter.
 * RigSensors[k] + ActuatorFeedback[k] (left, right; NULL = stale) -> RackState[k] */
#ifndef EPSIL_SERVICE_RACK_FUSION_H
#define EPSIL_SERVICE_RACK_FUSION_H

#include "epsil_control.h"
#include "epsil_rig.h"
#include "core/params.h"

typedef struct epsil_fusion epsil_fusion;

int epsil_fusion_new(const epsil_params *p, epsil_fusion **ret, epsil_error *err);
void epsil_fusion_free(epsil_fusion *f);
int epsil_fusion_step(epsil_fusion *f, const epsil_RigSensors *sens, const epsil_ActuatorFeedback *fb_left,
                      const epsil_ActuatorFeedback *fb_right, epsil_RackState *rack);

#endif
