/* epsil export RUN.h5 --csv OUT: a recorder file to the run format of DESIGN.md (topics joined
 * on seq, t_s = k * period). */
#include <stdio.h>
#include <string.h>

#include "io/runfile.h"
#include "tools/epsil.h"
#include "io/recording.h"
#include "io/mcap.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil export RUN.h5 --csv OUT.csv [--comments]   (or --out OUT.csv|OUT.h5)\n"
               "       epsil export RUN.h5 --mcap OUT.mcap   every topic as an MCAP channel (JSON, schemas in\n"
               "         the file, log time = receive time, publish time = t_source_ns, UTC): Foxglove reads it\n"
               "  joins the recorded topics on seq (cycle k, t_s = k * period_s) into the run format:\n"
               "  t_s sw_angle_rad sw_torque_Nm rack_pos_m tierod_force_left_N tierod_force_right_N\n"
               "  vehicle_speed_mps + the optional columns the recording has (perpendicular loads, force\n"
               "  targets, currents, actuator positions, lat_acc_mps2). Cycles missing in a topic hold\n"
               "  its previous value; their count per column is in the metadata (missing_cycles.COL).\n"
               "  --csv writes a plain CSV (header line first: pandas.read_csv reads it as it is) and the\n"
               "  metadata in the sidecar OUT.json; --comments keeps them in the CSV as '# key=value'\n"
               "  lines instead (the form --out OUT.csv writes). epsil reads both forms.\n"
               "  (analyze, diagnose, metrics and replay also take RUN.h5 directly.)\n");
}

int epsil_cmd_export(int argc, char **argv)
{
    const char *in = NULL, *csv = NULL, *out = NULL, *mcap = NULL;
    int comments = 0;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(argv[i], "--csv") == 0 && i + 1 < argc) {
            csv = argv[++i];
        } else if (strcmp(argv[i], "--mcap") == 0 && i + 1 < argc) {
            mcap = argv[++i];
        } else if (strcmp(argv[i], "--comments") == 0) {
            comments = 1;
        } else if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            out = argv[++i];
        } else if (argv[i][0] != '-' && !in) {
            in = argv[i];
        } else {
            fprintf(stderr, "epsil export: unexpected argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if (!in || (!csv && !out && !mcap)) {
        usage(stderr);
        return 2;
    }
    epsil_error err = { 0 };
    if (mcap) {
        uint64_t counts[EPSIL_REC_NTOPICS], total = 0;
        if (epsil_recording_to_mcap(in, mcap, counts, &err) < 0) {
            fprintf(stderr, "epsil export: %s\n", err.msg);
            return 1;
        }
        for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
            total += counts[t];
        fprintf(stderr, "epsil export: %s: %llu messages\n", mcap, (unsigned long long)total);
        if (!csv && !out)
            return 0;
    }
    epsil_run_table *t = NULL;
    if (epsil_recording_to_table(in, &t, &err) < 0) {
        fprintf(stderr, "epsil export: %s\n", err.msg);
        return 1;
    }
    int rc = !csv ? epsil_run_write(t, out, &err)
             : comments ? epsil_run_write_csv(t, csv, &err) : epsil_run_write_csv_plain(t, csv, &err);
    if (rc < 0) {
        fprintf(stderr, "epsil export: %s\n", err.msg);
        epsil_run_table_free(t);
        return 1;
    }
    const char *gaps = epsil_run_table_meta(t, "seq_gaps_total");
    char side[4096] = "";
    if (csv && !comments)
        epsil_run_sidecar_path(csv, side, sizeof side, NULL);
    fprintf(stderr, "epsil export: %s: %zu rows x %zu columns (seq gaps in the recording: %s)%s%s\n",
            csv ? csv : out, t->nrows, t->ncols, gaps ? gaps : "?", side[0] ? ", metadata in " : "", side);
    epsil_run_table_free(t);
    return 0;
}
