/* The diagnose engine (diagnose_level.h): the rounds over a level's table and solver.
 *
 * Per round (greedy, up to max_findings):
 *  1. the held-out error of the model as it stands; at the noise floor (min_excess) it stops;
 *  2. the candidates: the level's ranking at the current model (or, rank_once, each effect
 *     alone ranked once before the rounds), best first;
 *  3. each candidate (up to max_candidates, while it is predicted to explain min_explained) is
 *     fitted by the level on the fit part and scored on the held-out rest: the held-out mean
 *     square left, each extra parameter charged `occam` (Occam);
 *  4. levels that refit earlier findings with a candidate in (refit) get the two best
 *     promising candidates refitted, each refitted finding counting as a parameter;
 *  5. the best is kept when its held-out cut reaches min_gain_pct (refit_gain_pct more per
 *     earlier finding it needed refitted).
 * The residual's structure (rmse, correlations, lag, dominant frequency, description) is
 * analysed before and after, the same way at both levels. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/diagnose_level.h"
#include "signal/stats.h"

const epsil_dx_level *epsil_dx_level_of(int level)
{
    return level == EPSIL_DIAG_ACTUATOR ? &epsil_dx_actuator : &epsil_dx_steering;
}

/* ---------- signal helpers ---------- */

double epsil_diag_corr(const double *a, const double *b, size_t i0, size_t i1)
{
    double ma = 0, mb = 0;
    size_t n = i1 - i0;
    if (n < 2)
        return 0.0;
    for (size_t i = i0; i < i1; i++) {
        ma += a[i];
        mb += b[i];
    }
    ma /= n;
    mb /= n;
    double sab = 0, saa = 0, sbb = 0;
    for (size_t i = i0; i < i1; i++) {
        double u = a[i] - ma, v = b[i] - mb;
        sab += u * v;
        saa += u * u;
        sbb += v * v;
    }
    return saa > 0 && sbb > 0 ? sab / sqrt(saa * sbb) : 0.0;
}

void epsil_diag_spectrum(const double *x, size_t n, double dt_s, size_t nf, double *freq_hz,
                         double *mag)
{
    size_t N = 1;
    while (N < n)
        N <<= 1;
    double *re = calloc(N, sizeof *re), *im = calloc(N, sizeof *im);
    if (!re || !im) {
        free(re);
        free(im);
        for (size_t k = 0; k < nf; k++)
            freq_hz[k] = mag[k] = 0.0;
        return;
    }
    double m = 0;
    for (size_t i = 0; i < n; i++)
        m += x[i];
    m /= (double)n;
    for (size_t i = 0; i < n; i++) /* Hann window */
        re[i] = (x[i] - m) * (0.5 - 0.5 * cos(2.0 * M_PI * (double)i / (double)(n - 1)));
    epsil_fft(re, im, N, 0);
    for (size_t k = 0; k < nf; k++) {
        size_t b = nf > 1 ? k * (N / 2) / (nf - 1) : 0;
        if (b > N / 2)
            b = N / 2;
        freq_hz[k] = (double)b / ((double)N * dt_s);
        mag[k] = 4.0 * hypot(re[b], im[b]) / (double)n; /* Hann: amplitude of a sine */
    }
    free(re);
    free(im);
}

/* ---------- structure of the residual ---------- */

/* dominant frequency of x above 0.05 Hz (block means over the level's block first) */
static double dominant_freq(const epsil_dx_level *L, const double *x, size_t n, double dt)
{
    size_t blk = (size_t)(L->an->spectrum_block_s / dt);
    if (blk < 1)
        blk = 1;
    size_t m = n / blk;
    if (m < 16)
        return 0.0;
    double *d = malloc(m * sizeof *d);
    if (!d)
        return 0.0;
    for (size_t i = 0; i < m; i++) {
        double s = 0;
        for (size_t j = 0; j < blk; j++)
            s += x[i * blk + j];
        d[i] = s / (double)blk;
    }
    size_t nf = L->an->spectrum_nf;
    if (nf == 0) { /* every bin */
        size_t N = 1;
        while (N < m)
            N <<= 1;
        nf = N / 2 + 1;
    }
    double *f = malloc(nf * sizeof *f), *a = malloc(nf * sizeof *a);
    double best = L->an->spectrum_floor, fbest = 0;
    if (f && a) {
        epsil_diag_spectrum(d, m, dt * (double)blk, nf, f, a);
        for (size_t k = 0; k < nf; k++)
            if (f[k] > 0.05 && a[k] > best) {
                best = a[k];
                fbest = f[k];
            }
    }
    free(f);
    free(a);
    free(d);
    return fbest;
}

/* lag of y behind m: the argmax over l of the normalised correlation of y(i) and m(i - l) */
static double lag_of(const epsil_dx_level *L, const double *y, const double *m, size_t a,
                     size_t b, double dt)
{
    int Lmax = (int)(L->an->lag_max_s / dt), st = dt < L->an->lag_coarse_dt ? 2 : 1;
    double bc = -2;
    int bl = 0;
    for (int l = -Lmax; l <= Lmax; l += st) {
        size_t i0, i1;
        if (L->an->lag_fixed_window) {
            i0 = a + (size_t)Lmax;
            i1 = b - (size_t)Lmax;
        } else {
            i0 = a + 1 + (size_t)(l > 0 ? l : 0);
            i1 = b - 1 - (size_t)(l < 0 ? -l : 0);
        }
        double sab = 0, saa = 0, sbb = 0;
        for (size_t i = i0; i < i1; i += 2) {
            double u = y[i], v = m[(size_t)((long)i - l)];
            sab += u * v;
            saa += u * u;
            sbb += v * v;
        }
        double r = saa > 0 && sbb > 0 ? sab / sqrt(saa * sbb) : 0;
        if (r > bc) {
            bc = r;
            bl = l;
        }
    }
    return bl * dt;
}

typedef struct engine {
    const epsil_dx_level *L;
    void *lv;
    const epsil_dx_policy *pol;
    epsil_diag_result *res;
    double wgt[EPSIL_DIAG_NCH];
} engine;

static void describe(const engine *E, epsil_diag_structure *st)
{
    const epsil_dx_level *L = E->L;
    double w = epsil_dx_wrmse(st->rmse, E->wgt);
    if (w < E->pol->min_excess) {
        snprintf(st->hint, sizeof st->hint, "at the noise floor (%.2f x)", w);
        return;
    }
    int top = st->top_var[0];
    if (fabs(st->corr[1][st->top_var[1]]) > fabs(st->corr[0][top]))
        top = st->top_var[1];
    int lagged = fabs(st->lag_s[0]) >= 0.003 || fabs(st->lag_s[1]) >= 0.003;
    snprintf(st->hint, sizeof st->hint, "%.2f x the noise floor; correlates most with %s: %s%s",
             w, L->cat->vars[top], L->cat->why[top], lagged ? L->cat->why[EPSIL_DIAG_NVAR] : "");
}

static double *copy_of(const double *x, size_t n)
{
    double *y = malloc(n * sizeof *y);
    if (y)
        memcpy(y, x, n * sizeof *y);
    return y;
}

/* the residuals into keep; with the final ones (plots), time and the variables they are plotted
 * against */
static int keep_series(engine *E, const epsil_dx_signals *s, double **keep, int plots)
{
    epsil_diag_result *res = E->res;
    res->n = s->n;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        if (!(keep[c] = copy_of(s->res[c], s->n)))
            return -ENOMEM;
    if (!plots)
        return 0;
    if (!(res->t_s = copy_of(s->t_s, s->n)))
        return -ENOMEM;
    for (int c = 0; c < E->L->cat->plot_channels; c++)
        for (int k = 0; k < EPSIL_DIAG_NPLOT; k++)
            if (!(res->plot_var[c][k] = copy_of(s->var[c][k], s->n)))
                return -ENOMEM;
    return 0;
}

/* the structure of model m's residual into st; keep: copies of the residuals (n each) */
static int structure(engine *E, const void *m, epsil_diag_structure *st, double **keep)
{
    const epsil_dx_level *L = E->L;
    epsil_dx_signals s;
    memset(&s, 0, sizeof s);
    int rc = L->sol->signals(E->lv, m, &s);
    if (rc < 0)
        return rc;
    memset(st, 0, sizeof *st);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        const double *r = s.res[c];
        double ss = 0;
        for (size_t i = s.a; i < s.b; i++)
            ss += r[i] * r[i];
        st->rmse[c] = s.b > s.a ? sqrt(ss / (double)(s.b - s.a)) : 0.0;
        st->noise[c] = E->res->noise[c];
        for (int k = 0; k < EPSIL_DIAG_NVAR; k++)
            if (s.var[c][k])
                st->corr[c][k] = epsil_diag_corr(r, s.var[c][k], s.a, s.b);
        st->lag_s[c] = lag_of(L, s.lag_y[c], s.lag_m[c], s.a, s.b, s.dt);
        st->dominant_freq_hz[c] = dominant_freq(L, r + s.a, s.b - s.a, s.dt);
    }
    if (L->sol->structure)
        L->sol->structure(E->lv, m, st);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        int top = 0;
        for (int k = 1; k < EPSIL_DIAG_NVAR; k++)
            if (fabs(st->corr[c][k]) > fabs(st->corr[c][top]))
                top = k;
        st->top_var[c] = top;
    }
    if (L->cat->why)
        describe(E, st);
    return keep ? keep_series(E, &s, keep, keep == E->res->res_after) : 0;
}

/* ---------- the rounds ---------- */

/* effects of a level (the steering catalogue has more than the result's ranking keeps,
 * EPSIL_DIAG_MAX_EFFECTS) and candidates (ripple and delay come with their own) */
enum { MAXE = 2 * EPSIL_DIAG_MAX_EFFECTS, MAXC = MAXE + 2 };

typedef struct scored {
    int k, tried;
    double score, gain, Jf, after[EPSIL_DIAG_NCH];
    int refitted[EPSIL_DIAG_MAX_FINDINGS];
    void *Q;
} scored;

typedef struct rstate {
    epsil_dx_cand cands[MAXC];
    int ncand;
    scored sc[MAXC];
    int nsc;
    double hb[EPSIL_DIAG_NCH], wb;
    void *scratch;
} rstate;

/* best first; equal shares keep their order */
static void sort_cands(epsil_dx_cand *c, int n)
{
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && c[j].explained > c[j - 1].explained; j--) {
            epsil_dx_cand t = c[j];
            c[j] = c[j - 1];
            c[j - 1] = t;
        }
}

static void store_rank(epsil_diag_result *res, const epsil_dx_cand *c, int n)
{
    for (int k = 0; k < n && k < EPSIL_DIAG_MAX_EFFECTS; k++) {
        res->rank[k].effect = c[k].effect;
        res->rank[k].explained = c[k].explained;
    }
    res->nrank = n < EPSIL_DIAG_MAX_EFFECTS ? n : EPSIL_DIAG_MAX_EFFECTS;
}

static int candidates(engine *E, rstate *R, const void *cur, const int *excluded, int rno,
                      epsil_error *err)
{
    const epsil_dx_level *L = E->L;
    R->ncand = 0;
    if (L->sel->rank_once) { /* the ranking of each effect alone, those not yet found */
        for (int r = 0; r < E->res->nrank; r++) {
            int e = E->res->rank[r].effect;
            if (!excluded[e])
                R->cands[R->ncand++] = (epsil_dx_cand){ e, E->res->rank[r].explained, 0.0, -1, 0.0 };
        }
        return 0;
    }
    int rc = L->sol->rank(E->lv, cur, excluded, R->cands, &R->ncand, err);
    if (rc < 0)
        return rc;
    sort_cands(R->cands, R->ncand);
    if (rno == 0)
        store_rank(E->res, R->cands, R->ncand);
    if (E->pol->verbose)
        for (int k = 0; k < R->ncand; k++)
            fprintf(stderr, "%s: round %d rank %d %s explained %.3f beta %.4g\n", L->trace, rno, k,
                    L->cat->effects[R->cands[k].effect].name, R->cands[k].explained, R->cands[k].step);
    return 0;
}

static double score_of(const engine *E, int e, double wa, int nrf)
{
    return -log(wa * wa) - E->L->sel->occam * (E->L->cat->effects[e].np - 1 + nrf);
}

/* how many of the earlier findings a candidate needed refitted (refitted: one flag each) */
static int count_refitted(const engine *E, const int *refitted)
{
    int n = 0;
    for (int j = 0; j < E->res->nfindings; j++)
        n += refitted[j];
    return n;
}

/* effect e's parameters as model Q has them, in the reported convention, into a bare f */
static void report_of(const engine *E, int e, const void *Q, epsil_diag_finding *f)
{
    memset(f, 0, sizeof *f);
    f->effect = e;
    f->nparams = E->L->cat->effects[e].np;
    E->L->sol->report(E->lv, Q, f);
}

/* 1 when the fit of effect e in Q (and the earlier findings refitted with it) lies inside the
 * plausible ranges; a rejected fit is noted, evidence for the unexplained verdict */
static int plausible(engine *E, int e, const void *Q, const int *refitted)
{
    const epsil_dx_level *L = E->L;
    for (int j = -1; L->sol->plausible && j < E->res->nfindings; j++) {
        if (j >= 0 && !(refitted && refitted[j]))
            continue;
        epsil_diag_finding f;
        epsil_diag_rejected why;
        report_of(E, j < 0 ? e : E->res->findings[j].effect, Q, &f);
        if (!L->sol->plausible(E->lv, &f, &why)) {
            epsil_dx_note_rejected(E->res, &why);
            return 0;
        }
    }
    return 1;
}

/* each candidate fitted and scored on the held-out part */
static void fit_candidates(engine *E, rstate *R, const void *cur, int rno)
{
    const epsil_dx_level *L = E->L;
    R->nsc = 0;
    for (int k = 0; k < R->ncand && k < E->pol->max_candidates; k++) {
        if (R->cands[k].explained < L->sel->min_explained)
            break;
        scored *s = &R->sc[R->nsc];
        memset(s->refitted, 0, sizeof s->refitted);
        s->tried = 0;
        if (L->sol->fit(E->lv, &R->cands[k], cur, s->Q, &s->Jf) < 0)
            continue;
        if (L->sol->heldout(E->lv, s->Q, 0, s->after) < 0)
            continue;
        if (!plausible(E, R->cands[k].effect, s->Q, NULL))
            continue; /* outside its plausible range: no finding */
        double wa = epsil_dx_wrmse(s->after, E->wgt);
        s->k = k;
        s->gain = 100.0 * (1.0 - wa / R->wb);
        s->score = score_of(E, R->cands[k].effect, wa, 0);
        if (E->pol->verbose) {
            char buf[256];
            L->sol->describe(E->lv, &R->cands[k], s->Q, s->Jf, buf, sizeof buf);
            fprintf(stderr, "%s: round %d %s, held-out %.4g -> %.4g (%.1f %%)\n", L->trace, rno,
                    buf, R->wb, wa, s->gain);
        }
        R->nsc++;
    }
}

/* later rounds: the two best promising candidates refitted jointly with the earlier findings,
 * which were fitted without them and may have bent to stand in for them */
static void refit_best(engine *E, rstate *R, const void *cur, int rno)
{
    const epsil_dx_level *L = E->L;
    for (int pass = 0; pass < 2 && L->sol->refit && E->res->nfindings > 0; pass++) {
        int bi = -1;
        for (int i = 0; i < R->nsc; i++)
            if (!R->sc[i].tried && R->sc[i].gain >= 0.5 * E->pol->min_gain_pct &&
                (bi < 0 || R->sc[i].score > R->sc[bi].score))
                bi = i;
        if (bi < 0)
            break;
        scored *s = &R->sc[bi];
        s->tried = 1;
        int e = R->cands[s->k].effect;
        memcpy(R->scratch, s->Q, L->sol->model_size);
        double Jq = s->Jf, Jj = s->Jf, after[EPSIL_DIAG_NCH];
        int rf[EPSIL_DIAG_MAX_FINDINGS] = { 0 };
        L->sol->refit(E->lv, cur, E->res, e, R->scratch, &Jj, rf);
        if (!(Jj < Jq) || L->sol->heldout(E->lv, R->scratch, 0, after) < 0)
            continue;
        const int nrf = count_refitted(E, rf);
        double wj = epsil_dx_wrmse(after, E->wgt);
        double sj = score_of(E, e, wj, nrf);
        if (E->pol->verbose)
            fprintf(stderr, "%s: round %d refit %s with the earlier findings: J fit %.4g -> %.4g, "
                    "held-out %.4g (%.1f %%)\n", L->trace, rno, L->cat->effects[e].name, Jq, Jj, wj,
                    100.0 * (1.0 - wj / R->wb));
        if (sj > s->score && plausible(E, e, R->scratch, rf)) {
            memcpy(s->Q, R->scratch, L->sol->model_size);
            s->score = sj;
            s->gain = 100.0 * (1.0 - wj / R->wb);
            memcpy(s->after, after, sizeof after);
            memcpy(s->refitted, rf, sizeof rf);
        }
    }
}

/* The candidates the held-out part does not tell apart from the best b (scores within one
 * parameter's Occam charge, as many parameters, neither needing earlier findings refitted, a
 * significant gain of their own) into f's alternatives, closest first: a column inertia and the
 * scale of both inertias, the rack's share behind the boost within the noise, come out 0.3 %
 * apart either way; which one leads is then the noise's choice, and the report says so. */
static void alternatives(engine *E, const rstate *R, const scored *b, epsil_diag_finding *f)
{
    const epsil_dx_level *L = E->L;
    const int eb = R->cands[b->k].effect;
    f->nalt = 0;
    if (count_refitted(E, b->refitted))
        return;
    for (int pass = 0; pass < EPSIL_DIAG_MAX_ALT; pass++) {
        int pick = -1;
        for (int i = 0; i < R->nsc; i++) {
            const scored *s = &R->sc[i];
            const int e = R->cands[s->k].effect;
            int taken = e == eb;
            for (int a = 0; a < f->nalt; a++)
                taken |= f->alt_effect[a] == e;
            if (taken || count_refitted(E, s->refitted) || L->cat->effects[e].np != L->cat->effects[eb].np ||
                !(b->score - s->score < L->sel->occam) || s->gain < E->pol->min_gain_pct)
                continue;
            if (pick < 0 || s->score > R->sc[pick].score)
                pick = i;
        }
        if (pick < 0)
            return;
        const scored *s = &R->sc[pick];
        epsil_diag_finding t;
        report_of(E, R->cands[s->k].effect, s->Q, &t);
        f->alt_effect[f->nalt] = t.effect;
        f->alt_param[f->nalt] = t.params[0];
        f->alt_gain_pct[f->nalt] = s->gain;
        f->nalt++;
    }
}

/* The best candidate, if significant, becomes a finding and the current model: 1 when one was
 * kept, 0 when none, negative errno. */
static int keep_best(engine *E, rstate *R, void *cur, int *excluded, epsil_error *err)
{
    const epsil_dx_level *L = E->L;
    epsil_diag_result *res = E->res;
    int besti = -1;
    for (int i = 0; i < R->nsc; i++)
        if (besti < 0 || R->sc[i].score > R->sc[besti].score)
            besti = i;
    if (besti < 0)
        return 0;
    const scored *b = &R->sc[besti];
    /* a finding that needs earlier ones refitted must cut more per refitted one */
    const int nrf = count_refitted(E, b->refitted);
    if (b->gain < E->pol->min_gain_pct + L->sel->refit_gain_pct * nrf)
        return 0;
    for (int j = 0; j < res->nfindings; j++) /* refitted with this one in */
        if (b->refitted[j])
            L->sol->report(E->lv, b->Q, &res->findings[j]);
    epsil_diag_finding *f = &res->findings[res->nfindings++];
    int e = R->cands[b->k].effect;
    f->effect = e;
    f->nparams = L->cat->effects[e].np;
    for (int j = 0; j < f->nparams; j++)
        f->param_names[j] = L->cat->effects[e].p[j].name;
    L->sol->report(E->lv, b->Q, f);
    alternatives(E, R, b, f);
    memcpy(f->rmse_heldout_before, R->hb, sizeof R->hb);
    memcpy(f->rmse_heldout_after, b->after, sizeof b->after);
    f->gain_pct = b->gain;
    excluded[e] = 1;
    memcpy(cur, b->Q, L->sol->model_size);
    int rc = L->sol->accept(E->lv, e, cur, err);
    return rc < 0 ? rc : 1;
}

/* The level's polish of the findings standing in cur; one it bends out of its plausible range
 * undoes the polish (the model and the findings as they were, the current simulation again). */
static int polish(engine *E, rstate *R, void *cur, epsil_error *err)
{
    const epsil_dx_level *L = E->L;
    epsil_diag_finding saved[EPSIL_DIAG_MAX_FINDINGS];
    memcpy(saved, E->res->findings, sizeof saved);
    memcpy(R->scratch, cur, L->sol->model_size);
    L->sol->polish(E->lv, cur, E->res);
    int all[EPSIL_DIAG_MAX_FINDINGS] = { 1, 1, 1 };
    if (plausible(E, E->res->findings[0].effect, cur, all))
        return 0;
    memcpy(E->res->findings, saved, sizeof saved);
    memcpy(cur, R->scratch, L->sol->model_size);
    return L->sol->accept(E->lv, -1, cur, err);
}

static int rounds(engine *E, rstate *R, void *cur, epsil_error *err)
{
    const epsil_dx_level *L = E->L;
    int excluded[MAXE] = { 0 };
    int maxf = E->pol->max_findings > EPSIL_DIAG_MAX_FINDINGS ? EPSIL_DIAG_MAX_FINDINGS
                                                              : E->pol->max_findings;
    for (int rno = 0; rno < maxf; rno++) {
        if (rno > 0 && L->sol->polish) {
            int rc = polish(E, R, cur, err);
            if (rc < 0)
                return rc;
        }
        L->sol->heldout(E->lv, cur, 1, R->hb);
        R->wb = epsil_dx_wrmse(R->hb, E->wgt);
        double wx = R->wb, ex[EPSIL_DIAG_NCH];
        const epsil_dx_eiv *X = epsil_dx_eiv_of(L);
        if (X && X->excess && X->excess(E->lv, cur, ex) == 0)
            wx = epsil_dx_wrmse(ex, E->wgt); /* the input noise's own share taken out */
        if (wx < E->pol->min_excess)
            break; /* the held-out residual is already at the noise floor */
        int rc = candidates(E, R, cur, excluded, rno, err);
        if (rc < 0)
            return rc;
        fit_candidates(E, R, cur, rno);
        refit_best(E, R, cur, rno);
        if ((rc = keep_best(E, R, cur, excluded, err)) <= 0)
            return rc;
    }
    return 0;
}

void epsil_dx_begin(epsil_diag_result *res, int level)
{
    memset(res, 0, sizeof *res);
    res->level = level;
}

int epsil_dx_run(const epsil_dx_level *L, void *lv, const epsil_dx_policy *pol, void *model,
                 epsil_diag_result *res, epsil_error *err)
{
    engine E = { L, lv, pol, res, { 0 } };
    if (L->cat->neffects > MAXE)
        return epsil_fail(err, -EINVAL, "%s catalogue of %d effects: the engine holds %d",
                          L->name, L->cat->neffects, MAXE);
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        E.wgt[c] = 1.0 / (res->noise[c] * res->noise[c]);
    rstate *R = calloc(1, sizeof *R);
    unsigned char *models = malloc((MAXC + 2) * L->sol->model_size);
    int rc = -ENOMEM;
    if (!R || !models)
        goto out;
    for (int i = 0; i < MAXC; i++)
        R->sc[i].Q = models + (size_t)i * L->sol->model_size;
    R->scratch = models + (size_t)MAXC * L->sol->model_size;
    void *given = models + (size_t)(MAXC + 1) * L->sol->model_size; /* the model as given */
    memcpy(given, model, L->sol->model_size);
    if ((rc = structure(&E, model, &res->before, pol->keep_series ? res->res_before : NULL)) < 0)
        goto out;
    if (L->sel->rank_once) {
        if ((rc = L->sol->rank(lv, model, (int[MAXE]){ 0 }, R->cands, &R->ncand,
                          err)) < 0)
            goto out;
        sort_cands(R->cands, R->ncand);
        store_rank(res, R->cands, R->ncand);
    }
    if ((rc = rounds(&E, R, model, err)) < 0)
        goto out;
    L->sol->finish(lv, model, res);
    rc = structure(&E, model, &res->after, pol->keep_series ? res->res_after : NULL);
    if (rc == 0)
        rc = epsil_dx_intervals(L, lv, given, model, res, pol->verbose);
    if (rc >= 0)
        rc = epsil_dx_unexplained(L, lv, model, res);
out:
    if (rc == -ENOMEM)
        rc = epsil_fail(err, -ENOMEM, "out of memory");
    free(R);
    free(models);
    return rc;
}

void epsil_diag_result_free(epsil_diag_result *res)
{
    free(res->t_s);
    res->t_s = NULL;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        free(res->res_before[c]);
        free(res->res_after[c]);
        res->res_before[c] = res->res_after[c] = NULL;
        for (int k = 0; k < EPSIL_DIAG_NPLOT; k++) {
            free(res->plot_var[c][k]);
            res->plot_var[c][k] = NULL;
        }
    }
    res->n = 0;
    free(res->ring_f_hz);
    res->ring_f_hz = NULL;
    for (int k = 0; k < 3; k++) {
        free(res->ring_psd_db[k]);
        res->ring_psd_db[k] = NULL;
    }
    res->ring_nf = 0;
}

double epsil_diag_result_cut_pct(const epsil_diag_result *r)
{
    if (r->nfindings == 0)
        return 0.0;
    const epsil_diag_finding *f0 = &r->findings[0], *fl = &r->findings[r->nfindings - 1];
    double b = 0, a = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        double w = 1.0 / (r->noise[c] * r->noise[c]);
        b += w * f0->rmse_heldout_before[c] * f0->rmse_heldout_before[c];
        a += w * fl->rmse_heldout_after[c] * fl->rmse_heldout_after[c];
    }
    return 100.0 * (1.0 - sqrt(a / b));
}

/* ---------- run checks ---------- */

int epsil_dx_check_values(const epsil_dx_runcheck *c, epsil_error *err)
{
    char w[320];
    for (int k = 0; k < c->ncols; k++) {
        const double *v = c->cols[k].v;
        for (size_t i = 0; v && i < c->n; i++)
            if (!isfinite(v[i])) {
                c->place(c->run, c->cols[k].name, i, w, sizeof w);
                return epsil_fail(err, -EINVAL, "%s%s", w, isnan(v[i]) ? c->nan_text : c->inf_text);
            }
    }
    /* unit plausibility: the sensors cannot read beyond these */
    int ngroups = 0;
    for (int k = 0; k < c->ncols; k++)
        if (c->cols[k].group + 1 > ngroups)
            ngroups = c->cols[k].group + 1;
    for (int g = 0; g < ngroups; g++)
        for (size_t i = 0; i < c->n; i++)
            for (int k = 0; k < c->ncols; k++) {
                const epsil_dx_column *col = &c->cols[k];
                if (col->group != g || !(col->lim > 0.0) || !col->v || !(fabs(col->v[i]) > col->lim))
                    continue;
                c->place(c->run, col->name, i, w, sizeof w);
                return epsil_fail(err, -EINVAL, "%s: |%g| beyond %g (%s)", w, col->v[i], col->lim,
                                  col->hint);
            }
    return 0;
}

int epsil_dx_check_run(const epsil_dx_runcheck *c, const double *t, epsil_error *err)
{
    int rc = epsil_dx_check_values(c, err);
    if (rc < 0)
        return rc;
    char w[320];
    size_t n = c->n;
    double dt = (t[n - 1] - t[0]) / (double)(n - 1);
    for (size_t i = 1; i < n; i++) {
        double d = t[i] - t[i - 1];
        if (!(d > 0.0)) {
            c->place(c->run, "t_s", i, w, sizeof w);
            return epsil_fail(err, -EINVAL, "%s: time not strictly increasing", w);
        }
        if (fabs(d - dt) > 0.01 * dt) {
            c->place(c->run, "t_s", i, w, sizeof w);
            return epsil_fail(err, -EINVAL, "%s: non-uniform sampling (step %.6g s, mean %.6g s)",
                              w, d, dt);
        }
    }
    double dur = t[n - 1] - t[0];
    if (dur < c->min_duration_s)
        return epsil_fail(err, -EINVAL, "run lasts %.4g s, %s at least %.4g s", dur, c->who,
                          c->min_duration_s);
    if (dt > c->max_step_s)
        return epsil_fail(err, -EINVAL, "column 't_s': step %.4g s too coarse (%s)", dt,
                          c->max_step_text);
    return 0;
}

int epsil_dx_missing_column(const epsil_run_table *t, const char *name, const char *unit_note,
                            const char *missing_note, epsil_error *err)
{
    const char *src = t->source ? t->source : "run";
    const char *us = strrchr(name, '_');
    size_t stem = us ? (size_t)(us - name) : strlen(name);
    for (size_t c = 0; c < t->ncols; c++)
        if (strncmp(t->names[c], name, stem) == 0 && t->names[c][stem] == '_')
            return epsil_fail(err, -EINVAL, "%s: column '%s' has the wrong unit or name: expected "
                              "'%s' (SI%s)", src, t->names[c], name, unit_note);
    return epsil_fail(err, -EINVAL, "%s: missing column '%s'%s", src, name, missing_note);
}
