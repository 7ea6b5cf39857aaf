/* epsil-rig-sim: the clock master (epsil_svc_run_clock). Every period: ActuatorCommand[k] left,
 * right and the newest DriverCommand as they are at the tick (rig-sim.h picks what a drive
 * applies: a command after its tick goes in at the next one), step the plant to k+1, stamp
 * t_source_ns and publish RigSensors[k+1] + ActuatorFeedback[k+1] (left, right). The commands'
 * listener stamps their arrival, so the monitor's ActuatorCommand latency is the chain's
 * (rig-sim -> ... -> controllers -> rig-sim), not the wait until the tick; the thread wakes once
 * a cycle. --lockstep: no clock; cycle 0 starts once armed, and k -> k+1 waits (bounded, 5 s)
 * for both ActuatorCommand[k] and DriverCommand[k+1] (dds/service.h). */
#include <string.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/service.h"
#include "rig-sim/rig-sim.h"

#define TAG "rig-sim"

typedef struct rig_svc {
    epsil_rigsim *rig;
    epsil_rigsim_intake intake;
    epsil_input *in_cmd, *in_drv;
    dds_entity_t w_sens;
    epsil_writers w_fb;           /* one per side: each controller is sent its own side only */
    uint32_t used_mask, used_arms; /* what the step to the published cycle used (RigSensors' record, */
    uint64_t used_seq[epsil_INPUTS_MAX]; /* epsil_rig.idl INPUTS_*): commands left, right, driver */
    epsil_error err;
} rig_svc;

/* The accessors return the key's one copy (dds/endpoint.h): keep each sample in its own buffer. */
static const void *keep(void *dst, const void *src, size_t size)
{
    if (!src)
        return NULL;
    memcpy(dst, src, size);
    return dst;
}

/* The plant's outputs of cycle k, stamped with this clock. The readers in this process
 * (rack-fusion, the controllers, when composed) have them at once, and rack-fusion's RackState
 * leaves for the vehicle host from within the last write; the sends to other hosts (the
 * recorder's copies) go after it. */
static int publish(epsil_svc *s, void *ctx, uint64_t k)
{
    rig_svc *r = ctx;
    if (k == 0) /* cycle 0: the initial state, no step */
        epsil_svc_used_begin(s, &r->used_mask, &r->used_arms, r->used_seq);
    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_rigsim_sample(r->rig, &sens, fb);
    int64_t t_pub = epsil_now_ns();
    sens.seq = k;
    sens.t_source_ns = t_pub;
    sens.inputs_used_mask = r->used_mask;
    sens.arm_count = r->used_arms;
    memcpy(sens.input_seq, r->used_seq, sizeof sens.input_seq);
    for (int i = 0; i < 2; i++) {
        fb[i].side = (uint8_t)i;
        fb[i].seq = k;
        fb[i].t_source_ns = t_pub;
    }
    epsil_write_later(r->w_sens, &sens, sizeof sens);
    epsil_writers_write_later(&r->w_fb, &fb[0], sizeof fb[0]);
    epsil_writers_write_later(&r->w_fb, &fb[1], sizeof fb[1]);
    epsil_writers_flush(&r->w_fb); /* the controllers' feedback first: a separate rack-fusion needs all three */
    epsil_flush(r->w_sens);
    return 0;
}

static int rig_cycle(epsil_svc *s, void *ctx, uint64_t k)
{
    rig_svc *r = ctx;
    epsil_ActuatorCommand cmd_k[2], cmd_new[2];
    epsil_DriverCommand drv_next, drv_new;
    epsil_rigsim_arrivals a;
    for (int i = 0; i < 2; i++) {
        a.cmd_k[i] = keep(&cmd_k[i], epsil_input_get(r->in_cmd, i, k), sizeof cmd_k[i]);
        a.cmd_newest[i] = keep(&cmd_new[i], epsil_input_latest(r->in_cmd, i), sizeof cmd_new[i]);
    }
    a.drv_next = keep(&drv_next, epsil_input_get(r->in_drv, 0, k + 1), sizeof drv_next);
    a.drv_newest = keep(&drv_new, epsil_input_latest(r->in_drv, 0), sizeof drv_new);
    epsil_rigsim_choice c;
    epsil_rigsim_intake_pick(&r->intake, k, &a, &c);
    if (c.late)
        s->counters.late_cycles++;
    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    int rc = epsil_rigsim_step(r->rig, c.cmd[0], c.cmd[1], c.drv, &sens, fb, &r->err);
    if (rc < 0) {
        epsil_errorf(TAG, "plant step %llu: %s", (unsigned long long)k, r->err.msg);
        return rc;
    }
    epsil_svc_used_begin(s, &r->used_mask, &r->used_arms, r->used_seq);
    epsil_svc_used_input(&r->used_mask, r->used_seq, 0, EPSIL_T_ACTUATOR_COMMAND, c.cmd[0]);
    epsil_svc_used_input(&r->used_mask, r->used_seq, 1, EPSIL_T_ACTUATOR_COMMAND, c.cmd[1]);
    epsil_svc_used_input(&r->used_mask, r->used_seq, 2, EPSIL_T_DRIVER_COMMAND, c.drv);
    return publish(s, r, k + 1);
}

int EPSIL_SVC_MAIN(int argc, char **argv) /* dds/service.h */
{
    epsil_svc_args args;
    int prc = epsil_svc_parse(argc, argv, TAG, 0, &args);
    if (prc)
        return prc == 1 ? 0 : 2;

    epsil_error err = { 0 };
    epsil_svc s;
    epsil_rigsim *rig = NULL;
    epsil_input in_cmd, in_drv;
    dds_entity_t w_sens = 0;
    epsil_writers w_fb = { 0 };
    int rc = epsil_svc_init(&s, TAG, 0, &args, &err);
    if (rc == 0)
        rc = epsil_rigsim_new(&s.params, &rig, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_cmd, EPSIL_T_ACTUATOR_COMMAND, -1, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_drv, EPSIL_T_DRIVER_COMMAND, -1, &err);
    if (rc == 0 && (w_sens = epsil_svc_writer(&s, EPSIL_T_RIG_SENSORS, &err)) < 0)
        rc = w_sens;
    if (rc == 0)
        rc = epsil_writers_create(&w_fb, s.pp, s.profile, EPSIL_T_ACTUATOR_FEEDBACK, &err);
    if (rc < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_rigsim_free(rig);
        epsil_svc_fini(&s);
        return 1;
    }
    epsil_svc_watch_writer(&s, w_fb.w[0]);
    epsil_svc_watch_writer(&s, w_fb.w[1]);
    epsil_svc_ready(&s);

    rig_svc r = { .rig = rig, .in_cmd = &in_cmd, .in_drv = &in_drv, .w_sens = w_sens, .w_fb = w_fb };
    epsil_rigsim_intake_init(&r.intake, s.lockstep);
    epsil_clock_spec spec = { .ins = { &in_cmd, &in_drv }, .lead = { 0, 1 }, .n_ins = 2,
                              .start = publish, .fn = rig_cycle, .ctx = &r };
    int exit_code = epsil_svc_run_clock(&s, &spec) < 0 ? 1 : 0;
    s.counters.state = EPSIL_SVC_STATE_STOPPING;
    epsil_svc_fini(&s);
    epsil_rigsim_free(rig);
    return exit_code;
}
