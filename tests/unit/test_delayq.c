/* The delay queue of epsil-netdelay (common/supervise/delayq.c) against netem's model: delay + a uniform
 * jitter in [-J, +J] (mean delay, variance J^2/3, bounds), Bernoulli loss (binomial spread),
 * releases in time order, FIFO order without jitter, a clear error when full. Fixed seeds. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "supervise/delayq.h"

#define N_PKT 100000
#define MS 1000000LL

static epsil_delayq *make(int64_t delay_ns, int64_t jitter_ns, double loss, uint64_t seed, size_t cap)
{
    epsil_delayq_cfg c = { .delay_ns = delay_ns, .jitter_ns = jitter_ns, .loss = loss, .seed = seed,
                           .capacity = cap };
    epsil_error e = { 0 };
    epsil_delayq *q = epsil_delayq_new(&c, &e);
    if (!q)
        fail_msg("epsil_delayq_new: %s", e.msg);
    return q;
}

/* N packets 10 us apart (a 2 ms delay holds ~200 at once, jitter reorders them), popped as time
 * advances in 7 us steps: every packet comes out once, none before its release, in release order;
 * the applied delays (release - arrival) have the uniform's mean, variance and bounds. */
static void delay_and_jitter_statistics(void **state)
{
    (void)state;
    const int64_t d = 2 * MS, j = 1 * MS;
    epsil_delayq *q = make(d, j, 0.0, 42, 4096);
    static unsigned char seen[N_PKT];
    memset(seen, 0, sizeof seen);
    double sum = 0, sum2 = 0, mn = INFINITY, mx = -INFINITY;
    int64_t last_release = INT64_MIN, now = 0;
    size_t pushed = 0, popped = 0, reordered = 0;
    uint32_t last_id = 0;
    epsil_delayq_pkt out[64];
    while (popped < N_PKT) {
        while (pushed < N_PKT && (int64_t)pushed * 10000 <= now) {
            assert_int_equal(epsil_delayq_push(q, (uint32_t)pushed, (int64_t)pushed * 10000, NULL, NULL), 0);
            pushed++;
        }
        size_t k = epsil_delayq_pop_due(q, now, out, 64);
        for (size_t i = 0; i < k; i++) {
            const epsil_delayq_pkt *p = &out[i];
            assert_true(p->id < N_PKT);
            assert_int_equal(seen[p->id], 0);
            seen[p->id] = 1;
            assert_false(p->lost);
            assert_true(p->arrival_ns == (int64_t)p->id * 10000);
            assert_true(p->release_ns <= now);          /* never early */
            assert_true(p->release_ns >= last_release); /* time order */
            last_release = p->release_ns;
            if (popped > 0 && p->id < last_id)
                reordered++;
            last_id = p->id;
            double dl = (double)(p->release_ns - p->arrival_ns);
            sum += dl;
            sum2 += dl * dl;
            mn = fmin(mn, dl);
            mx = fmax(mx, dl);
            popped++;
        }
        if (epsil_delayq_len(q))
            assert_true(epsil_delayq_next_release_ns(q) >= last_release);
        now += 7000;
    }
    assert_int_equal(epsil_delayq_len(q), 0);
    assert_true(epsil_delayq_next_release_ns(q) == INT64_MAX);
    double mean = sum / N_PKT, var = sum2 / N_PKT - mean * mean;
    double sigma2 = (double)j * (double)j / 3.0;                  /* uniform on [-J, J] */
    double se_mean = sqrt(sigma2 / N_PKT);
    double se_var = sqrt(4.0 * pow((double)j, 4) / 45.0 / N_PKT); /* (mu4 - sigma^4) / N, mu4 = J^4/5 */
    print_message("mean %.1f ns (%+.2f se), var %.4g (expect %.4g, %+.2f se), min %.0f, max %.0f, %zu reordered\n",
                  mean, (mean - (double)d) / se_mean, var, sigma2, (var - sigma2) / se_var, mn, mx, reordered);
    assert_true(fabs(mean - (double)d) < 3.0 * se_mean);
    assert_true(fabs(var - sigma2) < 3.0 * se_var);
    assert_true(mn >= (double)(d - j) && mx <= (double)(d + j));
    /* the whole range is used: P(no draw within 1 % of an end) = 0.995^N ~ 1e-218 */
    assert_true(mn < (double)d - 0.99 * (double)j && mx > (double)d + 0.99 * (double)j);
    assert_true(reordered > 0); /* 10 us apart, +-1 ms of jitter: netem reorders such packets too */
    epsil_delayq_free(q);
}

/* a jitter larger than the delay: the release is clamped at the arrival, never before it */
static void clamped_at_arrival(void **state)
{
    (void)state;
    epsil_delayq *q = make(1 * MS, 3 * MS, 0.0, 7, 16);
    int clamped = 0;
    for (int i = 0; i < 2000; i++) {
        epsil_delayq_pkt p, o;
        assert_int_equal(epsil_delayq_push(q, (uint32_t)i, 5 * MS, &p, NULL), 0);
        assert_true(p.release_ns >= p.arrival_ns && p.release_ns <= 5 * MS + 4 * MS);
        clamped += p.release_ns == p.arrival_ns;
        assert_int_equal(epsil_delayq_pop_due(q, INT64_MAX, &o, 1), 1);
        assert_int_equal(o.id, (uint32_t)i);
    }
    /* P(d + U(-3, 3) <= 0) = 1/3 */
    double frac = clamped / 2000.0, se = sqrt((1.0 / 3) * (2.0 / 3) / 2000);
    assert_true(fabs(frac - 1.0 / 3) < 3 * se);
    epsil_delayq_free(q);
}

/* loss p: the lost fraction is binomial (within 3 sigma), lost packets are due at their arrival */
static void loss_fraction(void **state)
{
    (void)state;
    const double p = 0.05;
    epsil_delayq *q = make(2 * MS, 1 * MS, p, 1234, 8);
    size_t lost = 0;
    for (size_t i = 0; i < N_PKT; i++) {
        epsil_delayq_pkt in, o;
        int64_t t = (int64_t)i * MS;
        assert_int_equal(epsil_delayq_push(q, (uint32_t)i, t, &in, NULL), 0);
        if (in.lost) {
            assert_true(in.release_ns == t);
            assert_int_equal(epsil_delayq_pop_due(q, t, &o, 1), 1);
            assert_true(o.lost && o.id == (uint32_t)i);
            lost++;
        } else {
            assert_int_equal(epsil_delayq_pop_due(q, t, &o, 1), 0); /* not due yet */
            assert_int_equal(epsil_delayq_pop_due(q, in.release_ns, &o, 1), 1);
            assert_false(o.lost);
        }
    }
    double frac = (double)lost / N_PKT, sigma = sqrt(p * (1 - p) / N_PKT);
    print_message("lost %zu of %d (%.4f, expect %.4f +- %.4f)\n", lost, N_PKT, frac, p, sigma);
    assert_true(fabs(frac - p) < 3 * sigma);
    epsil_delayq_free(q);
}

/* zero jitter: a plain FIFO, also for packets that arrive at the same instant */
static void zero_jitter_keeps_fifo(void **state)
{
    (void)state;
    epsil_delayq *q = make(2 * MS, 0, 0.0, 3, 1000);
    for (uint32_t i = 0; i < 1000; i++)
        assert_int_equal(epsil_delayq_push(q, i, (int64_t)(i / 10) * 1000, NULL, NULL), 0);
    assert_true(epsil_delayq_next_release_ns(q) == 2 * MS);
    static epsil_delayq_pkt out[1000];
    assert_int_equal(epsil_delayq_pop_due(q, 2 * MS - 1, out, 1000), 0);
    size_t k = epsil_delayq_pop_due(q, 2 * MS + 49 * 1000, out, 1000); /* arrivals 0..49 us */
    assert_int_equal(k, 500);
    k += epsil_delayq_pop_due(q, INT64_MAX, out + k, 1000 - k);
    assert_int_equal(k, 1000);
    for (uint32_t i = 0; i < 1000; i++) {
        assert_int_equal(out[i].id, i);
        assert_true(out[i].release_ns == out[i].arrival_ns + 2 * MS);
    }
    epsil_delayq_free(q);
}

/* the same seed gives the same releases, another seed others */
static void seeded(void **state)
{
    (void)state;
    epsil_delayq *a = make(2 * MS, 1 * MS, 0.1, 99, 4), *b = make(2 * MS, 1 * MS, 0.1, 99, 4),
                 *c = make(2 * MS, 1 * MS, 0.1, 100, 4);
    int differ = 0;
    for (uint32_t i = 0; i < 100; i++) {
        epsil_delayq_pkt pa, pb, pc, o;
        assert_int_equal(epsil_delayq_push(a, i, 0, &pa, NULL), 0);
        assert_int_equal(epsil_delayq_push(b, i, 0, &pb, NULL), 0);
        assert_int_equal(epsil_delayq_push(c, i, 0, &pc, NULL), 0);
        assert_true(pa.release_ns == pb.release_ns && pa.lost == pb.lost);
        differ += pa.release_ns != pc.release_ns;
        epsil_delayq_pop_due(a, INT64_MAX, &o, 1);
        epsil_delayq_pop_due(b, INT64_MAX, &o, 1);
        epsil_delayq_pop_due(c, INT64_MAX, &o, 1);
    }
    assert_true(differ > 90);
    epsil_delayq_free(a);
    epsil_delayq_free(b);
    epsil_delayq_free(c);
}

static void capacity_and_bad_settings(void **state)
{
    (void)state;
    epsil_delayq *q = make(2 * MS, 1 * MS, 0.0, 1, 4);
    for (uint32_t i = 0; i < 4; i++)
        assert_int_equal(epsil_delayq_push(q, i, 0, NULL, NULL), 0);
    epsil_error e = { 0 };
    assert_int_equal(epsil_delayq_push(q, 4, 0, NULL, &e), -ENOBUFS);
    assert_int_equal(e.code, -ENOBUFS);
    assert_non_null(strstr(e.msg, "full"));
    assert_non_null(strstr(e.msg, "4 packets"));
    assert_int_equal(epsil_delayq_len(q), 4);
    epsil_delayq_pkt o;
    assert_int_equal(epsil_delayq_pop_due(q, INT64_MAX, &o, 1), 1); /* room again */
    assert_int_equal(epsil_delayq_push(q, 5, 0, NULL, NULL), 0);
    epsil_delayq_free(q);

    const epsil_delayq_cfg bad[] = {
        { .delay_ns = -1, .capacity = 4 },
        { .jitter_ns = -1, .capacity = 4 },
        { .loss = 1.5, .capacity = 4 },
        { .loss = NAN, .capacity = 4 },
        { .capacity = 0 },
    };
    const char *const needle[] = { "delay", "jitter", "loss", "loss", "capacity" };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        epsil_error be = { 0 };
        assert_null(epsil_delayq_new(&bad[i], &be));
        assert_int_equal(be.code, -EINVAL);
        assert_non_null(strstr(be.msg, needle[i]));
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(delay_and_jitter_statistics),
        cmocka_unit_test(clamped_at_arrival),
        cmocka_unit_test(loss_fraction),
        cmocka_unit_test(zero_jitter_keeps_fifo),
        cmocka_unit_test(seeded),
        cmocka_unit_test(capacity_and_bad_settings),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
