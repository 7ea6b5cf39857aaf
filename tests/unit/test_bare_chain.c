/* The bare chain (common/supervise/bare_chain.c), the floor of a pipeline of processes: every token stage 0
 * sends reaches every stage (pipes lose nothing), a token's age only grows down the chain (so
 * every quantile of it does), and a stall of stage 0 is counted at every depth as the periods it
 * lasted, by the same rule as the bare loop's missed periods. Only lower bounds on misses: this
 * VM adds its own. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cmocka.h>

#include "core/histogram.h"
#include "supervise/netns.h"
#include "supervise/floor.h"

static void nap_ms(long ms)
{
    struct timespec ts = { ms / 1000, (ms % 1000) * 1000000L };
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}

static void test_bad_stage_count(void **state)
{
    (void)state;
    int fd = -1;
    assert_int_equal(epsil_bare_chain_start(1.0, 0, -1, 1, NULL, &fd), -EINVAL);
    assert_int_equal(epsil_bare_chain_start(1.0, 0, -1, EPSIL_BARE_CHAIN_MAX + 1, NULL, &fd), -EINVAL);
    assert_int_equal(fd, -1);
}

static void stall_counted_at_every_depth(const epsil_bare_route *route)
{
    int fd = -1;
    pid_t pid = epsil_bare_chain_start(2.5, 0, -1, 6, route, &fd);
    assert_true(pid > 0);
    nap_ms(800);
    /* stage 0 (the leader, the chain's clock) stops for 60 ms: 60 periods without a token */
    assert_int_equal(kill(pid, SIGSTOP), 0);
    nap_ms(60);
    assert_int_equal(kill(pid, SIGCONT), 0);
    nap_ms(2500); /* it ends by itself */
    epsil_bare_chain_result r;
    assert_int_equal(epsil_bare_chain_finish(pid, fd, &r), 0);
    assert_int_equal(r.stages, 6);
    assert_int_equal(r.udp, route != NULL);
    /* the loop's own missed periods: a wake-up 60 ms late misses 60 periods (59 at least, as
     * the stop can land just after a wake-up) */
    assert_true(r.loop.missed >= 59);
    assert_true(r.loop.cycles > 1000 && r.loop.cycles <= 2500);
    for (int h = 1; h < r.stages; h++) {
        /* one token per cycle of stage 0, none lost on the way */
        assert_int_equal(r.stage[h].samples, r.loop.cycles);
        /* a silence of >= 60 ms: one miss past 1 ms + 1 ms of tolerance, one per period after
         * (58); 55, as a token delayed just before the stop shortens the silence that follows */
        assert_true(r.stage[h].misses >= 55);
        assert_int_equal(r.stage[h].age.count, r.stage[h].samples);
        if (h > 1) {
            /* a token reaches stage h after stage h-1: its age there is at least as large, so
             * is every quantile of the ages */
            for (int q = 0; q < 3; q++) {
                double qq = q == 0 ? 0.5 : q == 1 ? 0.9 : 0.99;
                assert_true(epsil_hist_quantile(&r.stage[h].age, qq) >= epsil_hist_quantile(&r.stage[h - 1].age, qq));
            }
            assert_true(r.stage[h].age.max_ns >= r.stage[h - 1].age.max_ns);
        }
    }
    assert_true(epsil_bare_chain_floor(&r, 0) == epsil_bare_floor_rate(&r.loop));
    assert_true(isnan(epsil_bare_chain_floor(&r, -1)));
    assert_true(isnan(epsil_bare_chain_floor(&r, 6)));
    double rate5 = epsil_bare_chain_floor(&r, 5);
    assert_true(rate5 >= 55.0 / (double)(r.stage[5].samples + r.stage[5].misses) && rate5 < 1.0);
    /* the depth an input compares with: hops from rig-sim's publish */
    assert_int_equal(epsil_topic_hops("RigSensors"), 1);
    assert_int_equal(epsil_topic_hops("ActuatorFeedback/L"), 1);
    assert_int_equal(epsil_topic_hops("TieRodCommand"), 4);
    assert_int_equal(epsil_topic_hops("ActuatorCommand/R"), 5);
}

static void test_stall_counted_at_every_depth(void **state)
{
    (void)state;
    stall_counted_at_every_depth(NULL);
}

/* The same chain on a route, each stage woken by a UDP datagram (here all on loopback, in this
 * namespace): the same counts, as loopback loses nothing at 16 bytes a millisecond. */
static void test_udp_route_stall_counted(void **state)
{
    (void)state;
    epsil_bare_route r;
    memset(&r, 0, sizeof r);
    for (int i = 0; i < 6; i++)
        r.addr[i] = "127.0.0.1";
    stall_counted_at_every_depth(&r);
}

/* A route that cannot be made fails the chain (its leader), with the cause on stderr. */
static void test_udp_route_bad_address(void **state)
{
    (void)state;
    epsil_bare_route r;
    memset(&r, 0, sizeof r);
    r.addr[0] = "127.0.0.1";
    r.addr[1] = "not-an-address";
    int fd = -1;
    pid_t pid = epsil_bare_chain_start(1.0, 0, -1, 2, &r, &fd);
    assert_true(pid > 0);
    epsil_bare_chain_result res;
    assert_int_equal(epsil_bare_chain_finish(pid, fd, &res), -1);
}

/* The chain of deploy/hosts/three-hosts.ini (rig: rig-sim, rack-fusion, both controllers; vehicle:
 * gateway, shaper): a stage per service, or with one process per host rig -> vehicle -> rig; and
 * the stage each input compares with is the host crossings on its sample's way from rig-sim's
 * tick, read off the layout. */
static void test_three_hosts_route(void **state)
{
    (void)state;
    const char *root = getenv("EPSIL_SOURCE_ROOT");
    assert_non_null(root);
    char path[1024];
    snprintf(path, sizeof path, "%s/deploy/hosts/three-hosts.ini", root);
    epsil_hosts h;
    epsil_error err = { 0 };
    assert_int_equal(epsil_hosts_load(path, &h, &err), 0);
    epsil_bare_route r;
    assert_int_equal(epsil_bare_route_hosts(&h, 0, &r), 6);
    assert_string_equal(r.addr[0], "10.203.0.1");
    assert_string_equal(r.addr[2], "10.203.0.2");
    assert_string_equal(r.addr[5], "10.203.0.1");
    assert_int_equal(epsil_bare_route_hosts(&h, 1, &r), 3);
    assert_string_equal(r.addr[0], "10.203.0.1");
    assert_string_equal(r.addr[1], "10.203.0.2");
    assert_string_equal(r.addr[2], "10.203.0.1");
    static const struct { const char *topic, *service; int composed, separate; } in[] = {
        { "RigSensors", "rack-fusion", 0, 1 },            /* rig-sim to rack-fusion, on the rig host */
        { "ActuatorFeedback/L", "actuator-controller/L", 0, 1 },
        { "RackState", "vehicle-gateway", 1, 2 },         /* over to the vehicle host */
        { "RackState", "actuator-controller/R", 0, 2 },   /* stays on the rig host */
        { "TieRodTarget", "shaper", 1, 3 },
        { "TieRodCommand", "actuator-controller/L", 2, 4 }, /* and back */
        { "DriverCommand", "rig-sim", 2, 3 },
        { "ActuatorCommand/R", "rig-sim", 2, 5 },
    };
    for (size_t i = 0; i < sizeof in / sizeof in[0]; i++) {
        assert_int_equal(epsil_input_depth(&h, 1, in[i].topic, in[i].service), in[i].composed);
        assert_int_equal(epsil_input_depth(&h, 0, in[i].topic, in[i].service), in[i].separate);
        assert_int_equal(epsil_input_depth(NULL, 1, in[i].topic, in[i].service), in[i].separate);
    }
}

static void test_finish_stops_early(void **state)
{
    (void)state;
    int fd = -1;
    pid_t pid = epsil_bare_chain_start(60.0, 0, -1, 3, NULL, &fd);
    assert_true(pid > 0);
    nap_ms(500);
    epsil_bare_chain_result r;
    assert_int_equal(epsil_bare_chain_finish(pid, fd, &r), 0); /* well before 60 s */
    assert_int_equal(r.stages, 3);
    assert_true(r.loop.cycles > 50 && r.loop.cycles < 5000);
    assert_int_equal(r.stage[2].samples, r.loop.cycles);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_stage_count),
        cmocka_unit_test(test_stall_counted_at_every_depth),
        cmocka_unit_test(test_finish_stops_early),
        cmocka_unit_test(test_udp_route_stall_counted),
        cmocka_unit_test(test_udp_route_bad_address),
        cmocka_unit_test(test_three_hosts_route),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
