/* Open-loop manoeuvres: steering-wheel angle (with its rate and acceleration) and vehicle speed
 * as functions of time (thesis 3.4 and Appendix A). t = 0 is the start of the run.
 *
 *   ramp_steer  100 km/h; 1 s straight, then the wheel turns at exactly 5 deg/s for 20 s
 *               (to 100 deg, into the limit), then holds 1 s. Duration 22 s.
 *   weave60     0.2 Hz sine at 60 km/h, 1 s straight, 4 periods, 1 s straight (22 s).
 *   weave120    same at 120 km/h. Amplitude: peak lateral acceleration 0.15 g (thesis: < 0.15 g)
 *               by the linear steady-state gain of the vehicle,
 *               A_sw = 0.15 g / (rw_per_sw u^2 / (L + K u^2)),
 *               rw_per_sw = road-wheel per steering-wheel radian = rp / steering_arm.
 *               (At 0.2 Hz the dynamic gain is within a few % of the steady one.)
 *   step        80 km/h; 1 s straight, then 30 deg in 0.15 s (raised-cosine rise, finite
 *               acceleration), held 5 s (6.15 s).
 *   sine_sweep  80 km/h; 1 s straight, linear chirp 0.2 -> 3 Hz over 25 s (40 whole periods,
 *               so it ends at zero), 1 s straight (27 s). Amplitude: 0.2 g steady-state at the
 *               low-frequency end (gain as for the weave).
 *   lap:TRACK   closed loop (model/driver.h); not evaluated here.
 * A duration_s > 0 overrides the manoeuvre's own (the profile keeps going: a ramp keeps
 * ramping, a weave keeps weaving, the end holds stay held). */
#ifndef EPSIL_MODEL_MANOEUVRE_H
#define EPSIL_MODEL_MANOEUVRE_H

#include "core/error.h"

typedef enum epsil_manoeuvre_kind {
    EPSIL_MAN_RAMP_STEER, EPSIL_MAN_WEAVE, EPSIL_MAN_STEP, EPSIL_MAN_SINE_SWEEP, EPSIL_MAN_LAP
} epsil_manoeuvre_kind;

/* The vehicle's linear steady-state gain, for amplitudes in lateral acceleration. */
typedef struct epsil_manoeuvre_vehicle {
    double L_m;              /* wheelbase */
    double K_rad_per_mps2;   /* understeer gradient */
    double rw_per_sw;        /* road-wheel / steering-wheel angle */
} epsil_manoeuvre_vehicle;

typedef struct epsil_manoeuvre {
    epsil_manoeuvre_kind kind;
    char name[64];
    char track[256];         /* lap: the TRACK part */
    double speed_mps;
    double amp_rad;          /* sw amplitude (weave, sweep), final angle (step) */
    double rate_rad_per_s;   /* ramp */
    double f0_hz, f1_hz;     /* weave: f0; sweep: f0 -> f1 */
    double t_start_s, t_active_s; /* straight lead-in, active part length */
    double rise_s;           /* step */
    double duration_s;
} epsil_manoeuvre;

typedef struct epsil_manoeuvre_out {
    double sw_angle_rad, sw_rate_rad_per_s, sw_acc_rad_per_s2, speed_mps;
} epsil_manoeuvre_out;

/* Parse a manoeuvre name. Unknown -> -EINVAL naming it and listing the valid ones. For "lap:"
 * only the TRACK text is stored (the gateway resolves it). veh may be NULL for lap. */
int epsil_manoeuvre_init(epsil_manoeuvre *m, const char *name, const epsil_manoeuvre_vehicle *veh,
                         double duration_s, epsil_error *err);

/* Linear steady-state ay per steering-wheel radian at speed u. */
double epsil_manoeuvre_ay_per_sw(const epsil_manoeuvre_vehicle *veh, double u_mps);

/* Profile at time t (open-loop kinds). */
void epsil_manoeuvre_eval(const epsil_manoeuvre *m, double t_s, epsil_manoeuvre_out *out);

/* The list of valid names, for messages. */
const char *epsil_manoeuvre_names(void);

#endif
