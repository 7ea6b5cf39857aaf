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

static void explore(void **state)
{
    (void)state;
    epsil_params base;
    epsil_params_defaults(&base);
    const char *s = getenv("SEEDS");
    int ns = s ? atoi(s) : 4;
    for (int e = -2; e < 3; e++)
        for (int k = 0; k < ns; k++) {
            epsil_dact_gen_config cfg;
            epsil_dact_gen_config_default(&cfg);
            cfg.seed = 100 + k;
            cfg.effect[0] = e;
            epsil_dact_gen_run g;
            epsil_error err = { 0 };
            int rc = epsil_dact_gen_make(&base, &cfg, &g, &err);
            if (rc < 0) { printf("gen: %s\n", err.msg); continue; }
            epsil_dact_options o;
            epsil_dact_options_default(&o);
            o.verbose = getenv("VERB") != NULL;
            epsil_dact_result r;
            rc = epsil_diagnose_actuator(&base, &g.run, &o, &r, &err);
            if (rc < 0) { printf("diag: %s\n", err.msg); epsil_dact_gen_free(&g); continue; }
            printf("effect %s man %d truth %.5g %.5g | base %.3g/%.3g noise %.3g | ", e >= 0 ? epsil_dact_effect_name(e) : "none", g.manoeuvre,
                   g.neffects ? g.effects[0].params[0] : 0, g.neffects ? g.effects[0].params[1] : 0, r.baseline_rmse[0], r.baseline_rmse[1], r.noise[0]);
            for (int i = 0; i < r.nfindings; i++)
                printf("%s %.5g %.5g gain %.1f; ", epsil_dact_effect_name(r.findings[i].effect), r.findings[i].params[0], r.findings[i].params[1], r.findings[i].gain_pct);
            printf("| after %.3g %.3g %s\n", r.after.rmse[0], r.after.rmse[1], r.after.hint);
            if (getenv("PRINT")) epsil_dact_result_print(&r, stdout);
            epsil_dact_result_free(&r);
            epsil_dact_gen_free(&g);
        }
}

int main(void)
{
    const struct CMUnitTest tests[] = { cmocka_unit_test(explore) };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
