/* A service's command line as the supervisor and the tests build it (supervise/spawn.h
 * epsil_svc_cmd_argv): the options given, in pairs, none of those not given, the hosted services
 * last, after a prefix (ip netns exec ...), NULL-terminated; a vector too small is -E2BIG. */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "supervise/spawn.h"

static void expect_argv(char **av, const char *const *want)
{
    int i = 0;
    for (; want[i]; i++) {
        assert_non_null(av[i]);
        assert_string_equal(av[i], want[i]);
    }
    assert_null(av[i]);
}

static void test_controller(void **state)
{
    (void)state;
    epsil_svc_cmd c = { .exe = "/x/epsil-actuator-controller", .profile = "net", .domain = "42",
                        .rt_priority = "10", .side = "right" };
    char *av[16];
    assert_int_equal(epsil_svc_cmd_argv(&c, av, 0, 16), 9);
    static const char *const want[] = { "/x/epsil-actuator-controller", "--profile", "net", "--domain", "42",
                                        "--rt-priority", "10", "--side", "right", NULL };
    expect_argv(av, want);
}

static void test_compose_after_prefix(void **state)
{
    (void)state;
    epsil_svc_cmd c = { .exe = "/x/epsil-compose", .profile = "net", .domain = "7", .lockstep = 1,
                        .manoeuvre = "weave60", .duration = "5", .hosted = { "vehicle-gateway", "shaper" },
                        .n_hosted = 2 };
    char *av[32] = { "/usr/sbin/ip", "netns", "exec", "epsil-1-vehicle" };
    int n = epsil_svc_cmd_argv(&c, av, 4, 32);
    assert_int_equal(n, 4 + 1 + 8 + 1 + 2);
    static const char *const want[] = { "/usr/sbin/ip", "netns", "exec", "epsil-1-vehicle", "/x/epsil-compose",
                                        "--profile", "net", "--domain", "7", "--manoeuvre", "weave60", "--duration",
                                        "5", "--lockstep", "vehicle-gateway", "shaper", NULL };
    expect_argv(av, want);
}

static void test_recorder_and_too_small(void **state)
{
    (void)state;
    epsil_svc_cmd c = { .exe = "/x/epsil-recorder", .profile = "shm", .domain = "3", .out = "/r/rec.h5" };
    char *av[8];
    /* exe + 3 pairs + NULL: 8 entries, it fits exactly */
    assert_int_equal(epsil_svc_cmd_argv(&c, av, 0, 8), 7);
    static const char *const want[] = { "/x/epsil-recorder", "--profile", "shm", "--domain", "3", "--out",
                                        "/r/rec.h5", NULL };
    expect_argv(av, want);
    /* one pair more does not, nor the same after a prefix */
    c.config = "a.ini";
    assert_int_equal(epsil_svc_cmd_argv(&c, av, 0, 8), -E2BIG);
    c.config = NULL;
    assert_int_equal(epsil_svc_cmd_argv(&c, av, 1, 8), -E2BIG);
    c.n_hosted = 9; /* more than hosted[] holds */
    assert_int_equal(epsil_svc_cmd_argv(&c, av, 0, 32), -E2BIG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_controller),
        cmocka_unit_test(test_compose_after_prefix),
        cmocka_unit_test(test_recorder_and_too_small),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
