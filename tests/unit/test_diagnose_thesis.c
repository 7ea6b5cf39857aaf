/* epsil diagnose on "measured" runs of the whole bench: the lockstep chain (rig-sim plant with its
 * rig, actuators, controllers, vehicle and sensors of appendix D, as `epsil sim`) runs a thesis
 * manoeuvre with a truth parameter set that differs from the model file in one steering
 * parameter; the run goes through the CSV run writer `epsil sim --out` uses and the reader
 * `epsil diagnose` uses, and is diagnosed against the model file (the defaults):
 *  - weave60 with an assist 10 x slower than modelled (tau_a_s 10 ms for 1 ms) on a static-map
 *    EPS (model file and bench: generator.h's static_map design): top finding assist_lag,
 *    tau_a_s within 20 % of the truth;
 *  - weave120 with bristles 5 x stiffer than modelled (sigma0 2.5e6 N/m for 5e5): top finding
 *    presliding, sigma0 within 20 % of the truth;
 *  - both manoeuvres with the truth equal to the model: no finding.
 * The bench's [truth] section makes the real EPS's friction and inertia differ from nominal by a
 * few per cent (a hidden effect of its own); it is set to 1 in the cases above so that each run
 * hides the one effect under test. With the bench's own scales (friction 1.05, inertia 1.03):
 *  - weave60, nothing else changed: no finding, or friction_scale / inertia_scale with the scale
 *    within 0.03 of the truth's (never a wrong cause such as assist_gain);
 *  - weave60 with the 10 x slower assist: assist_lag still found, tau_a_s within 20 %.
 * Seeded ([sim] seed), deterministic; each case takes a few seconds. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "core/params.h"
#include "io/runfile.h"
#include "analysis/diagnose.h"
#include "analysis/generator.h"
#include "sim/lockstep.h"

/* The bench runs the default force loop (flat to 15 Hz) except in the slow-assist cases, which
 * keep the thesis loop (data/params/force_loop_thesis.ini, +12 dB at 29 Hz): a motor lag shows
 * in proportion to the assist's rate of change near the assist loop's own bandwidth, and the
 * driver's weave has nothing there; the thesis loop's resonance puts rod force there, the flat
 * loop does not (measured: 10 ms lag on the static map, weave60: baseline torque residual 0.14
 * N.m with the thesis loop, 0.074 N.m with the default one, 0.056 N.m with no lag, noise
 * 0.025 N.m; the default loop leaves assist_lag below the held-out gain needed). The clean
 * cases run the default loop: no finding (the coulomb_friction the older EPS gave on
 * weave120 under this loop is gone with the boosted EPS). */
static void thesis_force_loop(epsil_params *p)
{
    epsil_error err = { 0 };
    int rc = epsil_params_load(p, EPSIL_SOURCE_ROOT "/data/params/force_loop_thesis.ini", &err);
    if (rc < 0)
        print_error("%s\n", err.msg);
    assert_int_equal(rc, 0);
}

/* the [truth] error sources beyond the scales (the EPS's position ripple, the actuators'
 * ripple and stiction, the frame mode) off: each run hides only the effect under test */
static void truth_sources_off(epsil_params *p)
{
    p->truth.eps_ripple_N = 0.0;
    p->truth.act_ripple_N = 0.0;
    p->truth.act_stiction_N = 0.0;
    p->truth.frame_mode_hz = 0.0;
}

/* the real bench: the model file, its EPS as nominal, with one steering parameter changed */
static void truth_params(epsil_params *p, unsigned seed)
{
    epsil_params_defaults(p);
    p->truth.eps_friction_scale = 1.0;
    p->truth.eps_inertia_scale = 1.0;
    truth_sources_off(p);
    p->sim.seed = (int)seed;
}

/* the real bench with its EPS a few per cent off nominal as a whole (the [truth] defaults,
 * set here so that the expectations below do not follow a change of the defaults) */
static void truth_params_scaled(epsil_params *p, unsigned seed)
{
    epsil_params_defaults(p);
    p->truth.eps_friction_scale = 1.05;
    p->truth.eps_inertia_scale = 1.03;
    truth_sources_off(p);
    p->sim.seed = (int)seed;
}

/* every finding is the EPS's friction or inertia as a whole, its scale within 0.03 of the
 * truth's; `except` (or -1) names the one other effect allowed */
static void expect_only_scales(const epsil_diag_result *res, const epsil_params *truth, int except)
{
    for (int i = 0; i < res->nfindings; i++) {
        int e = res->findings[i].effect;
        double k = res->findings[i].params[0];
        if (e == except)
            continue;
        if (e == EPSIL_FX_FRICTION_SCALE) {
            print_message("  friction scale: truth %.4g, found %.4g\n", truth->truth.eps_friction_scale, k);
            assert_true(fabs(k - truth->truth.eps_friction_scale) <= 0.03);
        } else if (e == EPSIL_FX_INERTIA_SCALE) {
            print_message("  inertia scale: truth %.4g, found %.4g\n", truth->truth.eps_inertia_scale, k);
            assert_true(fabs(k - truth->truth.eps_inertia_scale) <= 0.03);
        } else {
            print_error("unexpected finding %s\n", epsil_diag_effect_name(e));
            fail();
        }
    }
}

/* run the manoeuvre through the lockstep chain, write the run as CSV, read it back */
static epsil_run_table *measure(const epsil_params *truth, const char *manoeuvre)
{
    epsil_run_table *t = epsil_run_table_new();
    assert_non_null(t);
    epsil_lockstep_result lr;
    epsil_error err = { 0 };
    int rc = epsil_lockstep_run(truth, manoeuvre, 0.0, t, &lr, NULL, NULL, &err);
    if (rc < 0)
        print_error("lockstep: %s\n", err.msg);
    assert_int_equal(rc, 0);
    assert_int_equal(lr.fsm_final[0], 10);
    assert_int_equal(lr.fsm_final[1], 10);
    char path[] = "/tmp/epsil_test_diagnose_thesis_XXXXXX.csv";
    int fd = mkstemps(path, 4);
    assert_true(fd >= 0);
    close(fd);
    assert_int_equal(epsil_run_write_csv(t, path, &err), 0);
    epsil_run_table_free(t);
    epsil_run_table *r = NULL;
    rc = epsil_run_read(path, &r, &err);
    if (rc < 0)
        print_error("read: %s\n", err.msg);
    remove(path);
    assert_int_equal(rc, 0);
    return r;
}

/* the run format's steering-level columns (docs/design.md), as epsil diagnose reads them */
static void diag_run(const epsil_run_table *t, epsil_diag_run *r)
{
    epsil_error err = { 0 };
    int rc = epsil_diag_run_from_table(t, r, &err);
    if (rc < 0)
        print_error("%s\n", err.msg);
    assert_int_equal(rc, 0);
    assert_non_null(r->tierod_perp_right_N);
}

static void diagnose_run_on(const epsil_params *truth, const char *manoeuvre, int design,
                            epsil_diag_result *res)
{
    epsil_run_table *t = measure(truth, manoeuvre);
    epsil_diag_run run;
    diag_run(t, &run);
    epsil_params model;
    assert_int_equal(epsil_gen_design(design, &model), 0);
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    epsil_error err = { 0 };
    int rc = epsil_diagnose_steering(&model, &run, &opt, res, &err);
    if (rc < 0)
        print_error("diagnose: %s\n", err.msg);
    assert_int_equal(rc, 0);
    print_message("%s: baseline rmse sw_torque %.4g N.m (noise %.3g), rack %.3g m (noise %.3g); inputs "
                  "low-passed: angle %.3g Hz, forces %.3g Hz\n",
                  manoeuvre, res->baseline_rmse[0], res->noise[0], res->baseline_rmse[1], res->noise[1],
                  res->angle_cutoff_hz, res->force_cutoff_hz);
    for (int i = 0; i < res->nfindings; i++)
        print_message("  finding %d: %s %s=%.5g (held-out gain %.1f %%)\n", i + 1,
                      epsil_diag_effect_name(res->findings[i].effect), res->findings[i].param_names[0],
                      res->findings[i].params[0], res->findings[i].gain_pct);
    epsil_run_table_free(t);
}

static void diagnose_run(const epsil_params *truth, const char *manoeuvre, epsil_diag_result *res)
{
    diagnose_run_on(truth, manoeuvre, EPSIL_GEN_DESIGN_BOOSTED, res);
}

/* the bench with a static-map EPS (boost < 1, the assist behind a first-order lag, no
 * compensation: generator.h's static_map design) as the model file and as the real EPS: a
 * 10 x slower motor lag (10 ms) is stable there and shows in the torque. On the boosted
 * default EPS the same lag limit-cycles the rack (the phase lead is tuned for 1 ms; test_eps
 * proves the bound), so no bench runs it. */
static void static_map_truth(epsil_params *p)
{
    assert_int_equal(epsil_gen_design_apply(EPSIL_GEN_DESIGN_STATIC_MAP, p), 0);
    thesis_force_loop(p);
}

static void expect_top(const epsil_diag_result *res, int effect, double truth_value)
{
    assert_true(res->nfindings >= 1);
    assert_string_equal(epsil_diag_effect_name(res->findings[0].effect), epsil_diag_effect_name(effect));
    double v = res->findings[0].params[0];
    print_message("  truth %.5g, found %.5g (%+.1f %%)\n", truth_value, v, 100.0 * (v / truth_value - 1.0));
    assert_true(fabs(v - truth_value) <= 0.20 * truth_value);
    assert_true(res->findings[0].gain_pct > 0.0);
    /* the finding cuts the held-out residual on the noise-weighted sum of both channels */
    double b = 0, a = 0;
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        double w = 1.0 / (res->noise[c] * res->noise[c]);
        b += w * res->findings[0].rmse_heldout_before[c] * res->findings[0].rmse_heldout_before[c];
        a += w * res->findings[0].rmse_heldout_after[c] * res->findings[0].rmse_heldout_after[c];
    }
    assert_true(a < b);
}

/* weave 60 km/h, the real assist 10 x slower than the model's */
static void t_weave60_slow_assist(void **s)
{
    (void)s;
    epsil_params truth;
    truth_params(&truth, 3);
    static_map_truth(&truth);
    epsil_params model;
    assert_int_equal(epsil_gen_design(EPSIL_GEN_DESIGN_STATIC_MAP, &model), 0);
    truth.assist.tau_a_s = 10.0 * model.assist.tau_a_s;
    epsil_diag_result res;
    diagnose_run_on(&truth, "weave60", EPSIL_GEN_DESIGN_STATIC_MAP, &res);
    expect_top(&res, EPSIL_FX_ASSIST_LAG, truth.assist.tau_a_s);
    epsil_diag_result_free(&res);
}

/* weave 120 km/h, the real rack's bristles 5 x stiffer than the model's */
static void t_weave120_stiff_bristles(void **s)
{
    (void)s;
    epsil_params truth;
    truth_params(&truth, 3);
    epsil_params model;
    epsil_params_defaults(&model);
    truth.friction_rack.sigma0_N_per_m = 5.0 * model.friction_rack.sigma0_N_per_m;
    epsil_diag_result res;
    diagnose_run(&truth, "weave120", &res);
    expect_top(&res, EPSIL_FX_PRESLIDING, truth.friction_rack.sigma0_N_per_m);
    epsil_diag_result_free(&res);
}

/* the bench's EPS as modelled: the rig's own dynamics and the sensors leave nothing to find */
static void t_clean_bench(void **s)
{
    (void)s;
    const char *man[] = { "weave60", "weave120" };
    for (int k = 0; k < 2; k++) {
        epsil_params truth;
        truth_params(&truth, 3);
        epsil_diag_result res;
        diagnose_run(&truth, man[k], &res);
        assert_int_equal(res.nfindings, 0);
        epsil_diag_result_free(&res);
    }
}

/* weave 60 km/h on the bench as it is: its EPS's friction 5 % and inertia 3 % above nominal */
static void t_weave60_scaled_eps(void **s)
{
    (void)s;
    epsil_params truth;
    truth_params_scaled(&truth, 3);
    epsil_diag_result res;
    diagnose_run(&truth, "weave60", &res);
    expect_only_scales(&res, &truth, -1);
    epsil_diag_result_free(&res);
}

/* the 10 x slower assist on the bench as it is: the scaled friction must not bend the lag */
static void t_weave60_slow_assist_scaled_eps(void **s)
{
    (void)s;
    epsil_params truth;
    truth_params_scaled(&truth, 3);
    static_map_truth(&truth);
    epsil_params model;
    assert_int_equal(epsil_gen_design(EPSIL_GEN_DESIGN_STATIC_MAP, &model), 0);
    truth.assist.tau_a_s = 10.0 * model.assist.tau_a_s;
    epsil_diag_result res;
    diagnose_run_on(&truth, "weave60", EPSIL_GEN_DESIGN_STATIC_MAP, &res);
    int k = -1;
    for (int i = 0; i < res.nfindings; i++)
        if (res.findings[i].effect == EPSIL_FX_ASSIST_LAG)
            k = i;
    assert_true(k >= 0);
    double tau = res.findings[k].params[0];
    print_message("  assist_lag (finding %d): truth %.5g, found %.5g (%+.1f %%)\n", k + 1,
                  truth.assist.tau_a_s, tau, 100.0 * (tau / truth.assist.tau_a_s - 1.0));
    assert_true(fabs(tau - truth.assist.tau_a_s) <= 0.20 * truth.assist.tau_a_s);
    expect_only_scales(&res, &truth, EPSIL_FX_ASSIST_LAG);
    epsil_diag_result_free(&res);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(t_weave60_slow_assist),
        cmocka_unit_test(t_weave120_stiff_bristles),
        cmocka_unit_test(t_clean_bench),
        cmocka_unit_test(t_weave60_scaled_eps),
        cmocka_unit_test(t_weave60_slow_assist_scaled_eps),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
