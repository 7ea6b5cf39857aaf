/* The hosts file parser of common/supervise/netns.c: the shipped three-host layout, and bad files rejected
 * with file:line of the offending key, section or service. No namespaces are created. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "supervise/netns.h"

static const char *write_tmp(const char *text)
{
    static char path[64];
    snprintf(path, sizeof path, "/tmp/epsil-test-hosts-%d.ini", (int)getpid());
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
    return path;
}

static void expect_error(const char *text, const char *needle)
{
    epsil_hosts h;
    epsil_error err = { 0 };
    const char *path = write_tmp(text);
    assert_true(epsil_hosts_load(path, &h, &err) < 0);
    if (!strstr(err.msg, needle))
        fail_msg("error '%s' lacks '%s'", err.msg, needle);
    unlink(path);
}

static void shipped_layout(void **state)
{
    (void)state;
    const char *root = getenv("EPSIL_SOURCE_ROOT");
    char path[512];
    snprintf(path, sizeof path, "%s/deploy/hosts/three-hosts.ini", root ? root : ".");
    epsil_hosts h;
    epsil_error err = { 0 };
    assert_int_equal(epsil_hosts_load(path, &h, &err), 0);
    assert_int_equal(h.n, 3);
    assert_false(h.multicast);
    assert_string_equal(h.host[0].name, "rig");
    assert_string_equal(h.host[0].address, "10.203.0.1");
    assert_int_equal(epsil_hosts_find(&h, "rig-sim"), 0);
    assert_int_equal(epsil_hosts_find(&h, "actuator-controller-left"), 0);
    assert_int_equal(epsil_hosts_find(&h, "actuator-controller-right"), 0);
    assert_int_equal(epsil_hosts_find(&h, "rack-fusion"), 0);
    assert_int_equal(epsil_hosts_find(&h, "vehicle-gateway"), 1);
    assert_int_equal(epsil_hosts_find(&h, "shaper"), 1);
    assert_int_equal(epsil_hosts_find(&h, "recorder"), 2);
    assert_int_equal(epsil_hosts_find(&h, "monitor"), 2);
    /* the Cyclone file of a host: its address, every host a peer, unicast */
    char xml[64];
    snprintf(xml, sizeof xml, "/tmp/epsil-test-cdds-%d.xml", (int)getpid());
    assert_int_equal(epsil_netns_write_cyclone(&h, 1, xml, &err), 0);
    char buf[4096] = "";
    FILE *f = fopen(xml, "r");
    assert_non_null(f);
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = 0;
    fclose(f);
    unlink(xml);
    assert_non_null(strstr(buf, "<NetworkInterface address=\"10.203.0.2\"/>"));
    assert_non_null(strstr(buf, "<AllowMulticast>false</AllowMulticast>"));
    assert_non_null(strstr(buf, "<Peer address=\"10.203.0.1\"/>"));
    assert_non_null(strstr(buf, "<Peer address=\"10.203.0.3\"/>"));
}

#define NET "[network]\nsubnet = 10.203.0.0/24\n"
#define REST "[host b]\naddress = 10.203.0.2\nservices = vehicle-gateway, shaper, rack-fusion\n"

static void bad_files(void **state)
{
    (void)state;
    expect_error(NET "[host a]\naddress = 10.203.0.1\nservices = rig-sim, actuator-controller-left, "
                     "actuator-controller-right, flux-capacitor\n" REST,
                 ":5: unknown service 'flux-capacitor'");
    expect_error(NET "colour = blue\n", ":3: unknown key 'colour' in [network]");
    expect_error(NET "[host a]\naddres = 10.203.0.1\n", ":4: unknown key 'addres' in [host a]");
    expect_error(NET "[hots a]\naddress = 10.203.0.1\n", ":3: unknown section [hots a]");
    expect_error(NET "[host a]\naddress = 10.203.0.1\nservices = rig-sim, shaper\n[host c]\naddress = 10.203.0.3\n"
                     "services = shaper\n",
                 ":8: service 'shaper' already placed on host 'a'");
    expect_error(NET "[host a]\naddress = 10.204.0.1\nservices = rig-sim, actuator-controller-left, "
                     "actuator-controller-right\n" REST,
                 ":3: host 'a' address 10.204.0.1 is not a host address of 10.203.0.0/24");
    expect_error("[network]\nsubnet = 8.8.8.0/24\n", ":2: subnet '8.8.8.0/24' is not private");
    expect_error(NET "[host a]\naddress = 10.203.0.1\nservices = rig-sim\n", "service 'rack-fusion' is placed on no host");
    expect_error(NET "[host A_1]\naddress = 10.203.0.1\n", ":3: host name 'A_1'");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(shipped_layout),
        cmocka_unit_test(bad_files),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
