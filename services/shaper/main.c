/* epsil-shaper: TieRodTarget[k] (trigger) + RackState[k] -> TieRodCommand[k] (pass-through when
 * [shaper] enabled = 0). A RackState for k still missing at the deadline is passed as NULL.
 * --lockstep with the shaper enabled: during the pre-roll (vehicle-gateway.h, epsil_preroll: until
 * both controllers are in state 10 plus 0.5 s, from ActuatorCommand[k-1], as the gateway decides
 * it) the targets pass through and the models are not stepped (epsil_shaper_preroll), as in the
 * sim. */
#include <string.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/service.h"
#include "epsil_rig.h"
#include "shaper/shaper.h"
#include "vehicle-gateway/vehicle-gateway.h"

#define TAG "shaper"
#define COMPANION_FRACTION 0.65

typedef struct shaper_svc {
    epsil_shaper *sh;
    epsil_input *in_rack, *in_acmd;
    dds_entity_t w_cmd;
    int track;                    /* --lockstep with the shaper enabled: the pre-roll */
    epsil_preroll pr;
} shaper_svc;

static int shaper_cycle(epsil_svc *s, void *ctx, const void *trigger)
{
    shaper_svc *p = ctx;
    const epsil_TieRodTarget *tgt = trigger;
    uint64_t k = tgt->seq;
    epsil_TieRodCommand cmd;
    memset(&cmd, 0, sizeof cmd);
    int preroll = 0, rc = 0, st[2] = { -1, -1 };
    if (p->track && !p->pr.done) {
        epsil_svc_controller_states(s, p->in_acmd, k, st);
        preroll = !epsil_preroll_step(&p->pr, k, st[0], st[1]);
    } else if (p->track) {
        epsil_input_poll(p->in_acmd, epsil_now_ns());
    }
    const epsil_RackState *rack = preroll ? NULL : epsil_input_get(p->in_rack, 0, k);
    if (preroll)
        epsil_shaper_preroll(tgt, &cmd);
    else
        rc = epsil_shaper_step(p->sh, tgt, rack, &cmd);
    if (rc < 0) {
        epsil_errorf(TAG, "shaper step %llu failed: %d", (unsigned long long)k, rc);
        return rc;
    }
    /* what the step used (epsil_rig.idl, INPUTS_*): the target, the rack state; in the pre-roll
     * the controllers' states of k-1 (inputs 2, 3: their seq) */
    epsil_svc_used_begin(s, &cmd.inputs_used_mask, &cmd.arm_count, cmd.input_seq);
    epsil_svc_used_input(&cmd.inputs_used_mask, cmd.input_seq, 0, EPSIL_T_TIEROD_TARGET, tgt);
    epsil_svc_used_input(&cmd.inputs_used_mask, cmd.input_seq, 1, EPSIL_T_RACK_STATE, rack);
    for (int i = 0; i < 2; i++)
        if (st[i] >= 0) {
            cmd.inputs_used_mask |= 1u << (2 + i);
            cmd.input_seq[2 + i] = k - 1;
        }
    cmd.seq = k;
    cmd.t_source_ns = tgt->t_source_ns;
    epsil_write(p->w_cmd, &cmd, sizeof cmd);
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
    epsil_shaper *sh = NULL;
    epsil_input in_tgt, in_rack;
    dds_entity_t w_cmd = 0;
    int rc = epsil_svc_init(&s, TAG, 0, &args, &err);
    if (rc == 0)
        rc = epsil_shaper_new(&s.params, &sh, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_tgt, EPSIL_T_TIEROD_TARGET, -1, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_rack, EPSIL_T_RACK_STATE, -1, &err);
    if (rc == 0 && (w_cmd = epsil_svc_writer(&s, EPSIL_T_TIEROD_COMMAND, &err)) < 0)
        rc = w_cmd;
    if (rc < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_shaper_free(sh);
        epsil_svc_fini(&s);
        return 1;
    }
    epsil_input in_acmd;
    const int track = s.lockstep && s.params.shaper.enabled;
    if (track && epsil_svc_input(&s, &in_acmd, EPSIL_T_ACTUATOR_COMMAND, -1, &err) < 0) {
        epsil_errorf(TAG, "%s", err.msg);
        epsil_shaper_free(sh);
        epsil_svc_fini(&s);
        return 1;
    }
    shaper_svc p = { .sh = sh, .in_rack = &in_rack, .in_acmd = track ? &in_acmd : NULL, .w_cmd = w_cmd, .track = track };
    epsil_preroll_init(&p.pr, s.params.sim.dt_s);
    epsil_svc_ready(&s);

    epsil_cycle_spec spec = { .trigger = &in_tgt, .key = 0, .comps = { &in_rack }, .n_comps = 1,
                              .fraction = COMPANION_FRACTION, .fn = shaper_cycle, .ctx = &p };
    int exit_code = epsil_svc_run(&s, &spec) < 0 ? 1 : 0;
    s.counters.state = EPSIL_SVC_STATE_STOPPING;
    epsil_svc_fini(&s);
    epsil_shaper_free(sh);
    return exit_code;
}
