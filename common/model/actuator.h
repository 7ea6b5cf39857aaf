/* Linear actuator (ball screw) of one bench unit and its drive (thesis 4.1-4.2).
 *   M s'' = k_act i + F_ripple(s) - F_fric(s', z) - F_load
 * Friction (fig. 56 shape with a bristle state for a realistic breakaway):
 *   g(v)  = Fc + (Fs - Fc) exp(-(v/vs)^2)                      Stribeck level
 *   z'    = v - sigma0 |v| z / g(v)                            bristle (LuGre-type)
 *   f_v(v)= visc v - quad v |v|   (|v| capped at visc/(2 quad): the law stays monotonic)
 *   F     = sigma0 z + sigma1 z' + f_v(v)
 * so at constant speed F = sign(v) (g(v) + visc |v| - quad v^2): Coulomb + viscous with the
 * negative quadratic reduction of fig. 56, Stribeck at low speed.
 * Drive: first-order current loop i' = (sat(i_cmd, i_max) - i) / current_tau.
 * Ripple ([effects]): A sin(2 pi s / period) at the rod. Pure functions. */
#ifndef EPSIL_MODEL_ACTUATOR_H
#define EPSIL_MODEL_ACTUATOR_H

#include "core/params.h"

typedef struct epsil_actuator_model {
    double k_act_N_per_A, mass_kg;
    double Fc_N, Fs_N, vs_m_per_s, visc_Ns_per_m, quad_Ns2_per_m2, sigma0_N_per_m, sigma1_Ns_per_m;
    double i_max_A, current_tau_s;
    double ripple_amplitude_N, ripple_period_m;
} epsil_actuator_model;

/* Nominal model from [actuator] and [effects] (truth scaling is rig-sim's business). */
void epsil_actuator_model_from_params(epsil_actuator_model *m, const epsil_params *p);

double epsil_actuator_g(const epsil_actuator_model *m, double v_mps);
double epsil_actuator_viscous(const epsil_actuator_model *m, double v_mps);
double epsil_actuator_dz(const epsil_actuator_model *m, double z_m, double v_mps);
double epsil_actuator_friction(const epsil_actuator_model *m, double z_m, double v_mps);
/* Steady sliding friction at constant speed (fig. 56 law): sign(v)(g(v) + visc|v| - quad v^2). */
double epsil_actuator_friction_steady(const epsil_actuator_model *m, double v_mps);
/* Bristle update over h at frozen speed v (exact exponential, stable for any sigma0). */
double epsil_actuator_z_update(const epsil_actuator_model *m, double z_m, double v_mps, double h_s);

double epsil_actuator_current_limit(const epsil_actuator_model *m, double i_cmd_A);
double epsil_actuator_di(const epsil_actuator_model *m, double i_A, double i_cmd_A);
/* Exact current-loop update over h for a command held constant. */
double epsil_actuator_current_update(const epsil_actuator_model *m, double i_A, double i_cmd_A, double h_s);
double epsil_actuator_ripple(const epsil_actuator_model *m, double s_m);

/* Rod force produced by the drive: k_act i + ripple(s). */
double epsil_actuator_force(const epsil_actuator_model *m, double i_A, double s_m);

#endif
