/* The outside client's samples against the bench's recording (docs/interop.md).
 *
 *   interop_check --recording RUN.h5 --samples FILE [--ros2] [--min N]
 *
 * FILE: the lines of epsil-fastdds-sub (label, seq, t_source_ns, the members, doubles as %a).
 * Passes when RackState and ActuatorFeedback of both side partitions each arrived at least N
 * times (default 200), every side-left sample is side 0 and every side-right one side 1, the
 * default-partition ActuatorFeedback reader (and with --ros2 the plain-name RackState reader) got
 * nothing, and every received sample that the recording holds (at least 90 % of them) equals the
 * recorded one of its seq member by member, bit for bit. Exit 0 pass, 1 fail. */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/recording.h"

enum { L_RACK, L_LEFT, L_RIGHT, L_DEFAULT, L_PLAIN, L_N };
static const char *const labels[L_N] = { "RackState", "ActuatorFeedback/side-left", "ActuatorFeedback/side-right",
                                         "ActuatorFeedback/default", "RackState/plain" };

typedef struct tally {
    long received, recorded, equal, wrong_side;
    uint64_t shown[3];
    int nshown;
} tally;

static int failures;

static void check(int ok, const char *what, const char *detail)
{
    printf("%s: %s%s%s\n", ok ? "ok  " : "FAIL", what, detail ? " " : "", detail ? detail : "");
    if (!ok)
        failures++;
}

static int same(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0; /* exact: bits, -0 and NaN included */
}

static const char *arg(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 1; i + 1 < argc; i++)
        if (strcmp(argv[i], name) == 0)
            return argv[i + 1];
    return def;
}

static void compare_rack(epsil_recording *r, tally *t, const char *rest)
{
    unsigned long long seq;
    long long ts;
    double v[6];
    if (sscanf(rest, "%llu %lld %la %la %la %la %la %la", &seq, &ts, &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]) != 8)
        return;
    t->received++;
    const epsil_RackState *s = epsil_recording_find(r, EPSIL_REC_RACK_STATE, 0, seq);
    if (!s)
        return;
    t->recorded++;
    if (s->t_source_ns == ts && same(s->rack_pos_m, v[0]) && same(s->rack_vel_mps, v[1]) &&
        same(s->rack_acc_mps2, v[2]) && same(s->sw_angle_rad, v[3]) && same(s->sw_torque_Nm, v[4]) &&
        same(s->vehicle_speed_mps, v[5])) {
        t->equal++;
        if (t->nshown < 3 && (t->nshown == 0 || seq >= t->shown[t->nshown - 1] + 200))
            t->shown[t->nshown++] = seq;
    }
}

static void compare_feedback(epsil_recording *r, tally *t, int want_side, const char *rest)
{
    unsigned long long seq;
    long long ts;
    unsigned side, fault;
    double v[5];
    if (sscanf(rest, "%llu %lld %u %la %la %la %la %la %u", &seq, &ts, &side, &v[0], &v[1], &v[2], &v[3], &v[4],
               &fault) != 9)
        return;
    t->received++;
    if ((int)side != want_side) {
        t->wrong_side++;
        return;
    }
    const epsil_ActuatorFeedback *s = epsil_recording_find(r, EPSIL_REC_ACTUATOR_FEEDBACK, want_side, seq);
    if (!s)
        return;
    t->recorded++;
    if (s->side == side && s->t_source_ns == ts && same(s->rod_pos_m, v[0]) && same(s->rod_vel_mps, v[1]) &&
        same(s->loadcell_force_N, v[2]) && same(s->current_A, v[3]) && same(s->tierod_perp_N, v[4]) &&
        s->drive_fault == fault) {
        t->equal++;
        if (t->nshown < 3 && (t->nshown == 0 || seq >= t->shown[t->nshown - 1] + 200))
            t->shown[t->nshown++] = seq;
    }
}

int main(int argc, char **argv)
{
    const char *rec_path = arg(argc, argv, "--recording", NULL);
    const char *samples = arg(argc, argv, "--samples", NULL);
    long min = atol(arg(argc, argv, "--min", "200"));
    int ros2 = 0;
    for (int i = 1; i < argc; i++)
        ros2 |= strcmp(argv[i], "--ros2") == 0;
    if (!rec_path || !samples) {
        fprintf(stderr, "usage: interop_check --recording RUN.h5 --samples FILE [--ros2] [--min N]\n");
        return 2;
    }
    epsil_error err = { 0 };
    epsil_recording *r = NULL;
    if (epsil_recording_load(rec_path, &r, &err) < 0) {
        fprintf(stderr, "interop_check: %s\n", err.msg);
        return 1;
    }
    FILE *f = fopen(samples, "r");
    if (!f) {
        fprintf(stderr, "interop_check: %s: %s\n", samples, strerror(errno));
        epsil_recording_free(r);
        return 1;
    }
    tally t[L_N] = { 0 };
    char line[512];
    while (fgets(line, sizeof line, f)) {
        char *sp = strchr(line, ' ');
        if (!sp)
            continue;
        *sp = 0;
        int l = 0;
        while (l < L_N && strcmp(line, labels[l]) != 0)
            l++;
        if (l == L_RACK)
            compare_rack(r, &t[l], sp + 1);
        else if (l == L_LEFT || l == L_RIGHT)
            compare_feedback(r, &t[l], l == L_LEFT ? 0 : 1, sp + 1);
        else if (l < L_N)
            t[l].received++;
    }
    fclose(f);
    for (int l = L_RACK; l <= L_RIGHT; l++) {
        char d[256];
        snprintf(d, sizeof d, "%ld received (at least %ld)", t[l].received, min);
        check(t[l].received >= min, labels[l], d);
        if (l != L_RACK) {
            snprintf(d, sizeof d, "%ld of another side", t[l].wrong_side);
            check(t[l].wrong_side == 0, labels[l], d);
        }
        snprintf(d, sizeof d, "%ld of the received in the recording (at least 90 %%)", t[l].recorded);
        check(t[l].received > 0 && t[l].recorded * 10 >= t[l].received * 9, labels[l], d);
        int n = snprintf(d, sizeof d, "%ld of %ld recorded equal the recording bit for bit (e.g. seq", t[l].equal,
                         t[l].recorded);
        for (int k = 0; k < t[l].nshown && n > 0 && (size_t)n < sizeof d; k++)
            n += snprintf(d + n, sizeof d - (size_t)n, " %llu", (unsigned long long)t[l].shown[k]);
        if (n > 0 && (size_t)n < sizeof d)
            snprintf(d + n, sizeof d - (size_t)n, ")");
        check(t[l].recorded > 0 && t[l].equal == t[l].recorded, labels[l], d);
    }
    char d[128];
    snprintf(d, sizeof d, "%ld received (the bench publishes it only in side-left / side-right)", t[L_DEFAULT].received);
    check(t[L_DEFAULT].received == 0, labels[L_DEFAULT], d);
    if (ros2) {
        snprintf(d, sizeof d, "%ld received (the bench uses the ROS 2 names)", t[L_PLAIN].received);
        check(t[L_PLAIN].received == 0, labels[L_PLAIN], d);
    }
    epsil_recording_free(r);
    printf("%s\n", failures ? "interop: FAIL" : "interop: pass");
    return failures ? 1 : 0;
}
