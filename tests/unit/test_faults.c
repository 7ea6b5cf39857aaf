/* Fault specs (supervise/faults.h) against their grammar: KIND:TARGET with KIND kill, stop,
 * restart (TARGET a service as a hosts file names it, nothing after it) or netem (TARGET a host,
 * then delay=MS, jitter=MS, loss=PCT, comma-separated, at least one, loss at most 100 %, an
 * optional "ms" or "%" after a number). Every refusal says -EINVAL and quotes the spec. */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "supervise/faults.h"
#include "supervise/stack.h"

static void test_service_faults(void **state)
{
    (void)state;
    static const struct {
        const char *spec;
        int kind, svc;
    } ok[] = {
        { "kill:vehicle-gateway", EPSIL_FAULT_KILL, EPSIL_SVC_GATEWAY },
        { "stop:rack-fusion", EPSIL_FAULT_STOP, EPSIL_SVC_FUSION },
        { "restart:actuator-controller-right", EPSIL_FAULT_RESTART, EPSIL_SVC_CTL_R },
        { "stop:recorder", EPSIL_FAULT_STOP, EPSIL_SVC_RECORDER },
        { "kill:rig-sim", EPSIL_FAULT_KILL, EPSIL_SVC_RIG },
    };
    for (size_t i = 0; i < sizeof ok / sizeof ok[0]; i++) {
        epsil_fault_spec f;
        epsil_error err = { 0 };
        assert_int_equal(epsil_fault_parse(ok[i].spec, &f, &err), 0);
        assert_int_equal(f.kind, ok[i].kind);
        assert_int_equal(f.svc, ok[i].svc);
        assert_string_equal(f.text, ok[i].spec);
        assert_int_equal(strcspn(ok[i].spec, ":"), strlen(epsil_fault_kind_names[f.kind]));
    }
    /* the kinds' names are the specs' words */
    assert_string_equal(epsil_fault_kind_names[EPSIL_FAULT_KILL], "kill");
    assert_string_equal(epsil_fault_kind_names[EPSIL_FAULT_STOP], "stop");
    assert_string_equal(epsil_fault_kind_names[EPSIL_FAULT_RESTART], "restart");
    assert_string_equal(epsil_fault_kind_names[EPSIL_FAULT_NETEM], "netem");
}

static void test_netem(void **state)
{
    (void)state;
    epsil_fault_spec f;
    epsil_error err = { 0 };
    assert_int_equal(epsil_fault_parse("netem:vehicle:delay=2,jitter=1", &f, &err), 0);
    assert_int_equal(f.kind, EPSIL_FAULT_NETEM);
    assert_string_equal(f.host, "vehicle");
    assert_true(f.delay_ms == 2.0 && f.jitter_ms == 1.0 && f.loss_pct == 0.0);
    /* units after the numbers, any order, loss alone, loss at its bound */
    assert_int_equal(epsil_fault_parse("netem:rig:loss=2.5%,delay=10ms", &f, &err), 0);
    assert_true(f.delay_ms == 10.0 && f.jitter_ms == 0.0 && f.loss_pct == 2.5);
    assert_string_equal(f.host, "rig");
    assert_int_equal(epsil_fault_parse("netem:logging:loss=100", &f, &err), 0);
    assert_true(f.loss_pct == 100.0);
}

static void test_refused(void **state)
{
    (void)state;
    static const char *const bad[] = {
        "kill",                          /* no target */
        "pause:shaper",                  /* no such kind */
        "kill:nosuch",                   /* no such service */
        "stop:shaper:now",               /* nothing after a service */
        "kill:actuator-controller",      /* a controller is named by its side */
        "netem:vehicle",                 /* netem without a setting */
        "netem:vehicle:delay=0",         /* nor with nothing to do */
        "netem:vehicle:delay",           /* a setting without a value */
        "netem:vehicle:delay=x",         /* not a number */
        "netem:vehicle:delay=-1",        /* negative */
        "netem:vehicle:delay=2s",        /* a unit it does not take */
        "netem:vehicle:loss=101",        /* more than every packet */
        "netem:vehicle:rate=5",          /* no such setting */
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        epsil_fault_spec f;
        epsil_error err = { 0 };
        assert_int_equal(epsil_fault_parse(bad[i], &f, &err), -EINVAL);
        assert_int_equal(err.code, -EINVAL);
        assert_non_null(strstr(err.msg, bad[i]));
    }
}

static void test_service_names(void **state)
{
    (void)state;
    /* the hosts file's names, each its own index; anything else none */
    for (int i = 0; i < EPSIL_SVC_N; i++)
        assert_int_equal(epsil_svc_index(epsil_svc_names[i]), i);
    assert_int_equal(epsil_svc_index("actuator-controller"), -1);
    assert_int_equal(epsil_svc_index("monitor"), -1);
    assert_int_equal(epsil_svc_index(""), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_service_faults),
        cmocka_unit_test(test_netem),
        cmocka_unit_test(test_refused),
        cmocka_unit_test(test_service_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
