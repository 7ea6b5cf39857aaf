/* Linear actuator and drive. See actuator.h. */
#include "model/actuator.h"

#include <math.h>

#define G_MIN_N 1e-9

void epsil_actuator_model_from_params(epsil_actuator_model *m, const epsil_params *p)
{
    const epsil_actuator_params *a = &p->actuator;
    m->k_act_N_per_A = a->k_act_N_per_A;
    m->mass_kg = a->mass_kg;
    m->Fc_N = a->Fc_N;
    m->Fs_N = a->Fs_N;
    m->vs_m_per_s = a->vs_m_per_s;
    m->visc_Ns_per_m = a->visc_Ns_per_m;
    m->quad_Ns2_per_m2 = a->quad_Ns2_per_m2;
    m->sigma0_N_per_m = a->sigma0_N_per_m;
    m->sigma1_Ns_per_m = a->sigma1_Ns_per_m;
    m->i_max_A = a->i_max_A;
    m->current_tau_s = a->current_tau_s;
    m->ripple_amplitude_N = p->effects.actuator_ripple_amplitude_N;
    m->ripple_period_m = p->effects.actuator_ripple_period_m;
}

double epsil_actuator_g(const epsil_actuator_model *m, double v)
{
    double r = v / m->vs_m_per_s;
    return m->Fc_N + (m->Fs_N - m->Fc_N) * exp(-r * r);
}

double epsil_actuator_viscous(const epsil_actuator_model *m, double v)
{
    double av = fabs(v);
    if (m->quad_Ns2_per_m2 > 0.0) {
        double vpk = m->visc_Ns_per_m / (2.0 * m->quad_Ns2_per_m2);
        if (av > vpk)
            av = vpk;
    }
    double f = m->visc_Ns_per_m * av - m->quad_Ns2_per_m2 * av * av;
    return v >= 0.0 ? f : -f;
}

double epsil_actuator_dz(const epsil_actuator_model *m, double z, double v)
{
    double g = epsil_actuator_g(m, v);
    if (g < G_MIN_N)
        return 0.0;
    return v - m->sigma0_N_per_m * fabs(v) * z / g;
}

double epsil_actuator_friction(const epsil_actuator_model *m, double z, double v)
{
    return m->sigma0_N_per_m * z + m->sigma1_Ns_per_m * epsil_actuator_dz(m, z, v)
           + epsil_actuator_viscous(m, v);
}

double epsil_actuator_friction_steady(const epsil_actuator_model *m, double v)
{
    if (v == 0.0)
        return 0.0;
    double g = epsil_actuator_g(m, v);
    return (v > 0.0 ? g : -g) + epsil_actuator_viscous(m, v);
}

double epsil_actuator_z_update(const epsil_actuator_model *m, double z, double v, double h)
{
    double g = epsil_actuator_g(m, v);
    if (g < G_MIN_N)
        return z;
    double lh = m->sigma0_N_per_m * fabs(v) / g * h;
    double e = exp(-lh);
    double phi = lh > 1e-8 ? (1.0 - e) / lh : 1.0 - 0.5 * lh;
    return z * e + v * h * phi;
}

double epsil_actuator_current_limit(const epsil_actuator_model *m, double i_cmd)
{
    if (i_cmd > m->i_max_A)
        return m->i_max_A;
    if (i_cmd < -m->i_max_A)
        return -m->i_max_A;
    if (i_cmd != i_cmd)
        return 0.0; /* NaN command: the drive outputs nothing */
    return i_cmd;
}

double epsil_actuator_di(const epsil_actuator_model *m, double i, double i_cmd)
{
    return (epsil_actuator_current_limit(m, i_cmd) - i) / m->current_tau_s;
}

double epsil_actuator_current_update(const epsil_actuator_model *m, double i, double i_cmd, double h)
{
    double ic = epsil_actuator_current_limit(m, i_cmd);
    return ic + (i - ic) * exp(-h / m->current_tau_s);
}

double epsil_actuator_ripple(const epsil_actuator_model *m, double s)
{
    if (m->ripple_amplitude_N == 0.0)
        return 0.0;
    return m->ripple_amplitude_N * sin(2.0 * M_PI * s / m->ripple_period_m);
}

double epsil_actuator_force(const epsil_actuator_model *m, double i, double s)
{
    return m->k_act_N_per_A * i + epsil_actuator_ripple(m, s);
}
