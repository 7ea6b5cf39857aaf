/* epsil bench diagnose: accuracy of `epsil diagnose` over seeded generated cases (one hidden
 * catalogue effect each, or none), and its time on 60 s runs; the actuator level likewise, and
 * on lockstep runs of the whole chain (the thesis case). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "analysis/diagnose.h"
#include "analysis/generator.h"
#include "core/params.h"
#include "sim/lockstep.h"
#include "tools/bench.h"

/* CPU time of this thread: the machine may be shared, the figure is the cost on one core */
static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One generated case of a level's bench: case i hides the catalogue's effect i mod (n + 1), none
 * for the last slot; its run diagnosed against the base model. */
typedef struct bench_case {
    int level;
    epsil_gen_run g;       /* steering */
    epsil_dact_gen_run ga; /* actuator */
    int neffects, effect;  /* the hidden effects, the first of them */
    epsil_diag_result r;
    double t_gen, t_diag;  /* CPU time */
} bench_case;

/* 0; -1: no case (the generator failed); -2: not diagnosed (times kept). The cause is printed. */
static int bench_case_run(bench_case *c, int level, int i, const epsil_params *base,
                          const void *opt, FILE *out)
{
    epsil_error err = { 0 };
    c->level = level;
    double c0 = now_s();
    int rc;
    const int count = level == EPSIL_DIAG_STEERING ? EPSIL_FX_COUNT : EPSIL_AFX_COUNT;
    const int slot = i % (count + 1), hidden = slot == count ? -1 : slot;
    if (level == EPSIL_DIAG_STEERING) { /* the case's seed, length and hidden effect */
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 1000u + (unsigned long)i, cfg.duration_s = 20.0;
        cfg.effect[0] = hidden < 0 ? EPSIL_GEN_NONE : hidden;
        rc = epsil_gen_make(base, &cfg, &c->g, &err);
    } else {
        epsil_dact_gen_config cfg;
        epsil_dact_gen_config_default(&cfg);
        cfg.seed = 5000u + (unsigned long)i, cfg.duration_s = 20.0;
        cfg.effect[0] = hidden < 0 ? EPSIL_DACT_GEN_NONE : hidden;
        rc = epsil_dact_gen_make(base, &cfg, &c->ga, &err);
    }
    if (rc < 0) {
        fprintf(out, "  case %d: generator: %s\n", i, err.msg);
        return -1;
    }
    c->neffects = level == EPSIL_DIAG_STEERING ? c->g.neffects : c->ga.neffects;
    c->effect = level == EPSIL_DIAG_STEERING ? c->g.effects[0].effect : c->ga.effects[0].effect;
    double c1 = now_s();
    rc = level == EPSIL_DIAG_STEERING ? epsil_diagnose_steering(base, &c->g.run, opt, &c->r, &err)
                                      : epsil_diagnose_actuator(base, &c->ga.run, opt, &c->r, &err);
    c->t_gen = c1 - c0;
    c->t_diag = now_s() - c1;
    if (rc < 0) {
        fprintf(out, "  case %d: diagnose: %s\n", i, err.msg);
        if (level == EPSIL_DIAG_STEERING)
            epsil_gen_free(&c->g);
        else
            epsil_dact_gen_free(&c->ga);
        return -2;
    }
    return 0;
}

static void bench_case_free(bench_case *c)
{
    epsil_diag_result_free(&c->r);
    if (c->level == EPSIL_DIAG_STEERING)
        epsil_gen_free(&c->g);
    else
        epsil_dact_gen_free(&c->ga);
}

/* ---------- steering level ---------- */

typedef struct steer_tally {
    int per_eff[EPSIL_FX_COUNT], per_ok[EPSIL_FX_COUNT], per_p10[EPSIL_FX_COUNT];
    int n_exc, n_exc_ok;
    int n_eff, n_ok, n_p10, n_p20, n_clean, n_false, n_err, n_any, n_cut;
    double gain_sum, cut_sum, t_sum;
    int conf[EPSIL_FX_COUNT][EPSIL_FX_COUNT + 1]; /* truth x top finding (last: none) */
} steer_tally;

static void steer_count(steer_tally *T, const bench_case *c, int i, double min_excess, FILE *out)
{
    const epsil_diag_result *r = &c->r;
    if (c->neffects == 0) {
        T->n_clean++;
        T->n_false += r->nfindings > 0;
        return;
    }
    int e = c->effect;
    T->n_eff++;
    T->per_eff[e]++;
    T->n_any += r->nfindings > 0;
    if (r->nfindings > 0) {
        T->gain_sum += r->findings[0].gain_pct;
        T->cut_sum += epsil_diag_result_cut_pct(r); /* all findings' held-out cut */
        T->n_cut++;
    }
    /* excited: the hidden effect leaves a residual above the noise floor */
    double ex = 0;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        ex += pow(r->baseline_rmse[ch] / r->noise[ch], 2) / EPSIL_DIAG_NCH;
    int excited = sqrt(ex) > min_excess;
    T->n_exc += excited;
    int top = r->nfindings > 0 ? r->findings[0].effect : EPSIL_FX_COUNT;
    T->conf[e][top]++;
    if (top != e)
        fprintf(out, "  miss: case %d %s (%s, truth %.4g, baseline %.2f x noise) -> %s%s\n", i,
                epsil_diag_effect_name(e), epsil_gen_manoeuvre_names[c->g.manoeuvre],
                c->g.effects[0].params[0], sqrt(ex), top < EPSIL_FX_COUNT ? epsil_diag_effect_name(top) : "none",
                excited ? "" : " (not excited)");
    if (top == e) {
        T->n_exc_ok += excited;
        T->n_ok++;
        T->per_ok[e]++;
        double pe = epsil_gen_param_error(&c->g.effects[0], &r->findings[0], 0);
        if (pe <= 0.10) {
            T->n_p10++;
            T->per_p10[e]++;
        }
        T->n_p20 += pe <= 0.20;
    }
}

static void steer_print(const steer_tally *T, int ncases, double dur, FILE *out)
{
    fprintf(out, "  %-20s %6s %9s %9s\n", "effect", "cases", "top ok", "param10%");
    for (int e = 0; e < EPSIL_FX_COUNT; e++)
        fprintf(out, "  %-20s %6d %4d %3.0f%% %4d %3.0f%%\n", epsil_diag_effect_name(e), T->per_eff[e],
                T->per_ok[e], T->per_eff[e] ? 100.0 * T->per_ok[e] / T->per_eff[e] : 0.0, T->per_p10[e],
                T->per_ok[e] ? 100.0 * T->per_p10[e] / T->per_ok[e] : 0.0);
    fprintf(out, "confusion (truth: top findings other than the truth):\n");
    for (int e = 0; e < EPSIL_FX_COUNT; e++) {
        int any = 0;
        for (int k = 0; k <= EPSIL_FX_COUNT; k++)
            if (k != e && T->conf[e][k]) {
                if (!any)
                    fprintf(out, "  %-20s ->", epsil_diag_effect_name(e));
                any = 1;
                fprintf(out, " %s %d", k < EPSIL_FX_COUNT ? epsil_diag_effect_name(k) : "none", T->conf[e][k]);
            }
        if (any)
            fprintf(out, "\n");
    }
    fprintf(out, "correct top effect: %d/%d = %.1f %% (some finding: %.1f %%)\n", T->n_ok, T->n_eff,
            T->n_eff ? 100.0 * T->n_ok / T->n_eff : 0.0, T->n_eff ? 100.0 * T->n_any / T->n_eff : 0.0);
    fprintf(out, "correct top effect where the manoeuvre excites it (baseline above 1.15 x noise): "
                 "%d/%d = %.1f %%\n", T->n_exc_ok, T->n_exc, T->n_exc ? 100.0 * T->n_exc_ok / T->n_exc : 0.0);
    fprintf(out, "parameter within 10 %% (of correct top): %d/%d = %.1f %%, within 20 %%: %.1f %%\n",
            T->n_p10, T->n_ok, T->n_ok ? 100.0 * T->n_p10 / T->n_ok : 0.0,
            T->n_ok ? 100.0 * T->n_p20 / T->n_ok : 0.0);
    fprintf(out, "held-out rmse cut (noise-weighted): top finding %.1f %%, all findings %.1f %% (mean over %d cases with findings)\n",
            T->n_cut ? T->gain_sum / T->n_cut : 0.0, T->n_cut ? T->cut_sum / T->n_cut : 0.0, T->n_cut);
    fprintf(out, "false findings on clean runs: %d/%d = %.1f %%\n", T->n_false, T->n_clean,
            T->n_clean ? 100.0 * T->n_false / T->n_clean : 0.0);
    fprintf(out, "errors: %d; mean diagnose CPU time per %.0f s case: %.2f s\n", T->n_err, dur,
            ncases ? T->t_sum / ncases : 0.0);
}

/* time on 60 s runs (worst cases: effects that need several rounds) */
static void steer_timing(const epsil_params *base, const epsil_diag_options *opt, FILE *out)
{
    const int timed[] = { EPSIL_GEN_NONE, EPSIL_FX_STICTION, EPSIL_FX_POSITION_RIPPLE, EPSIL_FX_PRESLIDING,
                          EPSIL_FX_BACKLASH };
    double tmax = 0, tsum = 0, wsum = 0;
    int nt = 0;
    for (size_t k = 0; k < sizeof timed / sizeof timed[0]; k++) {
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 77u + (unsigned long)k;
        cfg.duration_s = 60.0;
        cfg.effect[0] = timed[k];
        epsil_gen_run g;
        epsil_error err = { 0 };
        if (epsil_gen_make(base, &cfg, &g, &err) < 0)
            continue;
        epsil_diag_result r;
        double t0 = now_s(), w0 = wall_s();
        if (epsil_diagnose_steering(base, &g.run, opt, &r, &err) == 0) {
            double dt = now_s() - t0;
            wsum += wall_s() - w0;
            tsum += dt;
            tmax = fmax(tmax, dt);
            nt++;
            epsil_diag_result_free(&r);
        }
        epsil_gen_free(&g);
    }
    fprintf(out, "time per 60 s run (1 kHz): CPU mean %.2f s, max %.2f s over %d runs (one core; "
                 "wall mean %.2f s on this machine's load)\n", nt ? tsum / nt : 0.0, tmax, nt,
            nt ? wsum / nt : 0.0);
}

int epsil_bench_diagnose(int ncases, FILE *out)
{
    if (ncases <= 0)
        ncases = 210;
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    steer_tally T;
    memset(&T, 0, sizeof T);
    const double dur = 20.0;
    fprintf(out, "bench diagnose: %d generated cases of %.0f s (1 kHz, sensor noise of appendix D), "
                 "one hidden effect or none (every %dth case)\n", ncases, dur, EPSIL_FX_COUNT + 1);
    for (int i = 0; i < ncases; i++) {
        bench_case c;
        int rc = bench_case_run(&c, EPSIL_DIAG_STEERING, i, &base, &opt, out);
        if (rc != -1)
            T.t_sum += c.t_diag;
        if (rc < 0) {
            T.n_err++;
            continue;
        }
        steer_count(&T, &c, i, opt.min_excess, out);
        bench_case_free(&c);
    }
    steer_print(&T, ncases, dur, out);
    steer_timing(&base, &opt, out);
    return T.n_err ? 1 : 0;
}

/* ---------- actuator level ---------- */

/* the thesis case: the whole chain in lockstep (epsil sim), sine sweep, real actuators heavier
 * or lighter than the model; the default truth otherwise (k_act 3 % low), friction as the
 * model, then with the default truth friction (+15 %: actuator_friction). Returns the errors. */
static int actuator_thesis(const epsil_dact_options *opt, FILE *out)
{
    static const struct { double mass_scale, fric_scale; } th[] = { { 1.4, 1.0 }, { 0.8, 1.0 }, { 1.4, -1.0 } };
    int n_err = 0;
    for (size_t k = 0; k < sizeof th / sizeof th[0]; k++) {
        epsil_params p;
        epsil_params_defaults(&p);
        p.truth.act_mass_scale = th[k].mass_scale;
        if (th[k].fric_scale > 0)
            p.truth.act_friction_scale = th[k].fric_scale;
        epsil_run_table *t = epsil_run_table_new();
        epsil_lockstep_result lr;
        epsil_error err = { 0 };
        epsil_dact_run run;
        epsil_diag_result r;
        if (!t || epsil_lockstep_run(&p, "sine_sweep", 0.0, t, &lr, NULL, NULL, &err) < 0 ||
            epsil_dact_run_from_table(t, &run, &err) < 0 ||
            epsil_diagnose_actuator(&p, &run, opt, &r, &err) < 0) {
            fprintf(out, "thesis case %zu: %s\n", k, err.msg);
            n_err++;
            epsil_run_table_free(t);
            continue;
        }
        fprintf(out, "thesis case (lockstep sine_sweep, act_mass_scale %.2f, act_friction_scale %.2f): "
                     "truth delta_mass %.3g kg, k_act %.5g N/A ->", p.truth.act_mass_scale,
                p.truth.act_friction_scale, (p.truth.act_mass_scale - 1.0) * p.actuator.mass_kg,
                p.truth.k_act_scale * p.actuator.k_act_N_per_A);
        for (int i = 0; i < r.nfindings; i++)
            fprintf(out, " %s %.5g (%.0f %%)", epsil_dact_effect_name(r.findings[i].effect), r.findings[i].params[0],
                    r.findings[i].gain_pct);
        fprintf(out, "%s; unexplained: %s\n", r.nfindings ? "" : " none", r.after.hint);
        epsil_diag_result_free(&r);
        epsil_run_table_free(t);
    }
    return n_err;
}

/* epsil bench diagnose, actuator part: accuracy over ncases (>= 60) generated cases. */
int epsil_bench_diagnose_actuator(int ncases, FILE *out)
{
    if (ncases < 60)
        ncases = 60;
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_dact_options opt;
    epsil_dact_options_default(&opt);
    const double dur = 20.0;
    int per[EPSIL_AFX_COUNT] = { 0 }, ok[EPSIL_AFX_COUNT] = { 0 }, p10[EPSIL_AFX_COUNT] = { 0 };
    int p20[EPSIL_AFX_COUNT] = { 0 }, ncut[EPSIL_AFX_COUNT] = { 0 }, per2 = 0;
    double cut[EPSIL_AFX_COUNT] = { 0 };
    int n_clean = 0, n_false = 0, n_err = 0;
    double t_gen = 0, t_diag = 0;
    fprintf(out, "bench diagnose --level actuator: %d generated cases of %.0f s (bench plant, 1 kHz, "
                 "sensors of appendix D), one hidden effect or none (every 4th case)\n", ncases, dur);
    for (int i = 0; i < ncases; i++) {
        bench_case c;
        int rc = bench_case_run(&c, EPSIL_DIAG_ACTUATOR, i, &base, &opt, out);
        if (rc != -1) {
            t_gen += c.t_gen;
            t_diag += c.t_diag;
        }
        if (rc < 0) {
            n_err++;
            continue;
        }
        const epsil_diag_result *r = &c.r;
        int e = c.effect;
        if (c.neffects == 0) {
            n_clean++;
            n_false += r->nfindings > 0;
        } else {
            per[e]++;
            if (r->nfindings > 0 && r->findings[0].effect == e) {
                ok[e]++;
                double pe = epsil_dact_param_error(&c.ga.effects[0], &base, &r->findings[0], 0);
                p10[e] += pe <= 0.10;
                p20[e] += pe <= 0.20;
                if (e == EPSIL_AFX_ACTUATOR_RIPPLE)
                    per2 += epsil_dact_param_error(&c.ga.effects[0], &base, &r->findings[0], 1) <= 0.02;
            }
            if (r->nfindings > 0) {
                cut[e] += epsil_diag_result_cut_pct(r);
                ncut[e]++;
            }
        }
        bench_case_free(&c);
    }
    fprintf(out, "  %-17s %6s %9s %10s %10s %14s\n", "effect", "cases", "top ok", "param10%",
            "param20%", "held-out cut");
    int tot = 0, tok = 0, t10 = 0;
    for (int e = 0; e < EPSIL_AFX_COUNT; e++) {
        fprintf(out, "  %-17s %6d %8.0f%% %9.0f%% %9.0f%% %13.1f%%\n", epsil_dact_effect_name(e), per[e],
                per[e] ? 100.0 * ok[e] / per[e] : 0.0, ok[e] ? 100.0 * p10[e] / ok[e] : 0.0,
                ok[e] ? 100.0 * p20[e] / ok[e] : 0.0, ncut[e] ? cut[e] / ncut[e] : 0.0);
        tot += per[e];
        tok += ok[e];
        t10 += p10[e];
    }
    fprintf(out, "correct top effect: %d/%d = %.1f %%; parameter within 10 %% (of correct): %.1f %% "
                 "(mass, force constant, friction scale: of the deviation from the model; ripple: "
                 "amplitude)\n",
            tok, tot, tot ? 100.0 * tok / tot : 0.0, tok ? 100.0 * t10 / tok : 0.0);
    fprintf(out, "ripple period within 2 %%: %d/%d\n", per2, ok[EPSIL_AFX_ACTUATOR_RIPPLE]);
    fprintf(out, "false findings on clean runs: %d/%d = %.1f %%\n", n_false, n_clean,
            n_clean ? 100.0 * n_false / n_clean : 0.0);
    fprintf(out, "errors: %d; CPU per case: generator %.2f s, diagnose %.2f s\n", n_err,
            ncases ? t_gen / ncases : 0.0, ncases ? t_diag / ncases : 0.0);
    n_err += actuator_thesis(&opt, out);
    return n_err ? 1 : 0;
}
