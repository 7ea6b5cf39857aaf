/* epsil replay RUN.h5 --service NAME: a service's recorded inputs through its step function,
 * compared with its recorded outputs (common/sim/replay.h); --publish: republish the recording
 * on DDS at the recorded timing. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dds/republish.h"
#include "sim/replay.h"
#include "tools/epsil.h"

/* ---- command ------------------------------------------------------------------------------ */

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil replay RUN.h5 --service NAME [--tolerance X] [--params FILE]\n"
               "                    [--manoeuvre M [--duration S]] [--arm 0|1] [--lockstep] [--quiet]\n"
               "       epsil replay RUN.h5 --publish [--profile shm|net] [--domain N] [--speed F]\n"
               "                    [--loops N] [--keep-time] [--with-run-control]\n"
               "  NAME: rack-fusion, vehicle-gateway, shaper, actuator-controller:left|right, rig-sim.\n"
               "  Feeds the recorded inputs to the step function, compares with the recorded outputs;\n"
               "  prints per-field max |diff| and mismatching cycles; exit 0 only if identical (or\n"
               "  within --tolerance). Parameters: the file's config attribute unless --params.\n"
               "  --lockstep: the run was made with the services' --lockstep (armed from cycle 0, the pre-roll).\n"
               "  --publish: republish every recorded topic at the recorded period (for epsil monitor);\n"
               "  t_source_ns is restamped with the publish time unless --keep-time; RunControl is not\n"
               "  republished (a recorded stop would end live services) unless --with-run-control.\n");
}

int epsil_cmd_replay(int argc, char **argv)
{
    const char *in = NULL, *service = NULL, *params = NULL, *profile = "net";
    epsil_replay_opts o = { .tolerance = 0.0, .default_arm = 0 };   /* the shells start disarmed */
    int do_publish = 0, quiet = 0, keep_time = 0, domain = 0, with_run_control = 0;
    double speed = 1.0, loops = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "--publish") == 0) {
            do_publish = 1;
        } else if (strcmp(a, "--quiet") == 0) {
            quiet = 1;
        } else if (strcmp(a, "--keep-time") == 0) {
            keep_time = 1;
        } else if (strcmp(a, "--with-run-control") == 0) {
            with_run_control = 1;
        } else if (strcmp(a, "--lockstep") == 0) {
            o.lockstep = 1;
        } else if (a[0] == '-' && !v) {
            fprintf(stderr, "epsil replay: %s needs a value\n", a);
            return 2;
        } else if (strcmp(a, "--service") == 0) {
            service = argv[++i];
        } else if (strcmp(a, "--tolerance") == 0) {
            o.tolerance = atof(argv[++i]);
        } else if (strcmp(a, "--params") == 0) {
            params = argv[++i];
        } else if (strcmp(a, "--manoeuvre") == 0) {
            o.manoeuvre = argv[++i];
        } else if (strcmp(a, "--duration") == 0) {
            o.duration_s = atof(argv[++i]);
        } else if (strcmp(a, "--arm") == 0) {
            o.default_arm = atoi(argv[++i]) != 0;
        } else if (strcmp(a, "--profile") == 0) {
            profile = argv[++i];
        } else if (strcmp(a, "--domain") == 0) {
            domain = atoi(argv[++i]);
        } else if (strcmp(a, "--speed") == 0) {
            speed = atof(argv[++i]);
        } else if (strcmp(a, "--loops") == 0) {
            loops = atof(argv[++i]);
        } else if (a[0] != '-' && !in) {
            in = a;
        } else {
            fprintf(stderr, "epsil replay: unexpected argument '%s'\n", a);
            usage(stderr);
            return 2;
        }
    }
    if (!in || (!service && !do_publish)) {
        usage(stderr);
        return 2;
    }
    epsil_error err = { 0 };
    epsil_recording *r = NULL;
    if (epsil_recording_load(in, &r, &err) < 0) {
        fprintf(stderr, "epsil replay: %s\n", err.msg);
        return 1;
    }
    int rc;
    if (do_publish) {
        epsil_republish_opts po = { .profile = profile, .domain = domain, .speed = speed, .loops = loops,
                                    .keep_time = keep_time, .with_run_control = with_run_control };
        rc = epsil_republish(r, &po, &err);
        if (rc < 0)
            fprintf(stderr, "epsil replay: %s\n", err.msg);
        epsil_recording_free(r);
        return rc < 0 ? 1 : 0;
    }
    epsil_params p;
    rc = params ? (epsil_params_defaults(&p), epsil_params_load(&p, params, &err)) : epsil_recording_params(r, &p, &err);
    epsil_replay_result res;
    if (rc == 0)
        rc = epsil_replay_service(r, service, &p, &o, &res, &err);
    if (rc < 0) {
        fprintf(stderr, "epsil replay: %s\n", err.msg);
        epsil_recording_free(r);
        return 1;
    }
    uint64_t k_first = 0, k_last = 0;
    if (epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, -1, &k_first, &k_last) == 0 && k_first > 0)
        printf("warning: the recording starts at cycle %llu, not 0: the step starts from its initial state, "
               "not the live one (differences near the start are expected)\n", (unsigned long long)k_first);
    printf("replay %s on %s: %llu cycles, %llu outputs compared, %llu inputs fed NULL (stale), %llu held, "
           "%llu skipped, %llu used live but not recorded; seq gaps in the recording: %llu\n",
           service, in, (unsigned long long)res.cycles, (unsigned long long)res.compared,
           (unsigned long long)res.null_inputs, (unsigned long long)res.held_inputs, (unsigned long long)res.skipped, (unsigned long long)res.missing_inputs,
           (unsigned long long)r->seq_gaps_total);
    if (!quiet || res.mismatch_cycles)
        for (size_t i = 0; i < res.nfields; i++)
            printf("  %-16s %-22s max |diff| %-12.6g mismatches %llu\n", res.fields[i].topic, res.fields[i].field,
                   res.fields[i].max_abs_diff, (unsigned long long)res.fields[i].mismatches);
    const int ok = res.mismatch_cycles == 0 && res.compared > 0;
    if (res.mismatch_cycles)
        printf("mismatching cycles: %llu (first at seq %llu), tolerance %g: DIFFERENT\n",
               (unsigned long long)res.mismatch_cycles, (unsigned long long)res.first_mismatch_seq, o.tolerance);
    else if (res.compared == 0)
        printf("nothing to compare: the recording has no outputs of %s\n", service);
    else
        printf("mismatching cycles: 0 (tolerance %g): %s\n", o.tolerance, o.tolerance > 0 ? "WITHIN TOLERANCE" : "IDENTICAL");
    epsil_recording_free(r);
    return ok ? 0 : 1;
}
