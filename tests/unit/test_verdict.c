/* The verdict of a run (supervise/verdict.h) on made-up statuses: each verdict from the case that
 * defines it (a complete run passes; a controller's trip, a service without a cycle, the worst
 * input over the target, another run's lock, Ctrl-C, a failure), the precedence when several
 * hold, --allow-trip, an unjudged floor, the exit statuses the --help promises, the JSON keys,
 * and a controller's trip line read back into its side, cycle and stale input. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "supervise/verdict.h"

static void add(epsil_status_set *s, const char *svc, unsigned inst, uint64_t cycles)
{
    epsil_ServiceStatus *st = &s->st[s->n++];
    memset(st, 0, sizeof *st);
    snprintf(st->service, sizeof st->service, "%s", svc);
    st->instance = inst;
    st->cycles = cycles;
    st->state = 10;
}

/* the six control services and the recorder, each with cycles */
static void full(epsil_status_set *s, uint64_t cycles)
{
    memset(s, 0, sizeof *s);
    add(s, "rig-sim", 0, cycles);
    add(s, "rack-fusion", 0, cycles);
    add(s, "vehicle-gateway", 0, cycles);
    add(s, "shaper", 0, cycles);
    add(s, "actuator-controller", 0, cycles);
    add(s, "actuator-controller", 1, cycles);
    add(s, "recorder", 0, 0); /* the recorder runs no cycle of its own */
}

static epsil_status_set set;

static void judge(epsil_verdict_in *in, epsil_verdict *v)
{
    epsil_verdict_decide(in, v);
}

static void test_pass(void **state)
{
    (void)state;
    full(&set, 20000);
    epsil_verdict_in in;
    epsil_verdict_in_init(&in);
    in.set = &set;
    in.armed_s = in.planned_s = 20.0;
    epsil_verdict v;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_PASS);
    assert_int_equal(v.n_reasons, 0);
    assert_int_equal(v.trip, -1);
    assert_int_equal((int)v.cycle_reached, 20000);
    assert_string_equal(epsil_verdict_name(v.kind), "pass");
    assert_int_equal(epsil_verdict_exit(v.kind), 0);
    /* a floor under the target passes too and says by how much */
    in.floor_measured = 1;
    in.worst_ratio = 0.72;
    in.worst_input = "RigSensors@shaper";
    in.max_miss_ratio = 1.5;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_PASS);
    assert_int_equal(v.n_reasons, 1);
    assert_non_null(strstr(v.reasons[0], "0.72"));
    /* exactly at the target: not over it */
    in.worst_ratio = 1.5;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_PASS);
}

static void test_tripped(void **state)
{
    (void)state;
    full(&set, 20000);
    epsil_verdict_in in;
    epsil_verdict_in_init(&in);
    in.set = &set;
    in.n_trips = 1;
    in.trips[0] = (epsil_verdict_trip){ .side = 1, .seq = 1234, .t_s = 0.9 };
    snprintf(in.trips[0].input, sizeof in.trips[0].input, "TieRodCommand");
    epsil_verdict v;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_TRIPPED);
    assert_int_equal(epsil_verdict_exit(v.kind), 3);
    assert_int_equal(v.trip, 0);
    assert_non_null(strstr(v.reasons[0], "right"));
    assert_non_null(strstr(v.reasons[0], "TieRodCommand"));
    assert_non_null(strstr(v.reasons[0], "0.900"));
    /* JSON: verdict, reasons, trip's time, side and input */
    cJSON *root = cJSON_CreateObject();
    epsil_verdict_to_json(root, &v, &in);
    assert_string_equal(cJSON_GetObjectItem(root, "verdict")->valuestring, "tripped");
    assert_int_equal(cJSON_GetArraySize(cJSON_GetObjectItem(root, "reasons")), 1);
    cJSON *t = cJSON_GetObjectItem(root, "trip");
    assert_non_null(t);
    assert_string_equal(cJSON_GetObjectItem(t, "side")->valuestring, "right");
    assert_string_equal(cJSON_GetObjectItem(t, "input")->valuestring, "TieRodCommand");
    assert_true(fabs(cJSON_GetObjectItem(t, "t_s")->valuedouble - 0.9) < 1e-12);
    assert_int_equal(cJSON_GetObjectItem(root, "exit_status")->valueint, 3);
    cJSON_Delete(root);
    /* allowed: a reason, the verdict passes */
    in.allow_trip = 1;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_PASS);
    assert_int_equal(v.n_reasons, 1);
    assert_non_null(strstr(v.reasons[0], "allowed"));
}

static void test_no_cycles(void **state)
{
    (void)state;
    epsil_verdict_in in;
    epsil_verdict_in_init(&in);
    epsil_verdict v;
    /* no status at all */
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_NO_CYCLES);
    assert_int_equal(epsil_verdict_exit(v.kind), 4);
    /* every service up, none ran a cycle */
    full(&set, 0);
    in.set = &set;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_NO_CYCLES);
    /* one service without a cycle is named */
    full(&set, 5000);
    set.st[4].cycles = 0;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_NO_CYCLES);
    assert_non_null(strstr(v.reasons[0], "actuator-controller/L"));
    assert_null(strstr(v.reasons[0], "shaper"));
    /* the recorder alone without cycles is no failure */
    full(&set, 5000);
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_PASS);
}

static void test_misses(void **state)
{
    (void)state;
    full(&set, 20000);
    epsil_verdict_in in;
    epsil_verdict_in_init(&in);
    in.set = &set;
    in.floor_measured = 1;
    in.worst_ratio = 3.6;
    in.worst_input = "TieRodCommand@actuator-controller/L";
    epsil_verdict v;
    /* not judged without a target */
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_PASS);
    in.max_miss_ratio = 1.5;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_MISSES);
    assert_string_equal(epsil_verdict_name(v.kind), "misses-over-target");
    assert_int_equal(epsil_verdict_exit(v.kind), 5);
    assert_non_null(strstr(v.reasons[0], "3.60"));
    assert_non_null(strstr(v.reasons[0], "TieRodCommand@actuator-controller/L"));
    /* a target with no floor measured cannot pass */
    in.floor_measured = 0;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_MISSES);
}

static void test_refused(void **state)
{
    (void)state;
    epsil_verdict_in in;
    epsil_verdict_in_init(&in);
    in.refused = 1;
    in.refused_why = "another epsil up runs here: pid 4242, domain 61";
    epsil_verdict v;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_REFUSED);
    assert_int_equal(epsil_verdict_exit(v.kind), 6);
    assert_int_equal(v.n_reasons, 1);
    assert_non_null(strstr(v.reasons[0], "pid 4242"));
}

static void test_interrupted_and_precedence(void **state)
{
    (void)state;
    full(&set, 7300);
    epsil_verdict_in in;
    epsil_verdict_in_init(&in);
    in.set = &set;
    in.interrupted = 1;
    in.armed_s = 7.3;
    in.planned_s = 20.0;
    in.n_trips = 1;
    in.trips[0] = (epsil_verdict_trip){ .side = 0, .seq = 100, .t_s = -1 };
    in.floor_measured = 1;
    in.worst_ratio = 9.0;
    in.max_miss_ratio = 1.5;
    epsil_verdict v;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_INTERRUPTED);
    assert_int_equal(epsil_verdict_exit(v.kind), 130);
    assert_int_equal((int)v.cycle_reached, 7300);
    assert_non_null(strstr(v.reasons[0], "cycle 7300"));
    assert_int_equal(v.n_reasons, 3); /* interrupted, tripped, misses: each said */
    cJSON *root = cJSON_CreateObject();
    epsil_verdict_to_json(root, &v, &in);
    cJSON *ia = cJSON_GetObjectItem(root, "interrupted_at");
    assert_non_null(ia);
    assert_int_equal(cJSON_GetObjectItem(ia, "cycle")->valueint, 7300);
    assert_true(cJSON_IsNull(cJSON_GetObjectItem(cJSON_GetObjectItem(root, "trip"), "t_s")));
    cJSON_Delete(root);
    /* without the interrupt: error beats the rest, then the trip beats the misses */
    in.interrupted = 0;
    in.error = 1;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_ERROR);
    assert_int_equal(epsil_verdict_exit(v.kind), 1);
    in.error = 0;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_TRIPPED);
    in.n_trips = 0;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_MISSES);
    /* no cycles beats a trip */
    in.n_trips = 1;
    set.st[0].cycles = 0;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_NO_CYCLES);
    /* refused beats everything */
    in.refused = 1;
    judge(&in, &v);
    assert_int_equal(v.kind, EPSIL_VERDICT_REFUSED);
}

static void test_exit_codes_distinct(void **state)
{
    (void)state;
    for (int a = 0; a < EPSIL_VERDICT_N; a++)
        for (int b = a + 1; b < EPSIL_VERDICT_N; b++) {
            assert_int_not_equal(epsil_verdict_exit(a), epsil_verdict_exit(b));
            assert_string_not_equal(epsil_verdict_name(a), epsil_verdict_name(b));
        }
    /* 2 is the usage error, never a verdict */
    for (int a = 0; a < EPSIL_VERDICT_N; a++)
        assert_int_not_equal(epsil_verdict_exit(a), 2);
}

static void test_parse_trip(void **state)
{
    (void)state;
    epsil_verdict_trip t;
    const char *line = "06:12:01.123 W actuator-controller: side right: tripped to 0, ramping to zero: state 10 at "
                       "cycle 5120: stale input: TieRodCommand 6 consecutive misses > limit 5 (last: late);\n";
    assert_int_equal(epsil_verdict_parse_trip(line, &t), 1);
    assert_int_equal(t.side, 1);
    assert_int_equal((int)t.seq, 5120);
    assert_string_equal(t.input, "TieRodCommand");
    assert_true(t.t_s < 0);
    assert_non_null(strstr(t.cause, "stale input"));
    assert_null(strchr(t.cause, '\n'));
    /* a failed check that is not a stale input: no input, the cause kept */
    assert_int_equal(epsil_verdict_parse_trip("side left: tripped to 0, ramping to zero: state 6 at cycle 77: "
                                              "stroke |0.0610| m > limit 0.0600 m;",
                                              &t),
                     1);
    assert_int_equal(t.side, 0);
    assert_int_equal((int)t.seq, 77);
    assert_string_equal(t.input, "");
    assert_non_null(strstr(t.cause, "stroke"));
    /* a disarm or a state change is no trip */
    assert_int_equal(epsil_verdict_parse_trip("side left: state 10 -> 0 (cycle 300)", &t), 0);
    assert_int_equal(epsil_verdict_parse_trip("side left: disarmed at cycle 9, ramping to zero", &t), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pass),         cmocka_unit_test(test_tripped),
        cmocka_unit_test(test_no_cycles),    cmocka_unit_test(test_misses),
        cmocka_unit_test(test_refused),      cmocka_unit_test(test_interrupted_and_precedence),
        cmocka_unit_test(test_exit_codes_distinct), cmocka_unit_test(test_parse_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
