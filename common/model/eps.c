/* EPS unit controller: per-call constants (see eps.h). */
#include "model/eps.h"

#include <math.h>

double epsil_eps_speed_law(double speed_mps, double v_ref_mps, double v_exp)
{
    const double r = fabs(speed_mps) / v_ref_mps;
    double p = r;
    if (v_exp == floor(v_exp) && v_exp >= 1.0 && v_exp <= 8.0) /* once per step: no pow() */
        for (int i = 1; i < (int)v_exp; i++)
            p *= r;
    else
        p = pow(r, v_exp);
    return 1.0 / (1.0 + p);
}

double epsil_eps_speed_factor(const epsil_assist_params *as, double speed_mps)
{
    return epsil_eps_speed_law(speed_mps, as->v_ref_mps, as->v_exp);
}

double epsil_eps_return_window(const epsil_assist_params *as, double speed_mps)
{
    if (!(as->return_speed_mps > 0.0))
        return 0.0;
    double r = fabs(speed_mps) / as->return_speed_mps;
    return r * exp(1.0 - r);
}

void epsil_eps_ctl_init(epsil_eps_ctl *c, const epsil_assist_params *as, double gain_scale,
                        double k1_Nm_per_rad, double speed_mps)
{
    c->gain = gain_scale;
    c->s_speed = epsil_eps_speed_factor(as, speed_mps);
    c->Tmax = as->Tmax_Nm;
    c->th_sat = as->theta_sat_rad;
    c->n = as->n;
    c->k = as->k_Nm_per_rad;
    c->Tsat = as->Tmax_Nm - as->k_Nm_per_rad * as->theta_sat_rad;
    if (c->Tsat < 0.0)
        c->Tsat = 0.0; /* k theta_sat > Tmax: the linear part alone reaches Tmax */
    double n2 = 2.0 * as->n;
    c->pow_int = n2 == floor(n2) && n2 <= 20.0;
    c->pow_n = (int)as->n;
    c->pow_half = n2 - 2.0 * c->pow_n > 0.5;
    c->tf = as->tf_s;
    c->lead = as->td_s / as->tf_s;
    c->damping = as->damping_Nms_per_rad;
    c->k_ret = as->return_Nm_per_rad * epsil_eps_return_window(as, speed_mps);
    c->fade_th = as->return_fade_Nm > 0.0 ? as->return_fade_Nm / k1_Nm_per_rad : 0.0;
}
