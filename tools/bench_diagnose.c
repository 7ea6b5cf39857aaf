/* epsil bench diagnose: accuracy of `epsil diagnose` over seeded generated cases (one hidden
 * catalogue effect each, or none), and its time on 60 s runs; the actuator level likewise, and
 * on lockstep runs of the whole chain (the thesis case). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "core/params.h"
#include "tools/bench.h"
#include "analysis/diagnose.h"
#include "analysis/diagnose_actuator.h"
#include "analysis/generator.h"
#include "sim/lockstep.h"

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

int epsil_bench_diagnose(int ncases, FILE *out)
{
    if (ncases <= 0)
        ncases = 210;
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    int per_eff[EPSIL_FX_COUNT] = { 0 }, per_ok[EPSIL_FX_COUNT] = { 0 }, per_p10[EPSIL_FX_COUNT] = { 0 };
    int n_exc = 0, n_exc_ok = 0;
    int n_eff = 0, n_ok = 0, n_p10 = 0, n_p20 = 0, n_clean = 0, n_false = 0, n_err = 0, n_any = 0;
    double gain_sum = 0.0, cut_sum = 0.0, t_sum = 0.0;
    int n_cut = 0;
    int conf[EPSIL_FX_COUNT][EPSIL_FX_COUNT + 1]; /* truth x top finding (last: none) */
    memset(conf, 0, sizeof conf);
    const double dur = 20.0;
    fprintf(out, "bench diagnose: %d generated cases of %.0f s (1 kHz, sensor noise of appendix D), "
                 "one hidden effect or none (every %dth case)\n", ncases, dur, EPSIL_FX_COUNT + 1);
    for (int i = 0; i < ncases; i++) {
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 1000u + (unsigned long)i;
        cfg.duration_s = dur;
        int slot = i % (EPSIL_FX_COUNT + 1);
        cfg.effect[0] = slot == EPSIL_FX_COUNT ? EPSIL_GEN_NONE : slot;
        epsil_gen_run g;
        epsil_error err = { 0 };
        if (epsil_gen_make(&base, &cfg, &g, &err) < 0) {
            fprintf(out, "  case %d: generator: %s\n", i, err.msg);
            n_err++;
            continue;
        }
        epsil_diag_result r;
        double t0 = now_s();
        int rc = epsil_diagnose_steering(&base, &g.run, &opt, &r, &err);
        t_sum += now_s() - t0;
        if (rc < 0) {
            fprintf(out, "  case %d: diagnose: %s\n", i, err.msg);
            n_err++;
            epsil_gen_free(&g);
            continue;
        }
        if (g.neffects == 0) {
            n_clean++;
            n_false += r.nfindings > 0;
        } else {
            int e = g.effects[0].effect;
            n_eff++;
            per_eff[e]++;
            n_any += r.nfindings > 0;
            if (r.nfindings > 0) {
                gain_sum += r.findings[0].gain_pct;
                /* overall held-out cut of the noise-weighted rmse by all findings */
                const epsil_diag_finding *f0 = &r.findings[0], *fl = &r.findings[r.nfindings - 1];
                double b = 0, a = 0;
                for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
                    double w = 1.0 / (r.noise[c] * r.noise[c]);
                    b += w * f0->rmse_heldout_before[c] * f0->rmse_heldout_before[c];
                    a += w * fl->rmse_heldout_after[c] * fl->rmse_heldout_after[c];
                }
                cut_sum += 100.0 * (1.0 - sqrt(a / b));
                n_cut++;
            }
            /* excited: the hidden effect leaves a residual above the noise floor */
            double ex = 0;
            for (int c = 0; c < EPSIL_DIAG_NCH; c++)
                ex += pow(r.baseline_rmse[c] / r.noise[c], 2) / EPSIL_DIAG_NCH;
            int excited = sqrt(ex) > opt.min_excess;
            n_exc += excited;
            int top = r.nfindings > 0 ? r.findings[0].effect : EPSIL_FX_COUNT;
            conf[e][top]++;
            if (top != e)
                fprintf(out, "  miss: case %d %s (%s, truth %.4g, baseline %.2f x noise) -> %s%s\n", i,
                        epsil_diag_effect_name(e), epsil_gen_manoeuvre_names[g.manoeuvre],
                        g.effects[0].params[0], sqrt(ex), top < EPSIL_FX_COUNT ? epsil_diag_effect_name(top) : "none",
                        excited ? "" : " (not excited)");
            if (r.nfindings > 0 && r.findings[0].effect == e) {
                n_exc_ok += excited;
                n_ok++;
                per_ok[e]++;
                double pe = epsil_gen_param_error(&g.effects[0], &r.findings[0], 0);
                if (pe <= 0.10) {
                    n_p10++;
                    per_p10[e]++;
                }
                n_p20 += pe <= 0.20;
            }
        }
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
    }
    fprintf(out, "  %-20s %6s %9s %9s\n", "effect", "cases", "top ok", "param10%");
    for (int e = 0; e < EPSIL_FX_COUNT; e++)
        fprintf(out, "  %-20s %6d %4d %3.0f%% %4d %3.0f%%\n", epsil_diag_effect_name(e), per_eff[e],
                per_ok[e], per_eff[e] ? 100.0 * per_ok[e] / per_eff[e] : 0.0, per_p10[e],
                per_ok[e] ? 100.0 * per_p10[e] / per_ok[e] : 0.0);
    fprintf(out, "confusion (truth: top findings other than the truth):\n");
    for (int e = 0; e < EPSIL_FX_COUNT; e++) {
        int any = 0;
        for (int k = 0; k <= EPSIL_FX_COUNT; k++)
            if (k != e && conf[e][k]) {
                if (!any)
                    fprintf(out, "  %-20s ->", epsil_diag_effect_name(e));
                any = 1;
                fprintf(out, " %s %d", k < EPSIL_FX_COUNT ? epsil_diag_effect_name(k) : "none", conf[e][k]);
            }
        if (any)
            fprintf(out, "\n");
    }
    fprintf(out, "correct top effect: %d/%d = %.1f %% (some finding: %.1f %%)\n", n_ok, n_eff,
            n_eff ? 100.0 * n_ok / n_eff : 0.0, n_eff ? 100.0 * n_any / n_eff : 0.0);
    fprintf(out, "correct top effect where the manoeuvre excites it (baseline above 1.15 x noise): "
                 "%d/%d = %.1f %%\n", n_exc_ok, n_exc, n_exc ? 100.0 * n_exc_ok / n_exc : 0.0);
    fprintf(out, "parameter within 10 %% (of correct top): %d/%d = %.1f %%, within 20 %%: %.1f %%\n",
            n_p10, n_ok, n_ok ? 100.0 * n_p10 / n_ok : 0.0, n_ok ? 100.0 * n_p20 / n_ok : 0.0);
    fprintf(out, "held-out rmse cut (noise-weighted): top finding %.1f %%, all findings %.1f %% (mean over %d cases with findings)\n",
            n_cut ? gain_sum / n_cut : 0.0, n_cut ? cut_sum / n_cut : 0.0, n_cut);
    fprintf(out, "false findings on clean runs: %d/%d = %.1f %%\n", n_false, n_clean,
            n_clean ? 100.0 * n_false / n_clean : 0.0);
    fprintf(out, "errors: %d; mean diagnose CPU time per %.0f s case: %.2f s\n", n_err, dur,
            ncases ? t_sum / ncases : 0.0);
    /* time on 60 s runs (worst cases: effects that need several rounds) */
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
        if (epsil_gen_make(&base, &cfg, &g, &err) < 0)
            continue;
        epsil_diag_result r;
        double t0 = now_s(), w0 = wall_s();
        if (epsil_diagnose_steering(&base, &g.run, &opt, &r, &err) == 0) {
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
    return n_err ? 1 : 0;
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
        epsil_dact_gen_config cfg;
        epsil_dact_gen_config_default(&cfg);
        cfg.seed = 5000u + (unsigned long)i;
        cfg.duration_s = dur;
        int slot = i % (EPSIL_AFX_COUNT + 1);
        cfg.effect[0] = slot == EPSIL_AFX_COUNT ? EPSIL_DACT_GEN_NONE : slot;
        epsil_dact_gen_run g;
        epsil_error err = { 0 };
        double c0 = now_s();
        if (epsil_dact_gen_make(&base, &cfg, &g, &err) < 0) {
            fprintf(out, "  case %d: generator: %s\n", i, err.msg);
            n_err++;
            continue;
        }
        double c1 = now_s();
        epsil_dact_result r;
        int rc = epsil_diagnose_actuator(&base, &g.run, &opt, &r, &err);
        t_gen += c1 - c0;
        t_diag += now_s() - c1;
        if (rc < 0) {
            fprintf(out, "  case %d: diagnose: %s\n", i, err.msg);
            n_err++;
            epsil_dact_gen_free(&g);
            continue;
        }
        if (g.neffects == 0) {
            n_clean++;
            n_false += r.nfindings > 0;
        } else {
            int e = g.effects[0].effect;
            per[e]++;
            if (r.nfindings > 0 && r.findings[0].effect == e) {
                ok[e]++;
                double pe = epsil_dact_param_error(&g.effects[0], &base, &r.findings[0], 0);
                p10[e] += pe <= 0.10;
                p20[e] += pe <= 0.20;
                if (e == EPSIL_AFX_ACTUATOR_RIPPLE)
                    per2 += epsil_dact_param_error(&g.effects[0], &base, &r.findings[0], 1) <= 0.02;
            }
            if (r.nfindings > 0) {
                const epsil_dact_finding *f0 = &r.findings[0], *fl = &r.findings[r.nfindings - 1];
                double b = 0, a = 0;
                for (int c = 0; c < 2; c++) {
                    double w = 1.0 / (r.noise[c] * r.noise[c]);
                    b += w * f0->rmse_heldout_before[c] * f0->rmse_heldout_before[c];
                    a += w * fl->rmse_heldout_after[c] * fl->rmse_heldout_after[c];
                }
                cut[e] += 100.0 * (1.0 - sqrt(a / b));
                ncut[e]++;
            }
        }
        epsil_dact_result_free(&r);
        epsil_dact_gen_free(&g);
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
    /* the thesis case: the whole chain in lockstep (epsil sim), sine sweep, real actuators
     * heavier or lighter than the model; the default truth otherwise (k_act 3 % low), friction
     * as the model, then with the default truth friction (+15 %: actuator_friction) */
    static const struct { double mass_scale, fric_scale; } th[] = { { 1.4, 1.0 }, { 0.8, 1.0 }, { 1.4, -1.0 } };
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
        epsil_dact_result r;
        if (!t || epsil_lockstep_run(&p, "sine_sweep", 0.0, t, &lr, NULL, NULL, &err) < 0 ||
            epsil_dact_run_from_table(t, &run, &err) < 0 ||
            epsil_diagnose_actuator(&p, &run, &opt, &r, &err) < 0) {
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
        epsil_dact_result_free(&r);
        epsil_run_table_free(t);
    }
    return n_err ? 1 : 0;
}
