/* The dashboard's pure part (dashboard/frame.h): display bins keep min and max (a one-cycle spike
 * survives the decimation), samples across channels in any order, the ring of closed bins, the
 * live eq. 19 pairing, the verdict from ServiceStatus samples, per-topic rows, and the JSON frame
 * read back with cJSON. Expectations from the inputs' construction, not from the code. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "dashboard/frame.h"

static void spike_survives(void **state)
{
    (void)state;
    epsil_dash_decim d;
    assert_int_equal(epsil_dash_decim_init(&d, 20, 3, 100), 0);
    /* 1 kHz, 0.2 s of a flat 0.25 with one cycle at 5.0 (seq 1137, bin 56 of 20 cycles) */
    for (uint64_t k = 1000; k < 1200; k++)
        assert_int_equal(epsil_dash_decim_add(&d, EPSIL_DASH_RACK_POS, k, k == 1137 ? 5.0 : 0.25), 1);
    epsil_dash_decim_close_all(&d);
    assert_int_equal(d.hist_n, 10); /* 200 cycles / 20 */
    int found = 0;
    for (size_t i = 0; i < d.hist_n; i++) {
        const epsil_dash_bin *b = epsil_dash_decim_hist(&d, i);
        assert_int_equal(b->index, 50 + i);
        assert_int_equal(b->n[EPSIL_DASH_RACK_POS], 20);
        assert_true(b->lo[EPSIL_DASH_RACK_POS] == 0.25);
        if (b->index == 1137 / 20) {
            assert_true(b->hi[EPSIL_DASH_RACK_POS] == 5.0);
            assert_int_equal(b->hi_seq[EPSIL_DASH_RACK_POS], 1137);
            found = 1;
        } else {
            assert_true(b->hi[EPSIL_DASH_RACK_POS] == 0.25);
        }
        assert_int_equal(b->n[EPSIL_DASH_SW_ANGLE], 0); /* a channel never fed */
    }
    assert_true(found);
    epsil_dash_decim_free(&d);
}

static void ramp_min_max_and_seq(void **state)
{
    (void)state;
    epsil_dash_decim d;
    assert_int_equal(epsil_dash_decim_init(&d, 10, 2, 100), 0);
    /* falling ramp v = -seq: each bin's min at its last cycle, max at its first */
    for (uint64_t k = 0; k < 50; k++)
        epsil_dash_decim_add(&d, EPSIL_DASH_SW_TORQUE, k, -(double)k);
    epsil_dash_decim_close_all(&d);
    assert_int_equal(d.hist_n, 5);
    for (size_t i = 0; i < 5; i++) {
        const epsil_dash_bin *b = epsil_dash_decim_hist(&d, i);
        assert_true(b->hi[EPSIL_DASH_SW_TORQUE] == -(double)(10 * i));
        assert_int_equal(b->hi_seq[EPSIL_DASH_SW_TORQUE], 10 * i);
        assert_true(b->lo[EPSIL_DASH_SW_TORQUE] == -(double)(10 * i + 9));
        assert_int_equal(b->lo_seq[EPSIL_DASH_SW_TORQUE], 10 * i + 9);
        assert_true(b->last[EPSIL_DASH_SW_TORQUE] == -(double)(10 * i + 9));
    }
    assert_int_equal(d.samples, 50);
    assert_int_equal(epsil_dash_decim_add(&d, 99, 60, 1.0), -EINVAL);
    assert_int_equal(epsil_dash_decim_add(&d, EPSIL_DASH_SW_TORQUE, 60, NAN), -EINVAL);
    epsil_dash_decim_free(&d);
}

static void channels_apart_and_late(void **state)
{
    (void)state;
    epsil_dash_decim d;
    assert_int_equal(epsil_dash_decim_init(&d, 10, 3, 100), 0);
    /* channel A runs 25 cycles ahead of B (2.5 bins, within the lag of 3): B still lands */
    for (uint64_t k = 0; k < 100; k++) {
        epsil_dash_decim_add(&d, EPSIL_DASH_SW_ANGLE, k + 25, 1.0);
        assert_int_equal(epsil_dash_decim_add(&d, EPSIL_DASH_LOAD_L, k, 2.0), 1);
    }
    assert_int_equal(d.late, 0);
    /* A at 124 made bin 12 the newest: bins up to 8 are closed; a B sample of bin 5 is late */
    assert_int_equal(epsil_dash_decim_add(&d, EPSIL_DASH_LOAD_L, 55, 3.0), 0);
    assert_int_equal(d.late, 1);
    epsil_dash_decim_close_all(&d);
    /* bins 0..12 all had samples; B filled bins 0..9 with 10 each, A bins 2..12 */
    assert_int_equal(d.hist_n, 13);
    for (size_t i = 0; i < 10; i++)
        assert_int_equal(epsil_dash_decim_hist(&d, i)->n[EPSIL_DASH_LOAD_L], 10);
    assert_int_equal(epsil_dash_decim_hist(&d, 0)->n[EPSIL_DASH_SW_ANGLE], 0);
    assert_int_equal(epsil_dash_decim_hist(&d, 2)->n[EPSIL_DASH_SW_ANGLE], 5); /* 25..29 */
    epsil_dash_decim_free(&d);
}

static void ring_keeps_newest(void **state)
{
    (void)state;
    epsil_dash_decim d;
    assert_int_equal(epsil_dash_decim_init(&d, 1, 0, 5), 0);
    for (uint64_t k = 0; k < 12; k++)
        epsil_dash_decim_add(&d, EPSIL_DASH_SPEED, k, (double)k);
    epsil_dash_decim_close_all(&d);
    assert_int_equal(d.closed, 12);
    assert_int_equal(d.hist_n, 5);
    assert_int_equal(epsil_dash_decim_hist(&d, 0)->index, 7);
    assert_int_equal(epsil_dash_decim_hist(&d, 4)->index, 11);
    assert_null(epsil_dash_decim_hist(&d, 5));
    /* a page that saw 9 closed bins gets 10, 11 (bins 9, 10, 11... counted from 1: 10th is index 9) */
    assert_int_equal(epsil_dash_decim_hist_after(&d, 9), 2);
    assert_int_equal(epsil_dash_decim_hist(&d, 2)->index, 9);
    assert_int_equal(epsil_dash_decim_hist_after(&d, 0), 0);   /* older than the ring: all kept */
    assert_int_equal(epsil_dash_decim_hist_after(&d, 12), 5);  /* up to date: none */
    /* a gap: bins without any sample are not kept */
    epsil_dash_decim_add(&d, EPSIL_DASH_SPEED, 20, 1.0);
    epsil_dash_decim_close_all(&d);
    assert_int_equal(d.closed, 13);
    assert_int_equal(epsil_dash_decim_hist(&d, 4)->index, 20);
    epsil_dash_decim_free(&d);
}

static void eq19_pairs_on_seq(void **state)
{
    (void)state;
    epsil_dash_eq19 q;
    epsil_dash_eq19_init(&q);
    double e = 0;
    /* seq 0: target 100 first, load 90: (100 - 90) / 100 */
    assert_int_equal(epsil_dash_eq19_add(&q, 0, 0, 100.0, &e), 0);
    assert_int_equal(epsil_dash_eq19_add(&q, 1, 0, 90.0, &e), 1);
    assert_true(fabs(e - 0.1) < 1e-15);
    /* seq 2 load first (-190), seq 1 target -200 (max 200), load -190: (-200 + 190) / 200 */
    assert_int_equal(epsil_dash_eq19_add(&q, 1, 2, 60.0, &e), 0);
    assert_int_equal(epsil_dash_eq19_add(&q, 0, 1, -200.0, &e), 0);
    assert_int_equal(epsil_dash_eq19_add(&q, 1, 1, -190.0, &e), 1);
    assert_true(fabs(e - (-0.05)) < 1e-15);
    /* seq 2 target 50 meets its load 60: (50 - 60) / 200 */
    assert_int_equal(epsil_dash_eq19_add(&q, 0, 2, 50.0, &e), 1);
    assert_true(fabs(e - (-0.05)) < 1e-15);
    /* the normaliser includes the target being paired: load 0 then target 400 -> 1 */
    assert_int_equal(epsil_dash_eq19_add(&q, 1, 3, 0.0, &e), 0);
    assert_int_equal(epsil_dash_eq19_add(&q, 0, 3, 400.0, &e), 1);
    assert_true(e == 1.0);
    /* a load of another seq in the same slot does not pair */
    assert_int_equal(epsil_dash_eq19_add(&q, 0, 4, 10.0, &e), 0);
    assert_int_equal(epsil_dash_eq19_add(&q, 1, 4 + EPSIL_DASH_EQ19_SLOTS, 10.0, &e), 0);
    /* all targets zero so far: undefined, not drawn */
    epsil_dash_eq19_init(&q);
    assert_int_equal(epsil_dash_eq19_add(&q, 0, 7, 0.0, &e), 0);
    assert_int_equal(epsil_dash_eq19_add(&q, 1, 7, 5.0, &e), 0);
}

static epsil_ServiceStatus ctl(int side, int state, uint64_t tierod_misses, uint64_t rack_misses)
{
    epsil_ServiceStatus st;
    memset(&st, 0, sizeof st);
    strcpy(st.service, "actuator-controller");
    st.instance = (uint8_t)side;
    st.state = (uint8_t)state;
    st.n_inputs = 2;
    strcpy(st.inputs[0].topic, "TieRodCommand");
    st.inputs[0].deadline_misses = tierod_misses;
    strcpy(st.inputs[1].topic, "RackState");
    st.inputs[1].deadline_misses = rack_misses;
    return st;
}

static void verdict_walk(void **state)
{
    (void)state;
    epsil_dash_verdict v;
    epsil_dash_verdict_init(&v);
    assert_string_equal(epsil_dash_verdict_state(&v), "waiting");
    epsil_ServiceStatus s;
    s = ctl(0, 0, 0, 0); epsil_dash_verdict_status(&v, &s);
    s = ctl(1, 0, 0, 0); epsil_dash_verdict_status(&v, &s);
    assert_string_equal(epsil_dash_verdict_state(&v), "idle");
    epsil_dash_verdict_command(&v, 1);
    s = ctl(0, 6, 0, 0); epsil_dash_verdict_status(&v, &s);
    assert_string_equal(epsil_dash_verdict_state(&v), "arming");
    s = ctl(0, 10, 1, 0); epsil_dash_verdict_status(&v, &s);
    s = ctl(1, 10, 0, 0); epsil_dash_verdict_status(&v, &s);
    assert_string_equal(epsil_dash_verdict_state(&v), "armed");
    /* the right side drops to 0; its RackState misses grew by 7, TieRodCommand by 2 */
    s = ctl(1, 0, 2, 7); epsil_dash_verdict_status(&v, &s);
    assert_string_equal(epsil_dash_verdict_state(&v), "tripped");
    assert_int_equal(v.trip_side, 1);
    assert_string_equal(v.trip_input, "RackState");
    assert_int_equal(v.trips, 1);
    /* a status of the other side, a service that is not a controller: no change */
    s = ctl(0, 10, 1, 0); epsil_dash_verdict_status(&v, &s);
    epsil_ServiceStatus other = ctl(0, 0, 99, 99);
    strcpy(other.service, "shaper");
    epsil_dash_verdict_status(&v, &other);
    assert_string_equal(epsil_dash_verdict_state(&v), "tripped");
    /* re-armed: both at 10 again; the trip stays counted and named */
    epsil_dash_verdict_command(&v, 1);
    s = ctl(1, 10, 2, 7); epsil_dash_verdict_status(&v, &s);
    assert_string_equal(epsil_dash_verdict_state(&v), "armed");
    assert_int_equal(v.trips, 1);
    assert_int_equal(v.trip_side, 1);
    /* a disarm takes both to 0: no trip */
    epsil_dash_verdict_command(&v, 2);
    s = ctl(0, 0, 1, 0); epsil_dash_verdict_status(&v, &s);
    s = ctl(1, 0, 2, 7); epsil_dash_verdict_status(&v, &s);
    assert_string_equal(epsil_dash_verdict_state(&v), "disarmed");
    assert_int_equal(v.trips, 1);
}

static void verdict_from_fsm(void **state)
{
    (void)state;
    epsil_dash_verdict v;
    epsil_dash_verdict_init(&v);
    epsil_ServiceStatus s;
    epsil_dash_verdict_command(&v, 1);
    s = ctl(0, 0, 5, 3); epsil_dash_verdict_status(&v, &s); /* the counts before */
    for (int st = 0; st <= 10; st += 2) {
        epsil_dash_verdict_fsm(&v, 0, st);
        epsil_dash_verdict_fsm(&v, 1, st);
    }
    assert_string_equal(epsil_dash_verdict_state(&v), "armed");
    /* left leaves 10 for a few cycles: a trip the 1 Hz statuses never showed */
    epsil_dash_verdict_fsm(&v, 0, 0);
    assert_string_equal(epsil_dash_verdict_state(&v), "tripped");
    assert_int_equal(v.trip_side, 0);
    assert_string_equal(v.trip_input, "");
    /* the next status names the input: TieRodCommand +9, RackState +1 */
    s = ctl(0, 0, 14, 4); epsil_dash_verdict_status(&v, &s);
    assert_string_equal(v.trip_input, "TieRodCommand");
    /* a late status saying 10 does not override the 1 kHz state, nor count a second trip */
    s = ctl(0, 10, 14, 4); epsil_dash_verdict_status(&v, &s);
    epsil_dash_verdict_fsm(&v, 0, 0);
    assert_int_equal(v.trips, 1);
    assert_int_equal(v.state[0], 0);
}

static void topics_aggregate(void **state)
{
    (void)state;
    epsil_ServiceStatus st[2];
    st[0] = ctl(0, 10, 3, 1);
    st[1] = ctl(1, 10, 4, 0);
    st[0].inputs[0].samples = 1000;
    st[1].inputs[0].samples = 999;
    st[0].inputs[0].latency_p99_us = 120.0;
    st[1].inputs[0].latency_p99_us = 180.0;
    st[1].inputs[0].seq_gaps = 2;
    st[1].n_inputs = 1;
    epsil_dash_topic_row rows[4];
    size_t n = epsil_dash_topics(st, 2, rows, 4);
    assert_int_equal(n, 2);
    assert_string_equal(rows[0].topic, "TieRodCommand");
    assert_int_equal(rows[0].samples, 1999);
    assert_int_equal(rows[0].misses, 7);
    assert_int_equal(rows[0].gaps, 2);
    assert_true(rows[0].p99_us == 180.0);
    assert_string_equal(rows[1].topic, "RackState");
    assert_int_equal(rows[1].misses, 1);
    assert_int_equal(epsil_dash_topics(st, 2, rows, 1), 1); /* room for one */
}

static double num_at(const cJSON *arr, int i)
{
    const cJSON *x = cJSON_GetArrayItem(arr, i);
    assert_non_null(x);
    assert_true(cJSON_IsNumber(x));
    return x->valuedouble;
}

static void frame_json_parses_back(void **state)
{
    (void)state;
    epsil_dash_bin b0, b1;
    memset(&b0, 0, sizeof b0);
    memset(&b1, 0, sizeof b1);
    b0.index = 600;
    b0.n[EPSIL_DASH_RACK_POS] = 20;
    b0.lo[EPSIL_DASH_RACK_POS] = -0.0123456789012345;
    b0.lo_seq[EPSIL_DASH_RACK_POS] = 12007;
    b0.hi[EPSIL_DASH_RACK_POS] = 0.1 + 0.2; /* not a short decimal: must come back bit for bit */
    b0.hi_seq[EPSIL_DASH_RACK_POS] = 12013;
    b1.index = 601;
    b1.n[EPSIL_DASH_FSM_R] = 3;
    b1.lo[EPSIL_DASH_FSM_R] = 8;
    b1.hi[EPSIL_DASH_FSM_R] = 10;
    const epsil_dash_bin *bins[2] = { &b0, &b1 };
    epsil_dash_latest lt;
    memset(&lt, 0, sizeof lt);
    lt.have[EPSIL_DASH_SW_ANGLE] = 1;
    lt.v[EPSIL_DASH_SW_ANGLE] = 1.0 / 3.0;
    lt.seq[EPSIL_DASH_SW_ANGLE] = 12039;
    epsil_dash_verdict v;
    epsil_dash_verdict_init(&v);
    v.have[0] = v.have[1] = 1;
    v.state[0] = 10;
    v.state[1] = 4;
    v.tripped = 1;
    v.trips = 2;
    v.trip_side = 1;
    strcpy(v.trip_input, "ActuatorFeedback/R");
    epsil_dash_topic_row row = { "RigSensors", 5000, 3, 1, 40.5, 310.25, 900.0 };
    epsil_dash_link link = { "recording.h5", "/run/recording.h5" };
    epsil_dash_status_snap snap = { .t_s = 12.345, .n = 1 };
    snap.rows[0] = row;
    const epsil_dash_status_snap *snaps[1] = { &snap };
    epsil_dash_frame f = { .frame = 77, .period_s = 0.001, .cycles_per_bin = 20, .bins = bins, .nbins = 2,
                           .closed = 1234, .latest = &lt, .verdict = &v, .misses_total = 42, .late_samples = 5,
                           .topics = &row, .ntopics = 1, .snaps = snaps, .nsnaps = 1,
                           .snap_count = 9, .run_state = "ended", .links = &link, .nlinks = 1 };
    char *s = epsil_dash_frame_json(&f);
    assert_non_null(s);
    cJSON *o = cJSON_Parse(s);
    assert_non_null(o);
    assert_true(cJSON_GetObjectItem(o, "frame")->valuedouble == 77);
    assert_true(cJSON_GetObjectItem(o, "closed")->valuedouble == 1234);
    const cJSON *names = cJSON_GetObjectItem(o, "channels");
    assert_int_equal(cJSON_GetArraySize(names), EPSIL_DASH_NCH);
    assert_string_equal(cJSON_GetArrayItem(names, EPSIL_DASH_RACK_POS)->valuestring, "rack_pos_m");
    const cJSON *ba = cJSON_GetObjectItem(o, "bins");
    assert_int_equal(cJSON_GetArraySize(ba), 2);
    const cJSON *j0 = cJSON_GetArrayItem(ba, 0);
    assert_true(cJSON_GetObjectItem(j0, "seq")->valuedouble == 12000);  /* 600 * 20 */
    assert_true(fabs(cJSON_GetObjectItem(j0, "t_s")->valuedouble - 12.0) < 1e-12);
    assert_true(num_at(cJSON_GetObjectItem(j0, "lo"), EPSIL_DASH_RACK_POS) == -0.0123456789012345);
    assert_true(num_at(cJSON_GetObjectItem(j0, "hi"), EPSIL_DASH_RACK_POS) == 0.1 + 0.2);
    assert_true(num_at(cJSON_GetObjectItem(j0, "lo_seq"), EPSIL_DASH_RACK_POS) == 12007);
    assert_true(num_at(cJSON_GetObjectItem(j0, "hi_seq"), EPSIL_DASH_RACK_POS) == 12013);
    assert_true(num_at(cJSON_GetObjectItem(j0, "n"), EPSIL_DASH_SW_ANGLE) == 0);
    assert_true(cJSON_IsNull(cJSON_GetArrayItem(cJSON_GetObjectItem(j0, "lo"), EPSIL_DASH_SW_ANGLE)));
    const cJSON *j1 = cJSON_GetArrayItem(ba, 1);
    assert_true(num_at(cJSON_GetObjectItem(j1, "hi"), EPSIL_DASH_FSM_R) == 10);
    const cJSON *lj = cJSON_GetObjectItem(o, "latest");
    assert_true(num_at(cJSON_GetObjectItem(lj, "v"), EPSIL_DASH_SW_ANGLE) == 1.0 / 3.0);
    assert_true(num_at(cJSON_GetObjectItem(lj, "seq"), EPSIL_DASH_SW_ANGLE) == 12039);
    assert_true(cJSON_IsNull(cJSON_GetArrayItem(cJSON_GetObjectItem(lj, "v"), EPSIL_DASH_RACK_POS)));
    const cJSON *vj = cJSON_GetObjectItem(o, "verdict");
    assert_string_equal(cJSON_GetObjectItem(vj, "state")->valuestring, "tripped");
    assert_string_equal(cJSON_GetObjectItem(vj, "trip_side")->valuestring, "right");
    assert_string_equal(cJSON_GetObjectItem(vj, "trip_input")->valuestring, "ActuatorFeedback/R");
    assert_true(cJSON_GetObjectItem(vj, "trips")->valuedouble == 2);
    assert_true(cJSON_GetObjectItem(vj, "misses")->valuedouble == 42);
    assert_true(num_at(cJSON_GetObjectItem(vj, "fsm"), 1) == 4);
    assert_true(cJSON_GetObjectItem(o, "late_samples")->valuedouble == 5);
    const cJSON *tj = cJSON_GetArrayItem(cJSON_GetObjectItem(o, "topics"), 0);
    assert_string_equal(cJSON_GetObjectItem(tj, "topic")->valuestring, "RigSensors");
    assert_true(cJSON_GetObjectItem(tj, "p99_us")->valuedouble == 310.25);
    assert_true(cJSON_GetObjectItem(tj, "gaps")->valuedouble == 1);
    assert_true(cJSON_GetObjectItem(o, "snap_count")->valuedouble == 9);
    const cJSON *sj = cJSON_GetArrayItem(cJSON_GetObjectItem(o, "status_history"), 0);
    assert_true(cJSON_GetObjectItem(sj, "t_s")->valuedouble == 12.345);
    const cJSON *sr = cJSON_GetArrayItem(cJSON_GetObjectItem(sj, "topics"), 0);
    assert_string_equal(cJSON_GetObjectItem(sr, "topic")->valuestring, "RigSensors");
    assert_true(cJSON_GetObjectItem(sr, "p99_us")->valuedouble == 310.25);
    assert_true(cJSON_GetObjectItem(sr, "misses")->valuedouble == 3);
    const cJSON *rj = cJSON_GetObjectItem(o, "run");
    assert_string_equal(cJSON_GetObjectItem(rj, "state")->valuestring, "ended");
    const cJSON *l0 = cJSON_GetArrayItem(cJSON_GetObjectItem(rj, "links"), 0);
    assert_string_equal(cJSON_GetObjectItem(l0, "href")->valuestring, "/run/recording.h5");
    cJSON_Delete(o);
    free(s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(spike_survives),     cmocka_unit_test(ramp_min_max_and_seq),
        cmocka_unit_test(channels_apart_and_late), cmocka_unit_test(ring_keeps_newest),
        cmocka_unit_test(eq19_pairs_on_seq),  cmocka_unit_test(verdict_walk), cmocka_unit_test(verdict_from_fsm),
        cmocka_unit_test(topics_aggregate),   cmocka_unit_test(frame_json_parses_back),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
