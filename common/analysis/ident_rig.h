/* The identification rig of `epsil ident`: rig-sim's pure step (the plant with its [truth]-scaled
 * parameters, as the real bench) driven period by period, one actuator under position control on
 * its encoder (feed-forward + PID), the other with a current of its own; every period is logged
 * as a row of a run table in the run format plus the ident_segment / ident_ramp marks. The
 * procedures (ident_procedures.c) are written on these moves; the analysis reads the table, so
 * a recorded run (epsil_ident_recordings) goes through the same analysis as a simulated one. */
#ifndef EPSIL_ANALYSIS_IDENT_RIG_H
#define EPSIL_ANALYSIS_IDENT_RIG_H

#include <stdint.h>

#include "analysis/ident.h"
#include "control/feedforward.h"
#include "model/rig.h"
#include "rig-sim/rig-sim.h"

typedef struct epsil_ident_rig {
    epsil_rigsim *rs;
    epsil_params plant;          /* what rig-sim was built from */
    epsil_rig_geom geom;
    double dt, k_nom, i_lim;
    int drive, bar;
    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_run_table *log;
    double seg, ramp;            /* written into ident_segment / ident_ramp of each row */
    epsil_DriverCommand drv;
    /* position controller of the driving side */
    double M_nom, Kp, Kd, Ki, integ, last_i;
    epsil_ff_friction ff;
    uint64_t seq;
} epsil_ident_rig;

/* rig-sim built from p (bar: the thesis' light-bar fixture instead of the steering system),
 * actuator `drive` driving; the log's metadata name the procedure `proc` and the sides. On
 * failure nothing is left allocated. */
int epsil_ident_rig_new(epsil_ident_rig *b, const epsil_params *p, int bar, int drive, int use_cvode,
                        const char *proc, epsil_error *err);
void epsil_ident_rig_free(epsil_ident_rig *b);

/* One period with the currents of the driving and the other actuator (clamped to the drive's
 * limit); on the bar fixture the robot follows the bar, else it plays b->drv. */
int epsil_ident_rig_step(epsil_ident_rig *b, double i_drive, double i_other, epsil_error *err);
/* One period of position control of the driving rod towards (s_ref, v_ref, a_ref). */
int epsil_ident_rig_pos(epsil_ident_rig *b, double s_ref, double v_ref, double a_ref, epsil_error *err);
/* Trapezoidal move (a triangle when short) from *s_ref to s_to, marked `seg`; *s_ref = s_to. */
int epsil_ident_rig_move(epsil_ident_rig *b, double *s_ref, double s_to, double v_max, double acc, double seg,
                         epsil_error *err);
/* Hold s_ref for T seconds. */
int epsil_ident_rig_hold(epsil_ident_rig *b, double s_ref, double T, epsil_error *err);
/* A move, then a hold of T seconds at its end. */
int epsil_ident_rig_move_hold(epsil_ident_rig *b, double *s_ref, double s_to, double v_max, double acc, double seg,
                              double T, epsil_error *err);

#endif
