/* epsil diagnose RUN --params MODEL.ini [--level steering|actuator] [--json FILE]
 *                  [--out-params FILE] [--plots DIR] [--report FILE] [--verbose]
 * What the model gets wrong on a measured run, the cause from the catalogue, and the gain
 * (DESIGN.md "Measured runs, simulation error and diagnose"). The library: common/analysis
 * (analysis/diagnose.h: the engine, the steering and actuator levels, the result's writers). */
#include <stdio.h>
#include <string.h>

#include "analysis/diagnose.h"
#include "core/params.h"
#include "io/runfile.h"
#include "tools/epsil.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: epsil diagnose RUN --params MODEL.ini [--level steering|actuator] [--json FILE]\n"
            "                      [--out-params FILE] [--plots DIR] [--report FILE] [--verbose]\n"
            "  RUN              measured run (CSV or HDF5, DESIGN.md run format)\n"
            "  --params FILE    model the run is compared against (layered over the defaults)\n"
            "  --level steering steering level: th1, tie-rod forces, speed -> T_sw, x (default)\n"
            "  --level actuator actuator level: current, rod position -> load-cell force per side\n"
            "                   (needs current_*_A, act_pos_*_m, tierod_force_*_N; catalogue\n"
            "                   actuator_mass, force_constant, actuator_ripple)\n"
            "  --json FILE      findings as JSON (level, baseline, findings, unexplained)\n"
            "  --out-params F   extended model (model + findings), complete parameter file;\n"
            "                   default: next to the JSON (NAME.params.ini)\n"
            "  --plots DIR      PNG plots: residual before/after, residual vs variables, spectrum\n"
            "  --report FILE    markdown report linking the plots\n");
}

typedef struct args {
    const char *run, *model, *json, *plots, *report, *out_params, *level;
    int verbose;
} args;

/* 0, or the exit status of a bad command line */
static int parse(int argc, char **argv, args *a)
{
    memset(a, 0, sizeof *a);
    a->level = "steering";
    for (int i = 1; i < argc; i++) {
        const char *s = argv[i];
        int has = i + 1 < argc;
        if (strcmp(s, "--help") == 0 || strcmp(s, "-h") == 0) {
            usage(stdout);
            return -1;
        } else if (strcmp(s, "--params") == 0 && has) {
            a->model = argv[++i];
        } else if (strcmp(s, "--level") == 0 && has) {
            a->level = argv[++i];
        } else if (strcmp(s, "--json") == 0 && has) {
            a->json = argv[++i];
        } else if (strcmp(s, "--plots") == 0 && has) {
            a->plots = argv[++i];
        } else if (strcmp(s, "--report") == 0 && has) {
            a->report = argv[++i];
        } else if (strcmp(s, "--out-params") == 0 && has) {
            a->out_params = argv[++i];
        } else if (strcmp(s, "--verbose") == 0) {
            a->verbose = 1;
        } else if (s[0] == '-') {
            fprintf(stderr, "epsil diagnose: unknown or incomplete option '%s'\n", s);
            usage(stderr);
            return 2;
        } else if (!a->run) {
            a->run = s;
        } else {
            fprintf(stderr, "epsil diagnose: unexpected argument '%s'\n", s);
            return 2;
        }
    }
    if (!a->run || !a->model) {
        fprintf(stderr, "epsil diagnose: %s\n", !a->run ? "RUN missing" : "--params MODEL.ini missing");
        usage(stderr);
        return 2;
    }
    if (strcmp(a->level, "actuator") != 0 && strcmp(a->level, "steering") != 0) {
        fprintf(stderr, "epsil diagnose: unknown level '%s' (steering or actuator)\n", a->level);
        return 2;
    }
    return 0;
}

/* the run diagnosed at the chosen level: 0, or 1 with the cause printed */
static int diagnose(const args *a, const epsil_run_table *t, const epsil_params *model,
                    epsil_diag_result *res, epsil_error *err)
{
    if (strcmp(a->level, "actuator") == 0) {
        epsil_dact_run run;
        epsil_dact_options opt;
        epsil_dact_options_default(&opt);
        opt.keep_series = a->plots != NULL;
        opt.verbose = a->verbose;
        if (epsil_dact_run_from_table(t, &run, err) < 0 ||
            epsil_diagnose_actuator(model, &run, &opt, res, err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", err->msg);
            return 1;
        }
        return 0;
    }
    epsil_diag_run run;
    if (epsil_diag_run_from_table(t, &run, err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err->msg);
        return 1;
    }
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    opt.keep_series = a->plots != NULL;
    opt.verbose = a->verbose;
    if (epsil_diagnose_steering(model, &run, &opt, res, err) < 0) {
        fprintf(stderr, "epsil diagnose: %s: %s\n", a->run, err->msg);
        return 1;
    }
    return 0;
}

/* the summary, then the files asked for: the exit status */
static int outputs(const args *a, const epsil_diag_result *res, epsil_error *err)
{
    int status = 0;
    epsil_diag_result_print(res, stdout);
    char defparams[4096];
    const char *out_params = a->out_params;
    if (!out_params && a->json) {
        epsil_diag_default_params_path(a->json, defparams, sizeof defparams);
        out_params = defparams;
    }
    if (a->json && epsil_diag_write_json(res, a->json, err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err->msg);
        status = 1;
    }
    if (out_params) {
        if (epsil_diag_write_extended(res, out_params, err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", err->msg);
            status = 1;
        } else {
            printf("extended model: %s\n", out_params);
        }
    }
    if (a->plots && status == 0 && epsil_diag_write_plots(res, a->plots, err) < 0) {
        fprintf(stderr, "epsil diagnose: plots: %s\n", err->msg);
        status = 1;
    }
    if (a->report && status == 0 &&
        epsil_diag_write_report(res, a->run, a->model, a->plots, a->report, err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err->msg);
        status = 1;
    }
    return status;
}

int epsil_cmd_diagnose(int argc, char **argv)
{
    args a;
    int rc = parse(argc, argv, &a);
    if (rc)
        return rc < 0 ? 0 : rc;
    epsil_error err = { 0 };
    epsil_params model;
    epsil_params_defaults(&model);
    if (epsil_params_load(&model, a.model, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        return 1;
    }
    epsil_run_table *t = NULL;
    if (epsil_run_read(a.run, &t, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        return 1;
    }
    epsil_diag_result res;
    int status = diagnose(&a, t, &model, &res, &err);
    if (status == 0) {
        status = outputs(&a, &res, &err);
        epsil_diag_result_free(&res);
    }
    epsil_run_table_free(t);
    return status;
}
