/* epsil diagnose beyond its catalogue (steering level): runs whose truth holds one effect the
 * catalogue lacks (generator_ooc.c: a torque-sensor offset and drift, a rack-position sensor
 * gain, a quadratic rack damping, a torque-sensor low-pass, a torque-dependent column
 * friction). Checks that no finding carries a parameter outside the plausible range of a real
 * steering system (the ranges stated here, from the physics, not the engine's table), that the
 * residual is flagged (unexplained.significant) with a signature that names what it follows,
 * and for the sensor gain that the residual's slope on the model's own output is the truth's
 * (g - 1); that the two generic terms now in the catalogue (rack_viscous_damping,
 * torque_sensor_gain) are named with their parameter within 20 %; that clean runs are not
 * flagged; the JSON block. Seeded runs of 20 s. A hidden rack force: on a synthetic residual
 * g(t) k x (g a given response to a unit rack force, varying along the run) the verdict's
 * hidden-force coefficient is k, also when a stand-in F took most of it (r = g k x - F, so
 * r = k g x - 1 F exactly); a generated centring-spring run is flagged with the spring named;
 * clean runs of each manoeuvre family are not flagged.
 *
 * `test_diagnose_unexplained --measure NCLEAN NPER` instead prints the false-alarm rate on
 * NCLEAN clean runs, the flag rate on NPER runs of each out-of-catalogue kind and how often the
 * two catalogued kinds are named; `--json SEED` one clean run's result. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cjson/cJSON.h>
#include <cmocka.h>

#include "analysis/diagnose.h"
#include "analysis/diagnose_level.h"
#include "analysis/generator.h"
#include "analysis/generator_ooc.h"
#include "core/params.h"

#define DUR 20.0

static void diagnose_opt(const epsil_gen_run *g, int max_findings, epsil_diag_result *r)
{
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    if (max_findings >= 0)
        opt.max_findings = max_findings;
    epsil_error err = { 0 };
    int rc = epsil_diagnose_steering(&base, &g->run, &opt, r, &err);
    if (rc < 0)
        fprintf(stderr, "diagnose: %s\n", err.msg);
    assert_int_equal(rc, 0);
}

static int make_ooc(int kind, unsigned long seed, int manoeuvre, epsil_ooc_run *o)
{
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_ooc_config cfg;
    epsil_ooc_config_default(&cfg);
    cfg.seed = seed;
    cfg.kind = kind;
    cfg.duration_s = DUR;
    cfg.manoeuvre = manoeuvre;
    epsil_error err = { 0 };
    int rc = epsil_ooc_make(&base, &cfg, o, &err);
    if (rc < 0)
        fprintf(stderr, "generator: %s\n", err.msg);
    return rc;
}

/* A real steering system's range of each catalogue parameter (reported convention), from the
 * physics and the figures, relative to the model where the effect is; NaN: no bound
 * checked. Independent of the engine's table: a friction within 0.3-3 x the model's, a
 * friction or inertia scale within 0.5-2, an assist gain within 0.6-1.6, a lag under 0.25 s,
 * a delay under 60 ms, a sensor gain within 0.75-1.33 ... */
static int plausible_here(const epsil_params *m, const epsil_diag_finding *f)
{
    double v = f->params[0];
    switch (f->effect) {
    case EPSIL_FX_ASSIST_LAG: return v < 0.25;
    case EPSIL_FX_ASSIST_GAIN: return v > 0.6 && v < 1.6;
    case EPSIL_FX_RACK_INERTIA: return m->steering.I2_kgm2 + v < 10.0 * m->steering.I2_kgm2 &&
                                       m->steering.I2_kgm2 + v > 0.3 * m->steering.I2_kgm2;
    case EPSIL_FX_COLUMN_INERTIA: return v < 2.0 * m->steering.I1_kgm2 && v > -0.7 * m->steering.I1_kgm2;
    case EPSIL_FX_COULOMB_FRICTION: return v > 0.3 * m->friction_rack.Fc_N && v < 3.0 * m->friction_rack.Fc_N;
    case EPSIL_FX_STICTION: return v > 0.3 * m->friction_rack.Fs_N && v < 4.0 * m->friction_rack.Fs_N;
    case EPSIL_FX_LOAD_FRICTION: return v >= 0.0 && v < 0.8;
    case EPSIL_FX_POSITION_RIPPLE: return v < 1.5 * m->friction_rack.Fc_N && f->params[1] < 0.06;
    case EPSIL_FX_TORSION_STIFFNESS: return v > 0.4 * m->steering.k1_Nm_per_rad && v < 2.5 * m->steering.k1_Nm_per_rad;
    case EPSIL_FX_BACKLASH: return v < 0.08;
    case EPSIL_FX_DELAY: return v < 0.06;
    case EPSIL_FX_PRESLIDING: return v > 0.01 * m->friction_rack.sigma0_N_per_m && v < 10.0 * m->friction_rack.sigma0_N_per_m;
    case EPSIL_FX_DIRECTION_ASYMMETRY: return fabs(v) < 1.2 * m->friction_rack.Fc_N;
    case EPSIL_FX_FRICTION_SCALE:
    case EPSIL_FX_INERTIA_SCALE: return v > 0.5 && v < 2.0;
    case EPSIL_FX_RACK_VISCOUS_DAMPING: return v > -0.8 * m->friction_rack.sigma2_Ns_per_m &&
                                               v < 14.0 * m->friction_rack.sigma2_Ns_per_m;
    case EPSIL_FX_TORQUE_SENSOR_GAIN: return v > 0.75 && v < 1.33;
    default: return 1;
    }
}

static void print_result(const char *what, const epsil_diag_result *r)
{
    printf("  %-24s findings:", what);
    for (int i = 0; i < r->nfindings; i++)
        printf(" %s %.4g", epsil_diag_effect_name(r->findings[i].effect), r->findings[i].params[0]);
    const epsil_diag_unexplained *u = &r->unexplained;
    for (int i = 0; i < u->nrejected; i++)
        printf("%s %s %.4g", i ? "," : "; rejected", epsil_diag_effect_name(u->rejected[i].effect),
               u->rejected[i].value);
    printf("; rejected %d; significant %d (excess %.2f, band %.2f / %.2f, r2 %.2f / %.2f, "
           "structured %.2f / %.2f)\n    %s\n", u->nrejected, u->significant, u->excess,
           u->sig[0].band_excess, u->sig[1].band_excess, u->sig[0].r2, u->sig[1].r2,
           u->sig[0].structured_excess, u->sig[1].structured_excess, u->hint);
}

/* a viscous damping among the findings (the EPS's or the rack's) */
static int named_damping(const epsil_diag_result *r)
{
    for (int i = 0; i < r->nfindings; i++)
        if (r->findings[i].effect == EPSIL_FX_ACTIVE_DAMPING || r->findings[i].effect == EPSIL_FX_RACK_VISCOUS_DAMPING)
            return 1;
    return 0;
}

/* the signature's best-followed regressor of the flagged channel */
static int follows(const epsil_diag_unexplained *u, int *ch)
{
    *ch = u->channel;
    return u->sig[*ch].follows;
}

/* an out-of-catalogue kind: no implausible finding, the residual flagged, its signature what
 * the kind's physics makes it follow */
static void check_ooc(int kind, unsigned long seed, int manoeuvre)
{
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_ooc_run o;
    assert_int_equal(make_ooc(kind, seed, manoeuvre, &o), 0);
    epsil_diag_result r;
    diagnose_opt(&o.g, -1, &r);
    char what[64];
    snprintf(what, sizeof what, "%s %.4g (seed %lu)", epsil_ooc_kind_names[kind], o.params[0], seed);
    print_result(what, &r);
    for (int i = 0; i < r.nfindings; i++)
        assert_true(plausible_here(&base, &r.findings[i]));
    const epsil_diag_unexplained *u = &r.unexplained;
    assert_true(u->assessed);
    assert_true(u->significant);
    int ch, k = follows(u, &ch);
    const epsil_diag_signature *g = &u->sig[ch];
    switch (kind) {
    case EPSIL_OOC_TORQUE_OFFSET_DRIFT: /* slow in time, on the torque */
        assert_int_equal(ch, EPSIL_DIAG_CH_TORQUE);
        assert_true(g->drift_share > 0.5);
        assert_non_null(strstr(u->hint, "drift"));
        break;
    case EPSIL_OOC_RACK_POS_GAIN: /* the rack reads (g - 1) x more: its own model value */
        assert_int_equal(ch, EPSIL_DIAG_CH_RACK);
        assert_true(k == EPSIL_DIAG_SIG_OUTPUT || k == EPSIL_DIAG_SIG_POS);
        assert_true(fabs(g->coef[EPSIL_DIAG_SIG_OUTPUT] - (o.params[0] - 1.0)) < 0.2 * fabs(o.params[0] - 1.0));
        assert_true(fabs(g->loop_pos_norm) < 0.3); /* no hysteresis: a gain, not a damping */
        break;
    case EPSIL_OOC_QUADRATIC_DAMPING: /* follows the motion, dissipates (a loop against
                                       * position), grows with |v| faster than a friction */
        assert_true(k == EPSIL_DIAG_SIG_SPEED || k == EPSIL_DIAG_SIG_SPEED_SQ ||
                    k == EPSIL_DIAG_SIG_DIRECTION || k == EPSIL_DIAG_SIG_DIRECTION_LOAD);
        if (named_damping(&r)) /* a linear damping took the law's mean: what is left of |v| v
                                * switches with the direction, a law not in the model */
            assert_non_null(strstr(u->hint, "law not in the model"));
        else {
            assert_true(g->loop_pos_norm > 0.2);
            assert_true(g->damping_part > fabs(g->friction_part));
            assert_non_null(strstr(u->hint, "damping law"));
        }
        break;
    case EPSIL_OOC_TORQUE_LOWPASS: /* measured ~ T - tau T': minus the torque's rate */
        assert_int_equal(ch, EPSIL_DIAG_CH_TORQUE);
        assert_non_null(strstr(u->hint, "filter or a delay"));
        assert_true(g->coef[EPSIL_DIAG_SIG_OUTPUT_RATE] < 0.0);
        break;
    case EPSIL_OOC_COLUMN_LOAD_FRICTION: /* switches with the motion, on the torque */
        assert_int_equal(ch, EPSIL_DIAG_CH_TORQUE);
        assert_true(k == EPSIL_DIAG_SIG_DIRECTION || k == EPSIL_DIAG_SIG_DIRECTION_LOAD ||
                    k == EPSIL_DIAG_SIG_SPEED || k == EPSIL_DIAG_SIG_SPEED_SQ);
        assert_true(g->loop_pos_norm > 0.2); /* dissipative: a loop against position */
        /* a friction or a damping law: once friction_scale took the friction's mean, what is
         * left (the part growing with the load) also grows with the speed */
        assert_non_null(strstr(u->hint, "law not in the model"));
        break;
    default:
        break;
    }
    epsil_diag_result_free(&r);
    epsil_ooc_free(&o);
}

static void t_offset_drift(void **s) { (void)s; for (unsigned long k = 1; k <= 2; k++) check_ooc(EPSIL_OOC_TORQUE_OFFSET_DRIFT, k, EPSIL_GEN_MULTISINE); }
static void t_rack_pos_gain(void **s) { (void)s; for (unsigned long k = 1; k <= 2; k++) check_ooc(EPSIL_OOC_RACK_POS_GAIN, k, EPSIL_GEN_MULTISINE); }
static void t_quadratic_damping(void **s) { (void)s; for (unsigned long k = 1; k <= 2; k++) check_ooc(EPSIL_OOC_QUADRATIC_DAMPING, k, EPSIL_GEN_WEAVE); }
static void t_torque_lowpass(void **s) { (void)s; for (unsigned long k = 1; k <= 2; k++) check_ooc(EPSIL_OOC_TORQUE_LOWPASS, k, EPSIL_GEN_MULTISINE); }
static void t_column_load_friction(void **s) { (void)s; for (unsigned long k = 2; k <= 3; k++) check_ooc(EPSIL_OOC_COLUMN_LOAD_FRICTION, k, EPSIL_GEN_MULTISINE); }

/* a generic term now in the catalogue: named, its parameter within 20 % of the truth */
static void check_catalogued(int kind, unsigned long seed, int manoeuvre)
{
    epsil_ooc_run o;
    assert_int_equal(make_ooc(kind, seed, manoeuvre, &o), 0);
    epsil_diag_result r;
    diagnose_opt(&o.g, -1, &r);
    char what[64];
    snprintf(what, sizeof what, "%s %.4g (seed %lu)", epsil_ooc_kind_names[kind], o.params[0], seed);
    print_result(what, &r);
    assert_true(r.nfindings >= 1);
    /* the rack damping may come as the EPS's active damping: the same law at the rack */
    epsil_params base;
    epsil_params_defaults(&base);
    double v = 0.0;
    assert_true(epsil_diag_equivalent(&base, r.findings[0].effect, r.findings[0].params[0],
                                      epsil_ooc_catalogued(kind), &v));
    assert_true(fabs(v - o.params[0]) <= 0.2 * fabs(o.params[0]));
    epsil_diag_result_free(&r);
    epsil_ooc_free(&o);
}

static void t_cat_torque_gain(void **s) { (void)s; check_catalogued(EPSIL_OOC_TORQUE_GAIN, 3, EPSIL_GEN_MULTISINE); }
static void t_cat_rack_damping(void **s) { (void)s; check_catalogued(EPSIL_OOC_RACK_DAMPING, 3, EPSIL_GEN_MULTISINE); }

/* the torque sensor's gain with no finding allowed: the residual is (g - 1) x the model's torque,
 * the signature's slope on the model's own output says g - 1 */
static void t_gain_signature(void **s)
{
    (void)s;
    epsil_ooc_run o;
    assert_int_equal(make_ooc(EPSIL_OOC_TORQUE_GAIN, 5, EPSIL_GEN_MULTISINE, &o), 0);
    epsil_diag_result r;
    diagnose_opt(&o.g, 0, &r);
    print_result("torque gain, no findings", &r);
    const epsil_diag_unexplained *u = &r.unexplained;
    assert_true(u->significant);
    double gm1 = o.params[0] - 1.0;
    assert_true(fabs(u->sig[0].coef[EPSIL_DIAG_SIG_OUTPUT] - gm1) < 0.15 * fabs(gm1));
    assert_true(fabs(u->sig[0].phase_deg[EPSIL_DIAG_SIG_OUTPUT]) < 20.0);
    assert_non_null(strstr(u->hint, "sensor gain"));
    /* the markdown report says so */
    char path[] = "/tmp/epsil_unexplained_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    epsil_error err = { 0 };
    assert_int_equal(epsil_diag_write_report(&r, "run.csv", "model.ini", NULL, path, &err), 0);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    char buf[16384];
    size_t nr = fread(buf, 1, sizeof buf - 1, f);
    buf[nr] = '\0';
    fclose(f);
    unlink(path);
    assert_non_null(strstr(buf, "Significant structure the catalogue does not explain"));
    assert_non_null(strstr(buf, "sensor gain"));
    epsil_diag_result_free(&r);
    epsil_ooc_free(&o);
}

/* clean runs (the truth is the model) are not flagged; the JSON carries the verdict */
/* An assist lag 2.7 x the mid boost's own (the generator's range) makes the truth's assist loop
 * ring: a limit cycle the stable model cannot follow in phase. The verdict flags it as an
 * oscillation on the torque at the frequency a plain DFT of the same run recorded without noise
 * finds above 15 Hz (held-out part), within 1.5 Hz; the same run's clean twin does not ring. The
 * spectra then name the cause: the assist lag, the truth's within 5 %, the model with it ringing
 * at that frequency too. */
static double peak_above(const double *x, size_t i0, size_t i1, double dt, double f0, double f1)
{
    double best = -1, fb = 0, m = 0;
    for (size_t i = i0; i < i1; i++)
        m += x[i] / (double)(i1 - i0);
    for (double f = f0; f <= f1; f += 0.1) {
        double re = 0, im = 0;
        for (size_t i = i0; i < i1; i++) {
            re += (x[i] - m) * cos(2.0 * M_PI * f * (double)i * dt);
            im += (x[i] - m) * sin(2.0 * M_PI * f * (double)i * dt);
        }
        if (re * re + im * im > best) {
            best = re * re + im * im;
            fb = f;
        }
    }
    return fb;
}

static void t_ringing(void **s)
{
    (void)s;
    epsil_params base;
    assert_int_equal(epsil_gen_design(EPSIL_GEN_DESIGN_MID, &base), 0);
    for (int clean = 0; clean < 2; clean++) {
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 7407;
        cfg.duration_s = 20.0;
        cfg.manoeuvre = EPSIL_GEN_WEAVE;
        cfg.effect[0] = clean ? EPSIL_GEN_NONE : EPSIL_FX_ASSIST_LAG;
        epsil_gen_run g, q;
        epsil_error err = { 0 };
        assert_int_equal(epsil_gen_make(&base, &cfg, &g, &err), 0);
        epsil_diag_options opt;
        epsil_diag_options_default(&opt);
        epsil_diag_result r;
        assert_int_equal(epsil_diagnose_steering(&base, &g.run, &opt, &r, &err), 0);
        const epsil_diag_unexplained *u = &r.unexplained;
        printf("  %s: ringing channel %d at %.2f Hz, %.3g rms, share %.2f; %s\n", clean ? "clean" : "lag",
               u->ring_channel, u->ring_hz, u->ring_rms, u->ring_share, u->hint);
        if (clean) {
            assert_int_equal(u->ring_channel, -1);
        } else {
            assert_true(g.truth.assist.tau_a_s > 2.5 * base.assist.tau_a_s);
            cfg.noise = 0;
            assert_int_equal(epsil_gen_make(&base, &cfg, &q, &err), 0);
            const double f = peak_above(q.run.sw_torque_Nm, (size_t)(0.6 * (double)q.run.n), q.run.n, 1e-3, 15.0, 100.0);
            printf("  the noise-free torque's peak above 15 Hz: %.2f Hz\n", f);
            assert_int_equal(u->ring_channel, 0);
            assert_true(fabs(u->ring_hz - f) < 1.5);
            assert_true(u->ring_rms > 10.0 * r.noise[0]);
            assert_non_null(strstr(u->hint, "rings"));
            /* the spectra name the loop's lag: the truth's within 5 %, ringing where it does */
            assert_true(r.nfindings >= 1);
            assert_int_equal(u->ring_effect, EPSIL_FX_ASSIST_LAG);
            assert_int_equal(r.findings[0].effect, EPSIL_FX_ASSIST_LAG);
            assert_int_equal(r.findings[0].basis, EPSIL_DIAG_BASIS_SPECTRUM);
            assert_true(fabs(r.findings[0].params[0] / g.truth.assist.tau_a_s - 1.0) < 0.05);
            assert_true(fabs(r.findings[0].ring_hz - f) < 1.5);
            epsil_gen_free(&q);
        }
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
    }
}

/* Beyond the generator's range: an assist lag 2.8-3.9 x the mid boost's own (its base scaled
 * by 1.4 before the draw), on two seeds the engine was not developed on. The truth rings; the
 * spectra name the assist lag first, the truth's within 5 %, the model with it ringing within
 * 1.5 Hz of a plain DFT of the noise-free truth's torque; the JSON and the text say so. The
 * extended model then rings itself: diagnosed against it, the ring is the model's own too. */
/* fontconfig (under cairo's text, the ring plot) keeps process-lifetime caches that
 * LeakSanitizer reports */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libfontconfig.so\nleak:libcairo.so\n";
}

static void remove_dir(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    for (struct dirent *e; (e = readdir(d));) {
        char p[512];
        if (e->d_name[0] == '.')
            continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        unlink(p);
    }
    closedir(d);
    assert_int_equal(rmdir(dir), 0);
}

static void t_ring_cause(void **s)
{
    (void)s;
    epsil_params base, gbase;
    assert_int_equal(epsil_gen_design(EPSIL_GEN_DESIGN_MID, &base), 0);
    gbase = base;
    gbase.assist.tau_a_s *= 1.4;
    const unsigned long seeds[] = { 9100, 9107 };
    for (int k = 0; k < 2; k++) {
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = seeds[k];
        cfg.duration_s = 20.0;
        cfg.effect[0] = EPSIL_FX_ASSIST_LAG;
        epsil_gen_run g, q;
        epsil_error err = { 0 };
        assert_int_equal(epsil_gen_make(&gbase, &cfg, &g, &err), 0);
        epsil_diag_options opt;
        epsil_diag_options_default(&opt);
        opt.keep_series = 1;
        epsil_diag_result r;
        assert_int_equal(epsil_diagnose_steering(&base, &g.run, &opt, &r, &err), 0);
        cfg.noise = 0;
        assert_int_equal(epsil_gen_make(&gbase, &cfg, &q, &err), 0);
        const double f = peak_above(q.run.sw_torque_Nm, (size_t)(0.6 * (double)q.run.n), q.run.n, 1e-3, 15.0, 100.0);
        const double ratio = g.truth.assist.tau_a_s / base.assist.tau_a_s;
        printf("  seed %lu: lag %.2f x, truth rings at %.2f Hz; %s\n", seeds[k], ratio, f, r.unexplained.hint);
        assert_true(ratio > 2.8);
        assert_int_equal(r.unexplained.ring_effect, EPSIL_FX_ASSIST_LAG);
        assert_true(r.nfindings >= 1);
        const epsil_diag_finding *f0 = &r.findings[0];
        assert_int_equal(f0->effect, EPSIL_FX_ASSIST_LAG);
        assert_int_equal(f0->basis, EPSIL_DIAG_BASIS_SPECTRUM);
        assert_true(fabs(f0->params[0] / g.truth.assist.tau_a_s - 1.0) < 0.05);
        assert_true(fabs(f0->ring_hz - f) < 1.5);
        /* its interval from the spectral distance holds the truth and not the model's own */
        printf("  assist_lag %.5g [%.5g, %.5g] for %.5g\n", f0->params[0], f0->ci_lo[0], f0->ci_hi[0],
               g.truth.assist.tau_a_s);
        assert_true(f0->ci_lo[0] <= g.truth.assist.tau_a_s && g.truth.assist.tau_a_s <= f0->ci_hi[0]);
        assert_true(f0->determined);
        assert_true(fabs(f0->model_value - base.assist.tau_a_s) < 1e-12);
        assert_true(fabs(r.extended.assist.tau_a_s / f0->params[0] - 1.0) < 1e-9); /* the extended model has it */
        /* the plotted spectra: at the ring the model with the cause within 6 dB of the run, the
         * model as given 10 dB or more below it; the plot written */
        assert_true(r.ring_nf > 0);
        size_t kr = 0;
        for (size_t i = 0; i < r.ring_nf; i++)
            if (fabs(r.ring_f_hz[i] - f) < fabs(r.ring_f_hz[kr] - f))
                kr = i;
        printf("  at %.1f Hz: run %.1f dB, as given %.1f dB, with the cause %.1f dB\n", r.ring_f_hz[kr],
               r.ring_psd_db[0][kr], r.ring_psd_db[1][kr], r.ring_psd_db[2][kr]);
        assert_true(fabs(r.ring_psd_db[2][kr] - r.ring_psd_db[0][kr]) < 6.0);
        assert_true(r.ring_psd_db[1][kr] < r.ring_psd_db[0][kr] - 10.0);
        char dir[] = "/tmp/epsil_test_ring_XXXXXX";
        assert_non_null(mkdtemp(dir));
        assert_int_equal(epsil_diag_write_plots(&r, dir, &err), 0);
        char png[64];
        snprintf(png, sizeof png, "%s/ring_spectrum.png", dir);
        struct stat st;
        assert_int_equal(stat(png, &st), 0);
        assert_true(st.st_size > 1000);
        remove_dir(dir);
        char *js = epsil_diag_result_json(&r);
        cJSON *root = cJSON_Parse(js);
        cJSON *j0 = cJSON_GetArrayItem(cJSON_GetObjectItem(root, "findings"), 0);
        assert_string_equal(cJSON_GetObjectItem(j0, "basis")->valuestring, "spectrum");
        cJSON *rg = cJSON_GetObjectItem(cJSON_GetObjectItem(root, "unexplained"), "ringing");
        assert_string_equal(cJSON_GetObjectItem(rg, "effect")->valuestring, "assist_lag");
        cJSON_Delete(root);
        free(js);
        if (k == 1) { /* against the extended model: it rings there itself, nothing to name */
            epsil_diag_result r2;
            assert_int_equal(epsil_diagnose_steering(&r.extended, &g.run, &opt, &r2, &err), 0);
            printf("  again, extended: %s\n", r2.unexplained.hint);
            assert_true(r2.unexplained.ring_in_model);
            assert_int_equal(r2.unexplained.ring_effect, -1);
            assert_true(r2.nfindings == 0 || r2.findings[0].basis == EPSIL_DIAG_BASIS_TIME);
            assert_non_null(strstr(r2.unexplained.hint, "makes too"));
            epsil_diag_result_free(&r2);
        }
        epsil_diag_result_free(&r);
        epsil_gen_free(&q);
        epsil_gen_free(&g);
    }
}

static void t_clean(void **s)
{
    (void)s;
    for (unsigned long seed = 1; seed <= 10; seed++) {
        epsil_params base;
        epsil_params_defaults(&base);
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 300 + seed;
        cfg.duration_s = DUR;
        cfg.effect[0] = EPSIL_GEN_NONE;
        epsil_gen_run g;
        epsil_error err = { 0 };
        assert_int_equal(epsil_gen_make(&base, &cfg, &g, &err), 0);
        epsil_diag_result r;
        diagnose_opt(&g, -1, &r);
        print_result("clean", &r);
        assert_true(r.unexplained.assessed);
        assert_false(r.unexplained.significant);
        if (seed == 1) {
            char *js = epsil_diag_result_json(&r);
            cJSON *root = cJSON_Parse(js);
            cJSON *un = cJSON_GetObjectItem(root, "unexplained");
            assert_non_null(un);
            assert_true(cJSON_IsFalse(cJSON_GetObjectItem(un, "significant")));
            cJSON *sg = cJSON_GetObjectItem(un, "signature");
            assert_non_null(sg);
            cJSON *tq = cJSON_GetObjectItem(sg, "sw_torque_Nm");
            assert_non_null(cJSON_GetObjectItem(tq, "band_hz"));
            assert_non_null(cJSON_GetObjectItem(tq, "hysteresis"));
            assert_non_null(cJSON_GetObjectItem(tq, "against"));
            cJSON_Delete(root);
            free(js);
        }
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
    }
}

/* ---- a hidden rack force on a synthetic level: the residual g(t) k x less a stand-in ---- */

#define SYN_N 20000
#define SYN_DT 0.001
#define SYN_K 15000.0     /* N/m: the hidden spring */
#define SYN_SIGMA 0.01    /* N m: the torque's white noise */

typedef struct syn {
    double t[SYN_N], x[SYN_N], v[SYN_N], a[SYN_N], F[SYN_N], dir[SYN_N], ym[SYN_N], xm[SYN_N];
    double g[SYN_N], gx[SYN_N], r0[SYN_N], r1[SYN_N], taken[SYN_N];
    double stand_in; /* 1: a stand-in fitted to g k x took what it could */
} syn;

static syn SY;

static void syn_make(double stand_in)
{
    syn *S = &SY;
    uint64_t st = 0x243F6A8885A308D3ull;
    S->stand_in = stand_in;
    for (size_t i = 0; i < SYN_N; i++) {
        double t = (double)i * SYN_DT, w1 = 2.0 * M_PI * 0.4, w2 = 2.0 * M_PI * 1.1;
        S->t[i] = t;
        S->x[i] = 0.02 * sin(w1 * t) + 0.01 * sin(w2 * t + 0.5);
        S->v[i] = 0.02 * w1 * cos(w1 * t) + 0.01 * w2 * cos(w2 * t + 0.5);
        S->a[i] = -0.02 * w1 * w1 * sin(w1 * t) - 0.01 * w2 * w2 * sin(w2 * t + 0.5);
        S->F[i] = 60000.0 * S->x[i];
        S->dir[i] = S->v[i] > 1e-4 ? 1.0 : (S->v[i] < -1e-4 ? -1.0 : 0.0);
        S->ym[i] = 3.0 * sin(w1 * t - 0.3);
        S->xm[i] = S->x[i];
        /* the boost moves the response to a rack force by a factor 5 along the run */
        S->g[i] = 0.001 * (3.0 + 2.0 * sin(2.0 * M_PI * 0.07 * t));
        S->gx[i] = S->g[i] * S->x[i];
        /* the stand-in's shape: a position ripple of period 60 mm through the same response */
        S->taken[i] = S->g[i] * sin(2.0 * M_PI * S->x[i] / 0.06);
        double u1 = ((double)((st = st * 6364136223846793005ull + 1442695040888963407ull) >> 11) + 0.5) / 9007199254740992.0;
        double u2 = ((double)((st = st * 6364136223846793005ull + 1442695040888963407ull) >> 11) + 0.5) / 9007199254740992.0;
        double z = sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
        S->r0[i] = SYN_SIGMA * z;
        S->r1[i] = 1e-6 * sqrt(-2.0 * log(u1)) * sin(2.0 * M_PI * u2);
    }
    /* the stand-in fitted to the force by least squares on the fit part (its first 60 %):
     * F = beta q takes stand_in (0 or 1) of what q can; r = g k x - F */
    double qq = 0.0, qh = 0.0;
    for (size_t i = 0; i < SYN_N * 6 / 10; i++) {
        qq += S->taken[i] * S->taken[i];
        qh += S->taken[i] * SYN_K * S->gx[i];
    }
    double beta = stand_in * qh / qq;
    for (size_t i = 0; i < SYN_N; i++) {
        S->taken[i] *= beta;
        S->r0[i] += SYN_K * S->gx[i] - S->taken[i];
    }
}

static int syn_signals(void *lv, const void *m, epsil_dx_signals *s)
{
    (void)lv;
    (void)m;
    syn *S = &SY;
    memset(s, 0, sizeof *s);
    s->n = SYN_N;
    s->b = SYN_N;
    s->dt = SYN_DT;
    s->t_s = S->t;
    s->res[0] = S->r0;
    s->res[1] = S->r1;
    s->lag_m[0] = s->lag_y[0] = S->ym;
    s->lag_m[1] = s->lag_y[1] = S->xm;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        s->var[c][EPSIL_DIAG_VAR_POS] = S->x;
        s->var[c][EPSIL_DIAG_VAR_SPEED] = S->v;
        s->var[c][EPSIL_DIAG_VAR_ACC] = S->a;
        s->var[c][EPSIL_DIAG_VAR_FORCE] = S->F;
        s->var[c][EPSIL_DIAG_VAR_DIRECTION] = S->dir;
        s->var[c][EPSIL_DIAG_VAR_TORQUE_RATE] = S->a;
    }
    return 0;
}

static int syn_hidden(void *lv, const void *m, double *const *sens, double *const *taken)
{
    (void)lv;
    (void)m;
    for (size_t i = 0; i < SYN_N; i++) {
        sens[0][i] = SY.g[i];
        sens[1][i] = 1e-7; /* the rack barely moves under a rack force: no law there */
        taken[0][i] = SY.taken[i];
        taken[1][i] = 0.0;
    }
    return 0;
}

static int syn_plausible(void *lv, const epsil_diag_finding *f, epsil_diag_rejected *why)
{
    (void)lv;
    (void)f;
    (void)why;
    return 1;
}

static void check_synthetic(double stand_in)
{
    syn_make(stand_in);
    epsil_dx_solver sol;
    memset(&sol, 0, sizeof sol);
    sol.signals = syn_signals;
    sol.plausible = syn_plausible;
    sol.hidden_force = syn_hidden;
    epsil_dx_level L = epsil_dx_steering; /* its catalogue's channel names */
    L.sol = &sol;
    epsil_diag_result *r = calloc(1, sizeof *r);
    assert_non_null(r);
    r->n_fit = SYN_N * 6 / 10;
    r->noise[0] = SYN_SIGMA;
    r->noise[1] = 1e-6;
    assert_int_equal(epsil_dx_unexplained(&L, NULL, NULL, r), 0);
    const epsil_diag_unexplained *u = &r->unexplained;
    const epsil_diag_signature *g = &u->sig[0];
    printf("  synthetic spring (stand-in %.0f): law %s k %.5g share %.3f hidden %.2f "
           "structured %.2f\n    %s\n", stand_in, epsil_diag_sig_names[g->hidden_law],
           g->hidden_coef, g->r2_hidden, g->hidden_excess, g->structured_excess, u->hint);
    assert_true(u->significant);
    assert_int_equal(u->channel, EPSIL_DIAG_CH_TORQUE);
    assert_int_equal(g->hidden_law, EPSIL_DIAG_SIG_HF_POS);
    assert_true(fabs(g->hidden_coef - SYN_K) < 0.03 * SYN_K);
    if (stand_in == 0.0) /* nothing taken: the slope on g x alone is k too */
        assert_true(fabs(g->coef[EPSIL_DIAG_SIG_HF_POS] - SYN_K) < 0.03 * SYN_K);
    assert_non_null(strstr(u->hint, "centring spring"));
    free(r);
}

static void t_hidden_synthetic(void **s) { (void)s; check_synthetic(0.0); check_synthetic(1.0); }

/* a generated centring spring on ramps (a seed used nowhere else; on weaves with the default
 * model the findings take most of it and what is left is near the floor): flagged, the position
 * law named with a spring of the truth's sign and size (within 25 %) */
static void t_centring_spring(void **s)
{
    (void)s;
    static const struct { unsigned long seed; int man; } runs[] = { { 45, EPSIL_GEN_RAMPS } };
    for (size_t q = 0; q < sizeof runs / sizeof runs[0]; q++) {
        epsil_ooc_run o;
        assert_int_equal(make_ooc(EPSIL_OOC_CENTRING_SPRING, runs[q].seed, runs[q].man, &o), 0);
        epsil_diag_result r;
        diagnose_opt(&o.g, -1, &r);
        char what[64];
        snprintf(what, sizeof what, "centring_spring %.4g (seed %lu)", o.params[0], runs[q].seed);
        print_result(what, &r);
        const epsil_diag_signature *g = &r.unexplained.sig[EPSIL_DIAG_CH_TORQUE];
        printf("    hidden force: %s %.4g, share %.2f, excess %.2f\n",
               epsil_diag_sig_names[g->hidden_law], g->hidden_coef, g->r2_hidden, g->hidden_excess);
        assert_true(r.unexplained.significant);
        assert_int_equal(r.unexplained.channel, EPSIL_DIAG_CH_TORQUE);
        assert_int_equal(g->hidden_law, EPSIL_DIAG_SIG_HF_POS);
        assert_true(fabs(g->hidden_coef - o.params[0]) < 0.25 * o.params[0]);
        assert_non_null(strstr(r.unexplained.hint, "centring spring"));
        epsil_diag_result_free(&r);
        epsil_ooc_free(&o);
    }
}

/* clean runs of each manoeuvre family (seeds used nowhere else) but the holds: not flagged, the
 * hidden-force test quiet (on holds the model's own mismatch, drift-like, flags some clean runs
 * with or without it: docs/performance.md) */
static void t_clean_families(void **s)
{
    (void)s;
    for (int man = EPSIL_GEN_WEAVE; man <= EPSIL_GEN_HOLDS; man++) {
        epsil_params base;
        epsil_params_defaults(&base);
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 420 + (unsigned long)man;
        cfg.duration_s = DUR;
        cfg.effect[0] = EPSIL_GEN_NONE;
        cfg.manoeuvre = man;
        epsil_gen_run g;
        epsil_error err = { 0 };
        assert_int_equal(epsil_gen_make(&base, &cfg, &g, &err), 0);
        epsil_diag_result r;
        diagnose_opt(&g, -1, &r);
        print_result(epsil_gen_manoeuvre_names[man], &r);
        for (int c = 0; c < EPSIL_DIAG_NCH && man != EPSIL_GEN_HOLDS; c++)
            assert_true(r.unexplained.sig[c].hidden_excess < 1.5);
        if (man != EPSIL_GEN_HOLDS)
            assert_false(r.unexplained.significant);
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
    }
}

/* the false-alarm and flag rates (not a test: `--measure NCLEAN NPER`) */
static int measure(int nclean, int nper)
{
    static const int kinds[] = { EPSIL_OOC_TORQUE_OFFSET_DRIFT, EPSIL_OOC_RACK_POS_GAIN,
                                 EPSIL_OOC_QUADRATIC_DAMPING, EPSIL_OOC_TORQUE_LOWPASS,
                                 EPSIL_OOC_COLUMN_LOAD_FRICTION, EPSIL_OOC_CENTRING_SPRING };
    epsil_params base;
    epsil_params_defaults(&base);
    int fa = 0;
    double bmax = 0;
    for (int k = 0; k < nclean; k++) {
        epsil_gen_config cfg;
        epsil_gen_config_default(&cfg);
        cfg.seed = 1000 + (unsigned long)k;
        cfg.duration_s = DUR;
        cfg.effect[0] = EPSIL_GEN_NONE;
        epsil_gen_run g;
        epsil_error err = { 0 };
        if (epsil_gen_make(&base, &cfg, &g, &err) < 0)
            return 1;
        epsil_diag_result r;
        epsil_diag_options opt;
        epsil_diag_options_default(&opt);
        if (epsil_diagnose_steering(&base, &g.run, &opt, &r, &err) < 0)
            return 1;
        fa += r.unexplained.significant;
        bmax = fmax(bmax, r.unexplained.band_excess);
        printf("clean %2d %-9s findings %d excess %.3f band %.3f %.3f r2 %.3f %.3f structured "
               "%.3f %.3f sig %d\n", k, epsil_gen_manoeuvre_names[g.manoeuvre], r.nfindings,
               r.unexplained.excess, r.unexplained.sig[0].band_excess,
               r.unexplained.sig[1].band_excess, r.unexplained.sig[0].r2, r.unexplained.sig[1].r2,
               r.unexplained.sig[0].structured_excess, r.unexplained.sig[1].structured_excess,
               r.unexplained.significant);
        if (getenv("EPSIL_MEASURE_VERBOSE")) {
            const epsil_diag_signature *q = &r.unexplained.sig[0];
            printf("   peak %.3g band %.3g-%.3g drift %.2f loops %.2f %.2f follows %s corr", q->peak_hz,
                   q->band_lo_hz, q->band_hi_hz, q->drift_share, q->loop_pos_norm, q->loop_speed_norm,
                   epsil_diag_sig_names[q->follows]);
            for (int j = 0; j < EPSIL_DIAG_NSIG; j++)
                printf(" %+.2f", q->corr[j]);
            printf("\n");
        }
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
    }
    printf("clean: %d / %d flagged, largest band excess %.3f\n", fa, nclean, bmax);
    int nk = (int)(sizeof kinds / sizeof kinds[0]), flag_all = 0, imp_all = 0, tot = 0;
    for (int q = 0; q < nk; q++) {
        int flagged = 0, implausible = 0;
        for (int k = 0; k < nper; k++) {
            epsil_ooc_config cfg;
            epsil_ooc_config_default(&cfg);
            cfg.seed = 2000 + (unsigned long)k;
            cfg.kind = kinds[q];
            cfg.duration_s = DUR;
            epsil_ooc_run o;
            epsil_error err = { 0 };
            if (epsil_ooc_make(&base, &cfg, &o, &err) < 0)
                return 1;
            epsil_diag_result r;
            epsil_diag_options opt;
            epsil_diag_options_default(&opt);
            if (epsil_diagnose_steering(&base, &o.g.run, &opt, &r, &err) < 0)
                return 1;
            int imp = 0;
            for (int i = 0; i < r.nfindings; i++)
                if (!plausible_here(&base, &r.findings[i])) {
                    imp = 1;
                    printf("  IMPLAUSIBLE %s %.5g\n", epsil_diag_effect_name(r.findings[i].effect),
                           r.findings[i].params[0]);
                }
            flagged += r.unexplained.significant;
            implausible += imp;
            char what[64];
            snprintf(what, sizeof what, "%s %.4g %s", epsil_ooc_kind_names[kinds[q]], o.params[0],
                     epsil_gen_manoeuvre_names[o.g.manoeuvre]);
            print_result(what, &r);
            epsil_diag_result_free(&r);
            epsil_ooc_free(&o);
        }
        printf("%s: flagged %d / %d, implausible findings %d\n", epsil_ooc_kind_names[kinds[q]],
               flagged, nper, implausible);
        flag_all += flagged;
        imp_all += implausible;
        tot += nper;
    }
    printf("out of catalogue: flagged %d / %d, implausible findings %d\n", flag_all, tot, imp_all);
    for (int q = EPSIL_OOC_TORQUE_GAIN; q <= EPSIL_OOC_RACK_DAMPING; q++) {
        int named = 0, within = 0;
        for (int k = 0; k < nper; k++) {
            epsil_ooc_config cfg;
            epsil_ooc_config_default(&cfg);
            cfg.seed = 3000 + (unsigned long)k;
            cfg.kind = q;
            cfg.duration_s = DUR;
            epsil_ooc_run o;
            epsil_error err = { 0 };
            epsil_diag_result r;
            epsil_diag_options opt;
            epsil_diag_options_default(&opt);
            if (epsil_ooc_make(&base, &cfg, &o, &err) < 0 ||
                epsil_diagnose_steering(&base, &o.g.run, &opt, &r, &err) < 0)
                return 1;
            int ok = r.nfindings > 0 && r.findings[0].effect == epsil_ooc_catalogued(q);
            named += ok;
            within += ok && fabs(r.findings[0].params[0] - o.params[0]) <= 0.2 * fabs(o.params[0]);
            epsil_diag_result_free(&r);
            epsil_ooc_free(&o);
        }
        printf("%s (catalogued): named first %d / %d, within 20 %% %d\n", epsil_ooc_kind_names[q],
               named, nper, within);
    }
    return 0;
}

/* one clean run's result as JSON (`--json SEED`: seed, 20 s) */
static int json_of(unsigned long seed)
{
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_gen_config cfg;
    epsil_gen_config_default(&cfg);
    cfg.seed = seed;
    cfg.duration_s = DUR;
    cfg.effect[0] = EPSIL_GEN_NONE;
    epsil_gen_run g;
    epsil_error err = { 0 };
    epsil_diag_result r;
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    if (epsil_gen_make(&base, &cfg, &g, &err) < 0 ||
        epsil_diagnose_steering(&base, &g.run, &opt, &r, &err) < 0)
        return 1;
    printf("%s %.1f m/s, K %.0f N/m, amplitude %.1f deg\n", epsil_gen_manoeuvre_names[g.manoeuvre],
           g.speed_mps, g.K_N_per_m, g.amplitude_rad * 180.0 / M_PI);
    char *js = epsil_diag_result_json(&r);
    printf("%s\n", js);
    free(js);
    epsil_diag_result_free(&r);
    epsil_gen_free(&g);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "--json") == 0)
        return json_of(strtoul(argv[2], NULL, 10));
    if (argc == 4 && strcmp(argv[1], "--measure") == 0)
        return measure(atoi(argv[2]), atoi(argv[3]));
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(t_offset_drift),
        cmocka_unit_test(t_rack_pos_gain),
        cmocka_unit_test(t_quadratic_damping),
        cmocka_unit_test(t_torque_lowpass),
        cmocka_unit_test(t_column_load_friction),
        cmocka_unit_test(t_cat_torque_gain),
        cmocka_unit_test(t_cat_rack_damping),
        cmocka_unit_test(t_gain_signature),
        cmocka_unit_test(t_ringing),
        cmocka_unit_test(t_ring_cause),
        cmocka_unit_test(t_clean),
        cmocka_unit_test(t_hidden_synthetic),
        cmocka_unit_test(t_centring_spring),
        cmocka_unit_test(t_clean_families),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
