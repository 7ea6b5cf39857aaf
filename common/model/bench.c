/* Bench plant ODE and its fixed-step integrator. See bench.h. */
#include "model/bench.h"

#include <math.h>
#include <string.h>

int epsil_bench_model_from_params(epsil_bench_model *m, const epsil_params *p, int apply_truth,
                                  epsil_error *err)
{
    memset(m, 0, sizeof *m);
    int rc = epsil_rig_geom_from_params(&m->geom, &p->rig, err);
    if (rc < 0)
        return rc;
    epsil_steering_model_from_params(&m->eps, p);
    epsil_actuator_model_from_params(&m->act[0], p);
    m->m_side_kg = p->rig.side_mass_kg;
    m->k_chain_N_per_m = p->rig.k_chain_N_per_m;
    m->c_chain_Ns_per_m = p->rig.c_chain_Ns_per_m;
    m->k_lc_N_per_m = p->rig.k_loadcell_N_per_m;
    m->c_lc_Ns_per_m = p->rig.c_loadcell_Ns_per_m;
    m->robot_wn_rad_per_s = 2.0 * M_PI * p->rig.robot_bw_hz;
    m->robot_zeta = p->rig.robot_zeta;
    m->stroke_max_m = p->rig.stroke_max_m;
    m->rod_stop_N_per_m = p->rig.rod_stop_N_per_m;
    m->rod_stop_Ns_per_m = p->rig.rod_stop_Ns_per_m;
    if (apply_truth) {
        const epsil_truth_params *t = &p->truth;
        epsil_actuator_model *a = &m->act[0];
        a->mass_kg *= t->act_mass_scale;
        a->Fc_N *= t->act_friction_scale;
        a->Fs_N *= t->act_friction_scale;
        a->visc_Ns_per_m *= t->act_friction_scale;
        a->quad_Ns2_per_m2 *= t->act_friction_scale;
        a->k_act_N_per_A *= t->k_act_scale;
        m->k_chain_N_per_m *= t->chain_stiffness_scale;
        m->eps.fr.Fc_N *= t->eps_friction_scale;
        m->eps.fr.Fs_N *= t->eps_friction_scale;
        m->eps.fr.sigma2_Ns_per_m *= t->eps_friction_scale;
        m->eps.fc.Tc_Nm *= t->eps_friction_scale;
        m->eps.st.I1_kgm2 *= t->eps_inertia_scale;
        m->eps.st.I2_kgm2 *= t->eps_inertia_scale;
    }
    m->act[1] = m->act[0];
    return 0;
}

void epsil_bench_state_init(double y[EPSIL_BENCH_NSTATE])
{
    memset(y, 0, sizeof(double) * EPSIL_BENCH_NSTATE);
}

/* Robot reference and the servo: angle, rate, acceleration of the wheel at time t. */
static void robot(const epsil_bench_model *m, double t, const double *y, const epsil_bench_input *in,
                  double *th1, double *w1, double *a1)
{
    double tau = t - in->t_ref_s;
    double r = in->sw_ref_rad + in->sw_ref_rate_rad_per_s * tau + 0.5 * in->sw_ref_acc_rad_per_s2 * tau * tau;
    double rd = in->sw_ref_rate_rad_per_s + in->sw_ref_acc_rad_per_s2 * tau;
    double rdd = in->sw_ref_acc_rad_per_s2;
    double wn = m->robot_wn_rad_per_s;
    if (wn <= 0.0) {
        *th1 = r;
        *w1 = rd;
        *a1 = rdd;
        return;
    }
    *th1 = y[EPSIL_BENCH_TH1];
    *w1 = y[EPSIL_BENCH_W1];
    *a1 = rdd + 2.0 * m->robot_zeta * wn * (rd - *w1) + wn * wn * (r - *th1);
}

void epsil_bench_deriv(const epsil_bench_model *m, double t, const double *y,
                       const epsil_bench_input *in, double *dy, epsil_bench_output *out)
{
    const epsil_rig_geom *g = &m->geom;
    double th1, w1, a1;
    robot(m, t, y, in, &th1, &w1, &a1);
    double rp = m->eps.st.rp_m_per_rad;
    double x = rp * y[EPSIL_BENCH_TH2], v = rp * y[EPSIL_BENCH_W2];
    double F_rack = 0.0, F_perp = 0.0;
    for (int i = 0; i < 2; i++) {
        const double *ys = y + EPSIL_BENCH_IDX(i, 0);
        const epsil_actuator_model *a = &m->act[i];
        double s = ys[EPSIL_BENCH_S], sd = ys[EPSIL_BENCH_SD];
        double q = ys[EPSIL_BENCH_Q], qd = ys[EPSIL_BENCH_QD];
        double za = ys[EPSIL_BENCH_ZA], cur = ys[EPSIL_BENCH_I];
        double s_lim = 1.1 * m->stroke_max_m;
        double th = epsil_rig_theta(g, s > s_lim ? s_lim : (s < -s_lim ? -s_lim : s));
        double pen = fabs(s) - m->stroke_max_m, F_stop = 0.0;
        if (pen > 0.0) {
            F_stop = m->rod_stop_N_per_m * pen + m->rod_stop_Ns_per_m * fabs(sd) * (s * sd > 0.0);
            F_stop = s > 0.0 ? F_stop : -F_stop;
        }
        double eta = epsil_rig_eta_theta(g, th);
        double pp = epsil_rig_tierod_pos(g, th);
        double pd = sd / eta;
        double F_ch = m->k_chain_N_per_m * (pp - q) + m->c_chain_Ns_per_m * (pd - qd);
        double F_lc = m->k_lc_N_per_m * (q + x) + m->c_lc_Ns_per_m * (qd + v);
        double dza = epsil_actuator_dz(a, za, sd);
        double F_fr = a->sigma0_N_per_m * za + a->sigma1_Ns_per_m * dza + epsil_actuator_viscous(a, sd);
        double F_act = epsil_actuator_force(a, cur, s);
        double sdd = (F_act - F_fr - F_ch / eta - F_stop) / a->mass_kg;
        double qdd = (F_ch - F_lc) / m->m_side_kg;
        double perp = fabs(F_lc * tan(epsil_rig_tierod_angle(g, th)));
        F_rack += F_lc;
        F_perp += perp;
        if (dy) {
            double *d = dy + EPSIL_BENCH_IDX(i, 0);
            d[EPSIL_BENCH_S] = sd;
            d[EPSIL_BENCH_SD] = sdd;
            d[EPSIL_BENCH_Q] = qd;
            d[EPSIL_BENCH_QD] = qdd;
            d[EPSIL_BENCH_ZA] = dza;
            d[EPSIL_BENCH_I] = epsil_actuator_di(a, cur, in->i_cmd_A[i]);
        }
        if (out) {
            out->tierod_force_N[i] = F_lc;
            out->tierod_perp_N[i] = perp;
            out->chain_force_N[i] = F_ch;
            out->rod_force_N[i] = F_act;
            out->rod_friction_N[i] = F_fr;
            out->rod_acc_mps2[i] = sdd;
            out->theta_rad[i] = th;
            out->eta[i] = eta;
            out->tierod_pos_m[i] = pp;
        }
    }
    epsil_steering_state st = {
        .th1_rad = th1, .w1_rad_per_s = w1,
        .th2_rad = y[EPSIL_BENCH_TH2], .w2_rad_per_s = y[EPSIL_BENCH_W2],
        .z_m = y[EPSIL_BENCH_Z], .Ta_Nm = y[EPSIL_BENCH_TA],
    };
    epsil_steering_input sin_ = {
        .th1_rad = th1, .w1_rad_per_s = w1, .a1_rad_per_s2 = a1,
        .F_rack_N = F_rack, .F_perp_N = F_perp, .speed_mps = in->speed_mps,
    };
    epsil_steering_state ds;
    epsil_steering_deriv(&m->eps, EPSIL_DRIVE_ANGLE, &st, &sin_, &ds, out ? &out->st : NULL);
    if (dy) {
        dy[EPSIL_BENCH_TH1] = w1;
        dy[EPSIL_BENCH_W1] = a1;
        dy[EPSIL_BENCH_TH2] = ds.th2_rad;
        dy[EPSIL_BENCH_W2] = ds.w2_rad_per_s;
        dy[EPSIL_BENCH_Z] = ds.z_m;
        dy[EPSIL_BENCH_TA] = ds.Ta_Nm;
    }
    if (out) {
        out->sw_angle_rad = th1;
        out->sw_rate_rad_per_s = w1;
        out->F_rack_N = F_rack;
        out->F_perp_N = F_perp;
    }
}

/* position / velocity pairs integrated by velocity Verlet */
static const int pos_idx[] = {EPSIL_BENCH_TH1, EPSIL_BENCH_TH2,
                              EPSIL_BENCH_IDX(0, EPSIL_BENCH_S), EPSIL_BENCH_IDX(0, EPSIL_BENCH_Q),
                              EPSIL_BENCH_IDX(1, EPSIL_BENCH_S), EPSIL_BENCH_IDX(1, EPSIL_BENCH_Q)};
#define NPOS ((int)(sizeof pos_idx / sizeof pos_idx[0]))

static double lugre_z_update(const epsil_friction_rack_params *fr, double z, double v,
                             double F_perp, double h)
{
    double g = epsil_lugre_g(fr, v, F_perp);
    if (g < 1e-9)
        return z;
    double lh = fr->sigma0_N_per_m * fabs(v) / g * h;
    double e = exp(-lh);
    double phi = lh > 1e-8 ? (1.0 - e) / lh : 1.0 - 0.5 * lh;
    return z * e + v * h * phi;
}

long epsil_bench_step_fixed(const epsil_bench_model *m, double *y, const epsil_bench_input *in,
                            double t0, double dt, int nsub, epsil_bench_output *out)
{
    if (nsub < 1)
        nsub = 1;
    double h = dt / nsub;
    double dy[EPSIL_BENCH_NSTATE];
    epsil_bench_output o;
    long nf = 0;
    int ideal = m->robot_wn_rad_per_s <= 0.0;
    double rp = m->eps.st.rp_m_per_rad;
    double tau_a = m->eps.as.tau_a_s;
    double e_lag = exp(-h / tau_a);
    epsil_bench_deriv(m, t0, y, in, dy, &o);
    nf++;
    for (int k = 0; k < nsub; k++) {
        double t = t0 + k * h;
        /* half kick, drift */
        for (int j = 0; j < NPOS; j++) {
            int ip = pos_idx[j];
            y[ip + 1] += 0.5 * h * dy[ip + 1];
            y[ip] += h * y[ip + 1];
        }
        /* first-order stiff states at the half-step speeds */
        y[EPSIL_BENCH_Z] = lugre_z_update(&m->eps.fr, y[EPSIL_BENCH_Z], rp * y[EPSIL_BENCH_W2],
                                          o.F_perp_N, h);
        /* assist lag: predicted with the demand frozen, corrected below with the demand
         * varying linearly over the sub-step (the assist loop has a high gain: a frozen demand
         * makes the scheme first order) */
        double a0 = o.st.a_demand_Nm, Ta0 = y[EPSIL_BENCH_TA];
        y[EPSIL_BENCH_TA] = a0 + (Ta0 - a0) * e_lag;
        for (int i = 0; i < 2; i++) {
            double *ys = y + EPSIL_BENCH_IDX(i, 0);
            ys[EPSIL_BENCH_ZA] = epsil_actuator_z_update(&m->act[i], ys[EPSIL_BENCH_ZA], ys[EPSIL_BENCH_SD], h);
            ys[EPSIL_BENCH_I] = epsil_actuator_current_update(&m->act[i], ys[EPSIL_BENCH_I], in->i_cmd_A[i], h);
        }
        if (ideal) {
            double tau = t + h - in->t_ref_s;
            y[EPSIL_BENCH_TH1] = in->sw_ref_rad + in->sw_ref_rate_rad_per_s * tau
                                 + 0.5 * in->sw_ref_acc_rad_per_s2 * tau * tau;
            y[EPSIL_BENCH_W1] = in->sw_ref_rate_rad_per_s + in->sw_ref_acc_rad_per_s2 * tau;
        }
        /* forces at the new positions, second half kick; the velocity-dependent (dissipative)
         * forces see a predicted end velocity (one corrector pass: second order with damping,
         * identical to velocity Verlet for conservative forces) */
        double vh[NPOS];
        epsil_bench_deriv(m, t + h, y, in, dy, &o);
        nf++;
        {
            double sl = (o.st.a_demand_Nm - a0) * tau_a; /* slope x tau */
            y[EPSIL_BENCH_TA] = o.st.a_demand_Nm - sl / h + (Ta0 - a0 + sl / h) * e_lag;
        }
        for (int j = 0; j < NPOS; j++) {
            int ip = pos_idx[j];
            vh[j] = y[ip + 1];
            y[ip + 1] = vh[j] + 0.5 * h * dy[ip + 1];
        }
        epsil_bench_deriv(m, t + h, y, in, dy, &o);
        nf++;
        for (int j = 0; j < NPOS; j++)
            y[pos_idx[j] + 1] = vh[j] + 0.5 * h * dy[pos_idx[j] + 1];
        if (ideal)
            y[EPSIL_BENCH_W1] = in->sw_ref_rate_rad_per_s + in->sw_ref_acc_rad_per_s2 * (t + h - in->t_ref_s);
    }
    if (out) {
        epsil_bench_deriv(m, t0 + dt, y, in, NULL, out);
        nf++;
    }
    return nf;
}
