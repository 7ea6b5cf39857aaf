/* epsil export --mcap: a synthetic recording (receive times, UTC anchor) written as MCAP, checked
 * in C where it is pure (CRC-32 check value, magic at both ends, the footer's summary CRC), then
 * read by an independent reader, the official @mcap/core under node (tests/unit/mcap_check.cjs):
 * summary, statistics, chunk indexes, messages per channel = rows per topic, one message of each
 * channel decoded as JSON with its schema's members. @mcap/core is installed with
 * `npm install --prefix BUILD/node_mcap` on the first run (skip, 77, only when neither it nor
 * npm's registry is reachable).
 *   test_mcap CHECK.cjs NODE_PREFIX */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "io/mcap.h"
#include "io/recording_h5.h"
#include "recorder/recorder.h"
#include "tools/epsil.h"

static const char *check_script, *node_prefix;
static int node_ready;   /* 1 ok, 0 not tried, -1 unavailable */

#define NRIG 700
#define NFB 1300

static void write_recording(const char *path)
{
    epsil_rec_h5_meta meta = { .config_ini = "[sim]\ndt_s = 0.001\n", .build_rev = "test", .source = "test",
                               .period_s = 0.001 };
    epsil_rec_h5 *h = NULL;
    epsil_recorder *r = NULL;
    epsil_error err = { 0 };
    assert_int_equal(epsil_rec_h5_create(path, &meta, &h, &err), 0);
    assert_int_equal(epsil_recorder_new(256, &r, &err), 0);
    assert_int_equal(epsil_rec_h5_anchor(h, 1700000000000000000LL, 1000000000LL, &err), 0);
    for (uint64_t k = 0; k < NFB; k++) {
        const int64_t ts = 1000000000LL + (int64_t)k * 1000000LL;
        if (k < NRIG) {
            epsil_RigSensors s = { .seq = k, .t_source_ns = ts, .sw_angle_rad = 0.001 * (double)k };
            if (epsil_recorder_add_rx(r, EPSIL_REC_RIG_SENSORS, &s, ts + 30000) == 1)
                assert_int_equal(epsil_recorder_flush_topic(r, h, EPSIL_REC_RIG_SENSORS, &err), 0);
        }
        epsil_ActuatorFeedback fb = { .side = (uint8_t)(k & 1), .seq = k / 2, .t_source_ns = ts, .current_A = 1.5 };
        if (epsil_recorder_add_rx(r, EPSIL_REC_ACTUATOR_FEEDBACK, &fb, ts + 20000) == 1)
            assert_int_equal(epsil_recorder_flush_topic(r, h, EPSIL_REC_ACTUATOR_FEEDBACK, &err), 0);
    }
    epsil_ServiceStatus st;
    memset(&st, 0, sizeof st);
    snprintf(st.service, sizeof st.service, "rig-sim");
    st.n_inputs = 1;
    snprintf(st.inputs[0].topic, sizeof st.inputs[0].topic, "ActuatorCommand");
    assert_true(epsil_recorder_add_rx(r, EPSIL_REC_SERVICE_STATUS, &st, 1500000000LL) >= 0);
    assert_int_equal(epsil_recorder_checkpoint(r, h, &err), 0);
    assert_int_equal(epsil_rec_h5_close(h, &err), 0);
    epsil_recorder_free(r);
}

static unsigned char *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    *n = (size_t)ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *b = malloc(*n);
    assert_int_equal(fread(b, 1, *n, f), *n);
    fclose(f);
    return b;
}

static uint64_t le64(const unsigned char *p)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++)
        v |= (uint64_t)p[i] << (8 * i);
    return v;
}

static void test_crc32(void **state)
{
    (void)state;
    /* the CRC-32 check value of the catalogue of parametrised CRCs: "123456789" -> 0xCBF43926 */
    assert_int_equal(epsil_crc32(0, "123456789", 9), 0xCBF43926u);
    /* incremental = whole */
    assert_int_equal(epsil_crc32(epsil_crc32(0, "1234", 4), "56789", 5), 0xCBF43926u);
}

static int ensure_node(void)
{
    if (node_ready)
        return node_ready;
    char cmd[1400];
    snprintf(cmd, sizeof cmd, "test -f '%s/node_modules/@mcap/core/package.json'", node_prefix);
    if (system(cmd) != 0) {
        snprintf(cmd, sizeof cmd, "command -v node >/dev/null && command -v npm >/dev/null && "
                 "npm install --silent --no-audit --no-fund --prefix '%s' @mcap/core >/dev/null 2>&1", node_prefix);
        print_message("installing @mcap/core into %s/node_modules\n", node_prefix);
        if (system(cmd) != 0)
            return node_ready = -1;
    }
    return node_ready = 1;
}

static void test_export_mcap(void **state)
{
    (void)state;
    char h5[] = "/tmp/test_mcap_XXXXXX";
    int fd = mkstemp(h5);
    assert_true(fd >= 0);
    close(fd);
    char out[64];
    snprintf(out, sizeof out, "%s.mcap", h5);
    write_recording(h5);
    char *argv[] = { "export", h5, "--mcap", out, NULL };
    assert_int_equal(epsil_cmd_export(4, argv), 0);

    size_t n;
    unsigned char *b = slurp(out, &n);
    static const unsigned char magic[8] = { 0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n' };
    assert_true(n > 64);
    assert_memory_equal(b, magic, 8);
    assert_memory_equal(b + n - 8, magic, 8);
    /* footer: opcode 0x02, length 20, summary_start, summary_offset_start, summary_crc */
    const unsigned char *ft = b + n - 8 - 29;
    assert_int_equal(ft[0], 0x02);
    assert_int_equal(le64(ft + 1), 20);
    uint64_t summary_start = le64(ft + 9);
    assert_true(summary_start > 8 && summary_start < n);
    uint32_t crc = (uint32_t)ft[25] | (uint32_t)ft[26] << 8 | (uint32_t)ft[27] << 16 | (uint32_t)ft[28] << 24;
    assert_int_equal(epsil_crc32(0, b + summary_start, (size_t)(ft + 25 - (b + summary_start))), crc);
    free(b);

    if (ensure_node() < 0) {
        print_message("skip: node/npm or @mcap/core unavailable: the independent reader did not run\n");
        unlink(h5);
        unlink(out);
        skip();
    }
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "node '%s' '%s' '%s' RigSensors=%d ActuatorFeedback=%d ServiceStatus=1", check_script,
             node_prefix, out, NRIG, NFB);
    int rc = system(cmd);
    assert_int_equal(rc, 0);
    unlink(h5);
    unlink(out);
}

int main(int argc, char **argv)
{
    check_script = argc > 1 ? argv[1] : "tests/unit/mcap_check.cjs";
    node_prefix = argc > 2 ? argv[2] : "build/node_mcap";
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc32),
        cmocka_unit_test(test_export_mcap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
