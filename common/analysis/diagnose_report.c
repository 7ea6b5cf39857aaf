/* What a diagnose result says, for either level: the human summary, the JSON (docs/design.md), the
 * markdown report, the plots and the extended model file. One writer; each level's table
 * (epsil_dx_report) names its channels, labels and plots, and adds its own parts (the
 * steering level its input low-passes, the actuator level its band, unfiltered baseline,
 * position period, description and inertia compensation check). */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <cjson/cJSON.h>

#include "analysis/diagnose_level.h"
#include "io/plot.h"

/* where a level's own part goes */
enum { PART_HEAD, PART_BASELINE, PART_AFTER_BASELINE, PART_FINDINGS, PART_UNEXPLAINED,
       PART_STRUCTURE, PART_END };

typedef struct strbuf {
    char *s;
    size_t cap, len;
} strbuf;

static void add(strbuf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

struct epsil_dx_report {
    int name_width;                   /* channel names in the structure lines */
    const char *held[EPSIL_DIAG_NCH]; /* channel labels of the held-out figures */
    const char *unit;                 /* after an rmse of a channel */
    const char *rank_title;
    int rank_prec;
    const char *md_held[EPSIL_DIAG_NCH]; /* labels in the markdown findings table */
    int md_lag;                       /* the markdown's unexplained lines give the lag */
    void (*print_part)(const epsil_diag_result *r, const epsil_diag_structure *s, int part, FILE *f);
    void (*json_part)(const epsil_diag_result *r, int part, cJSON *o);
    void (*md_part)(const epsil_diag_result *r, int part, strbuf *b);
    /* plots: residual per channel in time, against the level's variables, spectrum */
    const char *res_file[EPSIL_DIAG_NCH], *res_title[EPSIL_DIAG_NCH], *res_ylabel[EPSIL_DIAG_NCH];
    const char *vs_file[EPSIL_DIAG_NPLOT], *vs_title[EPSIL_DIAG_NPLOT], *vs_xlabel[EPSIL_DIAG_NPLOT];
    const char *vs_ylabel;
    const char *spec_title, *spec_ylabel;
    double spec_fmax_hz, spec_fmax_band; /* shown up to spec_fmax_hz + spec_fmax_band x band */
};

/* ---------- print ---------- */

/* a finding counts as a named effect unless its interval says the run does not determine it */
static int named(const epsil_diag_finding *f)
{
    return !f->needs || f->determined;
}

static void named_effects(const epsil_dx_level *L, const epsil_diag_result *res, char *buf,
                          size_t len)
{
    size_t k = 0;
    buf[0] = '\0';
    for (int i = 0; i < res->nfindings; i++)
        if (named(&res->findings[i]) && k < len)
            k += (size_t)snprintf(buf + k, len - k, "%s%s", k ? ", " : "",
                                  L->cat->effects[res->findings[i].effect].name);
    if (!buf[0])
        snprintf(buf, len, "none");
}

static void print_structure(const epsil_dx_level *L, const epsil_diag_result *r,
                            const epsil_diag_structure *s, FILE *f)
{
    const epsil_dx_report *R = L->writer;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        fprintf(f, "  %-*s rmse %.4g (noise %.3g), dominant %.3g Hz, lag %+.1f ms, correlates with",
                R->name_width, L->cat->channels[c], s->rmse[c], s->noise[c], s->dominant_freq_hz[c],
                1e3 * s->lag_s[c]);
        for (int k = 0; k < EPSIL_DIAG_NVAR; k++)
            fprintf(f, " %s %+.2f", L->cat->vars[k], s->corr[c][k]);
        fprintf(f, "\n");
    }
    if (R->print_part)
        R->print_part(r, s, PART_STRUCTURE, f);
}

/* The verdict on what is left in one sentence (markdown: the significant case in bold); a ring the
 * model makes too, in its own phase, stays in the held-out figures and the sentence says so. */
static void verdict_text(const epsil_diag_unexplained *u, int md, char *v, size_t len)
{
    const int own = u->ring_effect >= 0 || u->ring_in_model;
    snprintf(v, len, "%s (%.2f x the noise floor held out, %.2f x what noise leaves below %.0f Hz%s): %s.",
             u->significant ? (md ? "**Significant structure the catalogue does not explain**"
                                  : "significant structure the catalogue does not explain")
                            : (md ? "Nothing significant left unexplained" : "nothing significant left unexplained"),
             u->excess, u->band_excess, u->sig[0].band_cut_hz,
             own ? "; these hold the ring, which the model makes in a phase of its own" : "", u->hint);
}

/* the fits left out as implausible, with their plausible ranges */
static void rejected_text(const epsil_dx_level *L, const epsil_diag_unexplained *u, char *v, size_t len)
{
    size_t o = 0;
    v[0] = '\0';
    for (int i = 0; i < u->nrejected && o < len; i++) {
        const epsil_diag_rejected *x = &u->rejected[i];
        o += (size_t)snprintf(v + o, len - o, "%s%s %s = %.4g (plausible %.4g to %.4g)", i ? ", " : "",
                              L->cat->effects[x->effect].name, L->cat->effects[x->effect].p[x->param].name,
                              x->value, x->lo, x->hi);
    }
}

void epsil_diag_result_print(const epsil_diag_result *res, FILE *f)
{
    const epsil_dx_level *L = epsil_dx_level_of(res->level);
    const epsil_dx_report *R = L->writer;
    R->print_part(res, NULL, PART_HEAD, f);
    fprintf(f, "residual before:\n");
    print_structure(L, res, &res->before, f);
    if (res->nrank) {
        fprintf(f, "ranking (%s):", R->rank_title);
        for (int i = 0; i < res->nrank && i < 6; i++)
            fprintf(f, " %s %.*f", L->cat->effects[res->rank[i].effect].name, R->rank_prec,
                    res->rank[i].explained);
        fprintf(f, "\n");
    }
    if (!res->nfindings)
        fprintf(f, "findings: none (no effect cuts the held-out error significantly)\n");
    for (int i = 0; i < res->nfindings; i++) {
        const epsil_diag_finding *x = &res->findings[i];
        fprintf(f, "finding %d: %s", i + 1, L->cat->effects[x->effect].name);
        for (int j = 0; j < x->nparams; j++) {
            fprintf(f, " %s=%.5g", x->param_names[j], x->params[j]);
            if (x->needs)
                fprintf(f, " [%.5g, %.5g]", x->ci_lo[j], x->ci_hi[j]);
        }
        if (x->channel[0])
            fprintf(f, " channel=%s", x->channel);
        if (x->needs && !x->determined)
            fprintf(f, "\n  not determined by this run: the 95 %% interval of %s holds the model's "
                    "own %.5g; it needs %s", x->param_names[0], x->model_value, x->needs);
        for (int a = 0; a < x->nalt; a++)
            fprintf(f, "%s%s %.5g (gain %.1f %%)", a ? "; " : "\n  not told apart by this run from: ",
                    L->cat->effects[x->alt_effect[a]].name, x->alt_param[a], x->alt_gain_pct[a]);
        if (x->basis == EPSIL_DIAG_BASIS_SPECTRUM)
            fprintf(f, "\n  fitted on the spectra (the run rings): the model rings at %.1f Hz with it, "
                    "log-spectral distance cut %.1f %%\n", x->ring_hz, x->gain_pct);
        else
            fprintf(f, "\n  held-out rmse %s %.4g -> %.4g%s, %s %.4g -> %.4g%s, gain %.1f %%\n",
                    R->held[0], x->rmse_heldout_before[0], x->rmse_heldout_after[0], R->unit,
                    R->held[1], x->rmse_heldout_before[1], x->rmse_heldout_after[1], R->unit,
                    x->gain_pct);
    }
    if (res->nfindings) {
        char named[256];
        named_effects(L, res, named, sizeof named);
        fprintf(f, "named effects (determined by this run): %s\n", named);
    }
    if (R->print_part)
        R->print_part(res, NULL, PART_FINDINGS, f);
    fprintf(f, "unexplained:\n");
    print_structure(L, res, &res->after, f);
    if (res->unexplained.assessed) {
        char v[640];
        verdict_text(&res->unexplained, 0, v, sizeof v);
        fprintf(f, "verdict: %s\n", v);
        if (res->unexplained.nrejected) {
            rejected_text(L, &res->unexplained, v, sizeof v);
            fprintf(f, "fits left out as implausible: %s\n", v);
        }
    }
}

/* ---------- JSON ---------- */

static cJSON *ch_obj(const epsil_dx_level *L, const double *v)
{
    cJSON *o = cJSON_CreateObject();
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        cJSON_AddNumberToObject(o, L->cat->channels[c], v[c]);
    return o;
}

/* params_ci: [lo, hi] per parameter, in the order and units of params; determined, needs */
static void json_ci(const epsil_diag_finding *f, cJSON *o)
{
    cJSON *ci = cJSON_AddArrayToObject(o, "params_ci");
    for (int j = 0; j < f->nparams; j++) {
        const double v[2] = { f->ci_lo[j], f->ci_hi[j] };
        cJSON_AddItemToArray(ci, cJSON_CreateDoubleArray(v, 2));
    }
    cJSON_AddBoolToObject(o, "determined", f->determined);
    cJSON_AddNumberToObject(o, "model_value", f->model_value);
    cJSON_AddStringToObject(o, "needs", f->needs);
}

static void json_findings(const epsil_dx_level *L, const epsil_diag_result *res, cJSON *root)
{
    cJSON *fa = cJSON_AddArrayToObject(root, "findings");
    for (int i = 0; i < res->nfindings; i++) {
        const epsil_diag_finding *f = &res->findings[i];
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "effect", L->cat->effects[f->effect].name);
        cJSON *pr = cJSON_AddObjectToObject(o, "params");
        for (int j = 0; j < f->nparams; j++)
            cJSON_AddNumberToObject(pr, f->param_names[j], f->params[j]);
        if (f->channel[0])
            cJSON_AddStringToObject(pr, "channel", f->channel);
        if (f->needs)
            json_ci(f, o);
        if (f->basis == EPSIL_DIAG_BASIS_SPECTRUM) { /* a ringing run's cause: gain_pct of the spectral distance */
            cJSON_AddStringToObject(o, "basis", "spectrum");
            cJSON_AddNumberToObject(o, "ring_hz", f->ring_hz);
        } else {
            cJSON_AddStringToObject(o, "basis", "time");
            cJSON_AddItemToObject(o, "rmse_heldout_before", ch_obj(L, f->rmse_heldout_before));
            cJSON_AddItemToObject(o, "rmse_heldout_after", ch_obj(L, f->rmse_heldout_after));
        }
        cJSON_AddNumberToObject(o, "gain_pct", f->gain_pct);
        cJSON *al = cJSON_AddArrayToObject(o, "alternatives"); /* not told apart by this run */
        for (int a = 0; a < f->nalt; a++) {
            cJSON *x = cJSON_CreateObject();
            cJSON_AddStringToObject(x, "effect", L->cat->effects[f->alt_effect[a]].name);
            cJSON_AddNumberToObject(x, "value", f->alt_param[a]);
            cJSON_AddNumberToObject(x, "gain_pct", f->alt_gain_pct[a]);
            cJSON_AddItemToArray(al, x);
        }
        cJSON_AddItemToArray(fa, o);
    }
    cJSON *ne = cJSON_AddArrayToObject(root, "named_effects"); /* the determined findings */
    for (int i = 0; i < res->nfindings; i++)
        if (named(&res->findings[i]))
            cJSON_AddItemToArray(ne, cJSON_CreateString(L->cat->effects[res->findings[i].effect].name));
}

/* the verdict on what no catalogue effect explains, and its signature (diagnose_unexplained.c) */
static void json_verdict(const epsil_dx_level *L, const epsil_diag_unexplained *u, cJSON *un)
{
    cJSON_AddBoolToObject(un, "significant", u->significant);
    if (!u->assessed)
        return;
    cJSON_AddNumberToObject(un, "excess", u->excess);
    cJSON_AddNumberToObject(un, "band_excess", u->band_excess);
    cJSON_AddStringToObject(un, "hint", u->hint);
    if (u->ring_channel >= 0) {
        cJSON *rg = cJSON_AddObjectToObject(un, "ringing");
        cJSON_AddStringToObject(rg, "channel", L->cat->channels[u->ring_channel]);
        cJSON_AddNumberToObject(rg, "frequency_hz", u->ring_hz);
        cJSON_AddNumberToObject(rg, "rms", u->ring_rms);
        cJSON_AddNumberToObject(rg, "share", u->ring_share);
        if (u->ring_effect >= 0) /* the finding whose spectrum matches it */
            cJSON_AddStringToObject(rg, "effect", L->cat->effects[u->ring_effect].name);
        cJSON_AddBoolToObject(rg, "in_model", u->ring_in_model);
    }
    cJSON *sg = cJSON_AddObjectToObject(un, "signature");
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        const epsil_diag_signature *g = &u->sig[c];
        cJSON *o = cJSON_AddObjectToObject(sg, L->cat->channels[c]);
        cJSON_AddNumberToObject(o, "excess", g->excess);
        cJSON_AddNumberToObject(o, "band_excess", g->band_excess);
        cJSON *b = cJSON_AddObjectToObject(o, "band_hz");
        cJSON_AddNumberToObject(b, "peak", g->peak_hz);
        cJSON_AddNumberToObject(b, "lo", g->band_lo_hz);
        cJSON_AddNumberToObject(b, "hi", g->band_hi_hz);
        cJSON_AddNumberToObject(b, "cut", g->band_cut_hz);
        cJSON_AddNumberToObject(o, "drift_share", g->drift_share);
        cJSON *h = cJSON_AddObjectToObject(o, "hysteresis");
        cJSON_AddNumberToObject(h, "vs_position", g->loop_pos);
        cJSON_AddNumberToObject(h, "vs_speed", g->loop_speed);
        cJSON_AddNumberToObject(h, "vs_position_norm", g->loop_pos_norm);
        cJSON_AddNumberToObject(h, "vs_speed_norm", g->loop_speed_norm);
        cJSON_AddStringToObject(o, "follows", epsil_diag_sig_names[g->follows]);
        cJSON *hf = cJSON_AddObjectToObject(o, "hidden_force");
        cJSON_AddStringToObject(hf, "law", epsil_diag_sig_names[g->hidden_law]);
        cJSON_AddNumberToObject(hf, "coefficient", g->hidden_coef);
        cJSON_AddNumberToObject(hf, "share", g->r2_hidden);
        cJSON_AddNumberToObject(hf, "excess", g->hidden_excess);
        cJSON *ag = cJSON_AddObjectToObject(o, "against");
        for (int k = 0; k < EPSIL_DIAG_NSIG; k++) {
            cJSON *x = cJSON_AddObjectToObject(ag, epsil_diag_sig_names[k]);
            cJSON_AddNumberToObject(x, "slope", g->coef[k]);
            cJSON_AddNumberToObject(x, "correlation", g->corr[k]);
            cJSON_AddNumberToObject(x, "phase_deg", g->phase_deg[k]);
        }
    }
    cJSON *rj = cJSON_AddArrayToObject(un, "rejected_fits");
    for (int i = 0; i < u->nrejected; i++) {
        const epsil_diag_rejected *x = &u->rejected[i];
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "effect", L->cat->effects[x->effect].name);
        cJSON_AddStringToObject(o, "param", L->cat->effects[x->effect].p[x->param].name);
        cJSON_AddNumberToObject(o, "value", x->value);
        cJSON_AddNumberToObject(o, "plausible_lo", x->lo);
        cJSON_AddNumberToObject(o, "plausible_hi", x->hi);
        cJSON_AddItemToArray(rj, o);
    }
}

char *epsil_diag_result_json(const epsil_diag_result *res)
{
    const epsil_dx_level *L = epsil_dx_level_of(res->level);
    const epsil_dx_report *R = L->writer;
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "level", L->name);
    R->json_part(res, PART_HEAD, root);
    cJSON *base = cJSON_AddObjectToObject(root, "baseline");
    cJSON_AddItemToObject(base, "rmse", ch_obj(L, res->baseline_rmse));
    R->json_part(res, PART_BASELINE, base);
    cJSON_AddItemToObject(base, "noise_floor", ch_obj(L, res->noise));
    R->json_part(res, PART_AFTER_BASELINE, root);
    json_findings(L, res, root);
    const epsil_diag_structure *s = &res->after;
    cJSON *un = cJSON_AddObjectToObject(root, "unexplained");
    cJSON_AddItemToObject(un, "rmse", ch_obj(L, s->rmse));
    cJSON_AddItemToObject(un, "dominant_frequency_hz", ch_obj(L, s->dominant_freq_hz));
    cJSON *cw = cJSON_AddObjectToObject(un, "correlates_with");
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        cJSON *o = cJSON_AddObjectToObject(cw, L->cat->channels[c]);
        int k = s->top_var[c];
        cJSON_AddStringToObject(o, "variable", L->cat->vars[k]);
        cJSON_AddNumberToObject(o, "correlation", s->corr[c][k]);
    }
    cJSON_AddItemToObject(un, "lag_s", ch_obj(L, s->lag_s));
    json_verdict(L, &res->unexplained, un);
    R->json_part(res, PART_UNEXPLAINED, un);
    cJSON *rk = cJSON_AddArrayToObject(root, "ranking");
    for (int i = 0; i < res->nrank; i++) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "effect", L->cat->effects[res->rank[i].effect].name);
        cJSON_AddNumberToObject(o, "explained", res->rank[i].explained);
        cJSON_AddItemToArray(rk, o);
    }
    R->json_part(res, PART_END, root);
    char *out = cJSON_Print(root);
    cJSON_Delete(root);
    return out;
}

/* ---------- markdown ---------- */

static void add(strbuf *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    if (b->len < b->cap)
        b->len += (size_t)vsnprintf(b->s + b->len, b->cap - b->len, fmt, ap);
    va_end(ap);
}

/* the findings the run does not determine, in words, and the effects it names */
static void md_determined(const epsil_dx_level *L, const epsil_diag_result *r, strbuf *b)
{
    for (int i = 0; i < r->nfindings; i++) {
        const epsil_diag_finding *f = &r->findings[i];
        for (int a = 0; a < f->nalt; a++)
            add(b, "\nFinding %d (%s) is not told apart by this run from %s %.5g (held-out gain %.1f %% "
                "against %.1f %%): it would take %s.\n", i + 1, L->cat->effects[f->effect].name,
                L->cat->effects[f->alt_effect[a]].name, f->alt_param[a], f->alt_gain_pct[a], f->gain_pct,
                epsil_dx_needs(r->level, f->alt_effect[a]) ? epsil_dx_needs(r->level, f->alt_effect[a])
                                                           : "a run that excites them differently");
        if (named(f))
            continue;
        add(b, "\nFinding %d (%s) is not determined by this run: the 95 %% interval of %s "
            "(%.5g .. %.5g) holds the model's own value %.5g. It would take %s.\n", i + 1,
            L->cat->effects[f->effect].name, f->param_names[0], f->ci_lo[0], f->ci_hi[0],
            f->model_value, f->needs);
    }
    if (r->nfindings) {
        char names[256];
        named_effects(L, r, names, sizeof names);
        add(b, "\nNamed effects (determined by this run): %s.\n", names);
    }
}

/* the verdict in words: flagged or not, the signature's hint, the fits left out */
static void md_verdict(const epsil_dx_level *L, const epsil_diag_unexplained *u, strbuf *b)
{
    if (!u->assessed)
        return;
    char v[640];
    verdict_text(u, 1, v, sizeof v);
    add(b, "%s\n\n", v);
    if (u->nrejected) {
        rejected_text(L, u, v, sizeof v);
        add(b, "Fits left out as implausible: %s.\n\n", v);
    }
}

static char *report_md(const epsil_diag_result *r, const char *run, const char *model,
                       const char *plots)
{
    const epsil_dx_level *L = epsil_dx_level_of(r->level);
    const epsil_dx_report *R = L->writer;
    strbuf b = { malloc(16384), 16384, 0 };
    if (!b.s)
        return NULL;
    add(&b, "# Diagnose: %s\n\nModel: `%s`, level: ", run, model);
    R->md_part(r, PART_HEAD, &b);
    add(&b, ".\n\n## Baseline\n\n");
    R->md_part(r, PART_BASELINE, &b);
    add(&b, "\n## Findings\n\n");
    if (!r->nfindings)
        add(&b, "None: no catalogue effect cuts the held-out error significantly.\n");
    else
        add(&b, "| # | effect | parameters | held-out rmse %s before -> after | %s before -> after | "
            "gain |\n|---|---|---|---|---|---|\n", R->md_held[0], R->md_held[1]);
    for (int i = 0; i < r->nfindings; i++) {
        const epsil_diag_finding *f = &r->findings[i];
        add(&b, "| %d | %s | ", i + 1, L->cat->effects[f->effect].name);
        for (int j = 0; j < f->nparams; j++) {
            add(&b, "%s = %.5g ", f->param_names[j], f->params[j]);
            if (f->needs)
                add(&b, "(95 %%: %.5g .. %.5g) ", f->ci_lo[j], f->ci_hi[j]);
        }
        if (f->channel[0])
            add(&b, "channel = %s", f->channel);
        if (f->basis == EPSIL_DIAG_BASIS_SPECTRUM)
            add(&b, "| fitted on the spectra: rings at %.1f Hz | | %.1f %% of the spectral distance |\n",
                f->ring_hz, f->gain_pct);
        else
            add(&b, "| %.4g -> %.4g | %.4g -> %.4g | %.1f %% |\n", f->rmse_heldout_before[0],
                f->rmse_heldout_after[0], f->rmse_heldout_before[1], f->rmse_heldout_after[1], f->gain_pct);
    }
    md_determined(L, r, &b);
    R->md_part(r, PART_FINDINGS, &b);
    add(&b, "\n## Unexplained\n\n");
    md_verdict(L, &r->unexplained, &b);
    R->md_part(r, PART_UNEXPLAINED, &b);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        int k = r->after.top_var[c];
        add(&b, "- %s: rmse %.4g%s (noise %.3g%s), dominant frequency %.3g Hz", L->cat->channels[c],
            r->after.rmse[c], R->unit, r->noise[c], R->unit, r->after.dominant_freq_hz[c]);
        if (R->md_lag)
            add(&b, ", lag %+.1f ms", 1e3 * r->after.lag_s[c]);
        add(&b, ", correlates most with %s (%.2f)\n", L->cat->vars[k], r->after.corr[c][k]);
    }
    if (plots) {
        add(&b, "\n## Plots\n\n");
        const char *files[EPSIL_DIAG_NCH + EPSIL_DIAG_NPLOT + 1] = { R->res_file[0], R->res_file[1],
            R->vs_file[0], R->vs_file[1], R->vs_file[2], R->vs_file[3], "spectrum.png" };
        for (size_t k = 0; k < sizeof files / sizeof files[0]; k++)
            add(&b, "![%s](%s/%s)\n\n", files[k], plots, files[k]);
        if (r->ring_nf > 0 && r->unexplained.ring_effect >= 0)
            add(&b, "![ring_spectrum.png](%s/ring_spectrum.png)\n\n", plots);
    }
    return b.s;
}

/* ---------- the levels' own parts ---------- */

static void steering_print(const epsil_diag_result *r, const epsil_diag_structure *s, int part,
                           FILE *f)
{
    (void)s;
    if (part != PART_HEAD)
        return;
    fprintf(f, "diagnose (steering level): baseline rmse sw_torque_Nm %.4g, rack_pos_m %.4g\n",
            r->baseline_rmse[0], r->baseline_rmse[1]);
    fprintf(f, "inputs low-passed (zero phase): angle %.3g Hz, forces %.3g Hz\n", r->angle_cutoff_hz,
            r->force_cutoff_hz);
}

static void steering_json(const epsil_diag_result *r, int part, cJSON *o)
{
    if (part != PART_AFTER_BASELINE)
        return;
    cJSON *inp = cJSON_AddObjectToObject(o, "inputs");
    cJSON_AddNumberToObject(inp, "angle_cutoff_hz", r->angle_cutoff_hz);
    cJSON_AddNumberToObject(inp, "force_cutoff_hz", r->force_cutoff_hz);
}

static void steering_md(const epsil_diag_result *r, int part, strbuf *b)
{
    if (part == PART_HEAD)
        add(b, "steering");
    if (part != PART_BASELINE)
        return;
    add(b, "| channel | rmse | noise floor |\n|---|---|---|\n");
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        add(b, "| %s | %.4g | %.3g |\n", epsil_diag_channel_names[c], r->baseline_rmse[c], r->noise[c]);
}

const epsil_dx_report epsil_dx_report_steering = {
    .name_width = 13, .held = { "sw_torque_Nm", "rack_pos_m" }, .unit = "", .rank_prec = 2,
    .rank_title = "share of the fit-part cost each effect explains, first round",
    .md_held = { "T_sw", "rack" }, .print_part = steering_print, .json_part = steering_json,
    .md_part = steering_md, .res_file = { "residual_torque.png", "residual_rack.png" },
    .res_title = { "Steering-wheel torque residual (measured - model)",
                   "Rack position residual (measured - model)" },
    .res_ylabel = { "torque residual [N.m]", "rack position residual [m]" },
    /* the torque residual against the rack's motion and force */
    .vs_file = { "residual_vs_position.png", "residual_vs_speed.png",
                 "residual_vs_acceleration.png", "residual_vs_force.png" },
    .vs_title = { "Torque residual vs rack position", "Torque residual vs rack speed",
                  "Torque residual vs rack acceleration", "Torque residual vs rack force" },
    .vs_xlabel = { "rack position [m]", "rack speed [m/s]", "rack acceleration [m/s^2]",
                   "tie-rod force sum [N]" }, .vs_ylabel = "torque residual [N.m]",
    .spec_title = "Spectrum of the torque residual", .spec_ylabel = "amplitude [N.m]",
    .spec_fmax_hz = 20.0,
};

static const char *compensation(const epsil_diag_result *r, const char *under, const char *over)
{
    return r->found_mass_kg > r->controller_mass_eq_kg ? under : over;
}

static void actuator_print(const epsil_diag_result *r, const epsil_diag_structure *s, int part,
                           FILE *f)
{
    if (part == PART_HEAD)
        fprintf(f, "diagnose (actuator level, band 0-%.0f Hz): baseline rmse %s %.4g N, %s %.4g N "
                "(unfiltered %.4g, %.4g N; noise floor %.3g N)\n", r->band_hz,
                epsil_dact_channel_names[0], r->baseline_rmse[0], epsil_dact_channel_names[1],
                r->baseline_rmse[1], r->baseline_rmse_raw[0], r->baseline_rmse_raw[1], r->noise[0]);
    if (part == PART_STRUCTURE)
        fprintf(f, "  best position period %.4g mm (%.3g N); %s\n", 1e3 * s->periodic_period_m,
                s->periodic_amplitude_N, s->hint);
    if (part == PART_FINDINGS && isfinite(r->found_mass_kg))
        fprintf(f, "inertia compensation: actuator mass %.4g kg (model %.4g kg), controller mass_eq_kg "
                "%.4g kg: %s by %.3g kg\n", r->found_mass_kg, r->model_mass_kg,
                r->controller_mass_eq_kg, compensation(r, "under-compensated", "over-compensated"),
                fabs(r->found_mass_kg - r->controller_mass_eq_kg));
}

static void actuator_json(const epsil_diag_result *r, int part, cJSON *o)
{
    const epsil_dx_level *L = &epsil_dx_actuator;
    if (part == PART_HEAD)
        cJSON_AddNumberToObject(o, "band_hz", r->band_hz);
    if (part == PART_BASELINE)
        cJSON_AddItemToObject(o, "rmse_unfiltered", ch_obj(L, r->baseline_rmse_raw));
    if (part == PART_UNEXPLAINED) {
        cJSON *per = cJSON_AddObjectToObject(o, "position_periodic");
        cJSON_AddNumberToObject(per, "period_m", r->after.periodic_period_m);
        cJSON_AddNumberToObject(per, "amplitude_N", r->after.periodic_amplitude_N);
        cJSON_AddStringToObject(o, "description", r->after.hint);
    }
    if (part == PART_END && isfinite(r->found_mass_kg)) {
        cJSON *cm = cJSON_AddObjectToObject(o, "inertia_compensation");
        cJSON_AddNumberToObject(cm, "controller_mass_eq_kg", r->controller_mass_eq_kg);
        cJSON_AddNumberToObject(cm, "model_mass_kg", r->model_mass_kg);
        cJSON_AddNumberToObject(cm, "actuator_mass_kg", r->found_mass_kg);
        cJSON_AddNumberToObject(cm, "under_compensated_kg", r->found_mass_kg - r->controller_mass_eq_kg);
    }
}

static void actuator_md(const epsil_diag_result *r, int part, strbuf *b)
{
    if (part == PART_HEAD)
        add(b, "actuator (current and rod position -> load-cell force; residuals compared in the "
            "band 0-%.0f Hz)", r->band_hz);
    if (part == PART_BASELINE) {
        add(b, "| channel | rmse (band) | rmse (unfiltered) | noise floor (band) |\n|---|---|---|---|\n");
        for (int c = 0; c < EPSIL_DIAG_NCH; c++)
            add(b, "| %s | %.4g | %.4g | %.3g |\n", epsil_dact_channel_names[c], r->baseline_rmse[c],
                r->baseline_rmse_raw[c], r->noise[c]);
    }
    if (part == PART_FINDINGS && isfinite(r->found_mass_kg))
        add(b, "\nInertia compensation: actuator mass %.4g kg (model [actuator] mass_kg %.4g kg); the "
            "controller's [controller] mass_eq_kg = %.4g kg %s it by %.3g kg.\n", r->found_mass_kg,
            r->model_mass_kg, r->controller_mass_eq_kg,
            compensation(r, "under-compensates", "over-compensates"),
            fabs(r->found_mass_kg - r->controller_mass_eq_kg));
    if (part == PART_UNEXPLAINED)
        add(b, "%s.\n\n", r->after.hint);
}

const epsil_dx_report epsil_dx_report_actuator = {
    .name_width = 20, .held = { "left", "right" }, .unit = " N", .md_held = { "left", "right" },
    .md_lag = 1, .rank_title = "share of the fit-part cost each effect alone explains",
    .rank_prec = 3, .print_part = actuator_print, .json_part = actuator_json, .md_part = actuator_md,
    .res_file = { "residual_left.png", "residual_right.png" },
    .res_title = { "Left load-cell force residual (measured - model)",
                   "Right load-cell force residual (measured - model)" },
    .res_ylabel = { "force residual [N]", "force residual [N]" }, .vs_ylabel = "force residual [N]",
    /* both sides' residuals against the rods' motion and the drive currents */
    .vs_file = { "residual_vs_position.png", "residual_vs_speed.png", "residual_vs_acceleration.png",
                 "residual_vs_current.png" },
    .vs_title = { "Load-cell residual vs rod position (both sides)",
                  "Load-cell residual vs rod speed (both sides)",
                  "Load-cell residual vs rod acceleration (both sides)",
                  "Load-cell residual vs drive current (both sides)" },
    .vs_xlabel = { "rod position [m]", "rod speed [m/s]", "rod acceleration [m/s^2]", "current [A]" },
    .spec_title = "Spectrum of the load-cell residual (rms of both sides)",
    .spec_ylabel = "amplitude [N]", .spec_fmax_band = 1.25,
};

/* ---------- plots ---------- */

static int plot_series(const char *dir, const char *file, const char *title, const char *xl,
                       const char *yl, const double *x, const double *y0, const double *y1,
                       size_t n, int scatter, epsil_error *err)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, file);
    epsil_plot *p = epsil_plot_new(900, 560);
    if (!p)
        return epsil_fail(err, -ENOMEM, "out of memory");
    epsil_plot_title(p, title);
    epsil_plot_labels(p, xl, yl);
    int rc = scatter ? epsil_plot_scatter(p, x, y0, n, "before") : epsil_plot_line(p, x, y0, n, "before");
    if (rc >= 0 && y1)
        rc = scatter ? epsil_plot_scatter(p, x, y1, n, "after") : epsil_plot_line(p, x, y1, n, "after");
    if (rc >= 0)
        rc = epsil_plot_write(p, path, err);
    epsil_plot_free(p);
    return rc < 0 ? rc : 0;
}

/* the channels the level plots against its variables, stacked (NULL: no memory) */
static double *stacked(const epsil_diag_result *r, double *const *per_channel, int k, size_t *m)
{
    double *s = malloc(EPSIL_DIAG_NCH * r->n * sizeof *s);
    *m = 0;
    for (int c = 0; s && c < EPSIL_DIAG_NCH; c++)
        if (r->plot_var[c][0]) {
            memcpy(s + *m, k < 0 ? per_channel[c] : r->plot_var[c][k], r->n * sizeof *s);
            *m += r->n;
        }
    return s;
}

static int plot_vs(const epsil_dx_report *R, const epsil_diag_result *r, const char *dir,
                   epsil_error *err)
{
    size_t m;
    double *rb = stacked(r, r->res_before, -1, &m), *ra = stacked(r, r->res_after, -1, &m);
    int rc = rb && ra ? 0 : epsil_fail(err, -ENOMEM, "out of memory");
    for (int k = 0; k < EPSIL_DIAG_NPLOT && rc >= 0; k++) {
        double *x = stacked(r, NULL, k, &m);
        if (!x) {
            rc = epsil_fail(err, -ENOMEM, "out of memory");
            break;
        }
        rc = plot_series(dir, R->vs_file[k], R->vs_title[k], R->vs_xlabel[k], R->vs_ylabel, x, rb,
                         ra, m, 1, err);
        free(x);
    }
    free(rb);
    free(ra);
    return rc;
}

/* every FFT bin, the rms over the plotted channels, up to the level's limit */
static int plot_spectrum(const epsil_dx_report *R, const epsil_diag_result *r, const char *dir,
                         epsil_error *err)
{
    size_t n = r->n, N = 1;
    while (N < n)
        N <<= 1;
    size_t nf = N / 2 + 1;
    double *f = malloc(nf * sizeof *f), *a0 = calloc(nf, sizeof *a0), *a1 = calloc(nf, sizeof *a1);
    double *m = malloc(nf * sizeof *m);
    int rc = 0;
    if (!f || !a0 || !a1 || !m) {
        rc = epsil_fail(err, -ENOMEM, "out of memory");
        goto out;
    }
    double dt = n > 1 ? (r->t_s[n - 1] - r->t_s[0]) / (double)(n - 1) : 1e-3;
    int nc = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        nc += r->plot_var[c][0] != NULL;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        if (!r->plot_var[c][0])
            continue;
        for (int j = 0; j < 2; j++) {
            double *acc = j ? a1 : a0;
            epsil_diag_spectrum(j ? r->res_after[c] : r->res_before[c], n, dt, nf, f, m);
            for (size_t k = 0; k < nf; k++)
                acc[k] = nc == 1 ? m[k] : acc[k] + 1.0 / nc * m[k] * m[k];
        }
    }
    for (size_t k = 0; nc > 1 && k < nf; k++) {
        a0[k] = sqrt(a0[k]);
        a1[k] = sqrt(a1[k]);
    }
    double fmax = R->spec_fmax_hz + R->spec_fmax_band * r->band_hz;
    size_t mm = 0;
    while (mm < nf && f[mm] <= fmax)
        mm++;
    rc = plot_series(dir, "spectrum.png", R->spec_title, "frequency [Hz]", R->spec_ylabel, f, a0, a1,
                     mm, 0, err);
out:
    free(f);
    free(a0);
    free(a1);
    free(m);
    return rc;
}

/* a ringing run's cause: the ring channel's spectra, the run's, the model's as given and with it */
static int plot_ring(const epsil_dx_level *L, const epsil_diag_result *r, const char *dir,
                     epsil_error *err)
{
    char path[1024], title[160], lab[96];
    snprintf(path, sizeof path, "%s/ring_spectrum.png", dir);
    snprintf(title, sizeof title, "%s: the ring at %.1f Hz (Welch spectra)",
             L->cat->channels[r->unexplained.ring_channel], r->unexplained.ring_hz);
    snprintf(lab, sizeof lab, "the model with %s", L->cat->effects[r->unexplained.ring_effect].name);
    epsil_plot *p = epsil_plot_new(900, 560);
    if (!p)
        return epsil_fail(err, -ENOMEM, "out of memory");
    epsil_plot_title(p, title);
    epsil_plot_labels(p, "frequency [Hz]", "power spectral density [dB re 1 unit^2/Hz]");
    int rc = epsil_plot_line(p, r->ring_f_hz, r->ring_psd_db[0], r->ring_nf, "the run");
    if (rc >= 0)
        rc = epsil_plot_line(p, r->ring_f_hz, r->ring_psd_db[1], r->ring_nf, "the model as given");
    if (rc >= 0)
        rc = epsil_plot_line(p, r->ring_f_hz, r->ring_psd_db[2], r->ring_nf, lab);
    if (rc >= 0)
        rc = epsil_plot_write(p, path, err);
    epsil_plot_free(p);
    return rc;
}

int epsil_diag_write_plots(const epsil_diag_result *r, const char *dir, epsil_error *err)
{
    const epsil_dx_report *R = epsil_dx_level_of(r->level)->writer;
    if (mkdir(dir, 0777) < 0 && errno != EEXIST)
        return epsil_fail(err, -errno, "%s: cannot create directory: %s", dir, strerror(errno));
    int rc = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH && rc >= 0; c++)
        rc = plot_series(dir, R->res_file[c], R->res_title[c], "time [s]", R->res_ylabel[c], r->t_s,
                         r->res_before[c], r->res_after[c], r->n, 0, err);
    if (rc >= 0)
        rc = plot_vs(R, r, dir, err);
    if (rc >= 0)
        rc = plot_spectrum(R, r, dir, err);
    if (rc >= 0 && r->ring_nf > 0 && r->unexplained.ring_effect >= 0)
        rc = plot_ring(epsil_dx_level_of(r->level), r, dir, err);
    return rc;
}

/* ---------- files ---------- */

int epsil_diag_write_json(const epsil_diag_result *res, const char *path, epsil_error *err)
{
    char *js = epsil_diag_result_json(res);
    size_t l = js ? strlen(js) : 0;
    char *js2 = js ? malloc(l + 2) : NULL;
    int rc;
    if (js2) {
        memcpy(js2, js, l);
        js2[l] = '\n';
        js2[l + 1] = '\0';
        rc = epsil_atomic_write_text(path, js2, NULL, err);
    } else {
        rc = epsil_fail(err, -ENOMEM, "out of memory");
    }
    free(js);
    free(js2);
    return rc;
}

int epsil_diag_write_extended(const epsil_diag_result *res, const char *path, epsil_error *err)
{
    return epsil_params_write_file(&res->extended, path, err);
}

/* The plots folder as the report's links need it: relative to the folder the report is in (the
 * report opens from anywhere). Both must exist; else the path as given. */
static const char *plots_from_report(const char *plots, const char *report, char *out, size_t n)
{
    char dir[PATH_MAX], a[PATH_MAX], b[PATH_MAX];
    snprintf(dir, sizeof dir, "%s", report);
    char *slash = strrchr(dir, '/');
    if (slash)
        *slash = '\0';
    else
        snprintf(dir, sizeof dir, ".");
    if (!plots || !realpath(dir[0] ? dir : "/", a) || !realpath(plots, b))
        return plots;
    size_t common = 0; /* the shared leading folders, at a '/' boundary */
    for (size_t i = 0; a[i] && a[i] == b[i]; i++)
        if (a[i + 1] == '/' || a[i + 1] == '\0')
            if (b[i + 1] == '/' || b[i + 1] == '\0')
                common = i + 1;
    if (strcmp(a, "/") == 0)
        common = 0;
    size_t len = 0;
    out[0] = '\0';
    for (const char *q = a + common; *q; q++) /* one ".." per folder of the report's below it */
        if (*q == '/')
            len += (size_t)snprintf(out + len, len < n ? n - len : 0, "../");
    const char *rest = b + common + (b[common] == '/');
    if (!*rest && len > 0)
        out[len - 1] = '\0'; /* "../" -> ".." */
    else
        snprintf(out + len, len < n ? n - len : 0, "%s", *rest ? rest : ".");
    return out;
}

int epsil_diag_write_report(const epsil_diag_result *res, const char *run, const char *model,
                            const char *plots, const char *path, epsil_error *err)
{
    char rel[PATH_MAX];
    char *md = report_md(res, run, model, plots_from_report(plots, path, rel, sizeof rel));
    int rc = md ? epsil_atomic_write_text(path, md, NULL, err) : epsil_fail(err, -ENOMEM, "out of memory");
    free(md);
    return rc;
}

void epsil_diag_default_params_path(const char *json_path, char *buf, size_t len)
{
    snprintf(buf, len, "%s", json_path);
    char *dot = strrchr(buf, '.'), *slash = strrchr(buf, '/');
    if (dot && (!slash || dot > slash))
        *dot = '\0';
    strncat(buf, ".params.ini", len - strlen(buf) - 1);
}
