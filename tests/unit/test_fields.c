/* The generated field tables (epsil_fields.h, idl/gen_fields.py) against what they describe:
 * sizes and offsets of hand-picked members as the C compiler lays out idlc's structs; every
 * member of every struct of the IDL files once, in order (a second, naive reading of the IDL files
 * here); the topics in the cycle's order, as the DDS topic table numbers them; units and keys
 * from the names; and the sample checks over the tables keeping the rules of the hand-written
 * checks they replace (every double of a control topic finite, the side key 0..1). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dds/endpoint.h"
#include "epsil_control.h"
#include "epsil_fields.h"
#include "epsil_health.h"
#include "epsil_rig.h"
#include "epsil_vehicle.h"

static const epsil_field *field(const char *type, const char *member)
{
    const epsil_type_info *t = epsil_idl_type_find(type);
    if (!t)
        fail_msg("no type %s", type);
    const epsil_field *f = epsil_idl_field_find(t, member);
    if (!f)
        fail_msg("no member %s.%s", type, member);
    return f;
}

#define EXPECT_MEMBER(T, m, kind_)                                                                  \
    do {                                                                                           \
        const epsil_field *f_ = field(#T, #m);                                                     \
        assert_int_equal(f_->offset, offsetof(epsil_##T, m));                                      \
        assert_int_equal(f_->size * f_->count, sizeof(((epsil_##T *)0)->m));                       \
        assert_int_equal(f_->kind, kind_);                                                         \
    } while (0)

static void test_layout(void **state)
{
    (void)state;
    static const struct { const char *name; size_t size; } sizes[] = {
        { "RigSensors", sizeof(epsil_RigSensors) },       { "ActuatorFeedback", sizeof(epsil_ActuatorFeedback) },
        { "ActuatorCommand", sizeof(epsil_ActuatorCommand) }, { "RackState", sizeof(epsil_RackState) },
        { "TieRodTarget", sizeof(epsil_TieRodTarget) },   { "TieRodCommand", sizeof(epsil_TieRodCommand) },
        { "DriverCommand", sizeof(epsil_DriverCommand) }, { "VehicleState", sizeof(epsil_VehicleState) },
        { "RunControl", sizeof(epsil_RunControl) },       { "InputStatus", sizeof(epsil_InputStatus) },
        { "ServiceStatus", sizeof(epsil_ServiceStatus) },
    };
    assert_int_equal(EPSIL_IDL_NTYPES, sizeof sizes / sizeof sizes[0]);
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
        const epsil_type_info *t = epsil_idl_type_find(sizes[i].name);
        assert_non_null(t);
        assert_int_equal(t->size, sizes[i].size);
    }
    EXPECT_MEMBER(RigSensors, seq, EPSIL_FIELD_U64);
    EXPECT_MEMBER(RigSensors, rack_pos_laser_m, EPSIL_FIELD_F64);
    EXPECT_MEMBER(ActuatorFeedback, side, EPSIL_FIELD_U8);
    EXPECT_MEMBER(ActuatorFeedback, seq, EPSIL_FIELD_U64);   /* after the octet key: padded to 8 */
    EXPECT_MEMBER(ActuatorFeedback, drive_fault, EPSIL_FIELD_U8);
    EXPECT_MEMBER(ActuatorCommand, fsm_state, EPSIL_FIELD_U8);
    EXPECT_MEMBER(ActuatorCommand, misses, EPSIL_FIELD_U32);
    EXPECT_MEMBER(RackState, t_source_ns, EPSIL_FIELD_I64);
    EXPECT_MEMBER(RackState, vehicle_speed_mps, EPSIL_FIELD_F64);
    EXPECT_MEMBER(TieRodTarget, lat_acc_mps2, EPSIL_FIELD_F64);
    EXPECT_MEMBER(TieRodCommand, shaper_active, EPSIL_FIELD_U8);
    EXPECT_MEMBER(TieRodCommand, model_sw_torque_Nm, EPSIL_FIELD_F64);   /* after the octet */
    EXPECT_MEMBER(DriverCommand, sw_acc_rad_per_s2, EPSIL_FIELD_F64);
    EXPECT_MEMBER(VehicleState, road_wheel_angle_rad, EPSIL_FIELD_F64);
    EXPECT_MEMBER(RunControl, manoeuvre, EPSIL_FIELD_STR);
    EXPECT_MEMBER(RunControl, duration_s, EPSIL_FIELD_F64);
    EXPECT_MEMBER(InputStatus, topic, EPSIL_FIELD_STR);
    EXPECT_MEMBER(InputStatus, hop_max_us, EPSIL_FIELD_F64);
    EXPECT_MEMBER(ServiceStatus, service, EPSIL_FIELD_STR);
    EXPECT_MEMBER(ServiceStatus, instance, EPSIL_FIELD_U8);
    EXPECT_MEMBER(ServiceStatus, inputs, EPSIL_FIELD_STRUCT);
    EXPECT_MEMBER(ServiceStatus, uptime_s, EPSIL_FIELD_F64);
    /* strings: string<N> is char[N+1]; the nested array: its element and length */
    assert_int_equal(field("RunControl", "manoeuvre")->size, 64);
    assert_string_equal(field("RunControl", "manoeuvre")->ctype, "char[64]");
    assert_int_equal(field("ServiceStatus", "service")->size, 32);
    const epsil_field *in = field("ServiceStatus", "inputs");
    assert_int_equal(in->count, epsil_STATUS_MAX_INPUTS);
    assert_int_equal(in->size, sizeof(epsil_InputStatus));
    assert_string_equal(in->ctype, "epsil_InputStatus");
    assert_ptr_equal(in->sub, epsil_idl_type_find("InputStatus")->fields);
    assert_int_equal(in->n_sub, epsil_idl_type_find("InputStatus")->n_fields);
    assert_string_equal(field("ActuatorCommand", "misses")->ctype, "uint32_t");
    assert_string_equal(field("VehicleState", "x_m")->ctype, "double");
}

/* ---- a second reading of the IDL files ---------------------------------------------------- */

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        fail_msg("cannot open %s", path);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = calloc((size_t)n + 1, 1);
    assert_non_null(s);
    assert_int_equal(fread(s, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    for (char *c = strstr(s, "//"); c; c = strstr(c, "//")) /* line comments out */
        while (*c && *c != '\n')
            *c++ = ' ';
    return s;
}

/* The member name of one declaration "[@key] TYPE NAME[N]" (text without its ';'). */
static void member_name(const char *decl, size_t len, char *out, size_t outlen)
{
    size_t end = len;
    const char *br = memchr(decl, '[', len);
    if (br)
        end = (size_t)(br - decl);
    while (end > 0 && isspace((unsigned char)decl[end - 1]))
        end--;
    size_t start = end;
    while (start > 0 && (isalnum((unsigned char)decl[start - 1]) || decl[start - 1] == '_'))
        start--;
    snprintf(out, outlen, "%.*s", (int)(end - start), decl + start);
}

/* Every struct of one IDL file: its members, in order, against the generated table. */
static int check_file(const char *path)
{
    char *s = slurp(path);
    int structs = 0;
    for (char *p = strstr(s, "struct "); p; p = strstr(p, "struct ")) {
        char name[64];
        assert_int_equal(sscanf(p, "struct %63[A-Za-z0-9_]", name), 1);
        char *body = strchr(p, '{'), *end = strstr(p, "};");
        assert_non_null(body);
        assert_non_null(end);
        const epsil_type_info *t = epsil_idl_type_find(name);
        if (!t)
            fail_msg("%s: struct %s is not in the generated tables", path, name);
        size_t k = 0;
        for (char *d = body + 1; d < end;) {
            char *semi = memchr(d, ';', (size_t)(end - d));
            if (!semi)
                break;
            char member[64];
            member_name(d, (size_t)(semi - d), member, sizeof member);
            if (k >= t->n_fields)
                fail_msg("%s: %s.%s is not in the table", path, name, member);
            if (strcmp(t->fields[k].name, member) != 0)
                fail_msg("%s: member %zu of %s is %s, the table has %s", path, k, name, member, t->fields[k].name);
            for (size_t j = 0; j < t->n_fields; j++) /* once */
                if (j != k && strcmp(t->fields[j].name, member) == 0)
                    fail_msg("%s: %s.%s twice in the table", path, name, member);
            k++;
            d = semi + 1;
        }
        if (k != t->n_fields)
            fail_msg("%s: %s has %zu members, the table %zu", path, name, k, t->n_fields);
        structs++;
        p = end;
    }
    free(s);
    return structs;
}

static void test_every_idl_member_once(void **state)
{
    (void)state;
    const char *root = getenv("EPSIL_SOURCE_ROOT");
    if (!root)
        root = EPSIL_SOURCE_ROOT;
    static const char *const files[] = { "epsil_rig.idl", "epsil_control.idl", "epsil_vehicle.idl",
                                         "epsil_health.idl" };
    int structs = 0;
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/idl/%s", root, files[i]);
        structs += check_file(path);
    }
    assert_int_equal(structs, EPSIL_IDL_NTYPES);
}

/* ---- topics, units, keys ------------------------------------------------------------------ */

static void test_topics_in_cycle_order(void **state)
{
    (void)state;
    static const char *const cycle[] = { "RigSensors", "ActuatorFeedback", "ActuatorCommand", "RackState",
                                         "TieRodTarget", "TieRodCommand", "DriverCommand", "VehicleState",
                                         "RunControl", "ServiceStatus" };
    assert_int_equal(EPSIL_IDL_NTOPICS, sizeof cycle / sizeof cycle[0]);
    for (int t = 0; t < EPSIL_IDL_NTOPICS; t++) {
        assert_string_equal(epsil_idl_topic(t)->name, cycle[t]);
        assert_int_equal(epsil_idl_topic_find(cycle[t]), t);
        assert_string_equal(epsil_topic_get((epsil_topic_id)t)->name, cycle[t]);
        assert_int_equal(epsil_topic_get((epsil_topic_id)t)->size, epsil_idl_topic(t)->size);
        assert_int_equal(epsil_idl_topic(t)->seq_offset, epsil_topic_get((epsil_topic_id)t)->seq_offset);
        assert_int_equal(epsil_idl_topic(t)->t_source_offset, epsil_topic_get((epsil_topic_id)t)->t_source_offset);
    }
    assert_null(epsil_idl_topic(EPSIL_IDL_NTOPICS));
    assert_int_equal(epsil_idl_topic_find("InputStatus"), -1);   /* nested only, not a topic */
    assert_int_equal(epsil_idl_type_find("InputStatus")->seq_offset, EPSIL_FIELD_NONE);
}

static void test_units_and_keys(void **state)
{
    (void)state;
    assert_string_equal(field("RigSensors", "sw_torque_Nm")->unit, "N.m");
    assert_string_equal(field("RackState", "rack_acc_mps2")->unit, "m/s^2");
    assert_string_equal(field("RackState", "rack_vel_mps")->unit, "m/s");
    assert_string_equal(field("DriverCommand", "sw_rate_rad_per_s")->unit, "rad/s");
    assert_string_equal(field("DriverCommand", "sw_acc_rad_per_s2")->unit, "rad/s^2");
    assert_string_equal(field("ActuatorFeedback", "current_A")->unit, "A");
    assert_string_equal(field("ActuatorFeedback", "loadcell_force_N")->unit, "N");
    assert_string_equal(field("VehicleState", "yaw_rad")->unit, "rad");
    assert_string_equal(field("VehicleState", "x_m")->unit, "m");
    assert_string_equal(field("ServiceStatus", "t_source_ns")->unit, "ns");
    assert_string_equal(field("ServiceStatus", "rss_MB")->unit, "MB");
    assert_string_equal(field("ServiceStatus", "uptime_s")->unit, "s");
    assert_string_equal(field("ServiceStatus", "cpu_us_per_cycle")->unit, "1");
    assert_string_equal(field("InputStatus", "latency_p50_us")->unit, "us");
    assert_string_equal(field("ActuatorCommand", "seq")->unit, "1");
    assert_string_equal(field("RunControl", "manoeuvre")->unit, "");
    assert_string_equal(field("ServiceStatus", "inputs")->unit, "");
    assert_int_equal(epsil_idl_type_find("ActuatorFeedback")->key, EPSIL_KEY_SIDE);
    assert_int_equal(epsil_idl_type_find("ActuatorCommand")->key, EPSIL_KEY_SIDE);
    assert_int_equal(epsil_idl_type_find("ServiceStatus")->key, EPSIL_KEY_SERVICE);
    assert_int_equal(epsil_idl_type_find("RigSensors")->key, EPSIL_KEY_NONE);
    assert_int_equal(field("ServiceStatus", "service")->key, 1);
    assert_int_equal(field("ServiceStatus", "instance")->key, 1);
    assert_int_equal(field("ServiceStatus", "seq")->key, 0);
    assert_int_equal(field("ActuatorFeedback", "side")->key, 1);
}

/* ---- the sample checks -------------------------------------------------------------------- */

static void test_sample_valid(void **state)
{
    (void)state;
    /* the double members each control topic's hand-written check listed */
    static const int doubles[] = { 4, 5, 3, 6, 7, 4, 4, 9 };
    for (int t = 0; t < EPSIL_IDL_NTOPICS; t++) {
        const epsil_type_info *ti = epsil_idl_topic(t);
        unsigned char buf[sizeof(epsil_ServiceStatus)];
        memset(buf, 0, sizeof buf);
        assert_true(epsil_sample_valid((epsil_topic_id)t, buf));
        int n = 0;
        for (size_t i = 0; i < ti->n_fields; i++) {
            if (ti->fields[i].kind != EPSIL_FIELD_F64)
                continue;
            for (int bad = 0; bad < 3; bad++) {
                const double v = bad == 0 ? NAN : bad == 1 ? INFINITY : -INFINITY;
                memset(buf, 0, sizeof buf);
                memcpy(buf + ti->fields[i].offset, &v, sizeof v);
                /* run control and status samples are not checked */
                assert_int_equal(epsil_sample_valid((epsil_topic_id)t, buf), t >= EPSIL_IDL_RUN_CONTROL);
            }
            n++;
        }
        if (t < EPSIL_IDL_RUN_CONTROL)
            assert_int_equal(n, doubles[t]);
        memset(buf, 0, sizeof buf);
        buf[0] = 1;   /* right */
        if (ti->key == EPSIL_KEY_SIDE) {
            assert_true(epsil_sample_valid((epsil_topic_id)t, buf));
            buf[0] = 2;
            assert_false(epsil_sample_valid((epsil_topic_id)t, buf));
        }
    }
    /* the other members are free: a huge count, any flag */
    epsil_ActuatorCommand c;
    memset(&c, 0, sizeof c);
    c.misses = 0xffffffffu;
    c.fsm_state = 255;
    c.seq = UINT64_MAX;
    assert_true(epsil_sample_valid(EPSIL_T_ACTUATOR_COMMAND, &c));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_layout),
        cmocka_unit_test(test_every_idl_member_once),
        cmocka_unit_test(test_topics_in_cycle_order),
        cmocka_unit_test(test_units_and_keys),
        cmocka_unit_test(test_sample_valid),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
