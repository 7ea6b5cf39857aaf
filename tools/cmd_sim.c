/* epsil sim: the whole bench chain in lockstep, written in the run format. */
#include <cjson/cJSON.h>
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "analysis/analyze.h"
#include "io/progress.h"
#include "io/runfile.h"
#include "tools/epsil.h"
#include "sim/lockstep.h"
#include "tools/simargs.h"

static volatile sig_atomic_t interrupted;
static void on_signal(int sig) { (void)sig; interrupted = 1; }

static void usage(FILE *f)
{
    fprintf(f,
        "usage: epsil sim --manoeuvre NAME --out RUN [options]\n"
        "Runs rig-sim, rack-fusion, vehicle-gateway, shaper and both actuator controllers in\n"
        "lockstep in one process, through the services' step functions, and writes the run.\n\n"
        "  --manoeuvre NAME   ramp_steer, weave60, weave120, step, sine_sweep, lap:TRACK\n"
        "                     (TRACK: Monza, Spa, BrandsHatch, Nuerburgring or a track CSV)\n"
        "  --duration S       seconds (default: the manoeuvre's own)\n"
        "  --out RUN          RUN.csv (CSV), RUN.h5 (HDF5, units as attributes), or a name\n"
        "                     without extension: both RUN.csv and RUN.h5\n"
        "%s"
        "  --json FILE        {\"realtime_factor\", \"relative_error\": {\"left\": {...}, \"right\": {...}}}\n"
        "  --plots DIR        also write the analyze plots of the run\n"
        "  --quiet            no progress line\n", epsil_simargs_help());
}

struct progress_ctx {
    epsil_progress *pg;
    double dt;
};

static int on_progress(void *user, uint64_t cycle, uint64_t total, const double *row,
                       const epsil_run_table *cols)
{
    (void)total;
    (void)cols;
    struct progress_ctx *c = user;
    if (c->pg)
        epsil_progress_update(c->pg, (double)cycle * c->dt,
                              "cycle %llu, target L %.0f N, load cell L %.0f N",
                              (unsigned long long)cycle, row[9], row[4]);
    return interrupted;
}

static int ends_with(const char *s, const char *suffix)
{
    size_t a = strlen(s), b = strlen(suffix);
    return a >= b && strcmp(s + a - b, suffix) == 0;
}

static int write_json(const char *path, const epsil_lockstep_result *res,
                      const epsil_analyze_result *an, const char *manoeuvre, const epsil_params *p,
                      epsil_error *err)
{
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "manoeuvre", manoeuvre);
    cJSON_AddNumberToObject(root, "seed", p->sim.seed);
    cJSON_AddStringToObject(root, "integrator", p->sim.integrator);
    cJSON_AddNumberToObject(root, "cycles", (double)res->cycles);
    cJSON_AddNumberToObject(root, "duration_s", res->duration_s);
    cJSON_AddNumberToObject(root, "wall_s", res->wall_s);
    cJSON_AddNumberToObject(root, "realtime_factor", res->realtime_factor);
    cJSON *re = cJSON_AddObjectToObject(root, "relative_error");
    const epsil_analyze_side *sides[2] = { &an->left, &an->right };
    const char *names[2] = { "left", "right" };
    for (int s = 0; s < 2; s++) {
        cJSON *o = cJSON_AddObjectToObject(re, names[s]);
        cJSON_AddNumberToObject(o, "mean", sides[s]->mean);
        cJSON_AddNumberToObject(o, "sigma", sides[s]->sigma);
        cJSON_AddNumberToObject(o, "skewness", sides[s]->skewness);
        cJSON_AddNumberToObject(o, "max_target_N", sides[s]->max_target_N);
    }
    char *text = cJSON_Print(root);
    cJSON_Delete(root);
    int rc = 0;
    char tmp[4096];
    if (!text)
        return epsil_fail(err, -ENOMEM, "sim: out of memory writing %s", path);
    if ((rc = epsil_atomic_tmp_path(path, tmp, sizeof tmp, err)) == 0) {
        FILE *f = fopen(tmp, "w");
        if (!f) {
            rc = epsil_fail(err, -errno, "%s: cannot write: %s", tmp, strerror(errno));
        } else {
            fprintf(f, "%s\n", text);
            if (fclose(f) != 0)
                rc = epsil_fail(err, -EIO, "%s: write failed", tmp);
            if (rc == 0)
                rc = epsil_atomic_commit(tmp, path, err);
            else
                remove(tmp);
        }
    }
    free(text);
    return rc;
}

int epsil_cmd_sim(int argc, char **argv)
{
    epsil_simargs sa;
    epsil_simargs_init(&sa);
    const char *out = NULL, *json = NULL, *plots = NULL;
    int quiet = 0;
    static const struct option longopts[] = {
        EPSIL_SIMARGS_OPTIONS,
        { "out", required_argument, NULL, 'o' },
        { "json", required_argument, NULL, 'j' },
        { "plots", required_argument, NULL, 'P' },
        { "quiet", no_argument, NULL, 'q' },
        { "help", no_argument, NULL, 'h' },
        { 0, 0, 0, 0 },
    };
    epsil_error err = { 0 };
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "", longopts, NULL)) != -1) {
        int r = epsil_simargs_option(&sa, c, optarg, &err);
        if (r < 0) {
            fprintf(stderr, "epsil sim: %s\n", err.msg);
            return 1;
        }
        if (r > 0)
            continue;
        switch (c) {
        case 'o': out = optarg; break;
        case 'j': json = optarg; break;
        case 'P': plots = optarg; break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "epsil sim: unexpected argument '%s'\n", argv[optind]);
        return 2;
    }
    if (!sa.manoeuvre || !out) {
        fprintf(stderr, "epsil sim: --manoeuvre and --out are required (epsil sim --help)\n");
        return 2;
    }
    char csv[4096] = "", h5[4096] = "";
    if (ends_with(out, ".csv"))
        snprintf(csv, sizeof csv, "%s", out);
    else if (ends_with(out, ".h5") || ends_with(out, ".hdf5"))
        snprintf(h5, sizeof h5, "%s", out);
    else {
        snprintf(csv, sizeof csv, "%s.csv", out);
        snprintf(h5, sizeof h5, "%s.h5", out);
    }

    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    epsil_run_table *t = epsil_run_table_new();
    epsil_lockstep_result res;
    struct progress_ctx pc = { NULL, sa.params.sim.dt_s };
    if (!quiet)
        pc.pg = epsil_progress_new(NULL, "sim", sa.duration_s > 0 ? sa.duration_s : 0);
    int rc = epsil_lockstep_run(&sa.params, sa.manoeuvre, sa.duration_s, t, &res, on_progress, &pc, &err);
    if (pc.pg) {
        if (rc == 0)
            epsil_progress_finish(pc.pg, "%llu cycles, %.0fx real time", (unsigned long long)res.cycles,
                                  res.realtime_factor);
        else
            epsil_progress_free(pc.pg);
    }
    epsil_analyze_result an;
    if (rc == 0)
        rc = epsil_analyze_table(t, &an, &err);
    if (rc == 0 && csv[0])
        rc = epsil_run_write_csv(t, csv, &err);
    if (rc == 0 && h5[0])
        rc = epsil_run_write_hdf5(t, h5, &err);
    if (rc == 0 && json)
        rc = write_json(json, &res, &an, sa.manoeuvre, &sa.params, &err);
    if (rc == 0 && plots) {
        epsil_analyze_options o;
        epsil_analyze_defaults(&o);
        rc = epsil_analyze_plots(t, &o, &an, plots, &err);
    }
    if (rc < 0) {
        fprintf(stderr, "epsil sim: %s\n", err.msg);
        /* nothing half-written: a failed write removed its temporary file; an earlier output of
         * this run that did get written is removed too */
        if (csv[0] && h5[0]) {
            remove(csv);
            remove(h5);
        }
        epsil_run_table_free(t);
        return 1;
    }
    printf("sim %s: %llu cycles (%.1f s) in %.2f s wall, %.0fx real time, %llu arming cycles\n",
           sa.manoeuvre, (unsigned long long)res.cycles, res.duration_s, res.wall_s,
           res.realtime_factor, (unsigned long long)res.preroll_cycles);
    epsil_analyze_print(&an, csv[0] ? csv : h5, stdout);
    printf("wrote %s%s%s\n", csv, csv[0] && h5[0] ? " and " : "", h5);
    epsil_run_table_free(t);
    return 0;
}
