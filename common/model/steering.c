/* 2-DoF steering model in pinion coordinates with LuGre rack friction, the EPS controller and motor lag,
 * column Coulomb friction, end stops and the [effects] terms. See steering.h. */
#include "model/steering.h"

#include "model/eps.h"

#include <math.h>
#include <string.h>

/* Below this friction level the bristles carry no force: LuGre degenerates to viscous only. */
#define G_MIN_N 1e-9

static inline double sgn(double x) { return (x > 0.0) - (x < 0.0); }

void epsil_steering_model_from_params(epsil_steering_model *m, const epsil_params *p)
{
    m->st = p->steering;
    m->fr = p->friction_rack;
    m->fc = p->friction_column;
    m->as = p->assist;
    m->fx = p->effects;
    m->fr.sigma2_Ns_per_m += p->effects.rack_damping_Ns_per_m; /* [effects] extra rack damping */
}

void epsil_steering_state_init(epsil_steering_state *s) { memset(s, 0, sizeof *s); }

double epsil_lugre_g(const epsil_friction_rack_params *fr, double v_mps, double F_perp_N)
{
    double load = fr->omega * (F_perp_N > 0.0 ? F_perp_N : 0.0);
    double r = v_mps / fr->vs_m_per_s;
    return fr->Fc_N + load + (fr->Fs_N - fr->Fc_N) * exp(-r * r);
}

double epsil_lugre_dz(const epsil_friction_rack_params *fr, double z_m, double v_mps, double F_perp_N)
{
    double g = epsil_lugre_g(fr, v_mps, F_perp_N);
    if (g < G_MIN_N)
        return 0.0; /* z is pinned at 0 (infinitely fast relaxation) */
    return v_mps - fr->sigma0_N_per_m * fabs(v_mps) * z_m / g;
}

double epsil_lugre_force(const epsil_friction_rack_params *fr, double z_m, double v_mps, double F_perp_N)
{
    double dz = epsil_lugre_dz(fr, z_m, v_mps, F_perp_N);
    return fr->sigma0_N_per_m * z_m + fr->sigma1_Ns_per_m * dz + fr->sigma2_Ns_per_m * v_mps;
}

double epsil_assist_map(const epsil_assist_params *as, double th_tb_rad, double speed_mps)
{
    epsil_eps_ctl c;
    epsil_eps_ctl_init(&c, as, 1.0, 1.0, speed_mps);
    return c.s_speed * epsil_eps_map(&c, th_tb_rad);
}

static inline double backlash(double th_tb, double width)
{
    if (width <= 0.0)
        return th_tb;
    double a = fabs(th_tb) - 0.5 * width;
    return a > 0.0 ? sgn(th_tb) * a : 0.0;
}

static inline double effects_force(const epsil_effects_params *fx, double x)
{
    double f = fx->asymmetry_offset_N;
    if (fx->ripple_amplitude_N != 0.0)
        f += fx->ripple_amplitude_N * sin(2.0 * M_PI * x / fx->ripple_period_m + fx->ripple_phase_rad);
    return f;
}

static inline double end_stop(const epsil_steering_params *st, double x)
{
    double e = fabs(x) - st->x_stop_m;
    return e > 0.0 ? st->rp_m_per_rad * st->k_stop_N_per_m * e * sgn(x) : 0.0;
}

/* dz/dt = v - lambda z, lambda = sigma0 |v| / g, solved exactly for the frozen v. */
static inline double lugre_update(const epsil_friction_rack_params *fr, double *z, double v,
                                  double F_perp, double h)
{
    double g = epsil_lugre_g(fr, v, F_perp);
    double z_new, dz_mean;
    if (g < G_MIN_N) {
        z_new = 0.0;
        dz_mean = 0.0;
    } else {
        double lh = fr->sigma0_N_per_m * fabs(v) / g * h;
        double e = exp(-lh);
        double phi = lh > 1e-8 ? (1.0 - e) / lh : 1.0 - 0.5 * lh; /* (1 - e^-lh) / lh */
        z_new = *z * e + v * h * phi;
        dz_mean = (z_new - *z) / h;
    }
    *z = z_new;
    return fr->sigma0_N_per_m * z_new + fr->sigma1_Ns_per_m * dz_mean + fr->sigma2_Ns_per_m * v;
}

double epsil_lugre_update(const epsil_friction_rack_params *fr, double *z_m, double v_mps,
                          double F_perp_N, double h_s)
{
    return lugre_update(fr, z_m, v_mps, F_perp_N, h_s);
}

double epsil_steering_backlash(const epsil_effects_params *fx, double th_tb_rad)
{
    return backlash(th_tb_rad, fx->backlash_width_rad);
}

double epsil_steering_end_stop(const epsil_steering_params *st, double x_m) { return end_stop(st, x_m); }

double epsil_steering_effects_force(const epsil_effects_params *fx, double x_m)
{
    return effects_force(fx, x_m);
}

void epsil_steering_deriv(const epsil_steering_model *m, epsil_drive_mode mode,
                          const epsil_steering_state *s, const epsil_steering_input *in,
                          epsil_steering_state *ds, epsil_steering_output *out)
{
    const epsil_steering_params *st = &m->st;
    double th1 = s->th1_rad, w1 = s->w1_rad_per_s;
    if (mode == EPSIL_DRIVE_ANGLE) {
        th1 = in->th1_rad;
        w1 = in->w1_rad_per_s;
    }
    double rp = st->rp_m_per_rad;
    double th_tb = backlash(th1 - s->th2_rad, m->fx.backlash_width_rad);
    double x = rp * s->th2_rad, v = rp * s->w2_rad_per_s;
    double T_tb = st->k1_Nm_per_rad * th_tb + st->c1_Nms_per_rad * (w1 - s->w2_rad_per_s);
    double Tf1 = m->fc.Tc_Nm * tanh(w1 / m->fc.w_smooth_rad_per_s);
    double dz = epsil_lugre_dz(&m->fr, s->z_m, v, in->F_perp_N);
    double F_fric = m->fr.sigma0_N_per_m * s->z_m + m->fr.sigma1_Ns_per_m * dz + m->fr.sigma2_Ns_per_m * v;
    double Th = end_stop(st, x);
    double F_fx = effects_force(&m->fx, x);
    epsil_eps_ctl ctl;
    epsil_eps_ctl_init(&ctl, &m->as, m->fx.assist_gain_scale, st->k1_Nm_per_rad, in->speed_mps);
    double a_dem = epsil_eps_demand(&ctl, th_tb, s->q_rad, s->th2_rad, s->w2_rad_per_s);
    double a2 = (T_tb - st->c2_Nms_per_rad * s->w2_rad_per_s + s->Ta_Nm
                 - rp * (in->F_rack_N + F_fric + F_fx) - Th) / st->I2_kgm2;
    double a1, T_sw;
    if (mode == EPSIL_DRIVE_ANGLE) {
        a1 = in->a1_rad_per_s2;
        T_sw = st->I1_kgm2 * a1 + st->c0_Nms_per_rad * w1 + T_tb + Tf1;
    } else {
        T_sw = in->T_sw_Nm;
        a1 = (T_sw - st->c0_Nms_per_rad * w1 - T_tb - Tf1) / st->I1_kgm2;
    }
    if (ds) {
        ds->th1_rad = w1;
        ds->w1_rad_per_s = a1;
        ds->th2_rad = s->w2_rad_per_s;
        ds->w2_rad_per_s = a2;
        ds->z_m = dz;
        ds->Ta_Nm = (a_dem - s->Ta_Nm) / m->as.tau_a_s;
        ds->q_rad = epsil_eps_dq(&ctl, th_tb, s->q_rad);
    }
    if (out) {
        out->T_sw_Nm = T_sw;
        out->T_tb_Nm = T_tb;
        out->th_tb_rad = th_tb;
        out->x_m = x;
        out->v_mps = v;
        out->a_mps2 = rp * a2;
        out->F_fric_N = F_fric;
        out->Ta_Nm = s->Ta_Nm;
        out->a_demand_Nm = a_dem;
        out->Th_Nm = Th;
        out->Tf1_Nm = Tf1;
    }
}

/* Per-step constants of the sub-steps. */
typedef struct step_k {
    epsil_eps_ctl ctl;
    double e_lag, phi_lag; /* exp(-h / tau_a), (1 - e_lag) / (h / tau_a): mean of the lag over h */
    double e_q;            /* exp(-h / tf) */
} step_k;

/* One sub-step of length h:
 *  - bristle state: exact exponential update for the frozen speed (unconditionally stable for
 *    any sigma0), its mean rate feeds the sigma1 term;
 *  - mechanics: semi-implicit (symplectic) Euler, the linear viscous terms of each inertia
 *    implicit; explicit elastic/friction forces evaluated with the updated bristle state; the
 *    motor torque is its mean over the sub-step for the demand held at its start value;
 *  - EPS controller: the compensator filter exact for the twist linear over the sub-step, the
 *    motor lag exact for the demand linear between its start and end values. */
static double substep(const epsil_steering_model *m, epsil_drive_mode mode, epsil_steering_state *s,
                      const epsil_steering_input *in, double t0, double h, const step_k *K,
                      int have_a0, double a0_in)
{
    const epsil_steering_params *st = &m->st;
    const epsil_friction_rack_params *fr = &m->fr;
    double rp = st->rp_m_per_rad;
    double v = rp * s->w2_rad_per_s;
    double x = rp * s->th2_rad;

    double F_fric_el = lugre_update(fr, &s->z_m, v, in->F_perp_N, h) - fr->sigma2_Ns_per_m * v;

    double th1, w1;
    if (mode == EPSIL_DRIVE_ANGLE) {
        th1 = in->th1_rad + in->w1_rad_per_s * t0 + 0.5 * in->a1_rad_per_s2 * t0 * t0;
        w1 = in->w1_rad_per_s + in->a1_rad_per_s2 * t0;
    } else {
        th1 = s->th1_rad;
        w1 = s->w1_rad_per_s;
    }
    double th_tb = backlash(th1 - s->th2_rad, m->fx.backlash_width_rad);
    double Tk = st->k1_Nm_per_rad * th_tb;
    double Th = end_stop(st, x);
    double F_fx = effects_force(&m->fx, x);

    /* controller demand at the start of the sub-step (the previous one's end demand, the same
     * state: t0 is that sub-step's t0 + h), motor torque's mean under it */
    double a0 = have_a0 ? a0_in : epsil_eps_demand(&K->ctl, th_tb, s->q_rad, s->th2_rad, s->w2_rad_per_s);
    double Ta0 = s->Ta_Nm;
    double Ta = a0 + (Ta0 - a0) * K->phi_lag;

    double c1 = st->c1_Nms_per_rad;
    double D2 = c1 + st->c2_Nms_per_rad + rp * rp * fr->sigma2_Ns_per_m; /* implicit in w2 */
    double th1_e;
    if (mode == EPSIL_DRIVE_ANGLE) {
        double w1_end = in->w1_rad_per_s + in->a1_rad_per_s2 * (t0 + h);
        double f2 = Tk + c1 * w1_end + Ta - rp * (in->F_rack_N + F_fric_el + F_fx) - Th;
        s->w2_rad_per_s = (st->I2_kgm2 * s->w2_rad_per_s + h * f2) / (st->I2_kgm2 + h * D2);
        s->th2_rad += h * s->w2_rad_per_s;
        double t1 = t0 + h;
        s->th1_rad = in->th1_rad + in->w1_rad_per_s * t1 + 0.5 * in->a1_rad_per_s2 * t1 * t1;
        s->w1_rad_per_s = w1_end;
        th1_e = s->th1_rad;
    } else {
        /* both inertias' viscous terms implicit (2x2 linear solve), c1 couples them */
        double Tf1 = m->fc.Tc_Nm * tanh(w1 / m->fc.w_smooth_rad_per_s);
        double D1 = st->c0_Nms_per_rad + c1;
        double f1 = in->T_sw_Nm - Tk - Tf1;
        double f2 = Tk + Ta - rp * (in->F_rack_N + F_fric_el + F_fx) - Th;
        /* [I1 + h D1, -h c1; -h c1, I2 + h D2] [w1'; w2'] = [I1 w1 + h f1; I2 w2 + h f2] */
        double a11 = st->I1_kgm2 + h * D1, a12 = -h * c1;
        double a22 = st->I2_kgm2 + h * D2;
        double b1 = st->I1_kgm2 * w1 + h * f1, b2 = st->I2_kgm2 * s->w2_rad_per_s + h * f2;
        double det = a11 * a22 - a12 * a12;
        double w1n = (b1 * a22 - a12 * b2) / det;
        double w2n = (a11 * b2 - a12 * b1) / det;
        s->w1_rad_per_s = w1n;
        s->w2_rad_per_s = w2n;
        s->th1_rad += h * w1n;
        s->th2_rad += h * w2n;
        th1_e = s->th1_rad;
    }
    double th_tb1 = backlash(th1_e - s->th2_rad, m->fx.backlash_width_rad);
    s->q_rad = epsil_eps_lag_linear(s->q_rad, th_tb, th_tb1, h, K->ctl.tf, K->e_q);
    double a1 = epsil_eps_demand(&K->ctl, th_tb1, s->q_rad, s->th2_rad, s->w2_rad_per_s);
    s->Ta_Nm = epsil_eps_lag_linear(Ta0, a0, a1, h, m->as.tau_a_s, K->e_lag);
    return a1;
}

void epsil_steering_step(const epsil_steering_model *m, epsil_drive_mode mode,
                         epsil_steering_state *s, const epsil_steering_input *in, double dt,
                         int nsub, epsil_steering_output *out)
{
    if (nsub < 1)
        nsub = 1;
    double h = dt / nsub;
    step_k K;
    epsil_eps_ctl_init(&K.ctl, &m->as, m->fx.assist_gain_scale, m->st.k1_Nm_per_rad, in->speed_mps);
    double x = h / m->as.tau_a_s;
    K.e_lag = exp(-x);
    K.phi_lag = x > 1e-8 ? (1.0 - K.e_lag) / x : 1.0 - 0.5 * x;
    K.e_q = exp(-h / m->as.tf_s);
    double t0 = 0.0, a = 0.0;
    for (int i = 0; i < nsub; i++) {
        a = substep(m, mode, s, in, t0, h, &K, i > 0, a);
        t0 += h;
    }
    if (out) {
        epsil_steering_input end = *in;
        if (mode == EPSIL_DRIVE_ANGLE) {
            end.th1_rad = s->th1_rad;
            end.w1_rad_per_s = s->w1_rad_per_s;
        }
        epsil_steering_deriv(m, mode, s, &end, NULL, out);
    }
}
