/* An outside client of the bench in Cyclone DDS C (docs/interop.md): its own participant on the
 * net profile's configuration (CYCLONEDDS_URI=file://deploy/cyclonedds-net.xml, set by the
 * caller), the idlc types of idl/, none of common/dds.
 *
 *   epsil-cyclone-sub --domain N --seconds S --out FILE [--ros2]
 *
 * The same readers and the same lines as epsil-fastdds-sub (fastdds_sub.cpp): RackState,
 * ActuatorFeedback on a subscriber of partition side-left and one of side-right, ActuatorFeedback
 * in the default partition; --ros2: under the ROS 2 names (rt/<Topic>, a copy of the generated
 * descriptor with the type name epsil::msg::dds_::<Type>_), plus RackState under the plain
 * names. Exit 0, or 1 when DDS refuses an entity. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <dds/dds.h>

#include "epsil_control.h"
#include "epsil_rig.h"

enum { R_RACK, R_LEFT, R_RIGHT, R_DEFAULT, R_PLAIN, R_N };
static const char *const labels[R_N] = { "RackState", "ActuatorFeedback/side-left", "ActuatorFeedback/side-right",
                                         "ActuatorFeedback/default", "RackState/plain" };

static const char *arg(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 1; i + 1 < argc; i++)
        if (strcmp(argv[i], name) == 0)
            return argv[i + 1];
    return def;
}

/* A topic under its plain name, or under the ROS 2 names with a copy of the descriptor. */
static dds_entity_t topic(dds_entity_t pp, const dds_topic_descriptor_t *g, const char *name, const char *ros_type)
{
    if (!ros_type)
        return dds_create_topic(pp, g, name, NULL, NULL);
    const dds_topic_descriptor_t d = {
        .m_size = g->m_size, .m_align = g->m_align, .m_flagset = g->m_flagset, .m_nkeys = g->m_nkeys,
        .m_typename = ros_type, .m_keys = g->m_keys, .m_nops = g->m_nops, .m_ops = g->m_ops, .m_meta = g->m_meta,
        .type_information = g->type_information, .type_mapping = g->type_mapping,
        .restrict_data_representation = g->restrict_data_representation,
    };
    char rt[64];
    snprintf(rt, sizeof rt, "rt/%s", name);
    return dds_create_topic(pp, &d, rt, NULL, NULL);
}

/* The QoS a reader of the bench offers: best effort, volatile, KEEP_LAST 64, no deadline. */
static dds_entity_t reader(dds_entity_t pp, dds_entity_t tp, const char *partition)
{
    dds_entity_t parent = pp;
    if (partition) {
        dds_qos_t *pq = dds_create_qos();
        dds_qset_partition1(pq, partition);
        parent = dds_create_subscriber(pp, pq, NULL);
        dds_delete_qos(pq);
        if (parent < 0)
            return parent;
    }
    dds_qos_t *q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 64);
    dds_entity_t r = dds_create_reader(parent, tp, q, NULL);
    dds_delete_qos(q);
    return r;
}

static long drain(dds_entity_t rd, int is_rack, const char *label, FILE *out)
{
    enum { MAX = 64 };
    void *ptrs[MAX] = { 0 };
    dds_sample_info_t info[MAX];
    long n = 0;
    int got;
    while ((got = dds_take(rd, ptrs, info, MAX, MAX)) > 0) {
        for (int i = 0; i < got; i++) {
            if (!info[i].valid_data)
                continue;
            n++;
            if (is_rack) {
                const epsil_RackState *s = ptrs[i];
                fprintf(out, "%s %llu %lld %a %a %a %a %a %a\n", label, (unsigned long long)s->seq,
                        (long long)s->t_source_ns, s->rack_pos_m, s->rack_vel_mps, s->rack_acc_mps2, s->sw_angle_rad,
                        s->sw_torque_Nm, s->vehicle_speed_mps);
            } else {
                const epsil_ActuatorFeedback *s = ptrs[i];
                fprintf(out, "%s %llu %lld %u %a %a %a %a %a %u\n", label, (unsigned long long)s->seq,
                        (long long)s->t_source_ns, (unsigned)s->side, s->rod_pos_m, s->rod_vel_mps,
                        s->loadcell_force_N, s->current_A, s->tierod_perp_N, (unsigned)s->drive_fault);
            }
        }
        dds_return_loan(rd, ptrs, got);
    }
    return n;
}

int main(int argc, char **argv)
{
    int domain = atoi(arg(argc, argv, "--domain", "0"));
    double seconds = atof(arg(argc, argv, "--seconds", "5"));
    const char *out_path = arg(argc, argv, "--out", NULL);
    int ros2 = 0;
    for (int i = 1; i < argc; i++)
        ros2 |= strcmp(argv[i], "--ros2") == 0;
    if (!out_path) {
        fprintf(stderr, "usage: epsil-cyclone-sub --domain N --seconds S --out FILE [--ros2]\n");
        return 2;
    }
    FILE *out = fopen(out_path, "w");
    if (!out) {
        perror(out_path);
        return 1;
    }
    dds_entity_t pp = dds_create_participant((dds_domainid_t)domain, NULL, NULL);
    if (pp < 0) {
        fprintf(stderr, "cyclone-sub: dds_create_participant(%d): %s\n", domain, dds_strretcode(pp));
        return 1;
    }
    dds_entity_t t_rack = topic(pp, &epsil_RackState_desc, "RackState", ros2 ? "epsil::msg::dds_::RackState_" : NULL);
    dds_entity_t t_fb = topic(pp, &epsil_ActuatorFeedback_desc, "ActuatorFeedback",
                              ros2 ? "epsil::msg::dds_::ActuatorFeedback_" : NULL);
    dds_entity_t rd[R_N] = { 0 };
    rd[R_RACK] = reader(pp, t_rack, NULL);
    rd[R_LEFT] = reader(pp, t_fb, "side-left");
    rd[R_RIGHT] = reader(pp, t_fb, "side-right");
    rd[R_DEFAULT] = reader(pp, t_fb, NULL);
    if (ros2)
        rd[R_PLAIN] = reader(pp, topic(pp, &epsil_RackState_desc, "RackState", NULL), NULL);
    for (int k = 0; k < (ros2 ? R_N : R_PLAIN); k++)
        if (rd[k] < 0) {
            fprintf(stderr, "cyclone-sub: reader %s: %s\n", labels[k], dds_strretcode(rd[k]));
            return 1;
        }
    long count[R_N] = { 0 };
    struct timespec t0, now;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    do {
        for (int k = 0; k < (ros2 ? R_N : R_PLAIN); k++)
            count[k] += drain(rd[k], k == R_RACK || k == R_PLAIN, labels[k], out);
        nanosleep(&(struct timespec){ 0, 2000000 }, NULL); /* the readers keep 64: 2 ms is ample */
        clock_gettime(CLOCK_MONOTONIC, &now);
    } while ((double)(now.tv_sec - t0.tv_sec) + 1e-9 * (double)(now.tv_nsec - t0.tv_nsec) < seconds);
    dds_delete(pp);
    fclose(out);
    printf("cyclone-sub: %s names, %.1f s\n", ros2 ? "ROS 2" : "plain", seconds);
    for (int k = 0; k < (ros2 ? R_N : R_PLAIN); k++)
        printf("  %-28s samples %ld\n", labels[k], count[k]);
    return 0;
}
