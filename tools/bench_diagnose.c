/* epsil bench diagnose: accuracy of `epsil diagnose` over seeded generated cases (one hidden
 * catalogue effect each, or none), and its time on 60 s runs. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "core/params.h"
#include "tools/bench.h"
#include "tools/diagnose.h"
#include "tools/generator.h"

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
