/* epsil metrics RUN [--json FILE] [--plots DIR]: on-centre metrics of a weave or ramp run. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "io/plot.h"
#include "io/runfile.h"
#include "tools/epsil.h"
#include "analysis/metrics.h"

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

static cJSON *num(double v) { return isfinite(v) ? cJSON_CreateNumber(v) : cJSON_CreateNull(); }

typedef struct mrow { const char *key, *name, *unit; double v; } mrow;

static size_t rows_of(const epsil_metrics *m, mrow *r)
{
    size_t k = 0;
    r[k++] = (mrow){"torque_at_0g_Nm", "torque at 0 g", "N m", m->torque_at_0g_Nm};
    r[k++] = (mrow){"torque_hysteresis_0g_Nm", "torque hysteresis at 0 g", "N m", m->torque_hysteresis_0g_Nm};
    r[k++] = (mrow){"on_centre_gradient_Nm_per_g", "on-centre feel (gradient at 0 g)", "N m/g",
                    m->on_centre_gradient_Nm_per_g};
    r[k++] = (mrow){"gradient_015g_Nm_per_g", "torque gradient within +-0.15 g", "N m/g", m->gradient_015g_Nm_per_g};
    r[k++] = (mrow){"torque_linearity", "torque linearity (0.15 g / 0 g)", "-", m->torque_linearity};
    r[k++] = (mrow){"returnability_ay_mps2", "returnability: lat. acc. at 0 torque", "m/s^2",
                    m->returnability_ay_mps2};
    r[k++] = (mrow){"returnability_ay_hysteresis_mps2", "lat. acc. hysteresis at 0 torque", "m/s^2",
                    m->returnability_ay_hysteresis_mps2};
    r[k++] = (mrow){"angle_at_0T_deg", "steering angle at 0 torque", "deg", m->angle_at_0T_deg};
    r[k++] = (mrow){"deadband_deg", "deadband (angle width at 0 torque)", "deg", m->deadband_deg};
    r[k++] = (mrow){"torque_stiffness_Nm_per_deg", "effective torque stiffness (+-20 %)", "N m/deg",
                    m->torque_stiffness_Nm_per_deg};
    r[k++] = (mrow){"sensitivity_g_per_100deg", "steering sensitivity (+-0.2 g)", "g/100deg",
                    m->sensitivity_g_per_100deg};
    r[k++] = (mrow){"sens_angle_02g_deg", "angle enclosed by +-0.2 g", "deg", m->sens_angle_02g_deg};
    r[k++] = (mrow){"angle_hysteresis_0g_deg", "angle hysteresis at 0 g", "deg", m->angle_hysteresis_0g_deg};
    return k;
}

static int write_json(const epsil_metrics *m, const epsil_metrics_options *o, const char *run, const char *path,
                      epsil_error *err)
{
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "run", run);
    cJSON *mt = cJSON_AddObjectToObject(root, "metrics");
    mrow r[16];
    size_t k = rows_of(m, r);
    for (size_t i = 0; i < k; i++)
        cJSON_AddItemToObject(mt, r[i].key, num(r[i].v));
    cJSON *d = cJSON_AddObjectToObject(root, "definitions");
    cJSON_AddStringToObject(d, "branches", "samples split by the sign of the steering rate (|rate| <= rate_frac*max "
                                           "left out); per-branch least-squares lines; value = mean of the branches, "
                                           "hysteresis = |difference|");
    cJSON_AddStringToObject(d, "torque_at_0g_Nm", "torque vs ay, |ay| <= feel_window: mean branch intercept");
    cJSON_AddStringToObject(d, "on_centre_gradient_Nm_per_g", "torque vs ay slope, |ay| <= feel_window, x g "
                                                              "(thesis '+-0.5 g' read as ISO 13674-1 gradient at 0 g)");
    cJSON_AddStringToObject(d, "torque_linearity", "gradient |ay| <= 0.15 g / on-centre gradient");
    cJSON_AddStringToObject(d, "returnability_ay_mps2", "ay at zero torque: ay vs torque, |T| <= 20 % max|T|");
    cJSON_AddStringToObject(d, "deadband_deg", "|difference| of the branches' steering angles at zero torque");
    cJSON_AddStringToObject(d, "torque_stiffness_Nm_per_deg", "torque vs angle slope, |angle| <= 20 % of max|angle|");
    cJSON_AddStringToObject(d, "sensitivity_g_per_100deg", "ay vs angle slope, |ay| <= 0.2 g, in g per 100 deg");
    cJSON_AddStringToObject(d, "sens_angle_02g_deg", "steering angle enclosed by +-0.2 g: 0.4 g / slope");
    cJSON_AddStringToObject(d, "angle_hysteresis_0g_deg", "|difference| of the branches' angles at ay = 0");
    cJSON *op = cJSON_AddObjectToObject(root, "options");
    cJSON_AddNumberToObject(op, "feel_window_mps2", o->feel_window_mps2);
    cJSON_AddNumberToObject(op, "lin_window_g", o->lin_window_g);
    cJSON_AddNumberToObject(op, "sens_window_g", o->sens_window_g);
    cJSON_AddNumberToObject(op, "stiff_frac", o->stiff_frac);
    cJSON_AddNumberToObject(op, "zero_torque_frac", o->zero_torque_frac);
    cJSON_AddNumberToObject(op, "rate_frac", o->rate_frac);
    cJSON *rg = cJSON_AddObjectToObject(root, "run_ranges");
    cJSON_AddNumberToObject(rg, "lat_acc_max_mps2", m->ay_max_mps2);
    cJSON_AddNumberToObject(rg, "sw_angle_max_deg", m->angle_max_deg);
    cJSON_AddNumberToObject(rg, "sw_torque_max_Nm", m->torque_max_Nm);
    cJSON_AddNumberToObject(rg, "speed_mean_mps", m->speed_mean_mps);
    cJSON_AddNumberToObject(rg, "samples", (double)m->n);
    cJSON_AddNumberToObject(rg, "samples_rate_pos", (double)m->n_branch[0]);
    cJSON_AddNumberToObject(rg, "samples_rate_neg", (double)m->n_branch[1]);
    char *txt = cJSON_Print(root);
    cJSON_Delete(root);
    if (!txt)
        return epsil_fail(err, -ENOMEM, "metrics: JSON out of memory");
    int rc = 0;
    if (strcmp(path, "-") == 0) {
        puts(txt);
    } else {
        char tmp[4096];
        snprintf(tmp, sizeof tmp, "%s.tmp", path);
        FILE *f = fopen(tmp, "w");
        if (!f) {
            rc = epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
        } else {
            int ok = fputs(txt, f) >= 0 && fputc('\n', f) != EOF;
            ok = fclose(f) == 0 && ok;
            if (!ok || rename(tmp, path) != 0) {
                unlink(tmp);
                rc = epsil_fail(err, -EIO, "%s: write failed", path);
            }
        }
    }
    free(txt);
    return rc;
}

static int one_plot(const char *dir, const char *file, const char *title, const char *xl, const char *yl,
                    const double *x, const double *y, const signed char *br, size_t n, const epsil_metrics_line *L,
                    epsil_error *err)
{
    double *xb = malloc(n * sizeof *xb), *yb = malloc(n * sizeof *yb);
    if (!xb || !yb) {
        free(xb);
        free(yb);
        return epsil_fail(err, -ENOMEM, "metrics: out of memory");
    }
    epsil_plot *p = epsil_plot_new(900, 600);
    epsil_plot_title(p, title);
    epsil_plot_labels(p, xl, yl);
    for (int b = 0; b < 2; b++) {
        size_t m = 0;
        for (size_t i = 0; i < n; i++)
            if (br[i] == (b == 0 ? 1 : -1)) {
                xb[m] = x[i];
                yb[m++] = y[i];
            }
        epsil_plot_scatter(p, xb, yb, m, b == 0 ? "steering rate > 0" : "steering rate < 0");
        if (L && isfinite(L[b].slope))
            epsil_plot_fit_line(p, L[b].slope, L[b].intercept, b == 0 ? "fit (rate > 0)" : "fit (rate < 0)");
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, file);
    int rc = epsil_plot_write(p, path, err);
    epsil_plot_free(p);
    free(xb);
    free(yb);
    return rc;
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
    static const char *const req[] = {"t_s", "sw_angle_rad", "sw_torque_Nm", "lat_acc_mps2", NULL};
    if (epsil_run_validate(t, req, &err) < 0) {
        fprintf(stderr, "epsil metrics: %s%s%s\n", strstr(err.msg, run) ? "" : run, strstr(err.msg, run) ? "" : ": ",
                err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    const double *ts = epsil_run_table_column(t, "t_s"), *swa = epsil_run_table_column(t, "sw_angle_rad"),
                 *swt = epsil_run_table_column(t, "sw_torque_Nm"), *ay = epsil_run_table_column(t, "lat_acc_mps2"),
                 *spd = epsil_run_table_column(t, "vehicle_speed_mps");
    size_t i0 = 0;
    while (i0 < t->nrows && ts[i0] - ts[0] < skip_s)
        i0++;
    if (i0 > 0) {
        /* drop the skipped rows (in place, column by column) */
        for (size_t c = 0; c < t->ncols; c++)
            memmove(t->cols[c], t->cols[c] + i0, (t->nrows - i0) * sizeof(double));
        if (t->row_line)
            memmove(t->row_line, t->row_line + i0, (t->nrows - i0) * sizeof(size_t));
        epsil_run_table_resize(t, t->nrows - i0, NULL);
    }
    epsil_metrics m;
    if (epsil_metrics_compute(ts, swa, swt, ay, spd, t->nrows, &o, &m, &err) < 0) {
        fprintf(stderr, "epsil metrics: %s: %s\n", run, err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    int status = 0;
    if (!json || strcmp(json, "-") != 0) {
        mrow r[16];
        size_t k = rows_of(&m, r);
        printf("on-centre metrics of %s (max |ay| %.2f m/s^2, max |angle| %.1f deg, mean speed %.1f m/s)\n", run,
               m.ay_max_mps2, m.angle_max_deg, m.speed_mean_mps);
        for (size_t i = 0; i < k; i++)
            printf("  %-40s %12.5g %s\n", r[i].name, r[i].v, r[i].unit);
        if (!isfinite(m.gradient_015g_Nm_per_g) || !isfinite(m.sensitivity_g_per_100deg))
            printf("  (NaN: the run does not reach that window with %zu samples per branch)\n", o.min_points);
    }
    if (json && write_json(&m, &o, run, json, &err) < 0) {
        fprintf(stderr, "epsil metrics: %s\n", err.msg);
        status = 1;
    }
    if (plots) {
        if (mkdir(plots, 0777) != 0 && errno != EEXIST) {
            fprintf(stderr, "epsil metrics: %s: cannot create: %s\n", plots, strerror(errno));
            status = 1;
        } else {
            size_t n = t->nrows;
            signed char *br = malloc(n);
            double *deg = malloc(n * sizeof *deg);
            if (br && deg && epsil_metrics_branches(ts, swa, n, &o, br) == 0) {
                for (size_t i = 0; i < n; i++)
                    deg[i] = swa[i] * 180.0 / M_PI;
                if (one_plot(plots, "torque_vs_latacc.png", "Steering torque vs lateral acceleration (on-centre feel)",
                             "lateral acceleration [m/s^2]", "steering-wheel torque [N m]", ay, swt, br, n, m.feel,
                             &err) < 0 ||
                    one_plot(plots, "latacc_vs_angle.png", "Lateral acceleration vs steering angle (sensitivity)",
                             "steering-wheel angle [deg]", "lateral acceleration [m/s^2]", deg, ay, br, n, m.sens,
                             &err) < 0 ||
                    one_plot(plots, "torque_vs_angle.png", "Steering torque vs angle (torque stiffness)",
                             "steering-wheel angle [deg]", "steering-wheel torque [N m]", deg, swt, br, n, m.stiff,
                             &err) < 0) {
                    fprintf(stderr, "epsil metrics: %s\n", err.msg);
                    status = 1;
                }
            } else {
                fprintf(stderr, "epsil metrics: out of memory for the plots\n");
                status = 1;
            }
            free(br);
            free(deg);
        }
    }
    epsil_run_table_free(t);
    return status;
}
