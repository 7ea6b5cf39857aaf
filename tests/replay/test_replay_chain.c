/* Replay: a recording generated offline by the step functions in lockstep (DESIGN.md's cycle:
 * rig-sim -> rack-fusion -> vehicle-gateway -> shaper -> controllers -> rig-sim), written by the
 * recorder's own HDF5 writer with the stamping the DDS shells do, then each service replayed
 * from the file must reproduce its recorded outputs exactly. Two live misses are staged, of the
 * kind the recording shows: rack-fusion misses RigSensors of one cycle (no RackState, hence no
 * gateway, shaper output for it; the controllers run with NULL target and rack; rig-sim holds
 * the DriverCommand), and the right controller misses its ActuatorFeedback trigger once (no
 * right command: rig-sim holds it). The outputs carry the record of what each step used
 * (epsil_rig.idl, INPUTS_*), as the live shells fill it, and three decisions are staged that the
 * recording alone does not show: the right controller uses the late companion TieRodCommand[k-1]
 * at LATE_RIGHT, the left controller finds no RackState at STALE_LEFT, rig-sim applies the left
 * command of k-1 at RIG_LATE, though the recorder has the cycle's own samples. The replay must
 * follow the record (without it those cycles differ). A tampered recording must be reported as
 * different. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "actuator-controller/actuator-controller.h"
#include "core/params.h"
#include "rack-fusion/rack-fusion.h"
#include "recorder/recorder.h"
#include "io/recording_h5.h"
#include "rig-sim/rig-sim.h"
#include "sim/lockstep.h"
#include "shaper/shaper.h"
#include "sim/replay.h"
#include "vehicle-gateway/vehicle-gateway.h"

#define MANOEUVRE "weave60"
#define CYCLES 1500u
#define MISS_RIGHT 777u     /* the right controller misses its trigger of this cycle */
#define MISS_FUSION 600u    /* rack-fusion misses RigSensors of this cycle */
#define LATE_RIGHT 1000u    /* the right controller steps with TieRodCommand[k-1] */
#define STALE_LEFT 1100u    /* the left controller steps without RackState */
#define RIG_LATE 1200u      /* rig-sim applies the left ActuatorCommand[k-1] */

static char g_path[64];

static void rec_add(epsil_recorder *r, epsil_rec_h5 *h, epsil_rec_topic t, const void *sample)
{
    int full = epsil_recorder_add(r, t, sample);
    assert_true(full >= 0);
    if (full) {
        size_t n;
        const void *rows = epsil_recorder_rows(r, t, &n);
        epsil_error err = { 0 };
        assert_int_equal(epsil_rec_h5_append(h, t, rows, n, &err), 0);
        epsil_recorder_clear(r, t);
    }
}

/* The record of what a step used (epsil_rig.idl, INPUTS_*), as the shells fill it: input i was
 * the sample of cycle seq[i] (used[i]) or none. */
static void record(uint32_t *mask, uint32_t *arms, uint64_t *seq_out, int n, const int *used, const uint64_t *seq)
{
    *mask = epsil_INPUTS_FILLED | epsil_INPUTS_ARMED;
    *arms = 1;
    for (int i = 0; i < epsil_INPUTS_MAX; i++)
        seq_out[i] = 0;
    for (int i = 0; i < n; i++)
        if (used[i]) {
            *mask |= 1u << i;
            seq_out[i] = seq[i];
        }
}

static char *params_ini(const epsil_params *p)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    epsil_params_write(p, f);
    fclose(f);
    return buf;
}

/* The chain in lockstep, every sample stamped as the shells stamp it, into the recorder file. */
static int generate(void **state)
{
    (void)state;
    snprintf(g_path, sizeof g_path, "/tmp/test_replay_XXXXXX");
    int fd = mkstemp(g_path);
    if (fd < 0)
        return -1;
    close(fd);
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_error err = { 0 };
    epsil_chain ch;
    if (epsil_chain_new(&p, MANOEUVRE, 0, &ch, &err) < 0) {
        fprintf(stderr, "generate: %s\n", err.msg);
        return -1;
    }
    epsil_rigsim *rig = ch.rig;
    epsil_fusion *fu = ch.fusion;
    epsil_gateway *gw = ch.gw;
    epsil_shaper *sh = ch.shaper;
    epsil_actctl *const *ctl = ch.ctl;
    char *ini = params_ini(&p);
    epsil_rec_h5_meta meta = { .config_ini = ini, .build_rev = EPSIL_BUILD_REV, .created_utc = "",
                               .source = "test_replay_chain", .profile = "", .period_s = p.sim.dt_s,
                               .chunk_rows = 256 };
    epsil_rec_h5 *h = NULL;
    epsil_recorder *r = NULL;
    if (epsil_rec_h5_create(g_path, &meta, &h, &err) < 0 || epsil_recorder_new(256, &r, &err) < 0) {
        fprintf(stderr, "generate: %s\n", err.msg);
        return -1;
    }
    /* the run is armed at t = 0 with the manoeuvre (the controllers' shell sees one disarmed
     * cycle first: the arm edge) */
    epsil_RunControl run;
    memset(&run, 0, sizeof run);
    run.command = 1;
    snprintf(run.manoeuvre, sizeof run.manoeuvre, "%s", MANOEUVRE);
    rec_add(r, h, EPSIL_REC_RUN_CONTROL, &run);

    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_DriverCommand drv;
    memset(&drv, 0, sizeof drv);
    epsil_rigsim_sample(rig, &sens, fb);
    sens.inputs_used_mask = epsil_INPUTS_FILLED; /* cycle 0: no step */
    epsil_gateway_first_command(gw, &drv);
    drv.seq = 0;
    rec_add(r, h, EPSIL_REC_DRIVER_COMMAND, &drv);
    epsil_ActuatorCommand cmd[2];
    memset(cmd, 0, sizeof cmd);
    epsil_DriverCommand drv_next = drv;
    epsil_TieRodCommand trc_prev;
    epsil_ActuatorCommand cmd_prev_left;
    memset(&trc_prev, 0, sizeof trc_prev);
    memset(&cmd_prev_left, 0, sizeof cmd_prev_left);
    for (uint64_t k = 0; k < CYCLES; k++) {
        assert_int_equal(sens.seq, k);
        const int miss_fusion = k == MISS_FUSION, miss_right = k == MISS_RIGHT;
        rec_add(r, h, EPSIL_REC_RIG_SENSORS, &sens);
        fb[0].side = 0;
        fb[1].side = 1;
        rec_add(r, h, EPSIL_REC_ACTUATOR_FEEDBACK, &fb[0]);
        rec_add(r, h, EPSIL_REC_ACTUATOR_FEEDBACK, &fb[1]);

        epsil_RackState rack;
        epsil_TieRodCommand trc;
        memset(&rack, 0, sizeof rack);
        memset(&trc, 0, sizeof trc);
        if (!miss_fusion) {
            assert_int_equal(epsil_fusion_step(fu, &sens, &fb[0], &fb[1], &rack), 0);
            record(&rack.inputs_used_mask, &rack.arm_count, rack.input_seq, 3, (const int[]){ 1, 1, 1 },
                   (const uint64_t[]){ k, k, k });
            rack.seq = k;
            rack.t_source_ns = sens.t_source_ns;
            rec_add(r, h, EPSIL_REC_RACK_STATE, &rack);

            epsil_TieRodTarget trt;
            epsil_VehicleState veh;
            memset(&trt, 0, sizeof trt);
            memset(&veh, 0, sizeof veh);
            memset(&drv_next, 0, sizeof drv_next);
            assert_int_equal(epsil_gateway_step(gw, &rack, &trt, &veh, &drv_next), 0);
            record(&trt.inputs_used_mask, &trt.arm_count, trt.input_seq, 1, (const int[]){ 1 },
                   (const uint64_t[]){ k });
            trt.seq = veh.seq = k;
            drv_next.seq = k + 1;
            trt.t_source_ns = veh.t_source_ns = drv_next.t_source_ns = rack.t_source_ns;
            rec_add(r, h, EPSIL_REC_TIEROD_TARGET, &trt);
            rec_add(r, h, EPSIL_REC_VEHICLE_STATE, &veh);
            rec_add(r, h, EPSIL_REC_DRIVER_COMMAND, &drv_next);

            assert_int_equal(epsil_shaper_step(sh, &trt, &rack, &trc), 0);
            record(&trc.inputs_used_mask, &trc.arm_count, trc.input_seq, 2, (const int[]){ 1, 1 },
                   (const uint64_t[]){ k, k });
            rec_add(r, h, EPSIL_REC_TIEROD_COMMAND, &trc);
        }
        const epsil_ActuatorCommand *cmd_in[2] = { &cmd[0], &cmd[1] };
        for (int s = 0; s < 2; s++) {
            if (s == 1 && miss_right) {
                cmd_in[1] = NULL;   /* no right command for k: rig-sim holds the previous */
                continue;
            }
            epsil_actctl_inputs in = { .target = miss_fusion ? NULL : &trc, .rack = miss_fusion ? NULL : &rack,
                                       .fb = &fb[s], .arm = k == 0 ? 0 : 1 };
            uint64_t tgt_seq = k;
            if (s == 1 && k == LATE_RIGHT) { /* TieRodCommand[k] came after the deadline: the late one of k-1 */
                in.target = &trc_prev;
                tgt_seq = k - 1;
            }
            if (s == 0 && k == STALE_LEFT)
                in.rack = NULL;
            if (s == 0)
                cmd_prev_left = cmd[0];
            memset(&cmd[s], 0, sizeof cmd[s]);
            assert_int_equal(epsil_actctl_step(ctl[s], &in, &cmd[s]), 0);
            record(&cmd[s].inputs_used_mask, &cmd[s].arm_count, cmd[s].input_seq, 3,
                   (const int[]){ 1, in.target != NULL, in.rack != NULL }, (const uint64_t[]){ k, tgt_seq, k });
            cmd[s].side = (uint8_t)s;
            rec_add(r, h, EPSIL_REC_ACTUATOR_COMMAND, &cmd[s]);
        }
        if (!miss_fusion)
            trc_prev = trc;
        if (k == RIG_LATE) /* the left command of k came after the tick: the one of k-1 */
            cmd_in[0] = &cmd_prev_left;
        /* rig-sim uses the newest DriverCommand: for k+1, or the one before when it is missing */
        if (epsil_rigsim_step(rig, cmd_in[0], cmd_in[1], &drv_next, &sens, fb, &err) < 0) {
            fprintf(stderr, "generate: %s\n", err.msg);
            return -1;
        }
        record(&sens.inputs_used_mask, &sens.arm_count, sens.input_seq, 3,
               (const int[]){ cmd_in[0] != NULL, cmd_in[1] != NULL, 1 },
               (const uint64_t[]){ cmd_in[0] ? cmd_in[0]->seq : 0, cmd_in[1] ? cmd_in[1]->seq : 0, drv_next.seq });
        if (k % 500 == 499)
            assert_int_equal(epsil_recorder_checkpoint(r, h, &err), 0);
    }
    assert_int_equal(epsil_recorder_checkpoint(r, h, &err), 0);
    assert_int_equal(epsil_rec_h5_close(h, &err), 0);
    epsil_recorder_free(r);
    free(ini);
    epsil_chain_free(&ch);
    return 0;
}

static int cleanup(void **state)
{
    (void)state;
    if (getenv("EPSIL_REPLAY_KEEP")) /* debugging: keep the generated recording */
        print_message("recording kept: %s\n", g_path);
    else
        unlink(g_path);
    return 0;
}

static void replay_one(const char *service, uint64_t min_null_inputs, uint64_t min_cycles)
{
    epsil_error err = { 0 };
    epsil_recording *r = NULL;
    assert_int_equal(epsil_recording_load(g_path, &r, &err), 0);
    epsil_params p;
    assert_int_equal(epsil_recording_params(r, &p, &err), 0);
    epsil_replay_result res;
    int rc = epsil_replay_service(r, service, &p, NULL, &res, &err);
    if (rc < 0)
        fail_msg("%s: %s", service, err.msg);
    for (size_t i = 0; i < res.nfields; i++)
        if (res.fields[i].mismatches)
            print_message("%s: %s.%s max |diff| %g in %llu cycles\n", service, res.fields[i].topic,
                          res.fields[i].field, res.fields[i].max_abs_diff,
                          (unsigned long long)res.fields[i].mismatches);
    assert_true(res.cycles >= min_cycles);
    assert_true(res.compared >= min_cycles);
    assert_int_equal(res.mismatch_cycles, 0);
    assert_true(res.null_inputs >= min_null_inputs);
    for (size_t i = 0; i < res.nfields; i++)
        assert_true(res.fields[i].max_abs_diff == 0.0);
    epsil_recording_free(r);
}

static void test_replay_rig_sim(void **state)
{
    (void)state;
    replay_one("rig-sim", 1, CYCLES);   /* the right command of MISS_RIGHT: late, held */
}

static void test_replay_rack_fusion(void **state)
{
    (void)state;
    replay_one("rack-fusion", 0, CYCLES - 1);   /* it did not run at MISS_FUSION */
}

static void test_replay_vehicle_gateway(void **state)
{
    (void)state;
    replay_one("vehicle-gateway", 0, CYCLES - 1);
}

static void test_replay_shaper(void **state)
{
    (void)state;
    replay_one("shaper", 0, CYCLES - 1);
}

static void test_replay_controllers(void **state)
{
    (void)state;
    replay_one("actuator-controller:left", 2, CYCLES);       /* NULL target and rack at MISS_FUSION */
    replay_one("actuator-controller:right", 2, CYCLES - 1);  /* ... and no trigger at MISS_RIGHT */
}

/* A recorded output that the step does not reproduce is reported, at its cycle, with its size;
 * a tolerance above it accepts it. */
static void test_replay_detects_difference(void **state)
{
    (void)state;
    epsil_error err = { 0 };
    epsil_recording *r = NULL;
    assert_int_equal(epsil_recording_load(g_path, &r, &err), 0);
    epsil_params p;
    assert_int_equal(epsil_recording_params(r, &p, &err), 0);
    const uint64_t k = 1200;
    epsil_RackState *rack = (epsil_RackState *)epsil_recording_find(r, EPSIL_REC_RACK_STATE, 0, k);
    assert_non_null(rack);
    rack->rack_pos_m += 1e-3;
    epsil_replay_result res;
    assert_int_equal(epsil_replay_service(r, "rack-fusion", &p, NULL, &res, &err), 0);
    assert_int_equal(res.mismatch_cycles, 1);
    assert_int_equal(res.first_mismatch_seq, k);
    int seen = 0;
    for (size_t i = 0; i < res.nfields; i++) {
        if (strcmp(res.fields[i].field, "rack_pos_m") == 0) {
            seen = 1;
            assert_float_equal(res.fields[i].max_abs_diff, 1e-3, 1e-9);
            assert_int_equal(res.fields[i].mismatches, 1);
        } else {
            assert_true(res.fields[i].max_abs_diff == 0.0);
        }
    }
    assert_true(seen);
    epsil_replay_opts o = { .tolerance = 1.01e-3, .default_arm = 1 };
    assert_int_equal(epsil_replay_service(r, "rack-fusion", &p, &o, &res, &err), 0);
    assert_int_equal(res.mismatch_cycles, 0);
    epsil_recording_free(r);
}

/* Without the record (a recording made before it: the masks zeroed) the replay cannot know the
 * staged decisions: the first difference is at the staged cycle. */
static void replay_without_record(const char *service, epsil_rec_topic t, uint64_t expect_first)
{
    epsil_error err = { 0 };
    epsil_recording *r = NULL;
    assert_int_equal(epsil_recording_load(g_path, &r, &err), 0);
    epsil_params p;
    assert_int_equal(epsil_recording_params(r, &p, &err), 0);
    const epsil_rec_topic_info *ti = epsil_rec_topic_get(t);
    size_t off = 0;
    for (size_t i = 0; i < ti->n_fields; i++)
        if (strcmp(ti->fields[i].name, "inputs_used_mask") == 0)
            off = ti->fields[i].offset;
    assert_true(off > 0);
    for (size_t i = 0; i < r->n[t]; i++)
        memset((char *)epsil_recording_row(r, t, i) + off, 0, sizeof(uint32_t));
    epsil_replay_result res;
    assert_int_equal(epsil_replay_service(r, service, &p, NULL, &res, &err), 0);
    assert_true(res.mismatch_cycles > 0);
    assert_int_equal(res.first_mismatch_seq, expect_first);
    epsil_recording_free(r);
}

static void test_replay_needs_the_record(void **state)
{
    (void)state;
    replay_without_record("actuator-controller:right", EPSIL_REC_ACTUATOR_COMMAND, LATE_RIGHT);
    replay_without_record("actuator-controller:left", EPSIL_REC_ACTUATOR_COMMAND, STALE_LEFT);
    replay_without_record("rig-sim", EPSIL_REC_RIG_SENSORS, RIG_LATE + 1); /* step k's output is k+1's */
}

/* Replaying with other parameters than the recorded ones is not identical (the comparison is
 * not vacuous): rig-sim with another noise seed and a stiffer torsion bar. */
static void test_replay_other_params_differ(void **state)
{
    (void)state;
    epsil_error err = { 0 };
    epsil_recording *r = NULL;
    assert_int_equal(epsil_recording_load(g_path, &r, &err), 0);
    epsil_params p;
    assert_int_equal(epsil_recording_params(r, &p, &err), 0);
    p.sim.seed += 1;
    p.steering.k1_Nm_per_rad *= 1.5;
    epsil_replay_result res;
    assert_int_equal(epsil_replay_service(r, "rig-sim", &p, NULL, &res, &err), 0);
    assert_true(res.mismatch_cycles > 0);
    epsil_recording_free(r);
}

/* The recording joins into DESIGN.md's run format. */
static void test_recording_to_table(void **state)
{
    (void)state;
    epsil_error err = { 0 };
    epsil_run_table *t = NULL;
    assert_int_equal(epsil_recording_to_table(g_path, &t, &err), 0);
    assert_int_equal(epsil_run_validate(t, NULL, &err), 0);
    assert_int_equal(t->nrows, CYCLES);
    static const char *const optional[] = { "tierod_perp_left_N", "tierod_perp_right_N", "force_target_left_N",
                                            "force_target_right_N", "current_left_A", "current_right_A",
                                            "act_pos_left_m", "act_pos_right_m", "lat_acc_mps2" };
    for (size_t i = 0; i < sizeof optional / sizeof optional[0]; i++)
        assert_true(epsil_run_table_find(t, optional[i]) >= 0);
    assert_string_equal(epsil_run_table_meta(t, "missing_cycles.tierod_force_right_N"), "0");
    assert_string_equal(epsil_run_table_meta(t, "missing_cycles.rack_pos_m"), "1");
    assert_string_equal(epsil_run_table_meta(t, "missing_cycles.force_target_right_N"), "1");
    assert_string_equal(epsil_run_table_meta(t, "manoeuvre"), MANOEUVRE);
    epsil_run_table_free(t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_replay_rig_sim),
        cmocka_unit_test(test_replay_rack_fusion),
        cmocka_unit_test(test_replay_vehicle_gateway),
        cmocka_unit_test(test_replay_shaper),
        cmocka_unit_test(test_replay_controllers),
        cmocka_unit_test(test_replay_detects_difference),
        cmocka_unit_test(test_replay_needs_the_record),
        cmocka_unit_test(test_replay_other_params_differ),
        cmocka_unit_test(test_recording_to_table),
    };
    return cmocka_run_group_tests(tests, generate, cleanup);
}
