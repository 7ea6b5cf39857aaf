/* ROS 2 naming of the epsil topics (dds/profile.h): the names rmw_cyclonedds gives a ROS 2
 * message PKG/msg/TYPE on topic /NAME are topic "rt/NAME" and type "PKG::msg::dds_::TYPE_"
 * (ROS 2 design, "Topic and Service name mapping to DDS"; rosidl_typesupport_introspection),
 * and the switch that turns them on ($EPSIL_DDS_ROS2_NAMES, [dds] ros2_names). */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "core/params.h"
#include "dds/endpoint.h"
#include "dds/profile.h"

static void test_topic_names(void **state)
{
    (void)state;
    char out[64];
    assert_int_equal(epsil_ros2_topic_name("RackState", out, sizeof out), 0);
    assert_string_equal(out, "rt/RackState");
    assert_int_equal(epsil_ros2_topic_name("ActuatorFeedback", out, sizeof out), 0);
    assert_string_equal(out, "rt/ActuatorFeedback");
    /* "rt/" + 9 characters + NUL = 13 bytes: 12 is too small, and the output is then empty */
    char small[13];
    assert_int_equal(epsil_ros2_topic_name("RackState", small, 12), -ENAMETOOLONG);
    assert_string_equal(small, "");
    assert_int_equal(epsil_ros2_topic_name("RackState", small, 13), 0);
    assert_string_equal(small, "rt/RackState");
}

static void test_type_names(void **state)
{
    (void)state;
    char out[96];
    assert_int_equal(epsil_ros2_type_name("epsil::RackState", out, sizeof out), 0);
    assert_string_equal(out, "epsil::msg::dds_::RackState_");
    assert_int_equal(epsil_ros2_type_name("epsil::ServiceStatus", out, sizeof out), 0);
    assert_string_equal(out, "epsil::msg::dds_::ServiceStatus_");
    /* nested modules keep the whole path before the type; no module: the type alone */
    assert_int_equal(epsil_ros2_type_name("a::b::T", out, sizeof out), 0);
    assert_string_equal(out, "a::b::msg::dds_::T_");
    assert_int_equal(epsil_ros2_type_name("T", out, sizeof out), 0);
    assert_string_equal(out, "msg::dds_::T_");
    char small[8];
    assert_int_equal(epsil_ros2_type_name("epsil::RackState", small, sizeof small), -ENAMETOOLONG);
    assert_string_equal(small, "");
}

/* every topic of the table has both names, and they fit the buffers endpoint.c uses */
static void test_every_topic(void **state)
{
    (void)state;
    size_t n = 0;
    const epsil_topic_info *t = epsil_topic_table(&n);
    assert_int_equal(n, EPSIL_T_COUNT);
    for (size_t i = 0; i < n; i++) {
        char name[96], type[160], want[160];
        assert_int_equal(epsil_ros2_topic_name(t[i].name, name, sizeof name), 0);
        assert_int_equal(strncmp(name, "rt/", 3), 0);
        assert_string_equal(name + 3, t[i].name);
        assert_int_equal(epsil_ros2_type_name(t[i].desc->m_typename, type, sizeof type), 0);
        /* the IDL module is epsil and every topic's type is named as the topic */
        snprintf(want, sizeof want, "epsil::msg::dds_::%s_", t[i].name);
        assert_string_equal(type, want);
    }
}

static void test_switch(void **state)
{
    (void)state;
    unsetenv(EPSIL_DDS_ROS2_NAMES_ENV);
    assert_int_equal(epsil_dds_ros2_names(), 0);
    setenv(EPSIL_DDS_ROS2_NAMES_ENV, "0", 1);
    assert_int_equal(epsil_dds_ros2_names(), 0);
    setenv(EPSIL_DDS_ROS2_NAMES_ENV, "yes", 1);
    assert_int_equal(epsil_dds_ros2_names(), 0); /* only "1" turns it on */
    unsetenv(EPSIL_DDS_ROS2_NAMES_ENV);
    epsil_error err = { 0 };
    epsil_params p;
    epsil_params_defaults(&p);
    assert_int_equal(p.dds.ros2_names, 0); /* off by default */
    assert_int_equal(epsil_dds_naming_apply(p.dds.ros2_names, &err), 0);
    assert_int_equal(epsil_dds_ros2_names(), 0);
    assert_null(getenv(EPSIL_DDS_ROS2_NAMES_ENV));
    assert_int_equal(epsil_params_set(&p, "dds", "ros2_names", "1", &err), 0);
    assert_int_equal(epsil_dds_naming_apply(p.dds.ros2_names, &err), 0);
    assert_int_equal(epsil_dds_ros2_names(), 1);
    assert_string_equal(getenv(EPSIL_DDS_ROS2_NAMES_ENV), "1");
    unsetenv(EPSIL_DDS_ROS2_NAMES_ENV);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_topic_names),
        cmocka_unit_test(test_type_names),
        cmocka_unit_test(test_every_topic),
        cmocka_unit_test(test_switch),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
