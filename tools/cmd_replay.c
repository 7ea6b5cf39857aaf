/* epsil replay RUN.h5 --service NAME: a service's recorded inputs through its step function,
 * compared with its recorded outputs (common/sim/replay.h); --publish: republish the recording
 * on DDS at the recorded timing. */
#include <dds/dds.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/clock.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/service.h"
#include "sim/replay.h"
#include "tools/epsil.h"

/* ---- --publish ---------------------------------------------------------------------------- */

static int publish(epsil_recording *r, const char *profile, int domain, double speed, int keep_time, double loops,
                   int with_run_control, epsil_error *err)
{
    epsil_profile prof;
    int rc = epsil_profile_parse(profile, &prof, err);
    if (rc < 0)
        return rc;
    dds_entity_t pp = epsil_participant_create(prof, domain, err);
    if (pp < 0)
        return (int)pp;
    epsil_writers wr[EPSIL_REC_NTOPICS]; /* (a side-routed topic: one per side) */
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_topic_info *di = epsil_topic_find(epsil_rec_topic_get((epsil_rec_topic)t)->name);
        if (!di) {
            dds_delete(pp);
            return epsil_fail(err, -EINVAL, "topic %s unknown to dds/endpoint.h", epsil_rec_topic_get((epsil_rec_topic)t)->name);
        }
        if ((rc = epsil_writers_create(&wr[t], pp, prof, di->id, err)) < 0) {
            dds_delete(pp);
            return rc;
        }
    }
    uint64_t k0 = 0, k1 = 0;
    if (epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, -1, &k0, &k1) < 0) {
        dds_delete(pp);
        return epsil_fail(err, -ENODATA, "%s: no RigSensors recorded: nothing to pace the replay by", r->path);
    }
    /* give discovery a moment so the first cycles reach the tools */
    epsil_period per;
    const int64_t period_ns = (int64_t)llround(r->period_s * 1e9 / (speed > 0 ? speed : 1.0));
    uint64_t published = 0;
    for (double loop = 0; loop < loops && rc == 0; loop++) {
        size_t cur[EPSIL_REC_NTOPICS] = { 0 };
        epsil_period_init(&per, period_ns, epsil_now_ns() + 500000000LL);
        epsil_period_wait(&per);
        for (uint64_t k = k0; k <= k1; k++) {
            const epsil_RigSensors *rs = epsil_recording_find(r, EPSIL_REC_RIG_SENSORS, 0, k);
            const int64_t now = epsil_now_ns();
            for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
                const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
                const int by_time = t == EPSIL_REC_SERVICE_STATUS || t == EPSIL_REC_RUN_CONTROL;
                if (t == EPSIL_REC_RUN_CONTROL && !with_run_control)
                    continue;   /* a recorded stop would end the services on that domain */
                while (cur[t] < r->n[t]) {
                    const void *row = epsil_recording_row(r, (epsil_rec_topic)t, cur[t]);
                    if (by_time) {
                        int64_t ts;
                        memcpy(&ts, (const char *)row + ti->t_source_offset, sizeof ts);
                        if (!rs || ts > rs->t_source_ns)
                            break;
                    } else if (epsil_rec_seq(ti, row) > k) {
                        break;
                    }
                    unsigned char buf[sizeof(epsil_ServiceStatus)];
                    memcpy(buf, row, ti->size);
                    if (!keep_time)
                        memcpy(buf + ti->t_source_offset, &now, sizeof now);
                    epsil_writers_write(&wr[t], buf, ti->size);
                    published++;
                    cur[t]++;
                }
            }
            epsil_period_wait(&per);
        }
    }
    fprintf(stderr, "epsil replay: published %llu samples (cycles %llu..%llu), %llu late wake-ups\n",
            (unsigned long long)published, (unsigned long long)k0, (unsigned long long)k1,
            (unsigned long long)per.late);
    dds_delete(pp);
    return rc;
}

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
        rc = publish(r, profile, domain, speed, keep_time, loops, with_run_control, &err);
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
