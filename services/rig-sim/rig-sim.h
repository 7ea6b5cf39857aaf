/* rig-sim step: the bench plant standing in for the hardware. The real EPS (2-DoF steering,
 * LuGre, assist) driven in angle by the steering robot, two actuators with their drives
 * (current limit), rockers, chains and load cells, and the sensors of appendix D with noise and
 * resolution. Integrated with SUNDIALS CVODE (BDF) or fixed 0.1 ms sub-steps ([sim] integrator).
 * Its parameters are the nominal ones scaled by [truth]: the controllers never see a perfect
 * model. Deterministic for a given [sim] seed.
 *   ActuatorCommand[k] (left, right; NULL = late: hold the previous) + DriverCommand[k+1]
 *   -> integrate one period -> RigSensors[k+1], ActuatorFeedback[k+1] */
#ifndef EPSIL_SERVICE_RIG_SIM_H
#define EPSIL_SERVICE_RIG_SIM_H

#include <stdint.h>

#include "epsil_rig.h"
#include "epsil_vehicle.h"
#include "core/params.h"

typedef struct epsil_rigsim epsil_rigsim;

/* Ground truth of the plant for the record and the tests (not measured). */
typedef struct epsil_rigsim_truth {
    double t_s;
    double sw_angle_rad, sw_torque_Nm;
    double rack_pos_m, rack_vel_mps, rack_acc_mps2;
    double tierod_force_N[2];   /* true load-cell force, positive resists +x */
    double tierod_perp_N[2];
    double rod_pos_m[2], rod_vel_mps[2];
    double current_A[2];        /* true drive current after its limit and lag */
    double assist_Nm;           /* EPS motor torque at the pinion */
    double tb_torque_Nm;        /* torsion bar torque (what the EPS's torque sensor reads) */
    double rack_friction_N;
} epsil_rigsim_truth;

int epsil_rigsim_new(const epsil_params *p, epsil_rigsim **ret, epsil_error *err);
void epsil_rigsim_free(epsil_rigsim *r);

/* Sensors at the current time (cycle 0 before the first step). */
void epsil_rigsim_sample(epsil_rigsim *r, epsil_RigSensors *sens, epsil_ActuatorFeedback fb[2]);

/* One period. cmd[i] NULL: the command for that side was late: hold the previous one.
 * drv: steering robot target for the end of the period. Returns 0 or negative errno
 * (integrator failure, with the cause in err). */
int epsil_rigsim_step(epsil_rigsim *r, const epsil_ActuatorCommand *cmd_left,
                      const epsil_ActuatorCommand *cmd_right, const epsil_DriverCommand *drv,
                      epsil_RigSensors *sens, epsil_ActuatorFeedback fb[2], epsil_error *err);

void epsil_rigsim_truth_get(const epsil_rigsim *r, epsil_rigsim_truth *t);
uint64_t epsil_rigsim_late_cycles(const epsil_rigsim *r);

#endif
