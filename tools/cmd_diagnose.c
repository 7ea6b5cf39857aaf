/* epsil diagnose RUN --params MODEL.ini [--level steering|actuator] [--json FILE]
 *                  [--out-params FILE] [--plots DIR] [--report FILE] [--verbose]
 * What the model gets wrong on a measured run, the cause from the catalogue, and the gain
 * (DESIGN.md "Measured runs, simulation error and diagnose"). Library parts: diagnose.c
 * (steering level), diagnose_actuator.c (actuator level). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "core/params.h"
#include "io/plot.h"
#include "io/runfile.h"
#include "analysis/diagnose.h"
#include "analysis/diagnose_actuator.h"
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

static int write_text(const char *path, const char *text, epsil_error *err)
{
    char tmp[4096];
    int rc = epsil_atomic_tmp_path(path, tmp, sizeof tmp, err);
    if (rc < 0)
        return rc;
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
    int bad = fputs(text, f) < 0;
    bad |= fclose(f) != 0;
    if (bad) {
        remove(tmp);
        return epsil_fail(err, -EIO, "%s: write failed", path);
    }
    return epsil_atomic_commit(tmp, path, err);
}

static int plot_series(const char *dir, const char *file, const char *title, const char *xl,
                       const char *yl, const double *x, const double *y0, const double *y1,
                       size_t n, int scatter, epsil_error *err)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, file);
    epsil_plot *p = epsil_plot_new(900, 560);
    if (!p)
        return epsil_fail(err, -ENOMEM, "out of memory");
    epsil_plot_title(p, title);
    epsil_plot_labels(p, xl, yl);
    int rc = scatter ? epsil_plot_scatter(p, x, y0, n, "before") : epsil_plot_line(p, x, y0, n, "before");
    if (rc >= 0 && y1)
        rc = scatter ? epsil_plot_scatter(p, x, y1, n, "after") : epsil_plot_line(p, x, y1, n, "after");
    if (rc >= 0)
        rc = epsil_plot_write(p, path, err);
    epsil_plot_free(p);
    return rc < 0 ? rc : 0;
}

static int make_plots(const epsil_diag_result *r, const char *dir, epsil_error *err)
{
    if (mkdir(dir, 0777) < 0 && errno != EEXIST)
        return epsil_fail(err, -errno, "%s: cannot create directory: %s", dir, strerror(errno));
    size_t n = r->n;
    int rc = 0;
    rc = plot_series(dir, "residual_torque.png", "Steering-wheel torque residual (measured - model)",
                     "time [s]", "torque residual [N.m]", r->t_s, r->res_before[0], r->res_after[0],
                     n, 0, err);
    if (rc >= 0)
        rc = plot_series(dir, "residual_rack.png", "Rack position residual (measured - model)",
                         "time [s]", "rack position residual [m]", r->t_s, r->res_before[1],
                         r->res_after[1], n, 0, err);
    const struct { const char *file, *title, *xl; const double *x; } vs[] = {
        { "residual_vs_position.png", "Torque residual vs rack position", "rack position [m]", r->x_m },
        { "residual_vs_speed.png", "Torque residual vs rack speed", "rack speed [m/s]", r->v_mps },
        { "residual_vs_acceleration.png", "Torque residual vs rack acceleration", "rack acceleration [m/s^2]", r->a_mps2 },
        { "residual_vs_force.png", "Torque residual vs rack force", "tie-rod force sum [N]", r->F_rack_N },
    };
    for (size_t k = 0; k < sizeof vs / sizeof vs[0] && rc >= 0; k++)
        rc = plot_series(dir, vs[k].file, vs[k].title, vs[k].xl, "torque residual [N.m]", vs[k].x,
                         r->res_before[0], r->res_after[0], n, 1, err);
    if (rc >= 0) {
        size_t N = 1;
        while (N < n)
            N <<= 1;
        size_t nf = N / 2 + 1; /* every FFT bin */
        double *f = malloc(nf * sizeof *f), *a0 = malloc(nf * sizeof *a0), *a1 = malloc(nf * sizeof *a1);
        if (!f || !a0 || !a1) {
            rc = epsil_fail(err, -ENOMEM, "out of memory");
        } else {
            double dt = n > 1 ? (r->t_s[n - 1] - r->t_s[0]) / (double)(n - 1) : 1e-3;
            epsil_diag_spectrum(r->res_before[0], n, dt, nf, f, a0);
            epsil_diag_spectrum(r->res_after[0], n, dt, nf, f, a1);
            size_t m = 0; /* show up to 20 Hz */
            while (m < nf && f[m] <= 20.0)
                m++;
            rc = plot_series(dir, "spectrum.png", "Spectrum of the torque residual", "frequency [Hz]",
                             "amplitude [N.m]", f, a0, a1, m, 0, err);
        }
        free(f);
        free(a0);
        free(a1);
    }
    return rc;
}

static char *report_md(const epsil_diag_result *r, const char *run, const char *model,
                       const char *plots)
{
    size_t cap = 16384, len = 0;
    char *s = malloc(cap);
    if (!s)
        return NULL;
#define ADD(...) do { if (len < cap) len += (size_t)snprintf(s + len, cap - len, __VA_ARGS__); } while (0)
    ADD("# Diagnose: %s\n\nModel: `%s`, level: steering.\n\n", run, model);
    ADD("## Baseline\n\n| channel | rmse | noise floor |\n|---|---|---|\n");
    for (int c = 0; c < EPSIL_DIAG_NCH; c++)
        ADD("| %s | %.4g | %.3g |\n", epsil_diag_channel_names[c], r->baseline_rmse[c], r->noise[c]);
    ADD("\n## Findings\n\n");
    if (!r->nfindings)
        ADD("None: no catalogue effect cuts the held-out error significantly.\n");
    else
        ADD("| # | effect | parameters | held-out rmse T_sw before -> after | rack before -> after | gain |\n"
            "|---|---|---|---|---|---|\n");
    for (int i = 0; i < r->nfindings; i++) {
        const epsil_diag_finding *f = &r->findings[i];
        ADD("| %d | %s | ", i + 1, epsil_diag_effect_name(f->effect));
        for (int j = 0; j < f->nparams; j++)
            ADD("%s = %.5g ", f->param_names[j], f->params[j]);
        if (f->effect == EPSIL_FX_DELAY)
            ADD("channel = %s", f->channel);
        ADD("| %.4g -> %.4g | %.4g -> %.4g | %.1f %% |\n", f->rmse_heldout_before[0],
            f->rmse_heldout_after[0], f->rmse_heldout_before[1], f->rmse_heldout_after[1], f->gain_pct);
    }
    ADD("\n## Unexplained\n\n");
    for (int c = 0; c < EPSIL_DIAG_NCH; c++) {
        int k = r->after.top_var[c];
        ADD("- %s: rmse %.4g (noise %.3g), dominant frequency %.3g Hz, correlates most with %s (%.2f)\n",
            epsil_diag_channel_names[c], r->after.rmse[c], r->noise[c], r->after.dominant_freq_hz[c],
            epsil_diag_var_names[k], r->after.corr[c][k]);
    }
    if (plots) {
        ADD("\n## Plots\n\n");
        const char *const files[] = { "residual_torque.png", "residual_rack.png", "residual_vs_position.png",
            "residual_vs_speed.png", "residual_vs_acceleration.png", "residual_vs_force.png", "spectrum.png" };
        for (size_t k = 0; k < sizeof files / sizeof files[0]; k++)
            ADD("![%s](%s/%s)\n\n", files[k], plots, files[k]);
    }
#undef ADD
    return s;
}

/* ---------- actuator level ---------- */

/* both sides stacked (2n values) for the scatter plots */
static double *stack2(const double *a, const double *b, size_t n)
{
    double *s = malloc(2 * n * sizeof *s);
    if (s) {
        memcpy(s, a, n * sizeof *s);
        memcpy(s + n, b, n * sizeof *s);
    }
    return s;
}

static int make_plots_actuator(const epsil_dact_result *r, const char *dir, epsil_error *err)
{
    if (mkdir(dir, 0777) < 0 && errno != EEXIST)
        return epsil_fail(err, -errno, "%s: cannot create directory: %s", dir, strerror(errno));
    size_t n = r->n;
    int rc = plot_series(dir, "residual_left.png", "Left load-cell force residual (measured - model)",
                         "time [s]", "force residual [N]", r->t_s, r->res_before[0], r->res_after[0],
                         n, 0, err);
    if (rc >= 0)
        rc = plot_series(dir, "residual_right.png", "Right load-cell force residual (measured - model)",
                         "time [s]", "force residual [N]", r->t_s, r->res_before[1], r->res_after[1],
                         n, 0, err);
    double *rb = stack2(r->res_before[0], r->res_before[1], n);
    double *ra = stack2(r->res_after[0], r->res_after[1], n);
    const struct { const char *file, *title, *xl; double *const *x; } vs[] = {
        { "residual_vs_position.png", "Load-cell residual vs rod position (both sides)", "rod position [m]", r->pos_m },
        { "residual_vs_speed.png", "Load-cell residual vs rod speed (both sides)", "rod speed [m/s]", r->vel_mps },
        { "residual_vs_acceleration.png", "Load-cell residual vs rod acceleration (both sides)", "rod acceleration [m/s^2]", r->acc_mps2 },
        { "residual_vs_current.png", "Load-cell residual vs drive current (both sides)", "current [A]", r->cur_A },
    };
    if (!rb || !ra)
        rc = epsil_fail(err, -ENOMEM, "out of memory");
    for (size_t k = 0; k < sizeof vs / sizeof vs[0] && rc >= 0; k++) {
        double *x = stack2(vs[k].x[0], vs[k].x[1], n);
        if (!x) {
            rc = epsil_fail(err, -ENOMEM, "out of memory");
            break;
        }
        rc = plot_series(dir, vs[k].file, vs[k].title, vs[k].xl, "force residual [N]", x, rb, ra,
                         2 * n, 1, err);
        free(x);
    }
    free(rb);
    free(ra);
    if (rc >= 0) {
        size_t N = 1;
        while (N < n)
            N <<= 1;
        size_t nf = N / 2 + 1;
        double *f = malloc(nf * sizeof *f), *a0 = calloc(nf, sizeof *a0), *a1 = calloc(nf, sizeof *a1);
        double *m = malloc(nf * sizeof *m);
        if (!f || !a0 || !a1 || !m) {
            rc = epsil_fail(err, -ENOMEM, "out of memory");
        } else {
            double dt = n > 1 ? (r->t_s[n - 1] - r->t_s[0]) / (double)(n - 1) : 1e-3;
            for (int c = 0; c < EPSIL_DACT_NCH; c++) { /* rms of the two sides' spectra */
                epsil_diag_spectrum(r->res_before[c], n, dt, nf, f, m);
                for (size_t k = 0; k < nf; k++)
                    a0[k] += 0.5 * m[k] * m[k];
                epsil_diag_spectrum(r->res_after[c], n, dt, nf, f, m);
                for (size_t k = 0; k < nf; k++)
                    a1[k] += 0.5 * m[k] * m[k];
            }
            for (size_t k = 0; k < nf; k++) {
                a0[k] = sqrt(a0[k]);
                a1[k] = sqrt(a1[k]);
            }
            size_t mm = 0; /* up to 1.25 x the band */
            while (mm < nf && f[mm] <= 1.25 * r->band_hz)
                mm++;
            rc = plot_series(dir, "spectrum.png", "Spectrum of the load-cell residual (rms of both sides)",
                             "frequency [Hz]", "amplitude [N]", f, a0, a1, mm, 0, err);
        }
        free(f);
        free(a0);
        free(a1);
        free(m);
    }
    return rc;
}

static char *report_md_actuator(const epsil_dact_result *r, const char *run, const char *model,
                                const char *plots)
{
    size_t cap = 16384, len = 0;
    char *s = malloc(cap);
    if (!s)
        return NULL;
#define ADD(...) do { if (len < cap) len += (size_t)snprintf(s + len, cap - len, __VA_ARGS__); } while (0)
    ADD("# Diagnose: %s\n\nModel: `%s`, level: actuator (current and rod position -> load-cell "
        "force; residuals compared in the band 0-%.0f Hz).\n\n", run, model, r->band_hz);
    ADD("## Baseline\n\n| channel | rmse (band) | rmse (unfiltered) | noise floor (band) |\n|---|---|---|---|\n");
    for (int c = 0; c < EPSIL_DACT_NCH; c++)
        ADD("| %s | %.4g | %.4g | %.3g |\n", epsil_dact_channel_names[c], r->baseline_rmse[c],
            r->baseline_rmse_raw[c], r->noise[c]);
    ADD("\n## Findings\n\n");
    if (!r->nfindings)
        ADD("None: no catalogue effect cuts the held-out error significantly.\n");
    else
        ADD("| # | effect | parameters | held-out rmse left before -> after | right before -> after | gain |\n"
            "|---|---|---|---|---|---|\n");
    for (int i = 0; i < r->nfindings; i++) {
        const epsil_dact_finding *f = &r->findings[i];
        ADD("| %d | %s | ", i + 1, epsil_dact_effect_name(f->effect));
        for (int j = 0; j < f->nparams; j++)
            ADD("%s = %.5g ", f->param_names[j], f->params[j]);
        ADD("| %.4g -> %.4g | %.4g -> %.4g | %.1f %% |\n", f->rmse_heldout_before[0],
            f->rmse_heldout_after[0], f->rmse_heldout_before[1], f->rmse_heldout_after[1], f->gain_pct);
    }
    if (isfinite(r->found_mass_kg))
        ADD("\nInertia compensation: actuator mass %.4g kg (model [actuator] mass_kg %.4g kg); the "
            "controller's [controller] mass_eq_kg = %.4g kg %s it by %.3g kg.\n", r->found_mass_kg,
            r->model_mass_kg, r->controller_mass_eq_kg,
            r->found_mass_kg > r->controller_mass_eq_kg ? "under-compensates" : "over-compensates",
            fabs(r->found_mass_kg - r->controller_mass_eq_kg));
    ADD("\n## Unexplained\n\n%s.\n\n", r->after.hint);
    for (int c = 0; c < EPSIL_DACT_NCH; c++) {
        int k = r->after.top_var[c];
        ADD("- %s: rmse %.4g N (noise %.3g N), dominant frequency %.3g Hz, lag %+.1f ms, correlates "
            "most with %s (%.2f)\n", epsil_dact_channel_names[c], r->after.rmse[c], r->noise[c],
            r->after.dominant_freq_hz[c], 1e3 * r->after.lag_s[c], epsil_dact_var_names[k],
            r->after.corr[c][k]);
    }
    if (plots) {
        ADD("\n## Plots\n\n");
        const char *const files[] = { "residual_left.png", "residual_right.png", "residual_vs_position.png",
            "residual_vs_speed.png", "residual_vs_acceleration.png", "residual_vs_current.png", "spectrum.png" };
        for (size_t k = 0; k < sizeof files / sizeof files[0]; k++)
            ADD("![%s](%s/%s)\n\n", files[k], plots, files[k]);
    }
#undef ADD
    return s;
}

static int diagnose_actuator(const char *run_path, const char *model_path, const char *json_path,
                             const char *plots, const char *report, const char *out_params,
                             int verbose)
{
    epsil_error err = { 0 };
    epsil_params model;
    epsil_params_defaults(&model);
    if (epsil_params_load(&model, model_path, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        return 1;
    }
    epsil_run_table *t = NULL;
    if (epsil_run_read(run_path, &t, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        return 1;
    }
    epsil_dact_run run;
    epsil_dact_options opt;
    epsil_dact_options_default(&opt);
    opt.keep_series = plots != NULL;
    opt.verbose = verbose;
    epsil_dact_result res;
    if (epsil_dact_run_from_table(t, &run, &err) < 0 ||
        epsil_diagnose_actuator(&model, &run, &opt, &res, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    int status = 0;
    epsil_dact_result_print(&res, stdout);
    char defparams[4096];
    if (!out_params && json_path) {
        snprintf(defparams, sizeof defparams, "%s", json_path);
        char *dot = strrchr(defparams, '.'), *slash = strrchr(defparams, '/');
        if (dot && (!slash || dot > slash))
            *dot = '\0';
        strncat(defparams, ".params.ini", sizeof defparams - strlen(defparams) - 1);
        out_params = defparams;
    }
    if (json_path) {
        char *js = epsil_dact_result_json(&res);
        size_t l = js ? strlen(js) : 0;
        char *js2 = js ? malloc(l + 2) : NULL;
        if (js2) {
            memcpy(js2, js, l);
            js2[l] = '\n';
            js2[l + 1] = '\0';
        }
        if (!js2 || write_text(json_path, js2, &err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", js2 ? err.msg : "out of memory");
            status = 1;
        }
        free(js);
        free(js2);
    }
    if (out_params) {
        if (epsil_params_write_file(&res.extended, out_params, &err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", err.msg);
            status = 1;
        } else {
            printf("extended model: %s\n", out_params);
        }
    }
    if (plots && status == 0 && make_plots_actuator(&res, plots, &err) < 0) {
        fprintf(stderr, "epsil diagnose: plots: %s\n", err.msg);
        status = 1;
    }
    if (report && status == 0) {
        char *md = report_md_actuator(&res, run_path, model_path, plots);
        if (!md || write_text(report, md, &err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", md ? err.msg : "out of memory");
            status = 1;
        }
        free(md);
    }
    epsil_dact_result_free(&res);
    epsil_run_table_free(t);
    return status;
}

int epsil_cmd_diagnose(int argc, char **argv)
{
    const char *run_path = NULL, *model_path = NULL, *json_path = NULL, *plots = NULL;
    const char *report = NULL, *out_params = NULL, *level = "steering";
    int verbose = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int has = i + 1 < argc;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "--params") == 0 && has) {
            model_path = argv[++i];
        } else if (strcmp(a, "--level") == 0 && has) {
            level = argv[++i];
        } else if (strcmp(a, "--json") == 0 && has) {
            json_path = argv[++i];
        } else if (strcmp(a, "--plots") == 0 && has) {
            plots = argv[++i];
        } else if (strcmp(a, "--report") == 0 && has) {
            report = argv[++i];
        } else if (strcmp(a, "--out-params") == 0 && has) {
            out_params = argv[++i];
        } else if (strcmp(a, "--verbose") == 0) {
            verbose = 1;
        } else if (a[0] == '-') {
            fprintf(stderr, "epsil diagnose: unknown or incomplete option '%s'\n", a);
            usage(stderr);
            return 2;
        } else if (!run_path) {
            run_path = a;
        } else {
            fprintf(stderr, "epsil diagnose: unexpected argument '%s'\n", a);
            return 2;
        }
    }
    if (!run_path || !model_path) {
        fprintf(stderr, "epsil diagnose: %s\n", !run_path ? "RUN missing" : "--params MODEL.ini missing");
        usage(stderr);
        return 2;
    }
    if (strcmp(level, "actuator") == 0)
        return diagnose_actuator(run_path, model_path, json_path, plots, report, out_params, verbose);
    if (strcmp(level, "steering") != 0) {
        fprintf(stderr, "epsil diagnose: unknown level '%s' (steering or actuator)\n", level);
        return 2;
    }
    epsil_error err = { 0 };
    epsil_params model;
    epsil_params_defaults(&model);
    if (epsil_params_load(&model, model_path, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        return 1;
    }
    epsil_run_table *t = NULL;
    if (epsil_run_read(run_path, &t, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        return 1;
    }
    epsil_diag_run run;
    if (epsil_diag_run_from_table(t, &run, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s\n", err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    epsil_diag_options opt;
    epsil_diag_options_default(&opt);
    opt.keep_series = plots != NULL;
    opt.verbose = verbose;
    epsil_diag_result res;
    if (epsil_diagnose_steering(&model, &run, &opt, &res, &err) < 0) {
        fprintf(stderr, "epsil diagnose: %s: %s\n", run_path, err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    int status = 0;
    epsil_diag_result_print(&res, stdout);
    char defparams[4096];
    if (!out_params && json_path) {
        snprintf(defparams, sizeof defparams, "%s", json_path);
        char *dot = strrchr(defparams, '.'), *slash = strrchr(defparams, '/');
        if (dot && (!slash || dot > slash))
            *dot = '\0';
        strncat(defparams, ".params.ini", sizeof defparams - strlen(defparams) - 1);
        out_params = defparams;
    }
    if (json_path) {
        char *js = epsil_diag_result_json(&res);
        size_t l = js ? strlen(js) : 0;
        char *js2 = js ? malloc(l + 2) : NULL;
        if (js2) {
            memcpy(js2, js, l);
            js2[l] = '\n';
            js2[l + 1] = '\0';
        }
        if (!js2 || write_text(json_path, js2, &err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", js2 ? err.msg : "out of memory");
            status = 1;
        }
        free(js);
        free(js2);
    }
    if (out_params) {
        if (epsil_params_write_file(&res.extended, out_params, &err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", err.msg);
            status = 1;
        } else {
            printf("extended model: %s\n", out_params);
        }
    }
    if (plots && status == 0) {
        if (make_plots(&res, plots, &err) < 0) {
            fprintf(stderr, "epsil diagnose: plots: %s\n", err.msg);
            status = 1;
        }
    }
    if (report && status == 0) {
        char *md = report_md(&res, run_path, model_path, plots);
        if (!md || write_text(report, md, &err) < 0) {
            fprintf(stderr, "epsil diagnose: %s\n", md ? err.msg : "out of memory");
            status = 1;
        }
        free(md);
    }
    epsil_diag_result_free(&res);
    epsil_run_table_free(t);
    return status;
}
