/* epsil ident: the thesis' identification procedures (4.2 inertia, friction, breakaway; 3.2.2
 * assist curves; 4.4.1 eq. 15) run on the bench (rig-sim) or analysed on recorded runs. The
 * procedures, estimators and reports are in common/analysis (ident.h); this parses the
 * arguments and prints. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/ident.h"
#include "tools/epsil.h"

static void usage(FILE *f)
{
    fprintf(f,
        "usage: epsil ident [--params FILE] [--out PARAMS.ini] [--json FILE] [--plots DIR]\n"
        "                   [--procedure all|inertia|friction|breakaway|assist] [--recording RUN]...\n"
        "                   [--save-runs DIR] [--quick] [--cvode] [--fit-vmin MPS]\n"
        "                   [--breakaway-threshold M] [--breakaway-vth MPS]\n"
        "\n"
        "Identification procedures of the thesis (4.2, 3.2.2, 4.4.1) run on the bench (rig-sim, whose\n"
        "parameters are --params scaled by [truth]) or analysed on recorded runs:\n"
        "  inertia    triangular speed profiles with equal slopes at several accelerations,\n"
        "             eq. 14: M = (C1 - C2) / (a1 - a2) from the force on both branches at equal speeds\n"
        "  friction   trapezoidal constant-speed sweeps (denser near zero), steady part averaged,\n"
        "             quadratic regression per direction (fig. 56), eq. 15 s1..s4 by least squares on\n"
        "             the points (s1, the cubic, kept only when it cuts the residual by 10 %%),\n"
        "             s5 by a 1-D search on the record; the force constant k_act from the\n"
        "             driving side's current against its own friction + load cell (report only)\n"
        "  breakaway  from rest, the drive current is ramped until the measured actuator moves, both\n"
        "             directions, several positions; the largest force before gross sliding is\n"
        "             the breakaway force (the force at first motion above 2 um is presliding)\n"
        "  assist     complete EPS, one tie rod loaded by a spring force, the steering robot turns\n"
        "             the wheel sinusoidally at several speeds; assist = rp (F_left + F_right)\n"
        "             - T_tb against the torsion-bar angle T_tb / k1 (T_tb: T_sw minus the column's\n"
        "             nominal inertia, damping and friction; both low-passed at 2 Hz),\n"
        "             direction-averaged (hysteresis out),\n"
        "             eq. 10 (Tmax, theta_sat, n, k, v_ref) by Levenberg-Marquardt\n"
        "Inertia, friction and breakaway use the thesis' fixture: the steering replaced by a light bar;\n"
        "one actuator drives under position control, the other is dragged with zero current and its\n"
        "drive force k_act i - F_loadcell / eta is analysed (roles swapped for the other side). The\n"
        "identified mass is the actuator's moving mass plus the side mass up to the load cell (at the\n"
        "rod): the controller's [controller] mass_eq_kg; friction is eq. 15 in rod speed.\n"
        "\n"
        "  --params FILE       parameter set (default: built-in defaults)\n"
        "  --out FILE          write the parameter set with the identified [controller] mass_eq_kg,\n"
        "                      ff_sigma1..5 and [assist] values (breakaway as a comment)\n"
        "  --json FILE         numbers as JSON ('-' stdout)\n"
        "  --plots DIR         PNG plots (friction sweep, eq. 14 per triangle, assist curves)\n"
        "  --procedure P       one procedure or all (default all)\n"
        "  --recording RUN     analyse a recorded run (CSV/HDF5; repeatable) instead of running the\n"
        "                      bench. The procedure comes from its ident_procedure metadata or from\n"
        "                      --procedure. Columns: act_pos_*_m, current_*_A, tierod_force_*_N (drive\n"
        "                      force = k_act current - load cell / eta), t_s; breakaway needs the\n"
        "                      ident_ramp column; assist needs sw_angle_rad, sw_torque_Nm, speed.\n"
        "  --save-runs DIR     write the procedures' runs (CSV) into DIR\n"
        "  --quick             fewer levels and speeds (for tests)\n"
        "  --cvode             integrate the plant with CVODE (default: fixed 0.1 ms sub-steps)\n"
        "  --fit-vmin MPS      sweep points below this speed stay out of the fits (default 0.02)\n"
        "  --breakaway-threshold M  displacement that counts as motion (default 0.002 m: above the\n"
        "                      presliding displacement of the ball screw, which is far above the\n"
        "                      encoder resolution; the force at first motion above 2 um is also given)\n"
        "  --breakaway-vth MPS speed below which the actuator is still presliding (default 0.002)\n"
        "\n"
        "Exit status: 0 ok, 1 failure, 2 usage.\n");
}

static int parse_pos(const char *opt, const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end || errno || !(v > 0) || !isfinite(v)) {
        fprintf(stderr, "epsil ident: %s needs a positive number, got '%s'\n", opt, s);
        return -1;
    }
    *out = v;
    return 0;
}

typedef struct ident_args {
    const char *params_path, *out, *json, *plots, *save;
    const char *recs[EPSIL_IDENT_MAX_RECORDINGS];
    int nrec;
    epsil_ident_options o;
} ident_args;

static int parse_procedure(const char *p, int *mask)
{
    static const struct { const char *name; int bit; } names[] = {
        {"all", EPSIL_IDENT_ALL}, {"inertia", EPSIL_IDENT_INERTIA}, {"friction", EPSIL_IDENT_FRICTION},
        {"breakaway", EPSIL_IDENT_BREAKAWAY}, {"assist", EPSIL_IDENT_ASSIST}};
    for (size_t k = 0; k < sizeof names / sizeof names[0]; k++)
        if (!strcmp(p, names[k].name)) {
            *mask = names[k].bit;
            return 0;
        }
    fprintf(stderr, "epsil ident: --procedure must be all, inertia, friction, breakaway or assist, got '%s'\n", p);
    return -1;
}

/* 0: run, 1: --help printed, 2: usage error (printed) */
static int parse_args(int argc, char **argv, ident_args *a)
{
    memset(a, 0, sizeof *a);
    epsil_ident_options_default(&a->o);
    for (int i = 1; i < argc; i++) {
        const char *s = argv[i];
        int hv = i + 1 < argc;
        if (!strcmp(s, "--help") || !strcmp(s, "-h")) {
            usage(stdout);
            return 1;
        } else if (!strcmp(s, "--params") && hv) {
            a->params_path = argv[++i];
        } else if (!strcmp(s, "--out") && hv) {
            a->out = argv[++i];
        } else if (!strcmp(s, "--json") && hv) {
            a->json = argv[++i];
        } else if (!strcmp(s, "--plots") && hv) {
            a->plots = argv[++i];
        } else if (!strcmp(s, "--save-runs") && hv) {
            a->save = argv[++i];
        } else if (!strcmp(s, "--recording") && hv) {
            if (a->nrec >= EPSIL_IDENT_MAX_RECORDINGS) {
                fprintf(stderr, "epsil ident: at most %d --recording runs\n", EPSIL_IDENT_MAX_RECORDINGS);
                return 2;
            }
            a->recs[a->nrec++] = argv[++i];
        } else if (!strcmp(s, "--procedure") && hv) {
            if (parse_procedure(argv[++i], &a->o.procedures) < 0)
                return 2;
        } else if (!strcmp(s, "--quick")) {
            a->o.quick = 1;
        } else if (!strcmp(s, "--cvode")) {
            a->o.use_cvode = 1;
        } else if (!strcmp(s, "--fit-vmin") && hv) {
            if (parse_pos(s, argv[++i], &a->o.fit_vmin_mps) < 0)
                return 2;
        } else if (!strcmp(s, "--breakaway-threshold") && hv) {
            if (parse_pos(s, argv[++i], &a->o.brk_threshold_m) < 0)
                return 2;
        } else if (!strcmp(s, "--breakaway-vth") && hv) {
            if (parse_pos(s, argv[++i], &a->o.brk_vth_mps) < 0)
                return 2;
        } else {
            fprintf(stderr, "epsil ident: unknown option or missing value: '%s' (epsil ident --help)\n", s);
            return 2;
        }
    }
    return 0;
}

/* the outputs after a successful identification: saved runs, table, JSON, parameters, plots;
 * each failure with its own message */
static int write_outputs(const ident_args *a, const epsil_params *p, const epsil_ident_result *res,
                         epsil_run_table *const *runs, size_t nruns, int have_truth)
{
    int status = 0;
    epsil_error e[4] = {{0}};
    if (a->save && epsil_ident_save_runs(runs, nruns, a->save, &e[0]) < 0) {
        fprintf(stderr, "epsil ident: %s\n", e[0].msg);
        status = 1;
    }
    epsil_ident_truth truth;
    epsil_ident_truth_of(p, &truth);
    if (!a->json || strcmp(a->json, "-") != 0)
        epsil_ident_print(stdout, res, &truth, have_truth);
    if (a->json) {
        char *txt = epsil_ident_json(res, &truth, have_truth);
        if (!txt || epsil_report_write_text(a->json, txt, &e[1]) < 0) {
            fprintf(stderr, "epsil ident: %s\n", txt ? e[1].msg : "JSON out of memory");
            status = 1;
        }
        free(txt);
    }
    if (a->out && epsil_ident_write_params(p, res, a->out, &e[2]) < 0) {
        fprintf(stderr, "epsil ident: %s\n", e[2].msg);
        status = 1;
    }
    if (a->plots && epsil_ident_write_plots(res, a->plots, &e[3]) < 0) {
        fprintf(stderr, "epsil ident: %s\n", e[3].msg);
        status = 1;
    }
    return status;
}

int epsil_cmd_ident(int argc, char **argv)
{
    ident_args a;
    int prc = parse_args(argc, argv, &a);
    if (prc)
        return prc == 1 ? 0 : 2;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_error err = {0};
    if (a.params_path && epsil_params_load(&p, a.params_path, &err) < 0) {
        fprintf(stderr, "epsil ident: %s\n", err.msg);
        return 1;
    }
    epsil_ident_result *res = calloc(1, sizeof *res);
    if (!res) {
        fprintf(stderr, "epsil ident: out of memory\n");
        return 1;
    }
    epsil_run_table *runs[8] = {0};
    size_t nruns = 0;
    int rc, have_truth = a.nrec == 0;
    if (a.nrec > 0)
        rc = epsil_ident_recordings(a.recs, (size_t)a.nrec, &p, &a.o, res, &err);
    else
        rc = epsil_ident_bench(&p, &a.o, res, runs, &nruns, &err);
    int status = 1;
    if (rc < 0)
        fprintf(stderr, "epsil ident: %s\n", err.msg);
    else
        status = write_outputs(&a, &p, res, runs, nruns, have_truth);
    for (size_t k = 0; k < nruns; k++)
        epsil_run_table_free(runs[k]);
    free(res);
    return status;
}
