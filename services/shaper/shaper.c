/* shaper step (fig. 68): TieRodTarget[k] + RackState[k] -> TieRodCommand[k]. Pass-through copy
 * when [shaper] enabled = 0; otherwise control/shaper_model.c shapes the targets. Pure. */
#include "shaper/shaper.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "control/shaper_model.h"

struct epsil_shaper {
    int enabled;
    epsil_shaper_model *model;
};

int epsil_shaper_new(const epsil_params *p, epsil_shaper **ret, epsil_error *err)
{
    *ret = NULL;
    epsil_shaper *s = calloc(1, sizeof *s);
    if (!s)
        return epsil_fail(err, -ENOMEM, "shaper: out of memory");
    s->enabled = p->shaper.enabled != 0;
    if (s->enabled) {
        int r = epsil_shaper_model_new(p, &s->model, err);
        if (r < 0) {
            free(s);
            return r;
        }
    }
    *ret = s;
    return 0;
}

void epsil_shaper_free(epsil_shaper *s)
{
    if (!s)
        return;
    epsil_shaper_model_free(s->model);
    free(s);
}

int epsil_shaper_step(epsil_shaper *s, const epsil_TieRodTarget *target, const epsil_RackState *rack,
                      epsil_TieRodCommand *cmd)
{
    cmd->seq = target->seq;
    cmd->t_source_ns = target->t_source_ns;
    if (!s->enabled) {
        cmd->force_left_N = target->force_left_N;
        cmd->force_right_N = target->force_right_N;
        cmd->shaper_active = 0;
        cmd->model_sw_torque_Nm = 0.0;
        cmd->model_rack_pos_m = 0.0;
        return 0;
    }
    if (!isfinite(rack->sw_angle_rad) || !isfinite(rack->rack_pos_m) || !isfinite(rack->rack_vel_mps)
        || !isfinite(target->force_left_N) || !isfinite(target->force_right_N)
        || !isfinite(target->perp_left_N) || !isfinite(target->perp_right_N)
        || !isfinite(target->vehicle_speed_mps)) {
        /* no model step on bad input: pass the targets on, restart from the next good sample */
        epsil_shaper_model_reset(s->model);
        cmd->force_left_N = target->force_left_N;
        cmd->force_right_N = target->force_right_N;
        cmd->shaper_active = 0;
        cmd->model_sw_torque_Nm = 0.0;
        cmd->model_rack_pos_m = 0.0;
        return -EINVAL;
    }
    epsil_shaper_model_input in = {
        .sw_angle_rad = rack->sw_angle_rad,
        .force_left_N = target->force_left_N,
        .force_right_N = target->force_right_N,
        .perp_left_N = target->perp_left_N,
        .perp_right_N = target->perp_right_N,
        .speed_mps = target->vehicle_speed_mps,
        .rack_pos_m = rack->rack_pos_m,
        .rack_vel_mps = rack->rack_vel_mps,
    };
    epsil_shaper_model_output out;
    epsil_shaper_model_step(s->model, &in, &out);
    cmd->force_left_N = out.force_left_N;
    cmd->force_right_N = out.force_right_N;
    cmd->shaper_active = 1;
    cmd->model_sw_torque_Nm = out.model_sw_torque_Nm;
    cmd->model_rack_pos_m = out.model_rack_pos_m;
    return 0;
}

void epsil_shaper_preroll(const epsil_TieRodTarget *target, epsil_TieRodCommand *cmd)
{
    memset(cmd, 0, sizeof *cmd);
    cmd->seq = target->seq;
    cmd->t_source_ns = target->t_source_ns;
    cmd->force_left_N = target->force_left_N;
    cmd->force_right_N = target->force_right_N;
}
