/* Reports of `epsil ident`: the comparison table, JSON, the parameter file with the identified
 * values, the plots (figs 56, eq. 14 per triangle, assist curves) and the procedures' runs. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "analysis/ident.h"
#include "control/feedforward.h"
#include "io/plot.h"

static double rel_pct(double est, double tru) { return tru != 0.0 ? 100.0 * (est - tru) / fabs(tru) : NAN; }

typedef struct row { const char *name, *unit; double id, tr; } row;

static size_t table_rows(const epsil_ident_result *r, const epsil_ident_truth *t, int have_truth, row *rows)
{
    size_t m = 0;
    double nan = NAN;
#define ROW(nm, un, a, b) rows[m++] = (row){nm, un, a, have_truth ? (b) : nan}
    if (r->procedures & EPSIL_IDENT_INERTIA)
        ROW("mass_eq (actuator + side, at the rod)", "kg", r->mass_eq_kg, t->mass_eq_kg);
    if (r->procedures & EPSIL_IDENT_FRICTION) {
        const epsil_ident_side *sd = r->side_valid[0] && r->side[0].have_friction ? &r->side[0] : &r->side[1];
        ROW("quad fit fwd c0 (Coulomb)", "N", sd->quad_fwd[0], t->Fc_N);
        ROW("quad fit fwd c1 (viscous)", "N s/m", sd->quad_fwd[1], t->visc_Ns_per_m);
        ROW("quad fit fwd c2", "N s^2/m^2", sd->quad_fwd[2], -t->quad_Ns2_per_m2);
        ROW("quad fit bwd c0", "N", sd->quad_bwd[0], -t->Fc_N);
        ROW("quad fit bwd c1", "N s/m", sd->quad_bwd[1], t->visc_Ns_per_m);
        ROW("quad fit bwd c2", "N s^2/m^2", sd->quad_bwd[2], t->quad_Ns2_per_m2);
        ROW("eq.15 s1", "N s^3/m^3", r->ff_sigma[0], 0.0);
        ROW("eq.15 s2", "N s^2/m^2", r->ff_sigma[1], t->quad_Ns2_per_m2);
        ROW("eq.15 s3", "N s/m", r->ff_sigma[2], t->visc_Ns_per_m);
        ROW("eq.15 s4 (Coulomb)", "N", r->ff_sigma[3], t->Fc_N);
        ROW("eq.15 s5 (~sigma0/Fc)", "1/m", r->ff_sigma[4], t->s5_per_m);
    }
    if ((r->procedures & EPSIL_IDENT_FRICTION) && isfinite(r->k_act_N_per_A))
        ROW("k_act (current vs friction + load cell)", "N/A", r->k_act_N_per_A, t->k_act_N_per_A);
    if (r->procedures & EPSIL_IDENT_BREAKAWAY)
        ROW("breakaway |F| (mean)", "N", r->Fs_N, t->Fs_N);
    if (r->have_assist) {
        ROW("assist Tmax", "N m", r->assist.Tmax_Nm, t->Tmax_Nm);
        ROW("assist theta_sat", "rad", r->assist.theta_sat_rad, t->theta_sat_rad);
        ROW("assist n", "-", r->assist.n, t->n);
        ROW("assist k", "N m/rad", r->assist.k_Nm_per_rad, t->k_Nm_per_rad);
        ROW("assist v_ref", "m/s", r->assist.v_ref_mps, t->v_ref_mps);
    }
#undef ROW
    return m;
}

void epsil_ident_print(FILE *f, const epsil_ident_result *r, const epsil_ident_truth *t, int have_truth)
{
    row rows[32];
    size_t m = table_rows(r, t, have_truth, rows);
    fprintf(f, "%-40s %-10s %12s %12s %8s\n", "parameter", "unit", "identified", have_truth ? "true" : "-",
            have_truth ? "err %" : "");
    for (size_t i = 0; i < m; i++) {
        fprintf(f, "%-40s %-10s %12.5g", rows[i].name, rows[i].unit, rows[i].id);
        if (have_truth && rows[i].tr != 0.0)
            fprintf(f, " %12.5g %+8.2f\n", rows[i].tr, rel_pct(rows[i].id, rows[i].tr));
        else if (have_truth)
            fprintf(f, " %12.5g %8s\n", rows[i].tr, "-");
        else
            fprintf(f, "\n");
    }
    for (int s = 0; s < 2; s++) {
        if (!r->side_valid[s])
            continue;
        const epsil_ident_side *sd = &r->side[s];
        fprintf(f, "%s actuator:", s ? "right" : "left");
        const char *sep = " ";
        if (sd->have_mass) {
            fprintf(f, "%smass %.3f kg (sd %.3f, %zu triangles)", sep, sd->mass_kg, sd->mass_std_kg, sd->ntri);
            sep = "; ";
        }
        if (sd->have_friction) {
            fprintf(f, "%s%zu sweep points, eq.15 rms %.2f N steady / %.2f N record", sep, sd->npts,
                    sd->eq15_rms_steady, sd->eq15_rms_record);
            sep = "; ";
        }
        if (sd->nbrk)
            fprintf(f, "%sbreakaway fwd %.1f N bwd %.1f N (%zu ramps)", sep, sd->brk_fwd_N, sd->brk_bwd_N, sd->nbrk);
        fprintf(f, "\n");
    }
}

static cJSON *num(double v) { return isfinite(v) ? cJSON_CreateNumber(v) : cJSON_CreateNull(); }

/* one side's estimates: triangles, sweep points and fits, breakaway ramps */
static cJSON *side_json(const epsil_ident_side *sd, int s)
{
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "side", s ? "right" : "left");
    if (sd->have_mass) {
        cJSON_AddNumberToObject(o, "mass_kg", sd->mass_kg);
        cJSON_AddNumberToObject(o, "mass_std_kg", sd->mass_std_kg);
        cJSON *tr = cJSON_AddArrayToObject(o, "triangles");
        for (size_t k = 0; k < sd->ntri; k++) {
            cJSON *x = cJSON_CreateObject();
            cJSON_AddNumberToObject(x, "mass_kg", sd->tri[k].mass_kg);
            cJSON_AddNumberToObject(x, "acc1_mps2", sd->tri[k].acc1_mps2);
            cJSON_AddNumberToObject(x, "acc2_mps2", sd->tri[k].acc2_mps2);
            cJSON_AddNumberToObject(x, "v_peak_mps", sd->tri[k].v_peak_mps);
            cJSON_AddItemToArray(tr, x);
        }
    }
    if (sd->have_friction) {
        cJSON *pts = cJSON_AddArrayToObject(o, "sweep_points");
        for (size_t k = 0; k < sd->npts; k++) {
            cJSON *x = cJSON_CreateObject();
            cJSON_AddNumberToObject(x, "v_mps", sd->pts[k].v_mps);
            cJSON_AddNumberToObject(x, "F_N", sd->pts[k].F_N);
            cJSON_AddNumberToObject(x, "F_std_N", sd->pts[k].F_std_N);
            cJSON_AddItemToArray(pts, x);
        }
        cJSON *qf = cJSON_AddArrayToObject(o, "quad_fwd"), *qb = cJSON_AddArrayToObject(o, "quad_bwd");
        cJSON *s5 = cJSON_AddArrayToObject(o, "eq15");
        for (int j = 0; j < 3; j++) {
            cJSON_AddItemToArray(qf, num(sd->quad_fwd[j]));
            cJSON_AddItemToArray(qb, num(sd->quad_bwd[j]));
        }
        for (int j = 0; j < 5; j++)
            cJSON_AddItemToArray(s5, num(sd->s[j]));
        cJSON_AddNumberToObject(o, "eq15_rms_steady_N", sd->eq15_rms_steady);
        cJSON_AddNumberToObject(o, "eq15_rms_record_N", sd->eq15_rms_record);
    }
    if (sd->nbrk) {
        cJSON *br = cJSON_AddArrayToObject(o, "breakaway");
        for (size_t k = 0; k < sd->nbrk; k++) {
            cJSON *x = cJSON_CreateObject();
            cJSON_AddNumberToObject(x, "pos_m", sd->brk_pos_m[k]);
            cJSON_AddNumberToObject(x, "dir", sd->brk[k].dir);
            cJSON_AddNumberToObject(x, "F_onset_N", sd->brk[k].F_N);
            cJSON_AddNumberToObject(x, "F_max_N", sd->brk[k].F_max_N);
            cJSON_AddItemToObject(x, "F_first_motion_N", num(sd->brk_first_motion_N[k]));
            cJSON_AddItemToArray(br, x);
        }
    }
    return o;
}

static cJSON *result_json(const epsil_ident_result *r, const epsil_ident_truth *t, int have_truth)
{
    cJSON *root = cJSON_CreateObject();
    cJSON *defs = cJSON_AddObjectToObject(root, "definitions");
    cJSON_AddStringToObject(defs, "drive_force",
                            "k_act*current - load_cell/eta(rod): the actuator's own force at the rod, +rod stroke");
    cJSON_AddStringToObject(defs, "mass_eq_kg", "eq. 14 (C1-C2)/(a1-a2) on triangular speed profiles: actuator "
                                                "moving mass + side mass up to the load cell, at the rod");
    cJSON_AddStringToObject(defs, "quad", "per direction F = c0 + c1 v + c2 v^2 on plateau points |v| >= fit_vmin");
    cJSON_AddStringToObject(defs, "eq15", "F = s1 u^3 - s2 u^2 sign u + s3 u + s4 z, dz = s5 (u - |u| z)");
    cJSON_AddStringToObject(defs, "breakaway", "largest force (20 ms mean) from the start of the current ramp "
                                               "until the displacement exceeds brk_threshold (gross sliding); "
                                               "F_onset: at the last sample slower than brk_vth; F_first_motion: "
                                               "at the first displacement above 2 um (presliding)");
    cJSON *id = cJSON_AddObjectToObject(root, "identified");
    cJSON_AddItemToObject(id, "mass_eq_kg", num(r->mass_eq_kg));
    cJSON *sg = cJSON_AddArrayToObject(id, "ff_sigma");
    for (int j = 0; j < 5; j++)
        cJSON_AddItemToArray(sg, num(r->ff_sigma[j]));
    cJSON_AddItemToObject(id, "breakaway_N", num(r->Fs_N));
    cJSON_AddItemToObject(id, "k_act_N_per_A", num(r->k_act_N_per_A));
    if (r->have_assist) {
        cJSON *a = cJSON_AddObjectToObject(id, "assist");
        cJSON_AddNumberToObject(a, "Tmax_Nm", r->assist.Tmax_Nm);
        cJSON_AddNumberToObject(a, "theta_sat_rad", r->assist.theta_sat_rad);
        cJSON_AddNumberToObject(a, "n", r->assist.n);
        cJSON_AddNumberToObject(a, "k_Nm_per_rad", r->assist.k_Nm_per_rad);
        cJSON_AddNumberToObject(a, "v_ref_mps", r->assist.v_ref_mps);
        cJSON_AddBoolToObject(a, "v_ref_fitted", r->assist.v_ref_fitted);
        cJSON_AddNumberToObject(a, "rms_Nm", r->assist.rms_Nm);
        cJSON_AddNumberToObject(a, "points", (double)r->ncurve);
    }
    cJSON *sides = cJSON_AddArrayToObject(root, "sides");
    for (int s = 0; s < 2; s++) {
        if (!r->side_valid[s])
            continue;
        cJSON_AddItemToArray(sides, side_json(&r->side[s], s));
    }
    if (have_truth) {
        row rows[32];
        size_t m = table_rows(r, t, 1, rows);
        cJSON *cmp = cJSON_AddArrayToObject(root, "comparison");
        for (size_t i = 0; i < m; i++) {
            cJSON *x = cJSON_CreateObject();
            cJSON_AddStringToObject(x, "parameter", rows[i].name);
            cJSON_AddStringToObject(x, "unit", rows[i].unit);
            cJSON_AddItemToObject(x, "identified", num(rows[i].id));
            cJSON_AddItemToObject(x, "true", num(rows[i].tr));
            cJSON_AddItemToObject(x, "error_pct", num(rel_pct(rows[i].id, rows[i].tr)));
            cJSON_AddItemToArray(cmp, x);
        }
    }
    return root;
}

char *epsil_ident_json(const epsil_ident_result *r, const epsil_ident_truth *t, int have_truth)
{
    cJSON *root = result_json(r, t, have_truth);
    char *txt = root ? cJSON_Print(root) : NULL;
    cJSON_Delete(root);
    return txt;
}

int epsil_report_write_text(const char *path, const char *text, epsil_error *err)
{
    if (strcmp(path, "-") == 0) {
        fputs(text, stdout);
        fputc('\n', stdout);
        return 0;
    }
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
    int ok = fputs(text, f) >= 0 && fputc('\n', f) != EOF;
    ok = (fclose(f) == 0) && ok;
    if (!ok || rename(tmp, path) != 0) {
        unlink(tmp);
        return epsil_fail(err, -EIO, "%s: write failed", path);
    }
    return 0;
}

int epsil_ident_write_params(const epsil_params *in, const epsil_ident_result *r, const char *path, epsil_error *err)
{
    epsil_params q = *in;
    if (isfinite(r->mass_eq_kg))
        q.controller.mass_eq_kg = r->mass_eq_kg;
    if (isfinite(r->ff_sigma[0])) {
        q.controller.ff_sigma1 = r->ff_sigma[0];
        q.controller.ff_sigma2 = r->ff_sigma[1];
        q.controller.ff_sigma3 = r->ff_sigma[2];
        q.controller.ff_sigma4 = r->ff_sigma[3];
        q.controller.ff_sigma5 = r->ff_sigma[4];
    }
    if (r->have_assist) {
        q.assist.Tmax_Nm = r->assist.Tmax_Nm;
        q.assist.theta_sat_rad = r->assist.theta_sat_rad;
        q.assist.n = fmin(10.0, fmax(1.0, r->assist.n));
        q.assist.k_Nm_per_rad = r->assist.k_Nm_per_rad;
        q.assist.v_ref_mps = r->assist.v_ref_mps;
    }
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
    fprintf(f, "; written by epsil ident: [controller] mass_eq_kg, ff_sigma1..5 and [assist] identified\n");
    if (isfinite(r->Fs_N))
        fprintf(f, "; breakaway friction (mean largest |F| before gross sliding): %.6g N per actuator "
                   "([actuator] Fs_N left unchanged: it describes the plant)\n", r->Fs_N);
    if (isfinite(r->k_act_N_per_A))
        fprintf(f, "; force constant identified: %.6g N/A ([actuator] k_act_N_per_A left unchanged)\n",
                r->k_act_N_per_A);
    for (int s = 0; s < 2; s++)
        if (r->side_valid[s] && r->side[s].nbrk)
            fprintf(f, "; breakaway %s: forward %.6g N, backward %.6g N\n", s ? "right" : "left", r->side[s].brk_fwd_N,
                    r->side[s].brk_bwd_N);
    int rc = epsil_params_write(&q, f);
    int ok = fclose(f) == 0 && rc == 0;
    if (!ok || rename(tmp, path) != 0) {
        unlink(tmp);
        return epsil_fail(err, -EIO, "%s: write failed", path);
    }
    return 0;
}

/* fig. 56: the plateau points, the quadratic fits per direction and eq. 15 steady */
static int plot_friction(const epsil_ident_result *r, const char *dir, epsil_error *err)
{
    char path[4096];
    int rc = 0;
    for (int s = 0; s < 2 && rc == 0; s++) {
        const epsil_ident_side *sd = &r->side[s];
        if (!r->side_valid[s] || !sd->have_friction || sd->npts == 0)
            continue;
        double v[EPSIL_IDENT_MAX_POINTS], F[EPSIL_IDENT_MAX_POINTS], vf[200], ff[200], vb[200], fb[200], fe[200],
            ve[200];
        double vmax = 0.0;
        for (size_t k = 0; k < sd->npts; k++) {
            v[k] = sd->pts[k].v_mps;
            F[k] = sd->pts[k].F_N;
            vmax = fmax(vmax, fabs(v[k]));
        }
        epsil_ff_friction e;
        epsil_ff_friction_init(&e, sd->s[0], sd->s[1], sd->s[2], sd->s[3], sd->s[4] > 0 ? sd->s[4] : 1.0);
        for (int k = 0; k < 200; k++) {
            vf[k] = vmax * (k + 1) / 200.0;
            ff[k] = sd->quad_fwd[0] + sd->quad_fwd[1] * vf[k] + sd->quad_fwd[2] * vf[k] * vf[k];
            vb[k] = -vf[k];
            fb[k] = sd->quad_bwd[0] + sd->quad_bwd[1] * vb[k] + sd->quad_bwd[2] * vb[k] * vb[k];
            ve[k] = -vmax + 2.0 * vmax * k / 199.0;
            fe[k] = epsil_ff_friction_steady(&e, ve[k]);
        }
        epsil_plot *pl = epsil_plot_new(900, 600);
        char title[128];
        snprintf(title, sizeof title, "Friction sweep, %s actuator (fig. 56)", s ? "right" : "left");
        epsil_plot_title(pl, title);
        epsil_plot_labels(pl, "rod speed [m/s]", "drive force [N]");
        epsil_plot_scatter(pl, v, F, sd->npts, "plateau means");
        epsil_plot_line(pl, vf, ff, 200, "quadratic fit forward");
        epsil_plot_line(pl, vb, fb, 200, "quadratic fit backward");
        int si = epsil_plot_line(pl, ve, fe, 200, "eq. 15 steady");
        if (si >= 0)
            epsil_plot_style(pl, si, -1, 1, 1.5);
        snprintf(path, sizeof path, "%s/friction_%s.png", dir, s ? "right" : "left");
        rc = epsil_plot_write(pl, path, err);
        epsil_plot_free(pl);
    }
    return rc;
}

/* the direction-averaged assist curves per speed with the eq. 10 fit */
static int plot_assist(const epsil_ident_result *r, const char *dir, epsil_error *err)
{
    if (r->ncurve == 0)
        return 0;
    char path[4096];
    epsil_plot *pl = epsil_plot_new(900, 600);
    epsil_plot_title(pl, "Assist curves, direction-averaged, with the eq. 10 fit");
    epsil_plot_labels(pl, "torsion bar angle [rad]", "assist torque at the pinion [N m]");
    double vs[16];
    int nv = 0;
    for (size_t i = 0; i < r->ncurve; i++) {
        int f = 0;
        for (int k = 0; k < nv; k++)
            f |= vs[k] == r->curve_v[i];
        if (!f && nv < 16)
            vs[nv++] = r->curve_v[i];
    }
    for (int k = 0; k < nv; k++) {
        double th[EPSIL_IDENT_MAX_CURVE], a[EPSIL_IDENT_MAX_CURVE], thf[200], af[200], thmax = 0;
        size_t m = 0;
        for (size_t i = 0; i < r->ncurve; i++)
            if (r->curve_v[i] == vs[k]) {
                th[m] = r->curve_th[i];
                a[m++] = r->curve_a[i];
                thmax = fmax(thmax, fabs(r->curve_th[i]));
            }
        char lab[64];
        snprintf(lab, sizeof lab, "%.0f m/s", vs[k]);
        epsil_plot_scatter(pl, th, a, m, lab);
        if (r->have_assist) {
            for (int j = 0; j < 200; j++) {
                thf[j] = -thmax + 2.0 * thmax * j / 199.0;
                af[j] = epsil_ident_assist_eval(&r->assist, thf[j], vs[k]);
            }
            epsil_plot_line(pl, thf, af, 200, NULL);
        }
    }
    snprintf(path, sizeof path, "%s/assist.png", dir);
    int rc = epsil_plot_write(pl, path, err);
    epsil_plot_free(pl);
    return rc;
}

/* eq. 14: the mass of each triangle against its acceleration, and the mean */
static int plot_inertia(const epsil_ident_result *r, const char *dir, epsil_error *err)
{
    char path[4096];
    int rc = 0;
    for (int s = 0; s < 2 && rc == 0; s++) {
        const epsil_ident_side *sd = &r->side[s];
        if (!r->side_valid[s] || !sd->have_mass)
            continue;
        double acc[EPSIL_IDENT_MAX_TRI], m[EPSIL_IDENT_MAX_TRI];
        for (size_t k = 0; k < sd->ntri; k++) {
            acc[k] = 0.5 * fabs(sd->tri[k].acc1_mps2 - sd->tri[k].acc2_mps2);
            m[k] = sd->tri[k].mass_kg;
        }
        epsil_plot *pl = epsil_plot_new(900, 600);
        epsil_plot_title(pl, s ? "eq. 14 mass per triangle, right actuator" : "eq. 14 mass per triangle, left actuator");
        epsil_plot_labels(pl, "acceleration level [m/s^2]", "equivalent mass [kg]");
        epsil_plot_scatter(pl, acc, m, sd->ntri, "triangles");
        epsil_plot_fit_line(pl, 0.0, sd->mass_kg, "mean");
        snprintf(path, sizeof path, "%s/inertia_%s.png", dir, s ? "right" : "left");
        rc = epsil_plot_write(pl, path, err);
        epsil_plot_free(pl);
    }
    return rc;
}

int epsil_ident_write_plots(const epsil_ident_result *r, const char *dir, epsil_error *err)
{
    if (mkdir(dir, 0777) != 0 && errno != EEXIST)
        return epsil_fail(err, -errno, "%s: cannot create: %s", dir, strerror(errno));
    int rc = plot_friction(r, dir, err);
    if (rc == 0)
        rc = plot_assist(r, dir, err);
    if (rc == 0)
        rc = plot_inertia(r, dir, err);
    return rc;
}

int epsil_ident_save_runs(epsil_run_table *const *runs, size_t n, const char *dir, epsil_error *err)
{
    if (mkdir(dir, 0777) != 0 && errno != EEXIST)
        return epsil_fail(err, -errno, "%s: cannot create: %s", dir, strerror(errno));
    for (size_t k = 0; k < n; k++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/ident_%s_drive%s.csv", dir, epsil_run_table_meta(runs[k], "ident_procedure"),
                 epsil_run_table_meta(runs[k], "ident_drive_side"));
        int rc = epsil_run_write(runs[k], path, err);
        if (rc < 0)
            return rc;
    }
    return 0;
}
