/* epsil analyze RUN [--plots DIR] [--json FILE]: force-tracking error of a run (thesis 5.1). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "analysis/analyze.h"
#include "io/runfile.h"
#include "tools/epsil.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: epsil analyze RUN [--plots DIR] [--json FILE] [--cutoff HZ] [--force-cutoff HZ]\n"
            "                        [--range R] [--bins N] [--from S]\n"
            "\n"
            "Force-tracking error of a run (CSV, HDF5 or a recorder file) with columns t_s, rack_pos_m,\n"
            "force_target_{left,right}_N and tierod_force_{left,right}_N (load cells):\n"
            "relative error (target - load cell) / max|target| (thesis eq. 19) per actuator,\n"
            "mean, sigma, skewness (Table 5), PDF (eq. 20) with its normal fit (eq. 21), and\n"
            "the error against rack position, speed and acceleration with fitted slopes\n"
            "(figs 77-79). The acceleration slope times max|target| is the uncompensated\n"
            "inertia in kg. Speed and acceleration come from the low-passed position.\n"
            "\n"
            "  --plots DIR    write PNG plots into DIR (created if missing)\n"
            "  --json FILE    write the numbers as JSON (FILE '-' for stdout, then no summary)\n"
            "  --cutoff HZ    zero-phase low-pass of position/speed/acceleration (default 20)\n"
            "  --force-cutoff HZ  zero-phase low-pass of target and load cell before eq. 19 (default 30 Hz,\n"
            "                     as the thesis filtered its channels; 0 = raw)\n"
            "  --range R      histogram over [-R, R] of the relative error (default: data p0.5..p99.5)\n"
            "  --bins N       histogram bins (default: Freedman-Diaconis)\n"
            "  --from S       only the rows with t_s >= S (a recording's t_s is its cycle x period):\n"
            "                 the settled window after the arm's transient, as epsil up's summary gives it\n"
            "\n"
            "A few lost samples or repeated time stamps (up to 1 %% of the rows) are masked and counted.\n"
            "Exit status: 0 ok, 1 bad input or failed write (nothing half-written), 2 usage.\n");
}

static int parse_double(const char *opt, const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end || errno || !(v > 0)) {
        fprintf(stderr, "epsil analyze: %s needs a positive number, got '%s'\n", opt, s);
        return -1;
    }
    *out = v;
    return 0;
}

int epsil_cmd_analyze(int argc, char **argv)
{
    const char *run = NULL, *plots = NULL, *json = NULL;
    epsil_analyze_options opt;
    epsil_analyze_defaults(&opt);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        }
        int has_val = i + 1 < argc;
        if (strcmp(a, "--plots") == 0 && has_val) {
            plots = argv[++i];
        } else if (strcmp(a, "--json") == 0 && has_val) {
            json = argv[++i];
        } else if (strcmp(a, "--cutoff") == 0 && has_val) {
            if (parse_double(a, argv[++i], &opt.cutoff_Hz) < 0)
                return 2;
        } else if (strcmp(a, "--force-cutoff") == 0 && has_val) {
            /* 0 = raw channels */
            if (strcmp(argv[i + 1], "0") == 0) {
                opt.force_cutoff_Hz = 0.0;
                i++;
            } else if (parse_double(a, argv[++i], &opt.force_cutoff_Hz) < 0) {
                return 2;
            }
        } else if (strcmp(a, "--from") == 0 && has_val) {
            if (parse_double(a, argv[++i], &opt.from_s) < 0)
                return 2;
        } else if (strcmp(a, "--range") == 0 && has_val) {
            if (parse_double(a, argv[++i], &opt.hist_range) < 0)
                return 2;
        } else if (strcmp(a, "--bins") == 0 && has_val) {
            double b;
            if (parse_double(a, argv[++i], &b) < 0 || b > 100000)
                return 2;
            opt.nbins = (size_t)b;
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "epsil analyze: unknown option or missing value: '%s' "
                            "(epsil analyze --help)\n", a);
            return 2;
        } else if (!run) {
            run = a;
        } else {
            fprintf(stderr, "epsil analyze: more than one RUN ('%s', '%s')\n", run, a);
            return 2;
        }
    }
    if (!run) {
        usage(stderr);
        return 2;
    }
    epsil_error err = { 0 };
    epsil_run_table *t = NULL;
    epsil_analyze_result res;
    if (epsil_run_read(run, &t, &err) < 0 || epsil_analyze_table_opts(t, &opt, &res, &err) < 0) {
        fprintf(stderr, "epsil analyze: %s\n", err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    int to_stdout = json && strcmp(json, "-") == 0;
    int rc = 0;
    if (json && !to_stdout && epsil_analyze_write_json(&res, json, &err) < 0)
        rc = 1;
    if (rc == 0 && plots && epsil_analyze_plots(t, &opt, &res, plots, &err) < 0) {
        if (json && !to_stdout)
            unlink(json); /* all outputs or none */
        rc = 1;
    }
    if (rc) {
        fprintf(stderr, "epsil analyze: %s\n", err.msg);
    } else if (to_stdout) {
        char *s = epsil_analyze_json(&res);
        if (s)
            puts(s);
        free(s);
    } else {
        epsil_analyze_print(&res, run, stdout);
        const char *miss = epsil_run_table_meta(t, "masked_missing_rows");
        if (miss)
            printf("masked: %s missing samples filled by interpolation, %s repeated or backwards time stamps "
                   "dropped (share %s of the rows; refused above %.0f %%)\n", miss,
                   epsil_run_table_meta(t, "masked_repeated_rows"), epsil_run_table_meta(t, "masked_share"),
                   100.0 * EPSIL_RUN_MASK_MAX_SHARE);
        if (plots)
            printf("plots: %s/{forces,error_time,error_pdf,error_normal_left,error_normal_right,"
                   "error_vs_pos,error_vs_vel,error_vs_acc}.png\n", plots);
        if (json)
            printf("json: %s\n", json);
    }
    epsil_run_table_free(t);
    return rc;
}
