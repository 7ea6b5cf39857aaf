/* epsil metrics RUN [--json FILE] [--plots DIR]: on-centre metrics of a weave or ramp run. The
 * computation and the reports are in common/analysis (metrics.h); this parses and prints. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/metrics.h"
#include "io/runfile.h"
#include "tools/epsil.h"

static void usage(FILE *f)
{
    fprintf(f,
        "usage: epsil metrics RUN [--json FILE] [--plots DIR] [--skip S] [--feel-window MPS2] [--min-points N]\n"
        "\n"
        "On-centre metrics (thesis ch. 1 / 5.3, ISO 13674-1) of a weave or ramp run (CSV or HDF5) with\n"
        "columns t_s, sw_angle_rad, sw_torque_Nm, lat_acc_mps2 (vehicle_speed_mps optional). The run is\n"
        "split into its two branches by the sign of the steering rate (turning points, slower than 10 %%\n"
        "of the largest rate, left out); each number is a least-squares line per branch in a window,\n"
        "the value the mean of the branches, the hysteresis their difference. g = 9.80665 m/s^2.\n"
        "  torque at 0 g, torque hysteresis at 0 g: intercepts of torque vs lat. acc., |ay| <= 0.5 m/s^2\n"
        "  on-centre feel: torque gradient in the same window [N m/g] (the thesis' '+-0.5 g' read as\n"
        "                  ISO's gradient at 0 g)\n"
        "  torque linearity: gradient within +-0.15 g divided by the on-centre gradient\n"
        "  returnability: lateral acceleration at zero torque (ay vs torque, |T| <= 20 %% of max|T|),\n"
        "                 and the steering angle at zero torque; deadband = the angle difference of\n"
        "                 the branches at zero torque\n"
        "  effective torque stiffness: torque vs angle slope within +-20 %% of the largest angle [N m/deg]\n"
        "  steering sensitivity: lat. acc. vs angle slope within +-0.2 g [g/100 deg], and the angle\n"
        "                 enclosed by +-0.2 g; angle hysteresis at 0 g\n"
        "\n"
        "  --json FILE        numbers as JSON ('-' for stdout, then no table)\n"
        "  --plots DIR        PNG plots: torque vs lat. acc., lat. acc. vs angle, torque vs angle\n"
        "  --skip S           leave out the first S seconds (start transient; default 0)\n"
        "  --feel-window A    half width of the on-centre window [m/s^2] (default 0.5)\n"
        "  --min-points N     fewest samples per branch and window (default 20)\n"
        "\n"
        "Exit status: 0 ok, 1 bad input or failed write, 2 usage.\n");
}

int epsil_cmd_metrics(int argc, char **argv)
{
    const char *run = NULL, *json = NULL, *plots = NULL;
    double skip_s = 0.0;
    epsil_metrics_options o;
    epsil_metrics_defaults(&o);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int hv = i + 1 < argc;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--json") && hv) {
            json = argv[++i];
        } else if (!strcmp(a, "--plots") && hv) {
            plots = argv[++i];
        } else if (!strcmp(a, "--skip") && hv) {
            char *end;
            errno = 0;
            skip_s = strtod(argv[++i], &end);
            if (end == argv[i] || *end || errno || !(skip_s >= 0) || !isfinite(skip_s)) {
                fprintf(stderr, "epsil metrics: --skip needs a number of seconds >= 0, got '%s'\n", argv[i]);
                return 2;
            }
        } else if ((!strcmp(a, "--feel-window") || !strcmp(a, "--min-points")) && hv) {
            char *end;
            errno = 0;
            double v = strtod(argv[++i], &end);
            if (end == argv[i] || *end || errno || !(v > 0) || !isfinite(v)) {
                fprintf(stderr, "epsil metrics: %s needs a positive number, got '%s'\n", a, argv[i]);
                return 2;
            }
            if (!strcmp(a, "--feel-window"))
                o.feel_window_mps2 = v;
            else
                o.min_points = (size_t)v;
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "epsil metrics: unknown option or missing value: '%s' (epsil metrics --help)\n", a);
            return 2;
        } else if (!run) {
            run = a;
        } else {
            fprintf(stderr, "epsil metrics: more than one run given ('%s', '%s')\n", run, a);
            return 2;
        }
    }
    if (!run) {
        usage(stderr);
        return 2;
    }
    epsil_error err = {0};
    epsil_run_table *t = NULL;
    if (epsil_run_read(run, &t, &err) < 0) {
        fprintf(stderr, "epsil metrics: %s\n", err.msg);
        return 1;
    }
    if (epsil_run_validate(t, epsil_metrics_columns, &err) < 0) {
        fprintf(stderr, "epsil metrics: %s%s%s\n", strstr(err.msg, run) ? "" : run, strstr(err.msg, run) ? "" : ": ",
                err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    epsil_metrics m;
    if (epsil_metrics_table(t, skip_s, &o, &m, &err) < 0) {
        fprintf(stderr, "epsil metrics: %s: %s\n", run, err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    int status = 0;
    if (!json || strcmp(json, "-") != 0)
        epsil_metrics_print(stdout, &m, &o, run);
    epsil_error werr = {0};
    if (json && epsil_metrics_write_json(&m, &o, run, json, &werr) < 0) {
        fprintf(stderr, "epsil metrics: %s\n", werr.msg);
        status = 1;
    }
    epsil_error perr = {0};
    if (plots && epsil_metrics_plots(t, &o, &m, plots, &perr) < 0) {
        fprintf(stderr, "epsil metrics: %s\n", perr.msg);
        status = 1;
    }
    epsil_run_table_free(t);
    return status;
}
