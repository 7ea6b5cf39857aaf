/* io/recording + epsil export: a synthetic recorder file (known values per cycle) joins on
 * seq into DESIGN.md's run format; a lost sample holds the previous value and is counted; a
 * missing required topic is an error naming it. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <hdf5.h>

#include "io/recording.h"
#include "io/recording_h5.h"
#include "io/runfile.h"
#include "recorder/recorder.h"
#include "tools/epsil.h"

#define K0 10u
#define K1 109u
#define LOST_RIGHT 50u

static double val(uint64_t k, double scale) { return scale * sin(0.01 * (double)k) + 0.001 * scale; }

static void add(epsil_recorder *r, epsil_rec_h5 *h, epsil_rec_topic t, const void *s)
{
    int full = epsil_recorder_add(r, t, s);
    assert_true(full >= 0);
    if (full) {
        size_t n;
        const void *rows = epsil_recorder_rows(r, t, &n);
        assert_int_equal(epsil_rec_h5_append(h, t, rows, n, NULL), 0);
        epsil_recorder_clear(r, t);
    }
}

static void write_synthetic(const char *path, int with_rack, int with_rig)
{
    epsil_rec_h5_meta meta = { .config_ini = "[sim]\n", .build_rev = "test", .source = "test", .period_s = 0.001 };
    epsil_rec_h5 *h = NULL;
    epsil_recorder *r = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_rec_h5_create(path, &meta, &h, &err), 0);
    assert_int_equal(epsil_recorder_new(32, &r, &err), 0);
    for (uint64_t k = K0; k <= K1; k++) {
        epsil_RigSensors s = { .seq = k, .sw_angle_rad = val(k, 1.0), .sw_torque_Nm = val(k, 3.0),
                               .rack_pos_laser_m = val(k, 0.05), .vehicle_speed_mps = 20.0 };
        if (with_rig)
            add(r, h, EPSIL_REC_RIG_SENSORS, &s);
        epsil_RackState rs = { .seq = k, .rack_pos_m = val(k, 0.04) };
        if (with_rack)
            add(r, h, EPSIL_REC_RACK_STATE, &rs);
        for (uint8_t side = 0; side < 2; side++) {
            double sg = side ? -1.0 : 1.0;
            epsil_ActuatorFeedback fb = { .side = side, .seq = k, .rod_pos_m = sg * val(k, 0.02),
                                          .loadcell_force_N = sg * val(k, 1000.0), .current_A = sg * val(k, 2.0),
                                          .tierod_perp_N = val(k, 100.0) };
            if (!(side == 1 && k == LOST_RIGHT))
                add(r, h, EPSIL_REC_ACTUATOR_FEEDBACK, &fb);
            epsil_ActuatorCommand c = { .side = side, .seq = k, .force_target_N = sg * val(k, 900.0) };
            add(r, h, EPSIL_REC_ACTUATOR_COMMAND, &c);
        }
        epsil_VehicleState v = { .seq = k, .lat_acc_mps2 = val(k, 4.0) };
        add(r, h, EPSIL_REC_VEHICLE_STATE, &v);
    }
    assert_int_equal(epsil_recorder_checkpoint(r, h, &err), 0);
    assert_int_equal(epsil_rec_h5_close(h, &err), 0);
    epsil_recorder_free(r);
}

static void temp_path(char *buf, size_t len, const char *tag)
{
    snprintf(buf, len, "/tmp/test_recording_%s_XXXXXX", tag);
    int fd = mkstemp(buf);
    assert_true(fd >= 0);
    close(fd);
}

static void test_export_columns(void **state)
{
    (void)state;
    char h5[64], csv[80];
    temp_path(h5, sizeof h5, "h5");
    snprintf(csv, sizeof csv, "%s.csv", h5);
    write_synthetic(h5, 1, 1);
    char *argv[] = { "export", h5, "--csv", csv, NULL };
    assert_int_equal(epsil_cmd_export(4, argv), 0);

    epsil_run_table *t = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_run_read_csv(csv, &t, &err), 0);
    assert_int_equal(epsil_run_validate(t, NULL, &err), 0);   /* the required DESIGN columns */
    static const char *const cols[] = { "t_s", "sw_angle_rad", "sw_torque_Nm", "rack_pos_m", "tierod_force_left_N",
                                        "tierod_force_right_N", "vehicle_speed_mps", "tierod_perp_left_N",
                                        "tierod_perp_right_N", "force_target_left_N", "force_target_right_N",
                                        "current_left_A", "current_right_A", "act_pos_left_m", "act_pos_right_m",
                                        "lat_acc_mps2" };
    assert_int_equal(t->ncols, sizeof cols / sizeof cols[0]);
    for (size_t c = 0; c < t->ncols; c++)
        assert_string_equal(t->names[c], cols[c]);
    assert_int_equal(t->nrows, K1 - K0 + 1);
    const double *ts = epsil_run_table_column(t, "t_s");
    const double *sw = epsil_run_table_column(t, "sw_angle_rad");
    const double *rack = epsil_run_table_column(t, "rack_pos_m");
    const double *fr = epsil_run_table_column(t, "tierod_force_right_N");
    const double *tg = epsil_run_table_column(t, "force_target_left_N");
    const double *la = epsil_run_table_column(t, "lat_acc_mps2");
    for (uint64_t k = K0; k <= K1; k++) {
        size_t i = (size_t)(k - K0);
        assert_float_equal(ts[i], (double)k * 0.001, 1e-12);         /* t_s = k * 1 ms */
        assert_float_equal(sw[i], val(k, 1.0), 1e-8);
        assert_float_equal(rack[i], val(k, 0.04), 1e-9);              /* the fused one, not the laser */
        assert_float_equal(tg[i], val(k, 900.0), 1e-5);
        assert_float_equal(la[i], val(k, 4.0), 1e-7);
        uint64_t kr = k == LOST_RIGHT ? k - 1 : k;                    /* lost: previous value held */
        assert_float_equal(fr[i], -val(kr, 1000.0), 1e-5);
    }
    assert_string_equal(epsil_run_table_meta(t, "missing_cycles.tierod_force_right_N"), "1");
    assert_string_equal(epsil_run_table_meta(t, "missing_cycles.tierod_force_left_N"), "0");
    assert_string_equal(epsil_run_table_meta(t, "seq_gaps_total"), "1");
    assert_string_equal(epsil_run_table_meta(t, "seq0"), "10");   /* from the sidecar */
    epsil_run_table_free(t);
    /* plain: the first line is the header (no '#'), no '#' line anywhere; the sidecar is ours */
    FILE *f = fopen(csv, "r");
    char line[4096];
    assert_non_null(fgets(line, sizeof line, f));
    assert_true(strncmp(line, "t_s,sw_angle_rad,", 17) == 0);
    int hashes = 0;
    while (fgets(line, sizeof line, f))
        hashes += line[0] == '#';
    fclose(f);
    assert_int_equal(hashes, 0);
    char side[96];
    assert_int_equal(epsil_run_sidecar_path(csv, side, sizeof side, NULL), 0);
    assert_non_null(strstr(side, ".json"));
    f = fopen(side, "r");
    assert_non_null(f);
    char js[65536];
    size_t nj = fread(js, 1, sizeof js - 1, f);
    js[nj] = 0;
    fclose(f);
    assert_non_null(strstr(js, "\"epsil-run-meta/1\""));
    assert_non_null(strstr(js, "\"missing_cycles.tierod_force_right_N\""));
    assert_non_null(strstr(js, "\"tierod_force_left_N\""));
    /* --comments: the old form, '# key=value' lines first, read without a sidecar */
    unlink(side);
    char *argv2[] = { "export", h5, "--csv", csv, "--comments", NULL };
    assert_int_equal(epsil_cmd_export(5, argv2), 0);
    f = fopen(csv, "r");
    assert_non_null(fgets(line, sizeof line, f));
    fclose(f);
    assert_int_equal(line[0], '#');
    assert_int_equal(access(side, F_OK) != 0, 1);
    assert_int_equal(epsil_run_read_csv(csv, &t, &err), 0);
    assert_string_equal(epsil_run_table_meta(t, "missing_cycles.tierod_force_right_N"), "1");
    epsil_run_table_free(t);
    unlink(csv);
    unlink(h5);
}

static void test_fallbacks_and_errors(void **state)
{
    (void)state;
    char h5[64];
    temp_path(h5, sizeof h5, "norack");
    write_synthetic(h5, 0, 1);
    epsil_run_table *t = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_recording_to_table(h5, &t, &err), 0);
    const double *rack = epsil_run_table_column(t, "rack_pos_m");
    assert_float_equal(rack[0], val(K0, 0.05), 1e-12);   /* no RackState: the rack laser */
    epsil_run_table_free(t);
    unlink(h5);

    temp_path(h5, sizeof h5, "norig");
    write_synthetic(h5, 1, 0);
    epsil_error err2 = { 0 };
    assert_true(epsil_recording_to_table(h5, &t, &err2) < 0);
    assert_non_null(strstr(err2.msg, "RigSensors"));
    assert_non_null(strstr(err2.msg, "sw_angle_rad"));
    unlink(h5);

    /* not a recorder file */
    char csv[64];
    temp_path(csv, sizeof csv, "csv");
    FILE *f = fopen(csv, "w");
    fputs("t_s,x\n0,1\n", f);
    fclose(f);
    epsil_error err3 = { 0 };
    assert_true(epsil_recording_to_table(csv, &t, &err3) < 0);
    assert_non_null(strstr(err3.msg, csv));
    assert_int_equal(epsil_recording_is_recorder_file(csv), 0);
    unlink(csv);
    char *argv[] = { "export", "/nonexistent.h5", "--csv", "/tmp/x.csv", NULL };
    assert_int_equal(epsil_cmd_export(4, argv), 1);
    char *argv2[] = { "export", "/nonexistent.h5", NULL };
    assert_int_equal(epsil_cmd_export(2, argv2), 2);
}

/* epsil_run_read takes a recorder file directly (analyze, diagnose, metrics, replay): the same
 * table as the export, every cycle, the required columns; the lost right-side sample is held and
 * counted (missing_cycles) */
static void test_run_read_recording(void **state)
{
    (void)state;
    char h5[64];
    temp_path(h5, sizeof h5, "rd");
    write_synthetic(h5, 1, 1);
    epsil_run_table *t = NULL;
    epsil_error err = { 0 };
    if (epsil_run_read(h5, &t, &err) < 0)
        fail_msg("%s", err.msg);
    assert_int_equal(t->nrows, K1 - K0 + 1);
    assert_int_equal(epsil_run_validate(t, NULL, &err), 0);
    const double *f = epsil_run_table_column(t, "tierod_force_left_N");
    assert_non_null(f);
    assert_true(fabs(f[5] - val(K0 + 5, 1000.0)) < 1e-9);
    assert_string_equal(epsil_run_table_meta(t, "duplicates_total"), "0");
    epsil_run_table_free(t);
    unlink(h5);
}

/* ---- the recording's meaning: typed parameters, receive times, UTC anchor, events, flat status */

static hsize_t ds_rows(hid_t f, const char *name)
{
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    assert_true(d >= 0);
    hid_t sp = H5Dget_space(d);
    hsize_t n = 0;
    H5Sget_simple_extent_dims(sp, &n, NULL);
    H5Sclose(sp);
    H5Dclose(d);
    return n;
}

static double attr_double(hid_t obj, const char *name)
{
    double v = NAN;
    hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
    assert_true(a >= 0);
    assert_true(H5Aread(a, H5T_NATIVE_DOUBLE, &v) >= 0);
    H5Aclose(a);
    return v;
}

static void attr_str(hid_t obj, const char *name, char *out, size_t len)
{
    hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
    assert_true(a >= 0);
    hid_t ty = H5Tcopy(H5T_C_S1);
    H5Tset_size(ty, len);
    assert_true(H5Aread(a, ty, out) >= 0);
    out[len - 1] = 0;
    H5Tclose(ty);
    H5Aclose(a);
}

/* column `member` (a string of 32) of a compound dataset */
static void read_strings(hid_t f, const char *ds, const char *member, char (*out)[32], size_t n)
{
    hid_t d = H5Dopen2(f, ds, H5P_DEFAULT);
    hid_t s = H5Tcopy(H5T_C_S1);
    H5Tset_size(s, 32);
    hid_t m = H5Tcreate(H5T_COMPOUND, 32);
    H5Tinsert(m, member, 0, s);
    char (*buf)[32] = calloc(n, 32);
    assert_true(H5Dread(d, m, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) >= 0);
    memcpy(out, buf, n * 32);
    free(buf);
    H5Tclose(m);
    H5Tclose(s);
    H5Dclose(d);
}

static void status(epsil_recorder *r, const char *svc, uint8_t inst, uint64_t seq, uint8_t state, uint64_t rej)
{
    epsil_ServiceStatus st;
    memset(&st, 0, sizeof st);
    snprintf(st.service, sizeof st.service, "%s", svc);
    st.instance = inst;
    st.seq = seq;
    st.t_source_ns = (int64_t)seq * 1000000000LL;
    st.cycles = seq * 1000;
    st.state = state;
    st.n_inputs = 2;
    snprintf(st.inputs[0].topic, sizeof st.inputs[0].topic, "TieRodCommand");
    snprintf(st.inputs[1].topic, sizeof st.inputs[1].topic, "ActuatorFeedback");
    st.inputs[1].rejected = rej;
    assert_true(epsil_recorder_add_rx(r, EPSIL_REC_SERVICE_STATUS, &st, st.t_source_ns + 5) >= 0);
}

static void test_recording_meaning(void **state)
{
    (void)state;
    char h5[64];
    temp_path(h5, sizeof h5, "mean");
    epsil_rec_h5_meta meta = { .config_ini = "[sim]\ndt_s = 0.001\nmanoeuvre = weave60 ; a comment\n[assist]\n"
                                             "Tmax_Nm = 60\n",
                               .build_rev = "test", .source = "test", .period_s = 0.001,
                               .command_line = "epsil-recorder --out x.h5" };
    epsil_rec_h5 *h = NULL;
    epsil_recorder *r = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_rec_h5_create(h5, &meta, &h, &err), 0);
    assert_int_equal(epsil_recorder_new(8, &r, &err), 0);
    assert_int_equal(epsil_rec_h5_anchor(h, 1700000000123456789LL, 5000000000LL, &err), 0);
    epsil_RunControl arm = { .seq = 1, .t_source_ns = 1, .command = 1, .duration_s = 10.0 };
    snprintf(arm.manoeuvre, sizeof arm.manoeuvre, "weave60");
    assert_true(epsil_recorder_add_rx(r, EPSIL_REC_RUN_CONTROL, &arm, 2) >= 0);
    for (uint64_t k = 1; k <= 20; k++) {   /* 20 rows over blocks of 8: flushed on the way */
        epsil_RigSensors s = { .seq = k };
        if (epsil_recorder_add_rx(r, EPSIL_REC_RIG_SENSORS, &s, 1000 + (int64_t)k) == 1)
            assert_int_equal(epsil_recorder_flush_topic(r, h, EPSIL_REC_RIG_SENSORS, &err), 0);
    }
    /* right controller: 0 -> 10 (state), 10 -> 0 with ActuatorFeedback rejections growing (trip) */
    status(r, "actuator-controller", 1, 1, 0, 0);
    status(r, "actuator-controller", 1, 2, 10, 0);
    status(r, "actuator-controller", 1, 3, 0, 7);
    assert_int_equal(epsil_recorder_checkpoint(r, h, &err), 0);
    assert_int_equal(epsil_rec_h5_close(h, &err), 0);
    epsil_recorder_free(r);

    hid_t f = H5Fopen(h5, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);
    /* typed parameters, with unit and section */
    hid_t g = H5Gopen2(f, "/params/sim", H5P_DEFAULT);
    assert_true(g >= 0);
    assert_true(attr_double(g, "dt_s") == 0.001);
    char buf[64];
    attr_str(g, "unit.dt_s", buf, sizeof buf);
    assert_string_equal(buf, "s");
    attr_str(g, "manoeuvre", buf, sizeof buf);
    assert_string_equal(buf, "weave60");
    H5Gclose(g);
    g = H5Gopen2(f, "/params/assist", H5P_DEFAULT);
    assert_true(attr_double(g, "Tmax_Nm") == 60.0);
    H5Gclose(g);
    /* root: manoeuvre, command line, the UTC anchor */
    attr_str(f, "manoeuvre", buf, sizeof buf);
    assert_string_equal(buf, "weave60");
    attr_str(f, "command_line", buf, sizeof buf);
    assert_string_equal(buf, "epsil-recorder --out x.h5");
    attr_str(f, "anchor_utc", buf, sizeof buf);
    assert_string_equal(buf, "2023-11-14T22:13:20.123456789Z");   /* date -u -d @1700000000 */
    /* a receive time per row, in row order */
    assert_int_equal(ds_rows(f, "/RigSensors"), 20);
    assert_int_equal(ds_rows(f, "/t_receive_ns/RigSensors"), 20);
    int64_t rx[20];
    hid_t d = H5Dopen2(f, "/t_receive_ns/RigSensors", H5P_DEFAULT);
    assert_true(H5Dread(d, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, rx) >= 0);
    H5Dclose(d);
    for (int k = 0; k < 20; k++)
        assert_int_equal(rx[k], 1001 + k);
    /* ServiceStatus flat: one row per (sample, input) */
    assert_int_equal(ds_rows(f, "/ServiceStatus_inputs"), 3 * 2);
    char topics[6][32];
    read_strings(f, "/ServiceStatus_inputs", "input_topic", topics, 6);
    assert_string_equal(topics[1], "ActuatorFeedback");
    /* events: arm, the state change, the trip naming the input */
    assert_int_equal(ds_rows(f, "/events"), 3);
    char kinds[3][32], inputs[3][32];
    read_strings(f, "/events", "kind", kinds, 3);
    read_strings(f, "/events", "input", inputs, 3);
    assert_string_equal(kinds[0], "arm");
    assert_string_equal(kinds[1], "state");
    assert_string_equal(kinds[2], "trip");
    assert_string_equal(inputs[2], "ActuatorFeedback");
    H5Fclose(f);
    unlink(h5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_export_columns),
        cmocka_unit_test(test_run_read_recording),
        cmocka_unit_test(test_recording_meaning),
        cmocka_unit_test(test_fallbacks_and_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
