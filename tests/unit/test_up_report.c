/* The report of an `epsil up` run (supervise/report.h) on a made-up set of statuses: the totals
 * (rig-sim's cycles, every control input's misses, the recorder's samples apart), the services'
 * labels, the JSON summary's keys in the order `epsil up` wrote them before its supervisor became
 * a library (a net run of 2026-12-22: hosts, the extras, profile ... recording), misses per topic
 * summed over the services that read it, and the floor's "every input together" ratio worked out
 * by hand. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "supervise/report.h"

static void add_input(epsil_ServiceStatus *st, const char *topic, uint64_t samples, uint64_t misses, uint64_t gaps)
{
    epsil_InputStatus *in = &st->inputs[st->n_inputs++];
    snprintf(in->topic, sizeof in->topic, "%s", topic);
    in->samples = samples;
    in->deadline_misses = misses;
    in->dds_deadline_misses = misses / 2;
    in->seq_gaps = gaps;
    in->latency_p50_us = 100.0;
    in->latency_p99_us = 900.0;
}

static epsil_ServiceStatus *add_status(epsil_status_set *set, const char *service, int instance, uint64_t cycles)
{
    epsil_ServiceStatus *st = &set->st[set->n++];
    memset(st, 0, sizeof *st);
    snprintf(st->service, sizeof st->service, "%s", service);
    st->instance = (uint8_t)instance;
    st->cycles = cycles;
    st->overruns = 1;
    return st;
}

/* rig-sim, both controllers and the recorder's two parts */
static void make_set(epsil_status_set *set)
{
    epsil_status_set_init(set);
    epsil_ServiceStatus *rig = add_status(set, "rig-sim", 0, 1000);
    rig->late_cycles = 7;
    rig->timer_late = 5;
    add_input(rig, "ActuatorCommand/L", 998, 2, 0);
    epsil_ServiceStatus *l = add_status(set, "actuator-controller", 0, 1000);
    add_input(l, "TieRodCommand", 997, 3, 1);
    epsil_ServiceStatus *r = add_status(set, "actuator-controller", 1, 1000);
    add_input(r, "TieRodCommand", 996, 4, 0);
    epsil_ServiceStatus *rec = add_status(set, "recorder", 0, 900);
    add_input(rec, "RigSensors", 1000, 50, 6);
    epsil_ServiceStatus *rec1 = add_status(set, "recorder", 1, 900);
    add_input(rec1, "DriverCommand", 990, 0, 10);
}

static void test_totals_and_labels(void **state)
{
    (void)state;
    static epsil_status_set set;
    make_set(&set);
    epsil_up_totals t;
    epsil_up_totals_sum(&set, &t);
    assert_int_equal(t.cycles, 1000);
    assert_int_equal(t.late, 7);
    assert_int_equal(t.timer_late, 5);
    assert_int_equal(t.overruns, 5);              /* one per status, the recorder's too */
    assert_int_equal(t.misses, 2 + 3 + 4);        /* the control inputs only */
    assert_int_equal(t.dds_misses, 1 + 1 + 2);
    assert_int_equal(t.gaps, 1);
    assert_int_equal(t.rec_samples, 1000 + 990);  /* the recorder's, apart */
    assert_int_equal(t.rec_gaps, 6 + 10);
    static const char *const want[] = { "rig-sim", "actuator-controller/L", "actuator-controller/R", "recorder",
                                        "recorder#1" };
    for (int i = 0; i < set.n; i++) {
        char lab[48];
        epsil_status_label(&set.st[i], lab, sizeof lab);
        assert_string_equal(lab, want[i]);
    }
}

static void test_summary_json(void **state)
{
    (void)state;
    static epsil_status_set set;
    make_set(&set);
    epsil_up_summary s = { .set = &set, .profile = "net", .domain = 141, .run_s = 20.0, .hosts = "three.ini",
                           .ar_note = "no recording" };
    epsil_up_totals_sum(&set, &s.totals);
    cJSON *extra = cJSON_CreateObject();
    cJSON_AddBoolToObject(extra, "compose", 0);
    cJSON_AddObjectToObject(extra, "recording_file");
    cJSON *root = epsil_up_summary_json(&s, extra);
    static const char *const keys[] = { "hosts", "compose", "recording_file", "profile", "domain", "duration_s",
                                        "cycles", "deadline_misses", "dds_deadline_misses", "late_cycles",
                                        "seq_gaps", "overruns", "timer_late", "misses_per_topic", "latency_us",
                                        "services", "recorder", "recording", NULL };
    const cJSON *it = root->child;
    for (int i = 0; keys[i]; i++, it = it->next) {
        assert_non_null(it);
        assert_string_equal(it->string, keys[i]);
    }
    assert_null(it);
    assert_true(cJSON_IsNull(cJSON_GetObjectItemCaseSensitive(root, "recording")));
    assert_true(cJSON_GetObjectItemCaseSensitive(root, "deadline_misses")->valuedouble == 9.0);
    /* misses per topic: over both controllers, the recorder's inputs not among them */
    const cJSON *mt = cJSON_GetObjectItemCaseSensitive(root, "misses_per_topic");
    assert_int_equal(cJSON_GetArraySize(mt), 2);
    assert_true(cJSON_GetObjectItemCaseSensitive(mt, "TieRodCommand")->valuedouble == 7.0);
    assert_true(cJSON_GetObjectItemCaseSensitive(mt, "ActuatorCommand/L")->valuedouble == 2.0);
    /* one latency entry per control input, TOPIC@SERVICE, its figures in order */
    const cJSON *lat = cJSON_GetObjectItemCaseSensitive(root, "latency_us");
    assert_int_equal(cJSON_GetArraySize(lat), 3);
    const cJSON *h = cJSON_GetObjectItemCaseSensitive(lat, "TieRodCommand@actuator-controller/R");
    static const char *const hk[] = { "p50", "p99", "max", "hop_p50", "hop_p99", "hop_max", "samples", "misses",
                                      "dds_misses", "seq_gaps", NULL };
    it = h ? h->child : NULL;
    for (int i = 0; hk[i]; i++, it = it->next)
        assert_string_equal(it->string, hk[i]);
    assert_true(cJSON_GetObjectItemCaseSensitive(h, "misses")->valuedouble == 4.0);
    assert_true(cJSON_GetObjectItemCaseSensitive(h, "p99")->valuedouble == 900.0);
    /* every service, the recorder's parts too, with its misses summed */
    const cJSON *svcs = cJSON_GetObjectItemCaseSensitive(root, "services");
    assert_int_equal(cJSON_GetArraySize(svcs), 5);
    const cJSON *rec = cJSON_GetObjectItemCaseSensitive(svcs, "recorder");
    assert_true(cJSON_GetObjectItemCaseSensitive(rec, "deadline_misses")->valuedouble == 50.0);
    const cJSON *rr = cJSON_GetObjectItemCaseSensitive(root, "recorder");
    assert_true(cJSON_GetObjectItemCaseSensitive(rr, "samples")->valuedouble == 1990.0);
    cJSON_Delete(root);
}

static void test_summary_text(void **state)
{
    (void)state;
    static epsil_status_set set;
    make_set(&set);
    epsil_up_summary s = { .set = &set, .profile = "shm", .domain = 7, .run_s = 1.5, .ar_note = "no recording" };
    epsil_up_totals_sum(&set, &s.totals);
    char *text = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&text, &len);
    epsil_up_print_summary(f, &s);
    fclose(f);
    assert_non_null(strstr(text, "\nepsil up summary (profile shm, domain 7, 1.5 s armed)\n"));
    assert_non_null(strstr(text, "  cycles 1000   deadline misses 9 (DDS deadline 4)   late cycles 7   seq gaps 1   "));
    /* in the order first seen, each summed over its readers */
    assert_non_null(strstr(text, "  misses per topic: ActuatorCommand/L 2 TieRodCommand 7\n"));
    assert_non_null(strstr(text, "  force tracking: not computed (no recording)\n"));
    assert_non_null(strstr(text, "  recording: none (recorder not built or --no-recorder)\n"));
    free(text);
}

static void test_floor(void **state)
{
    (void)state;
    static epsil_status_set set;
    make_set(&set);
    epsil_up_floor fl = { .loop_rc = 0, .loop = { .cycles = 990, .late = 3, .missed = 10, .max_late_us = 4000 },
                          .chain_tried = 1, .chain_rc = -1 };
    cJSON *fj = cJSON_CreateObject();
    char *text = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&text, &len);
    epsil_up_floor_report(f, fj, &set, &fl, NULL, 0);
    fclose(f);
    const cJSON *b = cJSON_GetObjectItemCaseSensitive(fj, "bare_loop");
    /* the loop: 10 periods missed of 1000; every control input together: 9 misses of 3000 deadlines */
    double loop = 10.0 / 1000.0, all = 9.0 / 3000.0;
    assert_true(fabs(cJSON_GetObjectItemCaseSensitive(b, "missed_period_rate")->valuedouble - loop) < 1e-15);
    assert_true(fabs(cJSON_GetObjectItemCaseSensitive(b, "all_inputs_miss_rate")->valuedouble - all) < 1e-15);
    assert_true(fabs(cJSON_GetObjectItemCaseSensitive(b, "all_inputs_ratio")->valuedouble - all / loop) < 1e-12);
    /* the worst: the right controller's TieRodCommand, 4 of 1000 */
    assert_string_equal(cJSON_GetObjectItemCaseSensitive(b, "worst_input")->valuestring,
                        "TieRodCommand@actuator-controller/R");
    assert_true(fabs(cJSON_GetObjectItemCaseSensitive(b, "worst_miss_rate")->valuedouble - 0.004) < 1e-15);
    assert_null(cJSON_GetObjectItemCaseSensitive(fj, "bare_chain"));
    assert_non_null(strstr(text, "  floor of a chain: the bare chain failed\n"));
    free(text);
    cJSON_Delete(fj);
    /* a bare loop that failed: said, nothing else */
    fl.loop_rc = -1;
    fj = cJSON_CreateObject();
    f = open_memstream(&text, &len);
    epsil_up_floor_report(f, fj, &set, &fl, NULL, 0);
    fclose(f);
    assert_string_equal(text, "  floor: the bare loop failed\n");
    assert_null(fj->child);
    free(text);
    cJSON_Delete(fj);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_totals_and_labels),
        cmocka_unit_test(test_summary_json),
        cmocka_unit_test(test_summary_text),
        cmocka_unit_test(test_floor),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
