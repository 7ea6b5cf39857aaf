/* shaper step (fig. 68): direct model of the modified unit + inverse model of the real one.
 * TieRodTarget[k] + RackState[k] -> TieRodCommand[k]; pass-through when [shaper] enabled = 0. */
#ifndef EPSIL_SERVICE_SHAPER_H
#define EPSIL_SERVICE_SHAPER_H

#include "epsil_control.h"
#include "core/params.h"

typedef struct epsil_shaper epsil_shaper;

int epsil_shaper_new(const epsil_params *p, epsil_shaper **ret, epsil_error *err);
void epsil_shaper_free(epsil_shaper *s);
/* Returns 0, or -EINVAL on a non-finite input (then the targets pass through unshaped, shaper_active
 * = 0, and the models restart from the next good sample). */
int epsil_shaper_step(epsil_shaper *s, const epsil_TieRodTarget *target, const epsil_RackState *rack,
                      epsil_TieRodCommand *cmd);

/* The lockstep pre-roll's cycle (vehicle-gateway.h, epsil_preroll): the targets' forces pass
 * through (seq and t_source_ns too, the rest 0) and the models are not stepped, as the sim runs it. */
void epsil_shaper_preroll(const epsil_TieRodTarget *target, epsil_TieRodCommand *cmd);

#endif
