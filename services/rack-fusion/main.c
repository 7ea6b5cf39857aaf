/* epsil-rack-fusion: RigSensors[k] (trigger) + ActuatorFeedback[k] left/right -> RackState[k].
 * Data-triggered (epsil_svc_run): the cycle runs once the sensors and both feedbacks of cycle k are
 * in; a side still missing at the deadline is passed as NULL (the step holds it, the monitor
 * counts it). */
#include <string.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/service.h"
#include "rack-fusion/rack-fusion.h"

#define TAG "rack-fusion"
#define COMPANION_FRACTION 0.30 /* of the period after the sensors' stamp */

typedef struct fusion_svc {
    epsil_fusion *fu;
    epsil_input *in_fb;
    dds_entity_t w_rack;
} fusion_svc;

static int fusion_cycle(epsil_svc *s, void *ctx, const void *trigger)
{
    fusion_svc *f = ctx;
    const epsil_RigSensors *sens = trigger;
    uint64_t k = sens->seq;
    epsil_RackState rack;
    memset(&rack, 0, sizeof rack);
    const epsil_ActuatorFeedback *fl = epsil_input_get(f->in_fb, 0, k), *fr = epsil_input_get(f->in_fb, 1, k);
    int rc = epsil_fusion_step(f->fu, sens, fl, fr, &rack);
    if (rc < 0) {
        epsil_errorf(TAG, "fusion step %llu failed: %d", (unsigned long long)k, rc);
        return rc;
    }
    /* what the step used (epsil_rig.idl, INPUTS_*): the sensors, the feedback left, right */
    epsil_svc_used_begin(s, &rack.inputs_used_mask, &rack.arm_count, rack.input_seq);
    epsil_svc_used_input(&rack.inputs_used_mask, rack.input_seq, 0, EPSIL_T_RIG_SENSORS, sens);
    epsil_svc_used_input(&rack.inputs_used_mask, rack.input_seq, 1, EPSIL_T_ACTUATOR_FEEDBACK, fl);
    epsil_svc_used_input(&rack.inputs_used_mask, rack.input_seq, 2, EPSIL_T_ACTUATOR_FEEDBACK, fr);
    rack.seq = k;
    rack.t_source_ns = sens->t_source_ns;
    epsil_write(f->w_rack, &rack, sizeof rack);
    s->counters.state = EPSIL_SVC_STATE_RUNNING;
    return 0;
}

int EPSIL_SVC_MAIN(int argc, char **argv) /* dds/service.h */
{
    epsil_svc_args args;
    int prc = epsil_svc_parse(argc, argv, TAG, 0, &args);
    if (prc)
        return prc == 1 ? 0 : 2;

    epsil_error err = { 0 };
    epsil_svc s;
    epsil_fusion *fu = NULL;
    epsil_input in_sens, in_fb;
    dds_entity_t w_rack = 0;
    int rc = epsil_svc_init(&s, TAG, 0, &args, &err);
    if (rc == 0)
        rc = epsil_fusion_new(&s.params, &fu, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_sens, EPSIL_T_RIG_SENSORS, -1, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_fb, EPSIL_T_ACTUATOR_FEEDBACK, -1, &err);
    if (rc == 0 && (w_rack = epsil_svc_writer(&s, EPSIL_T_RACK_STATE, &err)) < 0)
        rc = w_rack;
    if (rc < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_fusion_free(fu);
        epsil_svc_fini(&s);
        return 1;
    }
    epsil_svc_ready(&s);

    fusion_svc f = { .fu = fu, .in_fb = &in_fb, .w_rack = w_rack };
    epsil_cycle_spec spec = { .trigger = &in_sens, .key = 0, .comps = { &in_fb }, .n_comps = 1,
                              .fraction = COMPANION_FRACTION, .fn = fusion_cycle, .ctx = &f };
    int exit_code = epsil_svc_run(&s, &spec) < 0 ? 1 : 0;
    s.counters.state = EPSIL_SVC_STATE_STOPPING;
    epsil_svc_fini(&s);
    epsil_fusion_free(fu);
    return exit_code;
}
