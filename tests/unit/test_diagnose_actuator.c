#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "core/params.h"
#include "tools/diagnose_actuator.h"
#include "model/rig.h"

static void explore(void **state)
{
    (void)state;
    epsil_params base;
    epsil_params_defaults(&base);
    if (getenv("CSV")) {
        epsil_run_table *t = NULL;
        epsil_error err = { 0 };
        assert_int_equal(epsil_run_read(getenv("CSV"), &t, &err), 0);
        epsil_dact_run run;
        assert_int_equal(epsil_dact_run_from_table(t, &run, &err), 0);
        if (getenv("FROMRUN")) {
            assert_int_equal(epsil_run_table_get_params(t, &base, &err), 0);
            if (base.sensors.loadcell_noise_N == 0) base.sensors.loadcell_noise_N = 0.5;
        }
        epsil_dact_options o;
        epsil_dact_options_default(&o);
        if (getenv("BAND")) o.band_hz = atof(getenv("BAND"));
        o.verbose = 1;
        epsil_dact_result r;
        assert_int_equal(epsil_diagnose_actuator(&base, &run, &o, &r, &err), 0);
        epsil_dact_result_print(&r, stdout);
        epsil_dact_result_free(&r);
        epsil_run_table_free(t);
        return;
    }
    if (getenv("FRICOFF")) { base.actuator.Fc_N = base.actuator.Fs_N = 0; base.actuator.visc_Ns_per_m = 0; base.actuator.quad_Ns2_per_m2 = 0; }
    const char *s = getenv("SEEDS");
    int ns = s ? atoi(s) : 4;
    for (int e = -2; e < 3; e++)
        for (int k = 0; k < ns; k++) {
            epsil_dact_gen_config cfg;
            epsil_dact_gen_config_default(&cfg);
            cfg.seed = 100 + k;
            cfg.effect[0] = e;
            if (getenv("NONOISE")) cfg.noise = 0;
            if (getenv("ONLY") && atoi(getenv("ONLY")) != e) continue;
            epsil_dact_gen_run g;
            epsil_error err = { 0 };
            int rc = epsil_dact_gen_make(&base, &cfg, &g, &err);
            if (rc < 0) { printf("gen: %s\n", err.msg); continue; }
            if (getenv("DBG")) {
                const epsil_run_table *T = g.table;
                const double *Fch = epsil_run_table_column(T, "dbg_chain_left_N"), *acc = epsil_run_table_column(T, "dbg_rodacc_left"),
                    *Fr = epsil_run_table_column(T, "dbg_rodforce_left"), *Ff = epsil_run_table_column(T, "dbg_fric_left"),
                    *eta = epsil_run_table_column(T, "dbg_eta_left"), *cu = epsil_run_table_column(T, "dbg_cur_left"),
                    *Flc = epsil_run_table_column(T, "tierod_force_left_N");
                double M = g.truth.actuator.mass_kg, k = g.truth.actuator.k_act_N_per_A;
                double e1 = 0, e2 = 0, e3 = 0;
                for (size_t i = 1000; i < T->nrows; i++) {
                    double fch = eta[i] * (Fr[i] - Ff[i] - M * acc[i]);
                    e1 += pow(fch - Fch[i], 2); e2 += pow(Fch[i] - Flc[i], 2); e3 += pow(Fr[i] - k * cu[i], 2);
                    if (i % 2000 == 0) printf("  i %zu Fch %.3f model %.3f Flc %.3f Fr %.3f kI %.3f fric %.3f acc %.4f\n", i, Fch[i], fch, Flc[i], Fr[i], k*cu[i], Ff[i], acc[i]);
                }
                {
                    epsil_rig_geom gg; epsil_error e0 = {0};
                    epsil_rig_geom_from_params(&gg, &g.truth.rig, &e0);
                    size_t N = T->nrows; const double *sp = epsil_run_table_column(T, "act_pos_left_m");
                    double *pp = malloc(N * sizeof *pp);
                    for (size_t i = 0; i < N; i++) pp[i] = epsil_rig_rod_to_tierod(&gg, sp[i]);
                    double ea = 0, eb = 0, cv = 0, vv = 0;
                    for (size_t i = 1000; i + 1 < N; i++) {
                        double pdd = (pp[i + 1] - 2 * pp[i] + pp[i - 1]) / 1e-6;
                        double qdd = (Fch[i] - Flc[i]) / g.truth.rig.side_mass_kg;
                        double v = (sp[i + 1] - sp[i - 1]) / 2e-3;
                        double Fdd = (Flc[i + 1] - 2 * Flc[i] + Flc[i - 1]) / 1e-6, Fcdd = (Fch[i + 1] - 2 * Fch[i] + Fch[i - 1]) / 1e-6;
                        double d = g.truth.rig.side_mass_kg * (pdd - qdd);
                        if (i % 2000 == 0) printf("   p''-q'' %.4f F''/kch %.4f Fch''/kch %.4f\n", pdd - qdd, Fdd / g.truth.rig.k_chain_N_per_m, Fcdd / g.truth.rig.k_chain_N_per_m);
                        ea += d * d; eb += qdd * qdd; cv += d * v; vv += v * v;
                        const double *xr = epsil_run_table_column(T, "rack_pos_m");
                        double xdd = (xr[i + 1] - 2 * xr[i] + xr[i - 1]) / 1e-6;
                        if (i % 2000 == 0) printf("   pdd %.4f qdd %.4f acc/eta %.4f -xdd %.4f v %.4f p+x %.6f\n", pdd, qdd, acc[i] / eta[i], -xdd, v, pp[i] + xr[i]);
                    }
                    printf("DBG m(p''-q'') rms %.4g (q'' rms %.4g), regression on v: %.4g N s/m\n", sqrt(ea / N), sqrt(eb / N), cv / vv);
                    free(pp);
                }
                printf("DBG rms Fch model err %.4g, Fch-Flc %.4g, Fr-kI %.4g\n", sqrt(e1 / T->nrows), sqrt(e2 / T->nrows), sqrt(e3 / T->nrows));
            }
            epsil_dact_options o;
            epsil_dact_options_default(&o);
            o.verbose = getenv("VERB") != NULL;
            o.keep_series = getenv("SERIES") != NULL;
            if (getenv("BAND")) o.band_hz = atof(getenv("BAND"));
            epsil_dact_result r;
            rc = epsil_diagnose_actuator(&base, &g.run, &o, &r, &err);
            if (rc < 0) { printf("diag: %s\n", err.msg); epsil_dact_gen_free(&g); continue; }
            printf("effect %s man %d truth %.5g %.5g | base %.3g/%.3g noise %.3g | ", e >= 0 ? epsil_dact_effect_name(e) : "none", g.manoeuvre,
                   g.neffects ? g.effects[0].params[0] : 0, g.neffects ? g.effects[0].params[1] : 0, r.baseline_rmse[0], r.baseline_rmse[1], r.noise[0]);
            for (int i = 0; i < r.nfindings; i++)
                printf("%s %.5g %.5g gain %.1f; ", epsil_dact_effect_name(r.findings[i].effect), r.findings[i].params[0], r.findings[i].params[1], r.findings[i].gain_pct);
            printf("| after %.3g %.3g %s\n", r.after.rmse[0], r.after.rmse[1], r.after.hint);
            if (getenv("PRINT")) epsil_dact_result_print(&r, stdout);
            if (getenv("SERIES") && r.n) {
                for (size_t i0 = 0; i0 + 1000 <= r.n; i0 += 1000) {
                    double q = 0, vv = 0;
                    for (size_t i = i0; i < i0 + 1000; i++) { q += r.res_after[0][i] * r.res_after[0][i]; vv += r.vel_mps[0][i] * r.vel_mps[0][i]; }
                    printf("  t %4.0f s rms %.3f  v rms %.4f\n", i0 * 1e-3, sqrt(q / 1000), sqrt(vv / 1000));
                }
            }
            epsil_dact_result_free(&r);
            epsil_dact_gen_free(&g);
        }
}

int main(void)
{
    const struct CMUnitTest tests[] = { cmocka_unit_test(explore) };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
