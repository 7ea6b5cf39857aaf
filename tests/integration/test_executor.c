/* The cycle executor of dds/service.h (epsil_svc_run) over real DDS, in one process: a service
 * shaped like rack-fusion (trigger RigSensors[k], companions ActuatorFeedback[k] left and right)
 * and, on a second participant of the same domain, the writers a rig-sim would have.
 *
 * Checks, for [dds] step_on_arrival = 1 and = 0:
 *   - every cycle k runs exactly once and in order, whatever order its three inputs come in;
 *   - a cycle whose inputs are all in runs with all of them (or, if the writing thread was held up
 *     past the deadline, not before the deadline);
 *   - a cycle whose companion never comes runs once its deadline has passed (t_source + fraction
 *     of the period, same host), with that companion missing, and not before the deadline;
 *   - step on arrival: most complete cycles run on the thread that delivered the last input (in
 *     one process Cyclone delivers on the writer's thread, here the test's), the deadline cycles
 *     on the service's thread; on the thread: every cycle on the service's thread;
 *   - a cycle function's error stops epsil_svc_run, which returns it.
 * No wall-clock bound is asserted: only orders, counts and "not before the deadline".
 *
 * Usage: test_executor [--domain N] (EPSIL_DEPLOY_DIR names deploy/) */
#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/clock.h"
#include "dds/service.h"
#include "epsil_rig.h"

#define N_COMPLETE 200
#define FRACTION 0.5
#define STOP_SEQ 100000
#define PERIOD_NS 20000000LL

typedef struct run_log {
    int n;
    uint64_t seq[N_COMPLETE + 16];
    int complete[N_COMPLETE + 16];    /* both feedbacks were there */
    int on_svc_thread[N_COMPLETE + 16];
    int64_t at_ns[N_COMPLETE + 16];
    int64_t t_source_ns[N_COMPLETE + 16];
    pthread_t svc_thread;
} run_log;

typedef struct ctx {
    run_log log;
    epsil_input *fb;
} ctx;

static int cycle(epsil_svc *s, void *arg, const void *trigger)
{
    (void)s;
    ctx *c = arg;
    const epsil_RigSensors *sens = trigger;
    if (sens->seq == STOP_SEQ)
        return -ECANCELED;
    run_log *l = &c->log;
    if (l->n < (int)(sizeof l->seq / sizeof l->seq[0])) {
        l->seq[l->n] = sens->seq;
        l->complete[l->n] = epsil_input_get(c->fb, 0, sens->seq) && epsil_input_get(c->fb, 1, sens->seq);
        l->on_svc_thread[l->n] = pthread_equal(pthread_self(), l->svc_thread);
        l->at_ns[l->n] = epsil_now_ns();
        l->t_source_ns[l->n] = sens->t_source_ns;
        l->n++;
    }
    return 0;
}

typedef struct svc_thread_arg {
    epsil_svc *s;
    epsil_cycle_spec *spec;
    int rc;
} svc_thread_arg;

static void *svc_main(void *p)
{
    svc_thread_arg *a = p;
    a->rc = epsil_svc_run(a->s, a->spec);
    return NULL;
}

static int failures;
#define CHECK(cond, ...)                                                                                           \
    do {                                                                                                           \
        if (cond) {                                                                                                \
            printf("ok  : ");                                                                                      \
        } else {                                                                                                   \
            printf("FAIL: ");                                                                                      \
            failures++;                                                                                            \
        }                                                                                                          \
        printf(__VA_ARGS__);                                                                                       \
        printf("\n");                                                                                              \
    } while (0)

static void write_sensors(dds_entity_t w, uint64_t k, int64_t t)
{
    epsil_RigSensors x;
    memset(&x, 0, sizeof x);
    x.seq = k;
    x.t_source_ns = t;
    epsil_write(w, &x, sizeof x);
}

static void write_fb(const epsil_writers *w, int side, uint64_t k, int64_t t)
{
    epsil_ActuatorFeedback x;
    memset(&x, 0, sizeof x);
    x.side = (uint8_t)side;
    x.seq = k;
    x.t_source_ns = t;
    epsil_writers_write(w, &x, sizeof x);
}

/* Wait (bounded, 10 s) until the log has n entries. */
static int wait_for(run_log *l, int n)
{
    int64_t until = epsil_now_ns() + 10000000000LL;
    while (__atomic_load_n(&l->n, __ATOMIC_SEQ_CST) < n && epsil_now_ns() < until)
        epsil_nap(200000);
    return __atomic_load_n(&l->n, __ATOMIC_SEQ_CST) >= n;
}

/* Wait until both writers match the service's readers (bounded, 10 s). */
static int wait_matched(dds_entity_t w1, const epsil_writers *w2)
{
    int64_t until = epsil_now_ns() + 10000000000LL;
    dds_publication_matched_status_t a, b, c;
    while (epsil_now_ns() < until) {
        dds_get_publication_matched_status(w1, &a);
        dds_get_publication_matched_status(w2->w[0], &b);
        dds_get_publication_matched_status(w2->w[1], &c);
        if (a.current_count > 0 && b.current_count > 0 && c.current_count > 0)
            return 1;
        epsil_nap(10000000);
    }
    return 0;
}

static void run_case(int on_arrival, int domain)
{
    printf("-- step_on_arrival = %d\n", on_arrival);
    char dom[16];
    snprintf(dom, sizeof dom, "%d", domain);
    char *argv[] = { "test_executor", "--profile", "net", "--domain", dom, NULL };
    epsil_svc_args args;
    if (epsil_svc_parse(5, argv, "test-executor", 0, &args) != 0) {
        CHECK(0, "argument parse");
        return;
    }
    epsil_error err = { 0 };
    static epsil_svc s; /* (big: keep it off the stack) */
    epsil_input in_sens, in_fb;
    int rc = epsil_svc_init(&s, "test-executor", 0, &args, &err);
    s.params.dds.step_on_arrival = on_arrival;
    /* a 20 ms period (deadline 10 ms after the stamp): the test's three writes of a cycle fit in
     * it even when this thread is preempted on a loaded machine */
    s.period_ns = PERIOD_NS;
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_sens, EPSIL_T_RIG_SENSORS, -1, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_fb, EPSIL_T_ACTUATOR_FEEDBACK, -1, &err);
    dds_entity_t pp = rc == 0 ? epsil_participant_create(EPSIL_PROFILE_NET, domain, &err) : -1;
    dds_entity_t w_sens = pp > 0 ? epsil_writer_create(pp, EPSIL_PROFILE_NET, EPSIL_T_RIG_SENSORS, &err) : -1;
    epsil_writers w_fb = { { -1, -1 }, 1 };
    if (pp > 0)
        epsil_writers_create(&w_fb, pp, EPSIL_PROFILE_NET, EPSIL_T_ACTUATOR_FEEDBACK, &err);
    CHECK(rc == 0 && w_sens > 0 && w_fb.w[0] > 0 && w_fb.w[1] > 0, "service, inputs and writers created%s%s", err.msg[0] ? ": " : "",
          err.msg);
    if (!(rc == 0 && w_sens > 0 && w_fb.w[0] > 0 && w_fb.w[1] > 0))
        return;
    CHECK(wait_matched(w_sens, &w_fb), "writers matched the service's readers");
    /* ActuatorFeedback is routed by side (dds/endpoint.h): a reader of the left side is not sent
     * the right side's samples at all; a writer of it without a side is refused */
    epsil_error e2 = { 0 };
    dds_entity_t only_left = epsil_side_reader_create(pp, EPSIL_PROFILE_NET, EPSIL_T_ACTUATOR_FEEDBACK, 0, 0, &e2);
    CHECK(only_left > 0, "a left-side reader%s%s", e2.msg[0] ? ": " : "", e2.msg);
    dds_entity_t no_side = epsil_writer_create(pp, EPSIL_PROFILE_NET, EPSIL_T_ACTUATOR_FEEDBACK, &e2);
    CHECK(no_side == -EINVAL && strstr(e2.msg, "routed by side"), "a writer without a side refused (%d: %s)",
          (int)no_side, e2.msg);
    if (only_left > 0) {
        dds_subscription_matched_status_t m;
        int64_t until = epsil_now_ns() + 10000000000LL;
        do {
            dds_get_subscription_matched_status(only_left, &m);
            epsil_nap(10000000);
        } while (m.current_count < 1 && epsil_now_ns() < until);
    }

    static ctx c;
    memset(&c, 0, sizeof c);
    c.fb = &in_fb;
    epsil_cycle_spec spec = { .trigger = &in_sens, .key = 0, .comps = { &in_fb }, .n_comps = 1, .fraction = FRACTION,
                              .fn = cycle, .ctx = &c };
    svc_thread_arg ta = { .s = &s, .spec = &spec, .rc = 1 };
    pthread_t th;
    pthread_create(&th, NULL, svc_main, &ta);
    c.log.svc_thread = th;

    /* complete cycles, the three inputs in the three orders a rig-sim's publish can give */
    uint64_t k = 1;
    for (int i = 0; i < N_COMPLETE; i++, k++) {
        int64_t t = epsil_now_ns();
        switch (i % 3) {
        case 0: write_sensors(w_sens, k, t); write_fb(&w_fb, 0, k, t); write_fb(&w_fb, 1, k, t); break;
        case 1: write_fb(&w_fb, 0, k, t); write_fb(&w_fb, 1, k, t); write_sensors(w_sens, k, t); break;
        default: write_fb(&w_fb, 1, k, t); write_sensors(w_sens, k, t); write_fb(&w_fb, 0, k, t); break;
        }
        epsil_nap(1000000);
    }
    CHECK(wait_for(&c.log, N_COMPLETE), "%d complete cycles ran (%d)", N_COMPLETE, c.log.n);
    if (only_left > 0) {
        int left = 0, right = 0;
        epsil_ActuatorFeedback fb[16];
        void *ptrs[16];
        dds_sample_info_t si[16];
        for (int i = 0; i < 16; i++)
            ptrs[i] = &fb[i];
        dds_return_t n;
        while ((n = dds_take(only_left, ptrs, si, 16, 16)) > 0)
            for (int i = 0; i < n; i++)
                if (si[i].valid_data) {
                    if (fb[i].side == 0)
                        left++;
                    else
                        right++;
                }
        /* (it keeps the last EPSIL_CONTROL_READER_DEPTH of them) */
        CHECK(left > 0 && right == 0, "the left-side reader got %d left and %d right samples", left,
              right);
        dds_delete(only_left);
    }
    int in_order = 1, early = 0, incomplete = 0, on_svc = 0;
    const int64_t budget = (int64_t)(FRACTION * (double)PERIOD_NS);
    for (int i = 0; i < c.log.n && i < N_COMPLETE; i++) {
        if (c.log.seq[i] != (uint64_t)i + 1)
            in_order = 0;
        if (!c.log.complete[i]) {
            incomplete++; /* only once its deadline passed (the writer was held up that long) */
            if (c.log.at_ns[i] < c.log.t_source_ns[i] + budget)
                early++;
        }
        on_svc += c.log.on_svc_thread[i];
    }
    CHECK(in_order, "each cycle once, in order");
    CHECK(early == 0, "every cycle ran with both feedbacks or after its deadline (%d without one, %d of them early)",
          incomplete, early);
    if (on_arrival)
        CHECK(on_svc * 2 < N_COMPLETE, "stepped on arrival: %d of %d complete cycles on the delivering thread",
              N_COMPLETE - on_svc, N_COMPLETE);
    else
        CHECK(on_svc == N_COMPLETE, "stepped on the service's thread: %d of %d", on_svc, N_COMPLETE);

    /* a cycle whose right feedback never comes: it runs at its deadline, without it */
    int64_t t = epsil_now_ns();
    write_sensors(w_sens, k, t);
    write_fb(&w_fb, 0, k, t);
    int64_t deadline = t + (int64_t)(FRACTION * (double)PERIOD_NS);
    CHECK(wait_for(&c.log, N_COMPLETE + 1), "the cycle with a missing companion ran");
    int j = N_COMPLETE;
    if (c.log.n > j) {
        CHECK(c.log.seq[j] == k && !c.log.complete[j], "it is cycle %llu, without the right feedback",
              (unsigned long long)k);
        CHECK(c.log.at_ns[j] >= deadline, "not before its deadline (%.3f ms after it)",
              (double)(c.log.at_ns[j] - deadline) * 1e-6);
        CHECK(c.log.on_svc_thread[j], "on the service's thread");
    }
    /* its late companion changes nothing; the next cycle runs as usual */
    write_fb(&w_fb, 1, k, epsil_now_ns());
    k++;
    t = epsil_now_ns();
    write_sensors(w_sens, k, t);
    write_fb(&w_fb, 0, k, t);
    write_fb(&w_fb, 1, k, t);
    CHECK(wait_for(&c.log, N_COMPLETE + 2) && c.log.seq[N_COMPLETE + 1] == k && c.log.complete[N_COMPLETE + 1],
          "the next cycle ran once, complete");

    /* an error from the cycle function stops the service and is returned */
    t = epsil_now_ns();
    write_fb(&w_fb, 0, STOP_SEQ, t);
    write_fb(&w_fb, 1, STOP_SEQ, t);
    write_sensors(w_sens, STOP_SEQ, t);
    pthread_join(th, NULL);
    CHECK(ta.rc == -ECANCELED, "epsil_svc_run returned the cycle's error (%d)", ta.rc);
    CHECK(c.log.n == N_COMPLETE + 2, "no cycle ran after it (%d)", c.log.n);
    dds_delete(pp);
    epsil_svc_fini(&s);
}

int main(int argc, char **argv)
{
    int domain = 73;
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--domain") == 0 && i + 1 < argc)
            domain = atoi(argv[++i]);
    setvbuf(stdout, NULL, _IOLBF, 0);
    run_case(1, domain);
    run_case(0, domain);
    printf("%s: %d failure(s)\n", failures ? "FAIL" : "PASS", failures);
    return failures ? 1 : 0;
}
