/* Same answer two ways (issue item 9): the services with --lockstep over real DDS, recorded by
 * epsil-recorder and exported with `epsil export`, against `epsil sim` (common/sim/lockstep.c) with the
 * same parameters, seed and manoeuvre (weave60, 5 s). Compared cycle by cycle over the 5 s after
 * the pre-roll: force_target_left/right_N (ActuatorCommand.force_target_N), the current commands
 * (ActuatorCommand.current_cmd_A, read from the recording), the measured currents and the other
 * plant channels of the export. Tolerance: none — both run the same step functions on the same
 * inputs in the same order; t_source_ns (the only field that differs) enters no step function.
 * The pre-roll length must match too (the manoeuvre starts on the same cycle). And `epsil replay
 * --lockstep` of the live recording through each of the six services reproduces its outputs exactly.
 *
 *   test_same_answer --epsil PATH --profile net|shm --domain N [--config FILE.ini] [--keep] [--compose]
 * (--config: the same parameter file for epsil sim --params and every service, e.g. the shaper on;
 * --compose: the six control services in one epsil-compose process, the same answer expected)
 * Exit 0 pass, 1 fail, 77 skip (shm without iox-roudi). */
#include <errno.h>
#include <stdarg.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"
#include "core/params.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "io/runfile.h"
#include "io/recording.h"
#include "supervise/stack.h"
#include "epsil_control.h"
#include "epsil_rig.h"

#define MANOEUVRE "weave60"
#define DURATION_S 5.0

static int failures;

static void check(int ok, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void check(int ok, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    printf("%s: ", ok ? "ok  " : "FAIL");
    vprintf(fmt, ap);
    printf("\n");
    fflush(stdout);
    va_end(ap);
    if (!ok)
        failures++;
}

static const char *arg(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 1; i + 1 < argc; i++)
        if (strcmp(argv[i], name) == 0)
            return argv[i + 1];
    return def;
}

/* Run a command, its stdout into out (may be NULL). Returns the exit status or -1. */
static int run_cmd(const char *cmd, char *out, size_t outlen)
{
    FILE *p = popen(cmd, "r");
    if (!p)
        return -1;
    size_t n = 0;
    char buf[512];
    while (fgets(buf, sizeof buf, p)) {
        fputs(buf, stdout);
        size_t l = strlen(buf);
        if (out && n + l + 1 < outlen) {
            memcpy(out + n, buf, l);
            n += l;
        }
    }
    if (out)
        out[n] = 0;
    int st = pclose(p);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

int main(int argc, char **argv)
{
    const char *epsil = arg(argc, argv, "--epsil", NULL);
    const char *profile = arg(argc, argv, "--profile", "net");
    int domain = atoi(arg(argc, argv, "--domain", "65"));
    const char *config = arg(argc, argv, "--config", NULL);
    int keep = 0, compose = 0;
    for (int i = 1; i < argc; i++) {
        keep |= strcmp(argv[i], "--keep") == 0;
        compose |= strcmp(argv[i], "--compose") == 0;
    }
    if (!epsil) {
        fprintf(stderr, "usage: test_same_answer --epsil PATH --profile net|shm --domain N\n");
        return 2;
    }
    if (strcmp(profile, "shm") == 0 && access("/usr/bin/iox-roudi", X_OK) != 0) {
        printf("skip: no iox-roudi\n");
        return 77;
    }
    char dir[] = "/tmp/epsil-same-answer-XXXXXX";
    if (!mkdtemp(dir)) {
        perror("mkdtemp");
        return 1;
    }
    printf("work dir %s, profile %s, domain %d\n", dir, profile, domain);
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_error perr = { 0 };
    if (config && epsil_params_load(&p, config, &perr) < 0) {
        fprintf(stderr, "%s\n", perr.msg);
        return 2;
    }
    const double dt = p.sim.dt_s;

    /* 1. epsil sim: the reference and its pre-roll length */
    char cmd[8192], outbuf[16384];
    char popt[4200] = "";
    if (config)
        snprintf(popt, sizeof popt, "--params '%s'", config);
    snprintf(cmd, sizeof cmd, "'%s' sim --manoeuvre %s --duration %g --seed %d %s --out %s/sim.h5 2>&1", epsil,
             MANOEUVRE, DURATION_S, p.sim.seed, popt, dir);
    int rc = run_cmd(cmd, outbuf, sizeof outbuf);
    check(rc == 0, "epsil sim %s %.0f s (exit %d)", MANOEUVRE, DURATION_S, rc);
    unsigned long long preroll = 0;
    const char *ac = strstr(outbuf, " arming cycles");
    if (ac) {
        const char *q = ac;
        while (q > outbuf && q[-1] >= '0' && q[-1] <= '9')
            q--;
        preroll = strtoull(q, NULL, 10);
    }
    check(preroll > 0, "epsil sim pre-roll: %llu cycles", preroll);
    if (failures)
        return 1;
    const uint64_t n_cmp = (uint64_t)llround(DURATION_S / dt);
    const uint64_t need = preroll + n_cmp + 50;

    /* 2. the services with --lockstep, recorded */
    char rec[4200];
    snprintf(rec, sizeof rec, "%s/rec.h5", dir);
    epsil_stack_opts so = { .profile = profile, .domain = domain, .manoeuvre = MANOEUVRE, .duration_s = DURATION_S,
                            .lockstep = 1, .run_dir = dir, .record = rec, .config = config, .compose = compose };
    epsil_error err = { 0 };
    epsil_stack *st = NULL;
    rc = epsil_stack_start(&so, &st, &err);
    check(rc == 0, "stack up with --lockstep (%s)", rc ? err.msg : "all ready");
    if (rc < 0)
        return 1;
    epsil_nap(1000000000LL); /* discovery among the services settles before cycle 0 */
    epsil_stack_arm(st, MANOEUVRE, DURATION_S);
    int64_t t0 = epsil_now_ns(), until = t0 + 200000000000LL;
    uint64_t cycles = 0, late = 0;
    while (epsil_now_ns() < until) {
        epsil_nap(200000000LL);
        if ((rc = epsil_stack_poll(st, &err)) < 0)
            break;
        const epsil_ServiceStatus *r = epsil_status_set_find(epsil_stack_statuses(st), "rig-sim", 0);
        if (r) {
            cycles = r->cycles;
            late = r->late_cycles;
        }
        if (cycles >= need)
            break;
    }
    double wall = (double)(epsil_now_ns() - t0) * 1e-9;
    check(rc == 0, "no service died (%s)", rc ? err.msg : "ok");
    check(cycles >= need, "rig-sim stepped %llu cycles (need %llu) in %.1f s wall", (unsigned long long)cycles,
          (unsigned long long)need, wall);
    check(late == 0, "rig-sim late cycles %llu (lockstep: none)", (unsigned long long)late);
    rc = epsil_stack_stop(st, &err);
    check(rc == 0, "stack stopped cleanly (%s)", rc ? err.msg : "ok");
    epsil_stack_free(st);

    /* 2b. replay (--lockstep): the live recording (no misses in lockstep) fed back through each service's step
     * function reproduces its recorded outputs exactly (issue: replay of a recorded run) */
    {
        static const char *const svcs[] = { "rack-fusion", "vehicle-gateway", "shaper", "actuator-controller:left",
                                            "actuator-controller:right", "rig-sim" };
        for (size_t i = 0; i < sizeof svcs / sizeof svcs[0]; i++) {
            char out[8192] = "";
            snprintf(cmd, sizeof cmd, "'%s' replay %s --service %s --lockstep %s 2>&1", epsil, rec, svcs[i], popt);
            int rr = run_cmd(cmd, out, sizeof out);
            const char *verdict = strstr(out, "mismatching cycles");
            char line[200] = "no verdict";
            if (verdict)
                snprintf(line, sizeof line, "%.*s", (int)strcspn(verdict, "\n"), verdict);
            check(rr == 0 && strstr(out, "IDENTICAL") != NULL, "replay of the live recording through %s: %s", svcs[i],
                  line);
            if (!strstr(out, "IDENTICAL"))
                printf("%s\n", out);
        }
    }

    /* 3. export */
    snprintf(cmd, sizeof cmd, "'%s' export %s --out %s/dist.h5 2>&1", epsil, rec, dir);
    rc = run_cmd(cmd, NULL, 0);
    check(rc == 0, "epsil export (exit %d)", rc);
    epsil_run_table *sim = NULL, *dist = NULL;
    char path[4200];
    snprintf(path, sizeof path, "%s/sim.h5", dir);
    if (epsil_run_read(path, &sim, &err) < 0)
        check(0, "read %s: %s", path, err.msg);
    snprintf(path, sizeof path, "%s/dist.h5", dir);
    if (rc == 0 && epsil_run_read(path, &dist, &err) < 0)
        check(0, "read %s: %s", path, err.msg);
    epsil_recording *recd = NULL;
    if (epsil_recording_load(rec, &recd, &err) < 0)
        check(0, "load %s: %s", rec, err.msg);
    if (!sim || !dist || !recd)
        return 1;

    /* 4. compare cycle by cycle: sim row i is cycle preroll + i */
    const double *t_d = epsil_run_table_column(dist, "t_s");
    size_t base = (size_t)-1;
    for (size_t r = 0; t_d && r < dist->nrows; r++)
        if (llround(t_d[r] / dt) == (long long)preroll) {
            base = r;
            break;
        }
    check(base != (size_t)-1 && base + n_cmp <= dist->nrows, "export has cycles %llu..%llu", preroll,
          (unsigned long long)(preroll + n_cmp - 1));
    if (base == (size_t)-1 || base + n_cmp > dist->nrows)
        return 1;
    static const char *cols[] = { "force_target_left_N", "force_target_right_N", "current_left_A", "current_right_A",
                                  "sw_angle_rad", "sw_torque_Nm", "tierod_force_left_N",
                                  "tierod_force_right_N", "act_pos_left_m", "act_pos_right_m" };
    for (size_t c = 0; c < sizeof cols / sizeof cols[0]; c++) {
        const double *a = epsil_run_table_column(sim, cols[c]), *b = epsil_run_table_column(dist, cols[c]);
        if (!a || !b) {
            check(0, "column %s in both (sim %s, export %s)", cols[c], a ? "yes" : "no", b ? "yes" : "no");
            continue;
        }
        uint64_t diff = 0, first = 0;
        double maxd = 0, scale = 0;
        for (uint64_t i = 0; i < n_cmp; i++) {
            double d = fabs(a[i] - b[base + i]);
            if (a[i] != b[base + i]) {
                if (!diff)
                    first = i;
                diff++;
            }
            if (d > maxd)
                maxd = d;
            if (fabs(a[i]) > scale)
                scale = fabs(a[i]);
        }
        check(diff == 0, "%-22s identical over %llu cycles (%llu differ, first at +%llu, max |diff| %.3g, |max| %.3g)",
              cols[c], (unsigned long long)n_cmp, (unsigned long long)diff, (unsigned long long)first, maxd, scale);
    }
    /* straight from the recorded samples: the current commands, the fusion's outputs and the laser
     * (the export's rack_pos_m is the fused estimate, the sim's the laser: compared here instead) */
    static const struct {
        const char *sim_col;
        epsil_rec_topic topic;
        int side;
        size_t offset;
    } rc_cols[] = {
        { "current_cmd_left_A", EPSIL_REC_ACTUATOR_COMMAND, 0, offsetof(epsil_ActuatorCommand, current_cmd_A) },
        { "current_cmd_right_A", EPSIL_REC_ACTUATOR_COMMAND, 1, offsetof(epsil_ActuatorCommand, current_cmd_A) },
        { "force_ff_left_N", EPSIL_REC_ACTUATOR_COMMAND, 0, offsetof(epsil_ActuatorCommand, force_ff_N) },
        { "force_ff_right_N", EPSIL_REC_ACTUATOR_COMMAND, 1, offsetof(epsil_ActuatorCommand, force_ff_N) },
        { "rack_pos_m", EPSIL_REC_RIG_SENSORS, 0, offsetof(epsil_RigSensors, rack_pos_laser_m) },
        { "rack_vel_mps", EPSIL_REC_RACK_STATE, 0, offsetof(epsil_RackState, rack_vel_mps) },
        { "rack_acc_mps2", EPSIL_REC_RACK_STATE, 0, offsetof(epsil_RackState, rack_acc_mps2) },
        { "vehicle_force_left_N", EPSIL_REC_TIEROD_TARGET, 0, offsetof(epsil_TieRodTarget, force_left_N) },
        { "vehicle_force_right_N", EPSIL_REC_TIEROD_TARGET, 0, offsetof(epsil_TieRodTarget, force_right_N) },
    };
    for (size_t c = 0; c < sizeof rc_cols / sizeof rc_cols[0]; c++) {
        const double *a = epsil_run_table_column(sim, rc_cols[c].sim_col);
        uint64_t diff = 0, missing = 0;
        double maxd = 0;
        for (uint64_t i = 0; a && i < n_cmp; i++) {
            const unsigned char *smp = epsil_recording_find(recd, rc_cols[c].topic, rc_cols[c].side, preroll + i);
            if (!smp) {
                missing++;
                continue;
            }
            double v;
            memcpy(&v, smp + rc_cols[c].offset, sizeof v);
            if (v != a[i])
                diff++;
            if (fabs(v - a[i]) > maxd)
                maxd = fabs(v - a[i]);
        }
        check(a && diff == 0 && missing == 0,
              "%-22s identical over %llu cycles (recorded; %llu differ, %llu not recorded, max |diff| %.3g)",
              rc_cols[c].sim_col, (unsigned long long)n_cmp, (unsigned long long)diff, (unsigned long long)missing,
              maxd);
    }
    epsil_run_table_free(sim);
    epsil_run_table_free(dist);
    epsil_recording_free(recd);
    if (!keep && failures == 0) {
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
        if (system(cmd) != 0)
            fprintf(stderr, "could not remove %s\n", dir);
    } else {
        printf("kept %s\n", dir);
    }
    printf("%s\n", failures ? "FAILED" : "PASSED");
    return failures ? 1 : 0;
}
