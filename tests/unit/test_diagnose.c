/* epsil diagnose (steering level) on runs from the generator: a truth model = base model + one
 * hidden catalogue effect (or two, or none) with the sensor noise of appendix D. Checks that
 * the hidden effect is named first, its parameter recovered within 20 % of the truth drawn by
 * the generator, with a positive held-out gain; that a clean run gives no finding; that bad
 * input is refused with a message naming the column or cause; cases the ranking once got wrong
 * (long ripple period, stiction vs Coulomb, column vs rack inertia on a weave, backlash); that
 * the generator's manoeuvre suits the hidden effect; the EPS's friction or inertia off as a whole
 * (friction_scale, inertia_scale) written back in the model's own keys. Runs are 20-25 s, seeded. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cjson/cJSON.h>
#include <cmocka.h>

#include "core/params.h"
#include "analysis/diagnose.h"
#include "analysis/diagnose_steering.h"
#include "analysis/generator.h"
#include "signal/stats.h"

/* The cases run on generator.h's boosted design (the defaults) unless they name another: the
 * rack-side effects (rack inertia, load friction, inertia as a whole) reach the torque sensor
 * divided by one plus the boost (test_eps_attenuation below), so on the boosted EPS they are
 * checked where that share is large, on the static-map design (boost < 1). */
static int make_dn(int design, int e0, int e1, unsigned long seed, int manoeuvre, double dur,
                   int noise, epsil_gen_run *g);

static int make_n(int e0, int e1, unsigned long seed, int manoeuvre, double dur, int noise,
                  epsil_gen_run *g)
{
    return make_dn(EPSIL_GEN_DESIGN_BOOSTED, e0, e1, seed, manoeuvre, dur, noise, g);
}

static int make(int e0, int e1, unsigned long seed, int manoeuvre, double dur, epsil_gen_run *g)
{
    return make_n(e0, e1, seed, manoeuvre, dur, 1, g);
}

static int make_dn(int design, int e0, int e1, unsigned long seed, int manoeuvre, double dur,
                   int noise, epsil_gen_run *g)
{
    epsil_params base;
    assert_int_equal(epsil_gen_design(design, &base), 0);
    epsil_gen_config cfg;
    epsil_gen_config_default(&cfg);
    cfg.seed = seed;
    cfg.duration_s = dur;
    cfg.manoeuvre = manoeuvre;
    cfg.effect[0] = e0;
    cfg.effect[1] = e1;
    cfg.noise = noise;
    epsil_error err = { 0 };
    int rc = epsil_gen_make(&base, &cfg, g, &err);
    if (rc < 0)
        fprintf(stderr, "generator: %s\n", err.msg);
    return rc;
}

static void diagnose_d(int design, const epsil_gen_run *g, epsil_diag_result *r)
{
    epsil_params base;
    assert_int_equal(epsil_gen_design(design, &base), 0);
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    epsil_error err = { 0 };
    int rc = epsil_diagnose_steering(&base, &g->run, &opt, r, &err);
    if (rc < 0)
        fprintf(stderr, "diagnose: %s\n", err.msg);
    assert_int_equal(rc, 0);
}

static void diagnose(const epsil_gen_run *g, epsil_diag_result *r)
{
    diagnose_d(EPSIL_GEN_DESIGN_BOOSTED, g, r);
}

/* one hidden effect: named first, parameter within 20 %, positive held-out gain */
static void check_effect_dd(int design, int effect, unsigned long seed, int manoeuvre, double dur)
{
    epsil_gen_run g;
    assert_int_equal(make_dn(design, effect, EPSIL_GEN_NONE, seed, manoeuvre, dur, 1, &g), 0);
    epsil_diag_result r;
    diagnose_d(design, &g, &r);
    printf("  %-20s truth %.5g -> %s %.5g (gain %.1f %%)\n", epsil_diag_effect_name(effect),
           g.effects[0].params[0], r.nfindings ? epsil_diag_effect_name(r.findings[0].effect) : "none",
           r.nfindings ? r.findings[0].params[0] : 0.0, r.nfindings ? r.findings[0].gain_pct : 0.0);
    assert_true(r.nfindings >= 1);
    assert_string_equal(epsil_diag_effect_name(r.findings[0].effect), epsil_diag_effect_name(effect));
    double pe = epsil_gen_param_error(&g.effects[0], &r.findings[0], 0);
    assert_true(pe <= 0.20);
    assert_true(r.findings[0].gain_pct > 0.0);
    if (effect == EPSIL_FX_DELAY)
        assert_string_equal(r.findings[0].channel, g.effects[0].channel);
    /* the held-out residual after the finding is smaller on the weighted sum of channels */
    double b = 0, a = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        double w = 1.0 / (r.noise[c] * r.noise[c]);
        b += w * r.findings[0].rmse_heldout_before[c] * r.findings[0].rmse_heldout_before[c];
        a += w * r.findings[0].rmse_heldout_after[c] * r.findings[0].rmse_heldout_after[c];
    }
    assert_true(a < b);
    epsil_diag_result_free(&r);
    epsil_gen_free(&g);
}

static void check_effect_d(int effect, unsigned long seed, int manoeuvre, double dur)
{
    check_effect_dd(EPSIL_GEN_DESIGN_BOOSTED, effect, seed, manoeuvre, dur);
}

static void check_effect(int effect, unsigned long seed, int manoeuvre)
{
    check_effect_d(effect, seed, manoeuvre, 25.0);
}

/* A motor lag 2-2.8 x the model's (a slower current loop) on driver inputs up to 2 Hz: the
 * assist loop's bandwidth is tens of Hz, the lag moves the torque and rack by less than the
 * sensors' noise on all three designs (generator.h), so nothing may be named for it; the
 * thesis case (test_diagnose_thesis) finds a 10 x lag where the bench's force loop excites it. */
/* the model as given's rms over the noise floor, noise-weighted over the channels */
static double baseline_excess(const epsil_diag_result *r)
{
    double ex = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        ex += pow(r->baseline_rmse[c] / r->noise[c], 2) / EPSIL_DIAG_NCH;
    return sqrt(ex);
}

static void t_assist_lag(void **s)
{
    (void)s;
    for (int d = 0; d < EPSIL_GEN_NDESIGN; d++) {
        epsil_gen_run g;
        assert_int_equal(make_dn(d, EPSIL_FX_ASSIST_LAG, EPSIL_GEN_NONE, 3, EPSIL_GEN_MULTISINE, 20.0, 1, &g), 0);
        epsil_diag_result r;
        diagnose_d(d, &g, &r);
        const double ex = baseline_excess(&r);
        epsil_params model;
        assert_int_equal(epsil_gen_design(d, &model), 0);
        printf("  %s: assist lag %.4g s for %.4g s: baseline %.3f x noise, %d findings\n",
               epsil_gen_design_names[d], g.truth.assist.tau_a_s, model.assist.tau_a_s, ex, r.nfindings);
        assert_true(ex < 1.15);
        assert_int_equal(r.nfindings, 0);
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
    }
}
static void t_assist_gain(void **s) { (void)s; check_effect(EPSIL_FX_ASSIST_GAIN, 3, EPSIL_GEN_MULTISINE); }
/* The rack's inertia sits behind the boost: where it lifts the baseline above 1.5 x the noise
 * (a multisine on each design, four seeds) it is named, within 20 %; below, it is named, or
 * nothing, or the scale of both inertias (inertia_scale: the rack's share is then within the
 * noise of the column's), never another effect. */
static void t_rack_inertia(void **s)
{
    (void)s;
    for (int d = 0; d < EPSIL_GEN_NDESIGN; d++) {
        int right = 0;
        for (unsigned long seed = 7; seed < 11; seed++) {
            epsil_gen_run g;
            assert_int_equal(make_dn(d, EPSIL_FX_RACK_INERTIA, EPSIL_GEN_NONE, seed, EPSIL_GEN_MULTISINE, 25.0, 1, &g), 0);
            epsil_diag_result r;
            diagnose_d(d, &g, &r);
            int ok = r.nfindings >= 1 && r.findings[0].effect == EPSIL_FX_RACK_INERTIA &&
                     epsil_gen_param_error(&g.effects[0], &r.findings[0], 0) <= 0.20;
            const double ex = baseline_excess(&r);
            printf("  %s seed %lu: baseline %.2f x noise, rack_inertia truth %.5g -> %s %.5g\n",
                   epsil_gen_design_names[d], seed, ex,
                   g.effects[0].params[0], r.nfindings ? epsil_diag_effect_name(r.findings[0].effect) : "none",
                   r.nfindings ? r.findings[0].params[0] : 0.0);
            right += ok;
            if (ex > 1.5)
                assert_true(ok);
            else
                assert_true(ok || r.nfindings == 0 || r.findings[0].effect == EPSIL_FX_INERTIA_SCALE);
            epsil_diag_result_free(&r);
            epsil_gen_free(&g);
        }
        assert_true(right >= 1);
    }
}
static void t_column_inertia(void **s) { (void)s; check_effect(EPSIL_FX_COLUMN_INERTIA, 3, EPSIL_GEN_MULTISINE); }
static void t_coulomb(void **s) { (void)s; check_effect(EPSIL_FX_COULOMB_FRICTION, 3, EPSIL_GEN_MULTISINE); }
static void t_stiction(void **s) { (void)s; check_effect(EPSIL_FX_STICTION, 3, EPSIL_GEN_MULTISINE); }
static void t_load_friction(void **s) { (void)s; check_effect(EPSIL_FX_LOAD_FRICTION, 3, EPSIL_GEN_MULTISINE); }
static void t_load_friction_static(void **s) { (void)s; check_effect_dd(EPSIL_GEN_DESIGN_STATIC_MAP, EPSIL_FX_LOAD_FRICTION, 3, EPSIL_GEN_MULTISINE, 25.0); }
static void t_ripple(void **s) { (void)s; check_effect(EPSIL_FX_POSITION_RIPPLE, 4, EPSIL_GEN_MULTISINE); }
static void t_torsion(void **s) { (void)s; check_effect(EPSIL_FX_TORSION_STIFFNESS, 4, EPSIL_GEN_MULTISINE); }
static void t_backlash(void **s) { (void)s; check_effect(EPSIL_FX_BACKLASH, 4, EPSIL_GEN_MULTISINE); }
static void t_delay(void **s) { (void)s; check_effect(EPSIL_FX_DELAY, 3, EPSIL_GEN_MULTISINE); }
static void t_presliding(void **s) { (void)s; check_effect(EPSIL_FX_PRESLIDING, 4, EPSIL_GEN_MULTISINE); }
/* the EPS controller's own terms (model/eps.h) on the boosted design: its active damping on the
 * pinion speed, its return towards centre (at the generator's 3-8 m/s for it) */
static void t_active_damping(void **s) { (void)s; check_effect(EPSIL_FX_ACTIVE_DAMPING, 3, EPSIL_GEN_MULTISINE); }
static void t_active_return(void **s) { (void)s; check_effect(EPSIL_FX_ACTIVE_RETURN, 3, EPSIL_GEN_WEAVE); }
static void t_asymmetry(void **s) { (void)s; check_effect(EPSIL_FX_DIRECTION_ASYMMETRY, 3, EPSIL_GEN_MULTISINE); }

/* The EPS's friction (rack Fc, Fs, sigma2 and column Tc) or its inertia (I1, I2) off as a whole
 * by the generator's drawn factor: named first, the scale within 10 % of the truth; the
 * extended model carries the scale in the model's own keys (each scaled key / the base's equals
 * the scale, the bristles and the Stribeck speed untouched) and, written and reloaded,
 * explains the run: a second diagnose against it finds nothing. */
static void check_scale(int design, int effect, unsigned long seed, int manoeuvre, int noise)
{
    epsil_gen_run g;
    assert_int_equal(make_dn(design, effect, EPSIL_GEN_NONE, seed, manoeuvre, 20.0, noise, &g), 0);
    epsil_diag_result r;
    diagnose_d(design, &g, &r);
    printf("  %-20s truth %.5g -> %s %.5g (gain %.1f %%)\n", epsil_diag_effect_name(effect),
           g.effects[0].params[0], r.nfindings ? epsil_diag_effect_name(r.findings[0].effect) : "none",
           r.nfindings ? r.findings[0].params[0] : 0.0, r.nfindings ? r.findings[0].gain_pct : 0.0);
    assert_true(r.nfindings >= 1);
    assert_string_equal(epsil_diag_effect_name(r.findings[0].effect), epsil_diag_effect_name(effect));
    assert_string_equal(r.findings[0].param_names[0], "scale");
    assert_true(epsil_gen_param_error(&g.effects[0], &r.findings[0], 0) <= 0.10);
    assert_true(r.findings[0].gain_pct > 0.0);

    char path[] = "/tmp/epsil_test_diagnose_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    epsil_error err = { 0 };
    assert_int_equal(epsil_params_write_file(&r.extended, path, &err), 0);
    epsil_params base, ext;
    assert_int_equal(epsil_gen_design(design, &base), 0);
    assert_int_equal(epsil_gen_design(design, &ext), 0);
    assert_int_equal(epsil_params_load(&ext, path, &err), 0);
    remove(path);
    double k = r.findings[0].params[0];
    if (effect == EPSIL_FX_FRICTION_SCALE) {
        assert_true(fabs(ext.friction_rack.Fc_N / base.friction_rack.Fc_N - k) < 1e-4 * k);
        assert_true(fabs(ext.friction_rack.Fs_N / base.friction_rack.Fs_N - k) < 1e-4 * k);
        assert_true(fabs(ext.friction_rack.sigma2_Ns_per_m / base.friction_rack.sigma2_Ns_per_m - k) < 1e-4 * k);
        assert_true(fabs(ext.friction_column.Tc_Nm / base.friction_column.Tc_Nm - k) < 1e-4 * k);
        assert_true(fabs(ext.friction_rack.sigma0_N_per_m - base.friction_rack.sigma0_N_per_m) <= 1e-6 * base.friction_rack.sigma0_N_per_m);
        assert_true(fabs(ext.friction_rack.sigma1_Ns_per_m - base.friction_rack.sigma1_Ns_per_m) <= 1e-6 * base.friction_rack.sigma1_Ns_per_m);
        assert_true(fabs(ext.friction_rack.vs_m_per_s - base.friction_rack.vs_m_per_s) <= 1e-6 * base.friction_rack.vs_m_per_s);
        assert_true(fabs(ext.steering.I1_kgm2 - base.steering.I1_kgm2) <= 1e-9);
    } else {
        assert_true(fabs(ext.steering.I1_kgm2 / base.steering.I1_kgm2 - k) < 1e-4 * k);
        assert_true(fabs(ext.steering.I2_kgm2 / base.steering.I2_kgm2 - k) < 1e-4 * k);
        assert_true(fabs(ext.friction_rack.Fc_N - base.friction_rack.Fc_N) <= 1e-6 * base.friction_rack.Fc_N);
    }
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    epsil_diag_result r2;
    assert_int_equal(epsil_diagnose_steering(&ext, &g.run, &opt, &r2, &err), 0);
    assert_int_equal(r2.nfindings, 0);
    epsil_diag_result_free(&r2);
    epsil_diag_result_free(&r);
    epsil_gen_free(&g);
}

static void t_friction_scale(void **s) { (void)s; check_scale(EPSIL_GEN_DESIGN_BOOSTED, EPSIL_FX_FRICTION_SCALE, 3, EPSIL_GEN_WEAVE, 1); }

/* Inertia as a whole: in angle drive I1 enters the wheel torque as I1 a1, and below the
 * rack's modes (tens of Hz) the rack follows the wheel, so I2 a2 looks like more I1 divided by
 * the assist's share; what tells a whole-inertia scale from a column inertia is what is left
 * of the I2 part once a column inertia has taken its share (on the 20 s multisines, a few
 * 1e-4 of the noise floor's power). Without sensor noise it is resolved: named, scale within
 * 10 %, keys as above. */
static void t_inertia_scale(void **s) { (void)s; check_scale(EPSIL_GEN_DESIGN_STATIC_MAP, EPSIL_FX_INERTIA_SCALE, 3, EPSIL_GEN_MULTISINE, 0); }

/* With the sensor noise of appendix D the load cells' noise, passed through the rack model,
 * moves the held-out error between the two by ten times that (a lighter rack passes it
 * differently), so inertia_scale and column_inertia are told apart only by chance; either
 * must come first and carry the truth's I1 within 10 %. */
static void t_inertia_scale_noisy(void **s)
{
    (void)s;
    epsil_gen_run g;
    assert_int_equal(make(EPSIL_FX_INERTIA_SCALE, EPSIL_GEN_NONE, 3, EPSIL_GEN_MULTISINE, 20.0, &g), 0);
    epsil_diag_result r;
    diagnose(&g, &r);
    assert_true(r.nfindings >= 1);
    int e = r.findings[0].effect;
    printf("  inertia_scale truth %.5g (I1 %.5g kg m2) -> %s %.5g, I1 %.5g kg m2\n", g.effects[0].params[0],
           g.truth.steering.I1_kgm2, epsil_diag_effect_name(e), r.findings[0].params[0], r.extended.steering.I1_kgm2);
    assert_true(e == EPSIL_FX_INERTIA_SCALE || e == EPSIL_FX_COLUMN_INERTIA);
    assert_true(fabs(r.extended.steering.I1_kgm2 - g.truth.steering.I1_kgm2) <= 0.10 * g.truth.steering.I1_kgm2);
    epsil_diag_result_free(&r);
    epsil_gen_free(&g);
}

/* Cases the ranking used to get wrong, each with the reason it is hard:
 * a ripple whose period is more than half of the rack's travel (1 to 2 periods travelled) */
static void t_ripple_long_period(void **s)
{
    (void)s;
    /* the first seed from 5009 on whose weave travels between one and two ripple periods */
    unsigned long seed = 5009;
    for (;; seed++) {
        assert_true(seed < 5200);
        epsil_gen_run g;
        assert_int_equal(make(EPSIL_FX_POSITION_RIPPLE, EPSIL_GEN_NONE, seed, EPSIL_GEN_WEAVE, 20.0, &g), 0);
        double xmin = 1e9, xmax = -1e9;
        for (size_t i = 0; i < g.n; i++) {
            xmin = fmin(xmin, g.col[3][i]);
            xmax = fmax(xmax, g.col[3][i]);
        }
        const int ok = g.effects[0].params[1] > 0.5 * (xmax - xmin) && g.effects[0].params[1] < xmax - xmin;
        if (ok)
            printf("  seed %lu: travel %.4g m, ripple period %.4g m\n", seed, xmax - xmin, g.effects[0].params[1]);
        epsil_gen_free(&g);
        if (ok)
            break;
    }
    check_effect_d(EPSIL_FX_POSITION_RIPPLE, seed, EPSIL_GEN_WEAVE, 20.0);
}

/* stiction vs Coulomb friction with rack speeds through the Stribeck speed: both fits come
 * close to the noise floor, only the held-out residual left tells them apart */
static void t_stiction_not_coulomb(void **s) { (void)s; check_effect_d(EPSIL_FX_STICTION, 1089, EPSIL_GEN_MULTISINE, 20.0); }

/* column inertia on a weave: the acceleration is -w^2 times the angle, rack inertia competes */
static void t_column_not_rack_inertia(void **s) { (void)s; check_effect_dd(EPSIL_GEN_DESIGN_STATIC_MAP, EPSIL_FX_COLUMN_INERTIA, 1185, EPSIL_GEN_WEAVE, 20.0); }

/* Holds and small reversals (issue 21's misses, runs the bench never saw: seeds 31xx): a
 * rack-only Coulomb friction named as itself, not as friction_scale (which moves the column's
 * too), and bristles 6 x softer (5-6 x stiffer on the mid boost) than the model's named
 * presliding (a soft fit once fell inside the range's linear 1 % margin, a tenth of the range's
 * bottom decade, and was rejected), on each design, within 20 %. */
static void t_holds_friction(void **s)
{
    (void)s;
    for (int d = 0; d < EPSIL_GEN_NDESIGN; d++) {
        check_effect_dd(d, EPSIL_FX_COULOMB_FRICTION, 3101 + (unsigned long)d, EPSIL_GEN_HOLDS, 20.0);
        check_effect_dd(d, EPSIL_FX_PRESLIDING, 3111 + (unsigned long)d, EPSIL_GEN_HOLDS, 20.0);
    }
}

/* A column inertia on multisines of the static map and the mid boost (seeds 3121-3124): the
 * first finding names it within 20 %, or names the scale of both inertias and gives the column
 * inertia as its equal on this run (finding.alternatives) with the truth's value within 10 %:
 * the report never hides the reading it could not rule out. */
static void t_inertia_alternatives(void **s)
{
    (void)s;
    for (int d = EPSIL_GEN_DESIGN_STATIC_MAP; d <= EPSIL_GEN_DESIGN_MID; d++)
        for (unsigned long seed = 3121; seed <= 3124; seed++) {
            epsil_gen_run g;
            assert_int_equal(make_dn(d, EPSIL_FX_COLUMN_INERTIA, EPSIL_GEN_NONE, seed, EPSIL_GEN_MULTISINE, 20.0, 1, &g), 0);
            epsil_diag_result r;
            diagnose_d(d, &g, &r);
            assert_true(r.nfindings >= 1);
            const epsil_diag_finding *f = &r.findings[0];
            const double truth = g.effects[0].params[0];
            int ok = f->effect == EPSIL_FX_COLUMN_INERTIA && epsil_gen_param_error(&g.effects[0], f, 0) <= 0.20;
            for (int a = 0; a < f->nalt; a++)
                ok |= f->effect == EPSIL_FX_INERTIA_SCALE && f->alt_effect[a] == EPSIL_FX_COLUMN_INERTIA &&
                      fabs(f->alt_param[a] - truth) <= 0.10 * fabs(truth);
            printf("  %s seed %lu: column_inertia truth %.5g -> %s %.5g, %d alternatives%s%s %.5g\n",
                   epsil_gen_design_names[d], seed, truth, epsil_diag_effect_name(f->effect), f->params[0], f->nalt,
                   f->nalt ? ": " : "", f->nalt ? epsil_diag_effect_name(f->alt_effect[0]) : "",
                   f->nalt ? f->alt_param[0] : 0.0);
            assert_true(ok);
            epsil_diag_result_free(&r);
            epsil_gen_free(&g);
        }
}

/* bristles 9.6 x stiffer than the model's on a weave (an independent run found nothing for 6 x
 * once): presliding named, sigma0 within 20 % */
static void t_presliding_stiff(void **s)
{
    (void)s;
    epsil_gen_run g;
    assert_int_equal(make(EPSIL_FX_PRESLIDING, EPSIL_GEN_NONE, 1007, EPSIL_GEN_WEAVE, 20.0, &g), 0);
    epsil_params base;
    epsil_params_defaults(&base);
    assert_true(g.effects[0].params[0] > 5.0 * base.friction_rack.sigma0_N_per_m);
    epsil_gen_free(&g);
    check_effect_d(EPSIL_FX_PRESLIDING, 1007, EPSIL_GEN_WEAVE, 20.0);
}

/* a dead zone has no first-order sensitivity at zero width */
static void t_backlash_weave(void **s) { (void)s; check_effect_d(EPSIL_FX_BACKLASH, 1107, EPSIL_GEN_WEAVE, 20.0); }

/* the generator draws the manoeuvre among those that excite the hidden effect */
static void t_suited_manoeuvres(void **s)
{
    (void)s;
    int list[EPSIL_GEN_NMAN];
    for (int e = -1; e < EPSIL_FX_COUNT; e++) {
        int n = epsil_gen_suited_manoeuvres(e, list);
        assert_true(n >= 1 && n <= EPSIL_GEN_NMAN);
        for (int k = 0; k < n; k++) {
            assert_true(list[k] >= 0 && list[k] < EPSIL_GEN_NMAN);
            /* no ramps where they cannot excite the effect */
            if (e == EPSIL_FX_RACK_INERTIA || e == EPSIL_FX_COLUMN_INERTIA || e == EPSIL_FX_STICTION ||
                e == EPSIL_FX_COULOMB_FRICTION || e == EPSIL_FX_ASSIST_LAG || e == EPSIL_FX_DELAY ||
                e == EPSIL_FX_FRICTION_SCALE || e == EPSIL_FX_INERTIA_SCALE)
                assert_int_not_equal(list[k], EPSIL_GEN_RAMPS);
        }
    }
    assert_int_equal(epsil_gen_suited_manoeuvres(-1, list), EPSIL_GEN_NMAN);
    for (unsigned long seed = 1; seed <= 6; seed++) {
        epsil_gen_run g;
        assert_int_equal(make(EPSIL_FX_RACK_INERTIA, EPSIL_GEN_NONE, seed, EPSIL_GEN_RANDOM, 6.0, &g), 0);
        assert_int_equal(g.manoeuvre, EPSIL_GEN_MULTISINE);
        epsil_gen_free(&g);
    }
}

/* the truth equals the model: nothing to find, the residual is at the noise floor */
static void t_clean(void **s)
{
    (void)s;
    for (int m = 0; m < EPSIL_GEN_NMAN; m++) {
        epsil_gen_run g;
        assert_int_equal(make(EPSIL_GEN_NONE, EPSIL_GEN_NONE, 11 + (unsigned long)m, m, 25.0, &g), 0);
        epsil_diag_result r;
        diagnose(&g, &r);
        printf("  %s: baseline torque %.4g N.m (floor %.4g), %d findings\n",
               epsil_gen_manoeuvre_names[m], r.baseline_rmse[0], r.noise[0], r.nfindings);
        assert_int_equal(r.nfindings, 0);
        /* baseline torque rmse within 30 % of the torque noise floor; on holds the rack sticks
         * and the model, driven by the measured forces, feels the load cells' noise the real rack
         * never felt: a bias the floor test takes out (errors in variables), 1-3 x the floor of the
         * sensors alone (reported: the weights' floor) */
        assert_true(r.baseline_rmse[0] < (m == EPSIL_GEN_HOLDS ? 4.0 : 1.3) * r.noise[0]);
        char *js = epsil_diag_result_json(&r);
        cJSON *root = cJSON_Parse(js);
        assert_non_null(root);
        assert_string_equal(cJSON_GetObjectItem(root, "level")->valuestring, "steering");
        assert_non_null(cJSON_GetObjectItem(cJSON_GetObjectItem(root, "baseline"), "rmse"));
        assert_int_equal(cJSON_GetArraySize(cJSON_GetObjectItem(root, "findings")), 0);
        assert_non_null(cJSON_GetObjectItem(root, "unexplained"));
        cJSON_Delete(root);
        free(js);
        epsil_diag_result_free(&r);
        epsil_gen_free(&g);
    }
}

/* clean holds runs (minimum-jerk moves, holds, small reversals: the rack sticks in pre-sliding,
 * where the model is most sensitive to the measured inputs' noise) on every design: no finding */
static void t_clean_holds_designs(void **s)
{
    (void)s;
    for (int d = 0; d < EPSIL_GEN_NDESIGN; d++)
        for (unsigned long k = 0; k < 4; k++) {
            epsil_gen_run g;
            assert_int_equal(make_dn(d, EPSIL_GEN_NONE, EPSIL_GEN_NONE, 600 + 13 * k,
                                     EPSIL_GEN_HOLDS, 25.0, 1, &g), 0);
            epsil_diag_result r;
            diagnose_d(d, &g, &r);
            printf("  %s seed %lu: baseline torque %.4g N.m (floor %.4g), %d findings%s%s\n",
                   epsil_gen_design_names[d], 600 + 13 * k, r.baseline_rmse[0], r.noise[0],
                   r.nfindings, r.nfindings ? ": " : "",
                   r.nfindings ? epsil_diag_effect_name(r.findings[0].effect) : "");
            assert_int_equal(r.nfindings, 0);
            epsil_diag_result_free(&r);
            epsil_gen_free(&g);
        }
}

/* The input noise through a model linear in the angle: the rack held (bristles 1e10 N/m under a heavy pinion, breakaway
 * 1e5 N), no column inertia, damping or friction, so T_sw = k1 (th1 - th2) with th2 still. The
 * propagated torque noise is then k1 times the rms of the angle noise (sigma^2 + res^2 / 12,
 * white at the sample rate) through the zero-phase 4th-order Butterworth: its power gain
 * 1 / (1 + (tan(w / 2) / tan(pi fc dt))^8)^2, whose mean over (0, pi) is the share of the white
 * noise's power kept (integrated here by the midpoint rule). No bias. */
static void t_eiv_linear(void **s)
{
    (void)s;
    epsil_params p;
    epsil_params_defaults(&p);
    p.steering.I1_kgm2 = 1e-5;
    p.steering.c0_Nms_per_rad = p.steering.c1_Nms_per_rad = 0.0;
    p.friction_column.Tc_Nm = 0.0;
    p.friction_rack.sigma0_N_per_m = 1e10;
    p.steering.I2_kgm2 = 1.0;
    p.friction_rack.Fc_N = p.friction_rack.Fs_N = 1e5;
    p.sensors.loadcell_noise_N = 0.0;
    const size_t n = 20000;
    const double dt = 1e-3, fc = 10.0;
    double *col = calloc(9 * n, sizeof(double));
    assert_non_null(col);
    for (size_t i = 0; i < n; i++)
        col[i] = (double)i * dt;
    epsil_diag_run run = { n, col, col + n, col + 2 * n, col + 3 * n, col + 4 * n, col + 5 * n,
                           col + 6 * n, NULL, NULL, NULL };
    epsil_dxs_prep pp;
    memset(&pp, 0, sizeof pp);
    pp.n = n;
    pp.dt = dt;
    pp.th1 = col + 2 * n; /* the recorded angle, rate, acceleration and forces: all zero */
    pp.w1 = pp.a1 = pp.F = pp.Fp = pp.spd = col + 7 * n;
    pp.nsub = 10;
    pp.decim = 1;
    pp.angle_cutoff_hz = fc;
    pp.force_cutoff_hz = 60.0;
    pp.orig = &p;
    epsil_dxs_sim nom, work;
    assert_int_equal(epsil_dxs_sim_alloc(&nom, n, 0), 0);
    assert_int_equal(epsil_dxs_sim_alloc(&work, n, 0), 0);
    epsil_error err = { 0 };
    assert_int_equal(epsil_dxs_simulate(&pp, &p, n, 1, &nom, &err), 0);
    epsil_dxs_eiv v;
    assert_int_equal(epsil_dxs_eiv_prepare(&v, &pp, &run, &p.sensors), 0);
    double rnd[EPSIL_DIAG_NCH], bias[EPSIL_DIAG_NCH];
    size_t edge = (size_t)(1.0 / dt); /* the filter's start and end transients left out */
    assert_int_equal(epsil_dxs_eiv_spread(&v, &pp, &p, &nom, &work, edge, n - edge, rnd, bias, NULL), 0);
    const double K = tan(M_PI * fc * dt);
    const int m = 200000;
    double share = 0;
    for (int j = 0; j < m; j++) {
        double w = M_PI * (j + 0.5) / m, g = 1.0 / (1.0 + pow(tan(0.5 * w) / K, 8));
        share += g * g / m;
    }
    const epsil_sensors_params *se = &p.sensors;
    double s2 = se->sw_angle_noise_rad * se->sw_angle_noise_rad + se->sw_angle_res_rad * se->sw_angle_res_rad / 12.0;
    double expect = p.steering.k1_Nm_per_rad * sqrt(s2 * share);
    printf("  propagated torque noise %.4g N.m, expected %.4g (k1 %.4g x %.4g rad); bias %.3g; "
           "the former guess sqrt(0.1) k1 sigma = %.4g\n", rnd[0], expect, p.steering.k1_Nm_per_rad,
           sqrt(s2 * share), bias[0], sqrt(0.1 * s2) * p.steering.k1_Nm_per_rad);
    assert_true(fabs(rnd[0] / expect - 1.0) < 0.10);
    assert_true(bias[0] < 0.3 * expect);
    epsil_dxs_eiv_free(&v);
    epsil_dxs_sim_free(&nom);
    epsil_dxs_sim_free(&work);
    free(col);
}

static int has_effect(const epsil_diag_result *r, int e, const epsil_gen_effect *truth)
{
    for (int i = 0; i < r->nfindings; i++)
        if (r->findings[i].effect == e)
            return epsil_gen_param_error(truth, &r->findings[i], 0) <= 0.20;
    return 0;
}

/* two simultaneous effects: both found; the extended model written and reloaded explains the
 * run (a second diagnose against it finds nothing more) */
static void t_two_effects(void **s)
{
    (void)s;
    epsil_gen_run g;
    assert_int_equal(make(EPSIL_FX_ASSIST_GAIN, EPSIL_FX_POSITION_RIPPLE, 5, EPSIL_GEN_MULTISINE, 25.0, &g), 0);
    epsil_diag_result r;
    diagnose(&g, &r);
    for (int i = 0; i < r.nfindings; i++)
        printf("  finding %d: %s %.5g\n", i + 1, epsil_diag_effect_name(r.findings[i].effect),
               r.findings[i].params[0]);
    printf("  truth: %s %.5g, %s %.5g\n", epsil_diag_effect_name(g.effects[0].effect), g.effects[0].params[0],
           epsil_diag_effect_name(g.effects[1].effect), g.effects[1].params[0]);
    assert_true(has_effect(&r, g.effects[0].effect, &g.effects[0]));
    assert_true(has_effect(&r, g.effects[1].effect, &g.effects[1]));

    char path[] = "/tmp/epsil_test_diagnose_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    epsil_error err = { 0 };
    assert_int_equal(epsil_params_write_file(&r.extended, path, &err), 0);
    epsil_params ext;
    epsil_params_defaults(&ext);
    assert_int_equal(epsil_params_load(&ext, path, &err), 0);
    remove(path);
    assert_true(fabs(ext.effects.assist_gain_scale - r.extended.effects.assist_gain_scale) < 1e-6);
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    epsil_diag_result r2;
    assert_int_equal(epsil_diagnose_steering(&ext, &g.run, &opt, &r2, &err), 0);
    assert_int_equal(r2.nfindings, 0);
    epsil_diag_result_free(&r2);
    epsil_diag_result_free(&r);
    epsil_gen_free(&g);
}

static void expect_error(const epsil_params *p, const epsil_diag_run *run, const char *needle)
{
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    epsil_diag_result r;
    epsil_error err = { 0 };
    int rc = epsil_diagnose_steering(p, run, &opt, &r, &err);
    printf("  refused: %s\n", err.msg);
    assert_true(rc < 0);
    assert_int_equal(r.nfindings, 0);
    assert_non_null(strstr(err.msg, needle));
}

/* The plausible range of a parameter that spans decades (bristle stiffness: 0.01-20 x the
 * model's, docs/design.md) holds a fit a tenth of the model's: bristles 5-10 x softer are a
 * real rack; the bounds themselves still reject. A linear range keeps its 1 % margin. */
static int plausible_at(const epsil_params *m, int effect, double v)
{
    epsil_diag_finding f;
    epsil_diag_rejected why;
    memset(&f, 0, sizeof f);
    f.effect = effect;
    f.nparams = 1;
    f.params[0] = v;
    return epsil_dxs_plausible(m, &f, &why);
}

static void t_plausible_decades(void **s)
{
    (void)s;
    epsil_params m;
    epsil_params_defaults(&m);
    const double s0 = m.friction_rack.sigma0_N_per_m, fc = m.friction_rack.Fc_N;
    const double soft[] = { 0.1, 0.15, 0.2, 0.05, 0.02, 10.0, 15.0 };
    for (size_t k = 0; k < sizeof soft / sizeof soft[0]; k++)
        assert_true(plausible_at(&m, EPSIL_FX_PRESLIDING, soft[k] * s0));
    assert_false(plausible_at(&m, EPSIL_FX_PRESLIDING, 0.009 * s0));
    assert_false(plausible_at(&m, EPSIL_FX_PRESLIDING, 21.0 * s0));
    assert_false(plausible_at(&m, EPSIL_FX_PRESLIDING, 0.0102 * s0)); /* within 1 % of the log range */
    assert_true(plausible_at(&m, EPSIL_FX_COULOMB_FRICTION, 0.35 * fc));
    assert_false(plausible_at(&m, EPSIL_FX_COULOMB_FRICTION, 0.31 * fc)); /* 1 % of 0.3-3 x */
    assert_false(plausible_at(&m, EPSIL_FX_COULOMB_FRICTION, 3.1 * fc));
}

static void t_bad_input(void **s)
{
    (void)s;
    epsil_params base;
    epsil_params_defaults(&base);
    epsil_gen_run g;
    assert_int_equal(make(EPSIL_GEN_NONE, EPSIL_GEN_NONE, 2, EPSIL_GEN_WEAVE, 8.0, &g), 0);
    epsil_diag_run run = g.run;

    run.tierod_force_right_N = NULL; /* missing column */
    expect_error(&base, &run, "tierod_force_right_N");
    run = g.run;

    double keep = g.col[2][1234]; /* NaN in the torque */
    g.col[2][1234] = NAN;
    expect_error(&base, &run, "sw_torque_Nm");
    g.col[2][1234] = keep;

    keep = g.col[0][500]; /* non-uniform time */
    g.col[0][500] += 0.0004;
    expect_error(&base, &run, "t_s");
    g.col[0][500] = g.col[0][499]; /* non-monotonic */
    expect_error(&base, &run, "t_s");
    g.col[0][500] = keep;

    /* degrees (x3 to exceed the wheel's range) in the radian column */
    for (size_t i = 0; i < g.n; i++)
        g.col[1][i] *= 180.0 / M_PI * 3.0;
    expect_error(&base, &run, "sw_angle_rad");
    for (size_t i = 0; i < g.n; i++)
        g.col[1][i] /= 180.0 / M_PI * 3.0;

    run.n = 3000; /* 3 s: too short */
    expect_error(&base, &run, "at least");
    run = g.run;

    epsil_params bad = base; /* a model that cannot be simulated at 0.1 ms */
    bad.steering.I2_kgm2 = 1e-6;
    bad.steering.k1_Nm_per_rad = 1e5;
    bad.assist.Tmax_Nm = 0.0;
    bad.assist.k_Nm_per_rad = 0.0;
    expect_error(&bad, &run, "diverges");

    bad = base; /* out of range */
    bad.friction_rack.Fc_N = -5.0;
    expect_error(&bad, &run, "Fc_N");
    epsil_gen_free(&g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(t_plausible_decades),
        cmocka_unit_test(t_bad_input),
        cmocka_unit_test(t_clean),
        cmocka_unit_test(t_clean_holds_designs),
        cmocka_unit_test(t_eiv_linear),
        cmocka_unit_test(t_assist_lag),
        cmocka_unit_test(t_assist_gain),
        cmocka_unit_test(t_rack_inertia),
        cmocka_unit_test(t_column_inertia),
        cmocka_unit_test(t_coulomb),
        cmocka_unit_test(t_stiction),
        cmocka_unit_test(t_load_friction),
        cmocka_unit_test(t_load_friction_static),
        cmocka_unit_test(t_active_damping),
        cmocka_unit_test(t_presliding_stiff),
        cmocka_unit_test(t_holds_friction),
        cmocka_unit_test(t_inertia_alternatives),
        cmocka_unit_test(t_active_return),
        cmocka_unit_test(t_ripple),
        cmocka_unit_test(t_torsion),
        cmocka_unit_test(t_backlash),
        cmocka_unit_test(t_delay),
        cmocka_unit_test(t_presliding),
        cmocka_unit_test(t_asymmetry),
        cmocka_unit_test(t_friction_scale),
        cmocka_unit_test(t_inertia_scale),
        cmocka_unit_test(t_inertia_scale_noisy),
        cmocka_unit_test(t_two_effects),
        cmocka_unit_test(t_ripple_long_period),
        cmocka_unit_test(t_stiction_not_coulomb),
        cmocka_unit_test(t_column_not_rack_inertia),
        cmocka_unit_test(t_backlash_weave),
        cmocka_unit_test(t_suited_manoeuvres),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
