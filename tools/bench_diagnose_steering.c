/* epsil bench diagnose, steering level: accuracy of `epsil diagnose` over seeded generated cases
 * on three EPS designs (generator.h: boosted, static_map, mid_boost; the design's parameter set is
 * the model given with the run) and four input families (weave, multisine, ramps, holds), a
 * third of them clean, and its CPU time on 60 s runs.
 *
 * Case i: design (i / 9 + i) mod 3; i mod 9 in {0, 1, 2}: clean; 3: an effect outside the
 * catalogue (generator_ooc.h, its uncatalogued kinds in turn); else a catalogue effect, the
 * effects in turn. An out-of-catalogue case counts as flagged when unexplained.significant. A catalogue case counts as right when the first determined finding names the
 * hidden effect; "not determined" when the engine reports the effect but says the run does not
 * determine it; "not excited" when the hidden effect's footprint (the model as given on the same case
 * recorded without noise, footprint below) would not lift the baseline to the floor test
 * (sqrt(1 + footprint^2) below min_excess). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "analysis/diagnose.h"
#include "analysis/generator.h"
#include "analysis/generator_ooc.h"
#include "core/params.h"
#include "tools/bench.h"


typedef struct cell {
    int n, ok;
} cell;

typedef struct steer_bench {
    int n_cat, n_exc, n_exc_ok, n_ok, n_undet, n_none, n_other, n_exc_alt;
    int n_spec, n_spec_cat, n_spec_ok; /* first findings from the spectra: all, catalogue cases, right */
    int n_det, n_p10, n_ci, n_ci_in;
    int n_clean, n_clean_false, n_clean_any, n_clean_flag;
    int n_ooc, n_ooc_flag, n_ooc_named;
    cell ooc[EPSIL_OOC_NKINDS];
    int n_err;
    cell eff[EPSIL_FX_COUNT][EPSIL_GEN_NDESIGN];
    cell fam[EPSIL_GEN_NMAN];           /* excited catalogue cases: right */
    cell fam_clean[EPSIL_GEN_NMAN];     /* clean cases: no named effect */
    cell design[EPSIL_GEN_NDESIGN];     /* excited catalogue cases: right */
    cell design_clean[EPSIL_GEN_NDESIGN];
    int conf[EPSIL_FX_COUNT][EPSIL_FX_COUNT + 1];
    double t_sum;
    int n_timed;
} steer_bench;

/* the first finding the engine calls determined (-1: none) */
static int first_named(const epsil_diag_result *r)
{
    for (int k = 0; k < r->nfindings; k++)
        if (r->findings[k].determined || !r->findings[k].needs)
            return k;
    return -1;
}

static double excess(const epsil_diag_result *r)
{
    double ex = 0;
    for (int ch = 0; ch < EPSIL_DIAG_NCH; ch++)
        ex += pow(r->baseline_rmse[ch] / r->noise[ch], 2) / EPSIL_DIAG_NCH;
    return sqrt(ex);
}

/* 1 when the run's first finding came from the spectra (a ringing run) */
static int spectral(steer_bench *B, const epsil_diag_result *r)
{
    const int s = r->nfindings > 0 && r->findings[0].basis == EPSIL_DIAG_BASIS_SPECTRUM;
    B->n_spec += s;
    return s;
}

static void count_clean(steer_bench *B, const epsil_gen_run *g, int design, const epsil_diag_result *r,
                        int i, FILE *out)
{
    spectral(B, r);
    const int named = first_named(r) >= 0;
    B->n_clean++;
    B->n_clean_false += named;
    B->n_clean_any += r->nfindings > 0;
    B->n_clean_flag += r->unexplained.significant;
    B->fam_clean[g->manoeuvre].n++;
    B->fam_clean[g->manoeuvre].ok += !named;
    B->design_clean[design].n++;
    B->design_clean[design].ok += !named;
    if (named)
        fprintf(out, "  false: case %d clean (%s, %s, baseline %.2f x noise) -> %s %.4g\n", i,
                epsil_gen_design_names[design], epsil_gen_manoeuvre_names[g->manoeuvre], excess(r),
                epsil_diag_effect_name(r->findings[first_named(r)].effect), r->findings[first_named(r)].params[0]);
}

/* The hidden effect's footprint: the same case recorded by perfect sensors (cfg with noise off:
 * the generator draws the effect and the manoeuvre before the noise), and the model as given
 * driven by its inputs; the rms of what it leaves over the noise floor (noise-weighted over the
 * channels). The truth's own measure of whether the run shows the effect, independent of the
 * engine's floor test (which sees the input sensors' noise through the model as well: on holds a
 * clean run's baseline is up to 9 x the floor). -1 when it cannot be computed. */
static double footprint(const epsil_params *base, const epsil_gen_config *cfg, const epsil_diag_options *opt)
{
    epsil_gen_config c = *cfg;
    c.noise = 0;
    epsil_gen_run g;
    epsil_error err = { 0 };
    if (epsil_gen_make(base, &c, &g, &err) < 0)
        return -1.0;
    epsil_diag_options o = *opt;
    o.max_findings = 0; /* the model as given only */
    epsil_diag_result r;
    double f = -1.0;
    if (epsil_diagnose_steering(base, &g.run, &o, &r, &err) == 0) {
        f = excess(&r);
        epsil_diag_result_free(&r);
    }
    epsil_gen_free(&g);
    return f;
}

static void count_effect(steer_bench *B, const epsil_gen_run *g, const epsil_params *base, int design,
                         const epsil_diag_result *r, double fp, double min_excess, int i, FILE *out)
{
    const int e = g->effects[0].effect;
    B->n_cat++;
    const double ex = excess(r);
    /* excited: the footprint alone would lift a perfect recording's baseline to the floor test */
    const int excited = fp > sqrt(min_excess * min_excess - 1.0);
    const int k = first_named(r);
    int top = k >= 0 ? r->findings[k].effect : EPSIL_FX_COUNT;
    /* one law at the rack named by its other name (epsil_diag_equivalent): right, its value
     * converted */
    double v_as = k >= 0 ? r->findings[k].params[0] : 0.0, v_conv = v_as;
    if (k >= 0 && top != e && epsil_diag_equivalent(base, top, v_as, e, &v_conv))
        top = e;
    int undet = 0;
    for (int j = 0; j < r->nfindings; j++)
        undet |= r->findings[j].effect == e && !r->findings[j].determined && r->findings[j].needs;
    B->conf[e][top]++;
    B->eff[e][design].n++;
    if (spectral(B, r)) {
        B->n_spec_cat++;
        B->n_spec_ok += top == e;
    }
    if (excited) {
        B->n_exc++;
        B->fam[g->manoeuvre].n++;
        B->design[design].n++;
    }
    if (top == e) {
        B->n_ok++;
        B->eff[e][design].ok++;
        if (excited) {
            B->n_exc_ok++;
            B->fam[g->manoeuvre].ok++;
            B->design[design].ok++;
        }
        const epsil_diag_finding *f = &r->findings[k];
        B->n_det++;
        const double pe = f->effect == e ? epsil_gen_param_error(&g->effects[0], f, 0)
                                         : fabs(v_conv - g->effects[0].params[0]) / fabs(g->effects[0].params[0]);
        B->n_p10 += pe <= 0.10;
        if (pe > 0.10)
            fprintf(out, "  off: case %d %s (%s, %s, truth %.4g, footprint %.2f x noise) -> %.4g [%.4g, %.4g], %.0f %% off\n",
                    i, epsil_diag_effect_name(e), epsil_gen_design_names[design],
                    epsil_gen_manoeuvre_names[g->manoeuvre], g->effects[0].params[0], fp, f->params[0],
                    f->ci_lo[0], f->ci_hi[0], 100.0 * pe);
        if (f->needs && f->effect == e) {
            /* the truth in the finding's reporting convention: params[0] of the generator's */
            const double v = g->effects[0].params[0];
            B->n_ci++;
            B->n_ci_in += v >= f->ci_lo[0] && v <= f->ci_hi[0];
        }
        return;
    }
    int alt = 0; /* the truth among the first finding's equals on this run (right value) */
    for (int a = 0; k >= 0 && a < r->findings[k].nalt; a++)
        alt |= r->findings[k].alt_effect[a] == e &&
               fabs(r->findings[k].alt_param[a] - g->effects[0].params[0]) <= 0.10 * fabs(g->effects[0].params[0]);
    B->n_exc_alt += excited && alt;
    if (undet)
        B->n_undet++;
    else if (top == EPSIL_FX_COUNT)
        B->n_none++;
    else
        B->n_other++;
    fprintf(out, "  miss: case %d %s (%s, %s, truth %.4g, footprint %.2f, baseline %.2f x noise) -> %s%s\n", i,
            epsil_diag_effect_name(e), epsil_gen_design_names[design], epsil_gen_manoeuvre_names[g->manoeuvre],
            g->effects[0].params[0], fp, ex, top < EPSIL_FX_COUNT ? epsil_diag_effect_name(top) : "none",
            undet ? " (found, not determined)" : alt ? " (the truth its equal on this run)" : excited ? "" : " (not excited)");
    if (r->unexplained.ring_channel >= 0)
        fprintf(out, "    unexplained: %s\n", r->unexplained.hint);
}

static void count_ooc(steer_bench *B, const epsil_ooc_run *o, int design, const epsil_diag_result *r, int i,
                      FILE *out)
{
    B->n_ooc++;
    spectral(B, r);
    B->ooc[o->kind].n++;
    const int flag = r->unexplained.significant, named = first_named(r) >= 0;
    B->n_ooc_flag += flag;
    B->ooc[o->kind].ok += flag;
    B->n_ooc_named += named;
    if (!flag)
        fprintf(out, "  not flagged: case %d %s (%s, %s, truth %.4g) -> %s; %s\n", i,
                epsil_ooc_kind_names[o->kind], epsil_gen_design_names[design],
                epsil_gen_manoeuvre_names[o->g.manoeuvre], o->params[0],
                named ? epsil_diag_effect_name(r->findings[first_named(r)].effect) : "no finding",
                r->unexplained.hint);
}

static double pct(int a, int b) { return b ? 100.0 * a / b : 0.0; }

static void print_tables(const steer_bench *B, FILE *out)
{
    fprintf(out, "per effect and design (right / cases):\n  %-20s", "effect");
    for (int d = 0; d < EPSIL_GEN_NDESIGN; d++)
        fprintf(out, " %12s", epsil_gen_design_names[d]);
    fprintf(out, "\n");
    for (int e = 0; e < EPSIL_FX_COUNT; e++) {
        fprintf(out, "  %-20s", epsil_diag_effect_name(e));
        for (int d = 0; d < EPSIL_GEN_NDESIGN; d++)
            fprintf(out, " %6d / %-3d", B->eff[e][d].ok, B->eff[e][d].n);
        fprintf(out, "\n");
    }
    fprintf(out, "per input family: right where excited, clean runs without a named effect\n");
    for (int m = 0; m < EPSIL_GEN_NMAN; m++)
        fprintf(out, "  %-10s %4d / %-4d = %5.1f %%   clean %3d / %-3d\n", epsil_gen_manoeuvre_names[m],
                B->fam[m].ok, B->fam[m].n, pct(B->fam[m].ok, B->fam[m].n), B->fam_clean[m].ok, B->fam_clean[m].n);
    fprintf(out, "per design: right where excited, clean runs without a named effect\n");
    for (int d = 0; d < EPSIL_GEN_NDESIGN; d++)
        fprintf(out, "  %-10s %4d / %-4d = %5.1f %%   clean %3d / %-3d\n", epsil_gen_design_names[d],
                B->design[d].ok, B->design[d].n, pct(B->design[d].ok, B->design[d].n), B->design_clean[d].ok,
                B->design_clean[d].n);
    fprintf(out, "outside the catalogue: flagged unexplained / cases\n");
    for (int k = 0; k < EPSIL_OOC_NKINDS; k++)
        if (B->ooc[k].n)
            fprintf(out, "  %-24s %3d / %-3d\n", epsil_ooc_kind_names[k], B->ooc[k].ok, B->ooc[k].n);
    fprintf(out, "confusion (truth: first named finding other than the truth):\n");
    for (int e = 0; e < EPSIL_FX_COUNT; e++) {
        int any = 0;
        for (int k = 0; k <= EPSIL_FX_COUNT; k++)
            if (k != e && B->conf[e][k]) {
                if (!any)
                    fprintf(out, "  %-20s ->", epsil_diag_effect_name(e));
                any = 1;
                fprintf(out, " %s %d", k < EPSIL_FX_COUNT ? epsil_diag_effect_name(k) : "none", B->conf[e][k]);
            }
        if (any)
            fprintf(out, "\n");
    }
}

static void print_summary(const steer_bench *B, int ncases, double dur, FILE *out)
{
    fprintf(out, "right effect named first where the run excites it (its noise-free footprint above the floor test): "
                 "%d/%d = %.1f %% (all catalogue cases: %d/%d = %.1f %%; not determined %d, none %d, other %d)\n",
            B->n_exc_ok, B->n_exc, pct(B->n_exc_ok, B->n_exc), B->n_ok, B->n_cat, pct(B->n_ok, B->n_cat),
            B->n_undet, B->n_none, B->n_other);
    fprintf(out, "right effect named first, or named its equal on this run with the truth's value "
                 "(finding.alternatives): %d/%d = %.1f %%\n",
            B->n_exc_ok + B->n_exc_alt, B->n_exc, pct(B->n_exc_ok + B->n_exc_alt, B->n_exc));
    fprintf(out, "parameter within 10 %% of the truth, determined right findings: %d/%d = %.1f %%\n", B->n_p10,
            B->n_det, pct(B->n_p10, B->n_det));
    fprintf(out, "truth inside the 95 %% interval: %d/%d = %.1f %%\n", B->n_ci_in, B->n_ci, pct(B->n_ci_in, B->n_ci));
    fprintf(out, "false findings on clean runs (a determined finding): %d/%d = %.1f %% (any finding: %d)\n",
            B->n_clean_false, B->n_clean, pct(B->n_clean_false, B->n_clean), B->n_clean_any);
    fprintf(out, "clean runs flagged unexplained.significant: %d/%d = %.1f %%\n", B->n_clean_flag, B->n_clean,
            pct(B->n_clean_flag, B->n_clean));
    fprintf(out, "out-of-catalogue runs flagged unexplained: %d/%d = %.1f %% (a catalogue effect named as well: %d; "
                 "the engine names none outside its plausible ranges)\n",
            B->n_ooc_flag, B->n_ooc, pct(B->n_ooc_flag, B->n_ooc), B->n_ooc_named);
    fprintf(out, "first finding from the spectra (a ringing run): %d cases (catalogue %d, right %d; clean and "
                 "outside the catalogue %d)\n", B->n_spec, B->n_spec_cat, B->n_spec_ok, B->n_spec - B->n_spec_cat);
    fprintf(out, "errors: %d; mean diagnose CPU per %.0f s case: %.2f s over %d cases\n", B->n_err, dur,
            B->n_timed ? B->t_sum / B->n_timed : 0.0, ncases);
}

/* CPU on 60 s runs of the boosted design (effects that need several rounds) */
static void timing(const epsil_diag_options *opt, FILE *out)
{
    const int timed[] = { EPSIL_GEN_NONE, EPSIL_FX_STICTION, EPSIL_FX_POSITION_RIPPLE, EPSIL_FX_PRESLIDING,
                          EPSIL_FX_BACKLASH };
    epsil_params base;
    epsil_gen_design(EPSIL_GEN_DESIGN_BOOSTED, &base);
    double tmax = 0, tsum = 0;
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
        double t0 = epsil_bench_cpu_s();
        if (epsil_diagnose_steering(&base, &g.run, opt, &r, &err) == 0) {
            double dt = epsil_bench_cpu_s() - t0;
            tsum += dt;
            tmax = fmax(tmax, dt);
            nt++;
            epsil_diag_result_free(&r);
        }
        epsil_gen_free(&g);
    }
    fprintf(out, "time per 60 s run (1 kHz): CPU mean %.2f s, max %.2f s over %d runs (one core)\n",
            nt ? tsum / nt : 0.0, tmax, nt);
}

/* out-of-catalogue case number k: the uncatalogued kinds in turn */
static void run_ooc(steer_bench *B, const epsil_params *base, int design, int k, int i, double dur,
                    const epsil_diag_options *opt, FILE *out)
{
    int kinds[EPSIL_OOC_NKINDS], nk = 0;
    for (int q = 0; q < EPSIL_OOC_NKINDS; q++)
        if (epsil_ooc_catalogued(q) < 0)
            kinds[nk++] = q;
    epsil_ooc_config oc;
    epsil_ooc_config_default(&oc);
    oc.seed = 1000u + (unsigned long)i;
    oc.duration_s = dur;
    oc.kind = kinds[k % nk];
    epsil_ooc_run o;
    epsil_error err = { 0 };
    if (epsil_ooc_make(base, &oc, &o, &err) < 0) {
        fprintf(out, "  case %d: generator: %s\n", i, err.msg);
        B->n_err++;
        return;
    }
    epsil_diag_result r;
    const double t0 = epsil_bench_cpu_s();
    const int rc = epsil_diagnose_steering(base, &o.g.run, opt, &r, &err);
    B->t_sum += epsil_bench_cpu_s() - t0;
    B->n_timed++;
    if (rc < 0) {
        fprintf(out, "  case %d: diagnose: %s\n", i, err.msg);
        B->n_err++;
    } else {
        count_ooc(B, &o, design, &r, i, out);
        epsil_diag_result_free(&r);
    }
    epsil_ooc_free(&o);
}

int epsil_bench_diagnose(int ncases, FILE *out)
{
    if (ncases <= 0)
        ncases = 360;
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    static steer_bench B;
    memset(&B, 0, sizeof B);
    const double dur = 20.0;
    fprintf(out, "bench diagnose: %d generated cases of %.0f s (1 kHz, sensor noise of appendix D) on %d EPS "
                 "designs, a third clean, one in nine outside the catalogue, the catalogue's %d effects in turn\n",
            ncases, dur, EPSIL_GEN_NDESIGN, EPSIL_FX_COUNT);
    int ncat = 0, nooc = 0;
    for (int i = 0; i < ncases; i++) {
        const int design = (i / 9 + i) % EPSIL_GEN_NDESIGN, slot = i % 9;
        epsil_params base;
        epsil_gen_design(design, &base);
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 1000u + (unsigned long)i;
        cfg.duration_s = dur;
        epsil_error err = { 0 };
        if (slot == 3) {
            run_ooc(&B, &base, design, nooc++, i, dur, &opt, out);
            continue;
        }
        cfg.effect[0] = slot < 3 ? EPSIL_GEN_NONE : ncat++ % EPSIL_FX_COUNT;
        epsil_gen_run g;
        if (epsil_gen_make(&base, &cfg, &g, &err) < 0) {
            fprintf(out, "  case %d: generator: %s\n", i, err.msg);
            B.n_err++;
            continue;
        }
        epsil_diag_result r;
        const double t0 = epsil_bench_cpu_s();
        const int rc = epsil_diagnose_steering(&base, &g.run, &opt, &r, &err);
        B.t_sum += epsil_bench_cpu_s() - t0;
        B.n_timed++;
        if (rc < 0) {
            fprintf(out, "  case %d: diagnose: %s\n", i, err.msg);
            B.n_err++;
            epsil_gen_free(&g);
            continue;
        }
        if (g.neffects == 0)
            count_clean(&B, &g, design, &r, i, out);
        else
            count_effect(&B, &g, &base, design, &r, footprint(&base, &cfg, &opt), opt.min_excess, i, out);
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
        if ((i + 1) % 30 == 0)
            fprintf(stderr, "bench diagnose: %d/%d cases\n", i + 1, ncases);
    }
    print_tables(&B, out);
    print_summary(&B, ncases, dur, out);
    timing(&opt, out);
    return B.n_err ? 1 : 0;
}
