/* Reports of the on-centre metrics: table, JSON, plots of the branches with their fits. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <cjson/cJSON.h>

#include "analysis/ident.h" /* epsil_report_write_text */
#include "analysis/metrics.h"
#include "io/plot.h"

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

void epsil_metrics_print(FILE *f, const epsil_metrics *m, const epsil_metrics_options *o, const char *run)
{
    mrow r[16];
    size_t k = rows_of(m, r);
    fprintf(f, "on-centre metrics of %s (max |ay| %.2f m/s^2, max |angle| %.1f deg, mean speed %.1f m/s)\n", run,
            m->ay_max_mps2, m->angle_max_deg, m->speed_mean_mps);
    for (size_t i = 0; i < k; i++)
        fprintf(f, "  %-40s %12.5g %s\n", r[i].name, r[i].v, r[i].unit);
    if (!isfinite(m->gradient_015g_Nm_per_g) || !isfinite(m->sensitivity_g_per_100deg))
        fprintf(f, "  (NaN: the run does not reach that window with %zu samples per branch)\n", o->min_points);
}

char *epsil_metrics_json(const epsil_metrics *m, const epsil_metrics_options *o, const char *run)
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
    return txt;
}

int epsil_metrics_write_json(const epsil_metrics *m, const epsil_metrics_options *o, const char *run,
                             const char *path, epsil_error *err)
{
    char *txt = epsil_metrics_json(m, o, run);
    if (!txt)
        return epsil_fail(err, -ENOMEM, "metrics: JSON out of memory");
    int rc = epsil_report_write_text(path, txt, err);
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

int epsil_metrics_plots(const epsil_run_table *t, const epsil_metrics_options *o, const epsil_metrics *m,
                        const char *dir, epsil_error *err)
{
    if (mkdir(dir, 0777) != 0 && errno != EEXIST)
        return epsil_fail(err, -errno, "%s: cannot create: %s", dir, strerror(errno));
    const double *ts = epsil_run_table_column(t, "t_s"), *swa = epsil_run_table_column(t, "sw_angle_rad"),
                 *swt = epsil_run_table_column(t, "sw_torque_Nm"), *ay = epsil_run_table_column(t, "lat_acc_mps2");
    if (!ts || !swa || !swt || !ay)
        return epsil_fail(err, -EINVAL, "metrics: plots need the columns t_s, sw_angle_rad, sw_torque_Nm, lat_acc_mps2");
    size_t n = t->nrows;
    signed char *br = malloc(n);
    double *deg = malloc(n * sizeof *deg);
    int rc;
    if (br && deg && epsil_metrics_branches(ts, swa, n, o, br) == 0) {
        for (size_t i = 0; i < n; i++)
            deg[i] = swa[i] * 180.0 / M_PI;
        rc = one_plot(dir, "torque_vs_latacc.png", "Steering torque vs lateral acceleration (on-centre feel)",
                      "lateral acceleration [m/s^2]", "steering-wheel torque [N m]", ay, swt, br, n, m->feel, err);
        if (rc == 0)
            rc = one_plot(dir, "latacc_vs_angle.png", "Lateral acceleration vs steering angle (sensitivity)",
                          "steering-wheel angle [deg]", "lateral acceleration [m/s^2]", deg, ay, br, n, m->sens, err);
        if (rc == 0)
            rc = one_plot(dir, "torque_vs_angle.png", "Steering torque vs angle (torque stiffness)",
                          "steering-wheel angle [deg]", "steering-wheel torque [N m]", deg, swt, br, n, m->stiff, err);
    } else {
        rc = epsil_fail(err, -ENOMEM, "out of memory for the plots");
    }
    free(br);
    free(deg);
    return rc;
}
