/* The run lock (supervise/runlock.h) in a fresh directory: the paths (host-wide for shm, per
 * domain for every profile), the owner's text back from its format, a second taker refused with
 * -EBUSY naming the first's pid, domain and profile, a net run on another domain not, a net run
 * on the same domain as a shm run refused, and the lock free again after the release. flock
 * locks belong to the open file, so two takers in one process meet as two processes do. */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "supervise/runlock.h"

static char dir[64];

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof dir, "/tmp/test_runlock.XXXXXX");
    return mkdtemp(dir) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    char p[128];
    snprintf(p, sizeof p, "%s/epsil-up-shm.lock", dir);
    unlink(p);
    for (int d = 0; d < 233; d++) {
        snprintf(p, sizeof p, "%s/epsil-up-domain-%d.lock", dir, d);
        unlink(p);
    }
    rmdir(dir);
    return 0;
}

static void test_paths(void **state)
{
    (void)state;
    char p[64];
    assert_int_equal(epsil_runlock_path("/run/epsil", 1, 7, p, sizeof p), 0);
    assert_string_equal(p, "/run/epsil/epsil-up-shm.lock");
    assert_int_equal(epsil_runlock_path("/run/epsil", 0, 61, p, sizeof p), 0);
    assert_string_equal(p, "/run/epsil/epsil-up-domain-61.lock");
    assert_int_equal(epsil_runlock_path("/run/epsil", 0, 61, p, 10), -ENAMETOOLONG);
}

static void test_text(void **state)
{
    (void)state;
    epsil_runlock_info a = { .pid = 4242, .domain = 61, .since_unix = 1800000000LL }, b;
    snprintf(a.profile, sizeof a.profile, "shm");
    char text[256];
    int n = epsil_runlock_format(&a, text, sizeof text);
    assert_true(n > 0 && (size_t)n < sizeof text);
    assert_non_null(strstr(text, "pid 4242\n"));
    /* 1800000000 s after the epoch is 2027-01-15T08:00:00Z */
    assert_non_null(strstr(text, "2027-01-15T08:00:00Z"));
    assert_int_equal(epsil_runlock_parse(text, &b), 0);
    assert_int_equal(b.pid, 4242);
    assert_int_equal(b.domain, 61);
    assert_string_equal(b.profile, "shm");
    assert_true(b.since_unix == 1800000000LL);
    char d[160];
    epsil_runlock_describe(&b, 1800000006LL, d, sizeof d);
    assert_non_null(strstr(d, "pid 4242"));
    assert_non_null(strstr(d, "domain 61"));
    assert_non_null(strstr(d, "08:00:00"));
    assert_non_null(strstr(d, "6 s ago"));
    /* without a pid or a domain it is not an owner's text */
    assert_int_equal(epsil_runlock_parse("domain 3\n", &b), -EINVAL);
    assert_int_equal(epsil_runlock_parse("pid 3\n", &b), -EINVAL);
    assert_int_equal(epsil_runlock_parse("", &b), -EINVAL);
}

static void test_second_refused(void **state)
{
    (void)state;
    epsil_runlock a, b;
    char why[400] = "", mine[32];
    snprintf(mine, sizeof mine, "pid %ld,", (long)getpid());
    assert_int_equal(epsil_runlock_take(dir, "shm", 61, &a, why, sizeof why), 0);
    /* a second shm run, any domain: the host's RouDi is taken */
    assert_int_equal(epsil_runlock_take(dir, "shm", 90, &b, why, sizeof why), -EBUSY);
    assert_non_null(strstr(why, mine));
    assert_non_null(strstr(why, "domain 61"));
    assert_non_null(strstr(why, "profile shm"));
    assert_int_equal(b.fd[0], -1);
    assert_int_equal(b.fd[1], -1);
    /* a net run on the same domain: refused; on another: runs */
    assert_int_equal(epsil_runlock_take(dir, "net", 61, &b, why, sizeof why), -EBUSY);
    assert_non_null(strstr(why, "epsil-up-domain-61.lock"));
    assert_int_equal(epsil_runlock_take(dir, "net", 62, &b, why, sizeof why), 0);
    epsil_runlock c;
    assert_int_equal(epsil_runlock_take(dir, "net", 62, &c, why, sizeof why), -EBUSY);
    assert_non_null(strstr(why, "profile net"));
    epsil_runlock_release(&b);
    epsil_runlock_release(&a);
    /* released: free again, and a net run on 61 sees none */
    assert_int_equal(epsil_runlock_take(dir, "net", 61, &b, why, sizeof why), 0);
    assert_int_equal(epsil_runlock_take(dir, "shm", 70, &a, why, sizeof why), 0);
    epsil_runlock_release(&a);
    epsil_runlock_release(&b);
    epsil_runlock_release(&b); /* twice: harmless */
}

static void test_missing_dir(void **state)
{
    (void)state;
    epsil_runlock a;
    char why[400] = "";
    assert_int_equal(epsil_runlock_take("/nonexistent/epsil", "net", 5, &a, why, sizeof why), -ENOENT);
    assert_non_null(strstr(why, "/nonexistent/epsil/epsil-up-domain-5.lock"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_paths),
        cmocka_unit_test(test_text),
        cmocka_unit_test(test_second_refused),
        cmocka_unit_test(test_missing_dir),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
