/* vehicle-gateway step: the simulated vehicle and its driver/manoeuvre. Pure (no DDS/clock/IO
 * beyond loading the .tir and track files at creation). Per cycle k:
 *   RackState[k] -> TieRodTarget[k], VehicleState[k], DriverCommand[k+1] */
#ifndef EPSIL_SERVICE_VEHICLE_GATEWAY_H
#define EPSIL_SERVICE_VEHICLE_GATEWAY_H

#include <stdint.h>

#include "epsil_control.h"
#include "epsil_vehicle.h"
#include "core/params.h"

typedef struct epsil_gateway epsil_gateway;

/* manoeuvre: ramp_steer, weave60, weave120, step, sine_sweep, lap:TRACK (TRACK = a file stem in
 * data/tracks, e.g. lap:Monza, or a path to a track CSV). duration_s <= 0: the manoeuvre's own. */
int epsil_gateway_new(const epsil_params *p, const char *manoeuvre, double duration_s,
                      epsil_gateway **ret, epsil_error *err);
void epsil_gateway_free(epsil_gateway *g);

/* Duration of the run (s) the manoeuvre asks for. */
double epsil_gateway_duration(const epsil_gateway *g);

/* DriverCommand for cycle 0 (before any RackState). */
void epsil_gateway_first_command(epsil_gateway *g, epsil_DriverCommand *drv);

/* The lockstep pre-roll's hold (tools/lockstep.c, the --lockstep shell, replay --lockstep): the
 * tie-rod forces of a throwaway gateway stepped once from rack. 0 or negative errno. */
int epsil_gateway_preroll_hold(const epsil_params *p, const char *manoeuvre, double duration_s,
                               const epsil_RackState *rack, double hold_N[2], epsil_error *err);

/* One 1 ms cycle. */
int epsil_gateway_step(epsil_gateway *g, const epsil_RackState *rack, epsil_TieRodTarget *target,
                       epsil_VehicleState *veh, epsil_DriverCommand *drv_next);

#endif
