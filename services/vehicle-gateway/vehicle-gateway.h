/* vehicle-gateway step: the simulated vehicle and its driver/manoeuvre. Pure (no DDS/clock/IO
 * beyond loading the .tir and track files at creation). Per cycle k:
 *   RackState[k] -> TieRodTarget[k], VehicleState[k], DriverCommand[k+1]
 * epsil_gateway is one manoeuvre's vehicle; epsil_gateway_session is the service over a run (its
 * manoeuvres built beforehand, the swap at the arm, the answers before it, the lockstep
 * pre-roll), used by epsil-vehicle-gateway and by the sim (common/sim/lockstep.c). */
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

/* The lockstep pre-roll's hold (replay --lockstep): the tie-rod forces of a fresh gateway's
 * first step from rack (epsil_gateway_hold_forces of a new one). 0 or negative errno. */
int epsil_gateway_preroll_hold(const epsil_params *p, const char *manoeuvre, double duration_s,
                               const epsil_RackState *rack, double hold_N[2], epsil_error *err);

/* The tie-rod forces (left, right) the next epsil_gateway_step would give for rack, without
 * stepping: for a gateway not stepped yet (after epsil_gateway_first_command), the pre-roll's
 * hold. -EINVAL (hold 0) for a non-finite rack position. No allocation, no I/O. */
int epsil_gateway_hold_forces(const epsil_gateway *g, const epsil_RackState *rack, double hold_N[2]);

/* One 1 ms cycle. */
int epsil_gateway_step(epsil_gateway *g, const epsil_RackState *rack, epsil_TieRodTarget *target,
                       epsil_VehicleState *veh, epsil_DriverCommand *drv_next);

/* --- The lockstep pre-roll ----------------------------------------------------------------------
 * Under --lockstep the run starts as the sim starts it: from cycle 0 (rig-sim starts it once
 * armed) the targets hold the vehicle's initial forces with the manoeuvre at its start, until
 * both controllers are in state 10 plus EPSIL_LOCKSTEP_SETTLE_S; the manoeuvre's first step is on
 * that cycle. The shaper (if enabled) passes the pre-roll's targets through (shaper.h). */
#define EPSIL_LOCKSTEP_SETTLE_S 0.5

typedef struct epsil_preroll {
    double dt_s;
    uint64_t max_cycles;          /* the pre-roll ends at this cycle at the latest (0: no limit) */
    int have_active;
    uint64_t active_at;
    int done;
    uint64_t start_cycle;         /* first cycle of the manoeuvre once done */
} epsil_preroll;
void epsil_preroll_init(epsil_preroll *pr, double dt_s);
/* Cycle k with the controllers' FSM states after their step k-1 (state_l/r < 0: unknown, e.g.
 * k = 0). Returns 1 from the first cycle of the manoeuvre on. Pure bookkeeping. */
int epsil_preroll_step(epsil_preroll *pr, uint64_t k, int state_l, int state_r);

/* --- The gateway over a run ------------------------------------------------------------------
 * Before the arm every cycle is answered with zero forces and the manoeuvre's first steering-robot
 * command (the chain is live while the controllers arm). On the first armed cycle the manoeuvre
 * the arm names (RunControl; if it differs from the run's) replaces the run's, for the arm's
 * duration (<= 0: the run's), and the manoeuvre starts; under --lockstep the pre-roll runs
 * first. Every manoeuvre the swap can take is built beforehand, at creation or by
 * epsil_gateway_session_load: a cycle reads no file and allocates nothing. */
typedef struct epsil_gateway_session epsil_gateway_session;
#define EPSIL_GATEWAY_SESSION_MAX 8   /* manoeuvres one session holds */

int epsil_gateway_session_new(const epsil_params *p, const char *manoeuvre, double duration_s, int lockstep,
                              epsil_gateway_session **ret, epsil_error *err);
void epsil_gateway_session_free(epsil_gateway_session *s);
/* An arm names manoeuvre for duration_s (RunControl; "" or NULL: none): build it now if the
 * swap at the arm would take it and it is not built yet (reads files, allocates: not from a
 * cycle). Nothing once the run has swapped or started. 0, or a negative errno with the cause in
 * err (the swap then keeps the run's manoeuvre). */
int epsil_gateway_session_load(epsil_gateway_session *s, const char *manoeuvre, double duration_s,
                               epsil_error *err);

/* The run's gateway and manoeuvre (the one swapped in after the swap). */
epsil_gateway *epsil_gateway_session_gateway(const epsil_gateway_session *s);
const char *epsil_gateway_session_manoeuvre(const epsil_gateway_session *s);
/* DriverCommand for cycle 0, the manoeuvre's first (seq, t_source_ns 0). */
void epsil_gateway_session_first_command(const epsil_gateway_session *s, epsil_DriverCommand *drv);
/* The manoeuvre is running (armed, past the pre-roll). */
int epsil_gateway_session_running(const epsil_gateway_session *s);
/* The next cycle needs the controllers' states (the lockstep pre-roll is under way). */
int epsil_gateway_session_wants_states(const epsil_gateway_session *s);
/* The pre-roll's rule (e.g. to set max_cycles) and hold (valid once EPSIL_GWS_HOLD). */
epsil_preroll *epsil_gateway_session_preroll(epsil_gateway_session *s);
void epsil_gateway_session_hold(const epsil_gateway_session *s, double hold_N[2]);

typedef struct epsil_gateway_session_in {
    const epsil_RackState *rack;  /* RackState[k] */
    int armed;                    /* the run is armed (RunControl) */
    const char *manoeuvre;        /* the arm's manoeuvre (NULL or "": none) ... */
    double duration_s;            /* ... and duration (<= 0: the run's) */
    int fsm_state[2];             /* lockstep pre-roll: the controllers' states after step k-1, -1 unknown */
} epsil_gateway_session_in;

/* What a cycle did (bits of *events), for the log. */
enum {
    EPSIL_GWS_SWAPPED = 1u << 0,     /* the arm's manoeuvre replaced the run's */
    EPSIL_GWS_KEPT = 1u << 1,        /* the arm named a manoeuvre that is not built: kept the run's */
    EPSIL_GWS_STARTED = 1u << 2,     /* the manoeuvre's first step is this cycle's */
    EPSIL_GWS_HOLD = 1u << 3,        /* lockstep: the pre-roll's hold was taken this cycle */
    EPSIL_GWS_HOLD_FAILED = 1u << 4, /* ... from a non-finite rack position (hold 0) */
};
/* One cycle: RackState[k] -> TieRodTarget[k], VehicleState[k], DriverCommand[k+1], stamped with
 * the rack's seq (DriverCommand: + 1) and t_source_ns. Returns 0 or the gateway step's error
 * (outputs filled). */
int epsil_gateway_session_step(epsil_gateway_session *s, const epsil_gateway_session_in *in,
                               epsil_TieRodTarget *target, epsil_VehicleState *veh, epsil_DriverCommand *drv_next,
                               unsigned *events);

#endif
