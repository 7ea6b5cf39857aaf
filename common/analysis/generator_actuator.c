/* Generator of actuator-level test runs for diagnose. See generator.h. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/diagnose_actuator.h"
#include "analysis/generator.h"
#include "analysis/generator_draw.h"
#include "model/bench.h"

/* draws at the bin centres (generator_draw.h) */
static double unif(uint64_t *r) { return epsil_gen_uniform(r, 0.5, 0.0, 1.0); }
static double unif_ab(uint64_t *r, double a, double b) { return epsil_gen_uniform(r, 0.5, a, b); }
static double gauss(uint64_t *r) { return epsil_gen_gauss(r, 0.5, 0.0); }
static double clampd(double v, double lim) { return v > lim ? lim : (v < -lim ? -lim : v); }

void epsil_dact_gen_config_default(epsil_dact_gen_config *c)
{
    *c = (epsil_dact_gen_config){ .seed = 1, .duration_s = 20.0,
                                  .effect = { EPSIL_DACT_GEN_RANDOM, EPSIL_DACT_GEN_NONE },
                                  .manoeuvre = EPSIL_DACT_GEN_RANDOM, .noise = 1, .nsub = 10 };
}

static void draw_effect(int e, uint64_t *r, const epsil_params *base, epsil_params *p,
                        epsil_dact_gen_effect *fx)
{
    memset(fx, 0, sizeof *fx);
    fx->effect = e;
    fx->nparams = epsil_dxa_effects[e].np;
    switch (e) {
    case EPSIL_AFX_ACTUATOR_MASS: { /* mostly heavier than believed (the thesis case) */
        double frac = unif_ab(r, 0.05, 0.5), sg = unif(r) < 0.25 ? -1.0 : 1.0;
        fx->params[0] = sg * frac * base->actuator.mass_kg;
        p->actuator.mass_kg = base->actuator.mass_kg + fx->params[0];
        break;
    }
    case EPSIL_AFX_FORCE_CONSTANT: {
        double frac = unif_ab(r, 0.02, 0.15), sg = unif(r) < 0.5 ? -1.0 : 1.0;
        p->actuator.k_act_N_per_A = base->actuator.k_act_N_per_A * (1.0 + sg * frac);
        fx->params[0] = p->actuator.k_act_N_per_A;
        break;
    }
    case EPSIL_AFX_ACTUATOR_FRICTION: { /* mostly more friction than identified */
        double frac = unif_ab(r, 0.1, 0.5), sg = unif(r) < 0.25 ? -1.0 : 1.0;
        double c = 1.0 + sg * (sg < 0 ? 0.6 : 1.0) * frac; /* 0.7 .. 0.94 or 1.1 .. 1.5 */
        p->actuator.Fc_N = base->actuator.Fc_N * c;
        p->actuator.Fs_N = base->actuator.Fs_N * c;
        p->actuator.visc_Ns_per_m = base->actuator.visc_Ns_per_m * c;
        p->actuator.quad_Ns2_per_m2 = base->actuator.quad_Ns2_per_m2 * c;
        fx->params[0] = c;
        break;
    }
    default:
        fx->params[0] = unif_ab(r, 10.0, 80.0);
        fx->params[1] = exp(unif_ab(r, log(3e-3), log(12e-3)));
        p->effects.actuator_ripple_amplitude_N = fx->params[0];
        p->effects.actuator_ripple_period_m = fx->params[1];
        break;
    }
}

typedef struct gen_law {
    int man;
    double T;                  /* duration */
    int nc;
    double f[6], d[6], ph[6];  /* multisine: rack displacement components */
    double f0, f1, a0;         /* sweep */
    double K, c, pre;
    double dith_f[2][3], dith_a[2][3], dith_ph[2][3];
} gen_law;

static double envelope(double t) { return t <= 0 ? 0.0 : (t >= 1.0 ? 1.0 : 0.5 * (1.0 - cos(M_PI * t))); }

/* rack position reference at t */
static double law_x(const gen_law *L, double t)
{
    double u = 0.0;
    if (L->man == EPSIL_DACT_GEN_MULTISINE) {
        for (int k = 0; k < L->nc; k++)
            u += L->d[k] * sin(2.0 * M_PI * L->f[k] * t + L->ph[k]);
    } else {
        double f = L->f0 + (L->f1 - L->f0) * fmin(t, L->T) / L->T;
        double w = 2.0 * M_PI * f, D = fmin(0.015, L->a0 / (w * w));
        u = D * sin(2.0 * M_PI * (L->f0 * t + 0.5 * (L->f1 - L->f0) * t * t / L->T));
    }
    return envelope(t) * u;
}

static double law_dither(const gen_law *L, int side, double t)
{
    double u = 0;
    for (int j = 0; j < 3; j++)
        u += L->dith_a[side][j] * sin(2.0 * M_PI * L->dith_f[side][j] * t + L->dith_ph[side][j]);
    return envelope(t) * u;
}

/* the manoeuvre (drawn unless given) and the seeded law: rack multisine or sweep, the vehicle's
 * preload + K x + c v per side, each drive's current dither */
static void draw_law(gen_law *L, uint64_t *r, const epsil_dact_gen_config *cfg)
{
    memset(L, 0, sizeof *L);
    L->man = cfg->manoeuvre == EPSIL_DACT_GEN_RANDOM || cfg->manoeuvre < 0 || cfg->manoeuvre >= EPSIL_DACT_GEN_NMAN
                 ? (int)(epsil_splitmix64(r) % EPSIL_DACT_GEN_NMAN) : cfg->manoeuvre;
    L->T = cfg->duration_s > 1.0 ? cfg->duration_s : 20.0;
    L->nc = 5;
    for (int k = 0; k < L->nc; k++) {
        L->f[k] = exp(unif_ab(r, log(0.3), log(4.0)));
        double w = 2.0 * M_PI * L->f[k];
        L->d[k] = fmin(0.01, unif_ab(r, 0.8, 2.5) / (w * w));
        L->ph[k] = unif_ab(r, 0, 2.0 * M_PI);
    }
    L->f0 = unif_ab(r, 0.2, 0.5);
    L->f1 = unif_ab(r, 3.0, 5.0);
    L->a0 = unif_ab(r, 1.5, 3.0);
    L->K = unif_ab(r, 3e4, 8e4);
    L->c = unif_ab(r, 200.0, 800.0);
    L->pre = unif_ab(r, 100.0, 300.0);
    for (int s = 0; s < 2; s++)
        for (int j = 0; j < 3; j++) {
            L->dith_f[s][j] = unif_ab(r, 1.0, 12.0);
            L->dith_a[s][j] = unif_ab(r, 40.0, 120.0);
            L->dith_ph[s][j] = unif_ab(r, 0, 2.0 * M_PI);
        }
}

enum { NC = 15 }; /* the run's columns */

/* sample i as the sensors of appendix D read it (noise: 0 for none) */
static void record_row(const epsil_sensors_params *S, int noise, const epsil_bench_output *out,
                       const double *y, const double *Ft, double speed, size_t i, double dt,
                       uint64_t *r, double *row)
{
    int ns = noise;
    row[0] = (double)i * dt;
    row[1] = ns ? epsil_gen_quantize(out->sw_angle_rad + S->sw_angle_noise_rad * gauss(r), S->sw_angle_res_rad)
                : out->sw_angle_rad;
    row[2] = ns ? clampd(out->st.T_sw_Nm + S->sw_torque_noise_Nm * gauss(r), S->sw_torque_range_Nm)
                : out->st.T_sw_Nm;
    row[3] = ns ? epsil_gen_quantize(out->st.x_m + S->laser_noise_m * gauss(r), S->laser_res_m) : out->st.x_m;
    for (int s = 0; s < 2; s++) {
        const double *ys = y + EPSIL_BENCH_IDX(s, 0);
        row[4 + s] = ns ? clampd(out->tierod_force_N[s] + S->loadcell_noise_N * gauss(r),
                                 1.5 * S->loadcell_range_N)
                        : out->tierod_force_N[s];
        row[7 + s] = out->tierod_perp_N[s];
        row[9 + s] = Ft[s];
        row[11 + s] = ns ? ys[EPSIL_BENCH_I] + S->current_noise_A * gauss(r) : ys[EPSIL_BENCH_I];
        row[13 + s] = ns ? epsil_gen_quantize(ys[EPSIL_BENCH_S], S->encoder_res_m) : ys[EPSIL_BENCH_S];
    }
    row[6] = speed;
}

/* the run's metadata: what generated it, the seed, the manoeuvre, the hidden effects */
static void set_meta(epsil_dact_gen_run *g, const epsil_dact_gen_config *cfg, epsil_error *err)
{
    epsil_run_table_set_meta(g->table, "source", "epsil diagnose actuator generator", err);
    epsil_run_table_set_metaf(g->table, err, "seed", "%lu", cfg->seed);
    epsil_run_table_set_meta(g->table, "manoeuvre", g->manoeuvre == EPSIL_DACT_GEN_MULTISINE ? "multisine" : "sweep", err);
    for (int k = 0; k < g->neffects; k++) {
        char key[32];
        snprintf(key, sizeof key, "hidden_effect_%d", k);
        const epsil_dact_gen_effect *e = &g->effects[k];
        if (e->nparams == 2)
            epsil_run_table_set_metaf(g->table, err, key, "%s %.9g %.9g", epsil_dact_effect_name(e->effect), e->params[0], e->params[1]);
        else
            epsil_run_table_set_metaf(g->table, err, key, "%s %.9g", epsil_dact_effect_name(e->effect), e->params[0]);
    }
}

int epsil_dact_gen_make(const epsil_params *base, const epsil_dact_gen_config *cfg,
                        epsil_dact_gen_run *g, epsil_error *err)
{
    memset(g, 0, sizeof *g);
    uint64_t r = cfg->seed * 0x2545F4914F6CDD1DULL + 0x1234567ULL;
    for (int i = 0; i < 4; i++)
        epsil_splitmix64(&r);
    g->truth = *base;
    for (int k = 0; k < 2; k++) {
        int e = cfg->effect[k];
        if (e == EPSIL_DACT_GEN_NONE)
            continue;
        if (e == EPSIL_DACT_GEN_RANDOM || e < 0 || e >= EPSIL_AFX_COUNT)
            e = (int)(epsil_splitmix64(&r) % EPSIL_AFX_COUNT);
        if (g->neffects == 1 && g->effects[0].effect == e)
            e = (e + 1) % EPSIL_AFX_COUNT;
        draw_effect(e, &r, base, &g->truth, &g->effects[g->neffects++]);
    }
    gen_law L;
    draw_law(&L, &r, cfg);
    g->manoeuvre = L.man;
    epsil_bench_model m;
    int rc = epsil_bench_model_from_params(&m, &g->truth, 0, err);
    if (rc < 0)
        return rc;
    static const char *const cols[] = {
        "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m", "tierod_force_left_N",
        "tierod_force_right_N", "vehicle_speed_mps", "tierod_perp_left_N", "tierod_perp_right_N",
        "force_target_left_N", "force_target_right_N", "current_left_A", "current_right_A",
        "act_pos_left_m", "act_pos_right_m"
    };
    const double dt = base->sim.dt_s > 0 ? base->sim.dt_s : 1e-3;
    const size_t n = (size_t)llround(L.T / dt);
    g->table = epsil_run_table_new();
    if (!g->table)
        return epsil_fail(err, -ENOMEM, "out of memory");
    for (int j = 0; j < NC; j++)
        if ((rc = epsil_run_table_add_column(g->table, cols[j], err)) < 0)
            goto fail;
    if ((rc = epsil_run_table_resize(g->table, n, err)) < 0)
        goto fail;
    const epsil_sensors_params *S = &base->sensors;
    const double k_ctl = base->actuator.k_act_N_per_A; /* the drive law believes the base */
    const double speed = 15.0, rp = base->steering.rp_m_per_rad;
    const int nsub = cfg->nsub > 0 ? cfg->nsub : 10;
    double y[EPSIL_BENCH_NSTATE];
    epsil_bench_state_init(y);
    epsil_bench_output out;
    epsil_bench_input in;
    memset(&in, 0, sizeof in);
    in.speed_mps = speed;
    epsil_bench_deriv(&m, 0.0, y, &in, NULL, &out);
    /* pre-roll 0.5 s at the preload: the run starts settled */
    const double t_pre = 0.5;
    const size_t npre = (size_t)llround(t_pre / dt);
    double Ft[2] = { 0, 0 };
    for (size_t k = 0; k < npre + n; k++) {
        double t = (double)k * dt - t_pre; /* recorded time */
        double x = out.st.x_m, v = out.st.v_mps;
        for (int s = 0; s < 2; s++)
            Ft[s] = (s == 0 ? L.pre : -L.pre) + 0.5 * (L.K * x + L.c * v) + law_dither(&L, s, t);
        if (k >= npre) {
            size_t i = k - npre;
            double row[NC];
            record_row(S, cfg->noise, &out, y, Ft, speed, i, dt, &r, row);
            for (int j = 0; j < NC; j++)
                g->table->cols[j][i] = row[j];
        }
        /* commands over [t, t + dt]: currents now, wheel reference for t + dt */
        const double h = 1e-4, te = t + dt;
        double xr = law_x(&L, te), xp = law_x(&L, te + h), xm = law_x(&L, te - h);
        in.sw_ref_rad = xr / rp;
        in.sw_ref_rate_rad_per_s = (xp - xm) / (2.0 * h) / rp;
        in.sw_ref_acc_rad_per_s2 = (xp - 2.0 * xr + xm) / (h * h) / rp;
        in.t_ref_s = (double)k * dt + dt;
        for (int s = 0; s < 2; s++)
            in.i_cmd_A[s] = Ft[s] / k_ctl;
        epsil_bench_step_fixed(&m, y, &in, (double)k * dt, dt, nsub, &out);
        for (int j = 0; j < EPSIL_BENCH_NSTATE; j++)
            if (!isfinite(y[j])) {
                rc = epsil_fail(err, -ERANGE, "generator: the bench plant diverged at %.3f s (seed %lu)",
                                t, cfg->seed);
                goto fail;
            }
    }
    set_meta(g, cfg, err);
    if ((rc = epsil_dact_run_from_table(g->table, &g->run, err)) < 0)
        goto fail;
    return 0;
fail:
    epsil_run_table_free(g->table);
    g->table = NULL;
    return rc;
}

void epsil_dact_gen_free(epsil_dact_gen_run *g)
{
    epsil_run_table_free(g->table);
    g->table = NULL;
}

double epsil_dact_param_error(const epsil_dact_gen_effect *truth, const epsil_params *base,
                              const epsil_diag_finding *f, int j)
{
    if (truth->effect != f->effect || j >= truth->nparams || j >= f->nparams)
        return INFINITY;
    double t = truth->params[j], v = f->params[j];
    if (truth->effect == EPSIL_AFX_FORCE_CONSTANT) {
        double d = t - base->actuator.k_act_N_per_A;
        return d != 0.0 ? fabs(v - t) / fabs(d) : fabs(v - t);
    }
    if (truth->effect == EPSIL_AFX_ACTUATOR_FRICTION) {
        double d = t - 1.0;
        return d != 0.0 ? fabs(v - t) / fabs(d) : fabs(v - t);
    }
    return t != 0.0 ? fabs(v - t) / fabs(t) : fabs(v);
}

