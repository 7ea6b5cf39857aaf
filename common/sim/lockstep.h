/* The whole bench chain in lockstep in one process, through the services' own step functions,
 * in DESIGN.md's cycle order: rig-sim -> rack-fusion -> vehicle-gateway -> shaper ->
 * actuator-controller L/R -> rig-sim, with the rules their shells follow under --lockstep taken
 * from the steps themselves (the gateway's session and pre-roll, the shaper's pre-roll, the
 * controllers' arm, rig-sim's command intake). Deterministic for a given [sim] seed. */
#ifndef EPSIL_TOOLS_LOCKSTEP_H
#define EPSIL_TOOLS_LOCKSTEP_H

#include <stdint.h>

#include "core/params.h"
#include "io/runfile.h"

struct epsil_rigsim;
struct epsil_fusion;
struct epsil_gateway;
struct epsil_gateway_session;
struct epsil_shaper;
struct epsil_actctl;

/* The services' step functions, one each, as the chain runs them (the actuator controllers
 * left and right). */
typedef struct epsil_chain {
    struct epsil_rigsim *rig;
    struct epsil_fusion *fusion;
    struct epsil_gateway *gw;
    struct epsil_shaper *shaper;
    struct epsil_actctl *ctl[2];
    struct epsil_gateway_session *gws; /* the gateway service's run (--lockstep); gw is its gateway */
} epsil_chain;
/* Create all of them from p (the gateway with manoeuvre for duration_s, <= 0: its own). On an
 * error nothing is left allocated; returns 0 or negative errno. gw may be stepped directly
 * (after epsil_gateway_first_command) when gws is not used. */
int epsil_chain_new(const epsil_params *p, const char *manoeuvre, double duration_s, epsil_chain *c,
                    epsil_error *err);
/* Free what is there (NULL members are skipped) and zero c. */
void epsil_chain_free(epsil_chain *c);

typedef struct epsil_lockstep_result {
    uint64_t cycles;          /* recorded cycles */
    uint64_t preroll_cycles;  /* cycles spent arming the controllers before the manoeuvre */
    double duration_s;
    double wall_s;
    double realtime_factor;   /* simulated time / wall time, recorded part */
    int fsm_final[2];
} epsil_lockstep_result;

/* Called about every 100 simulated ms; return non-zero to abort. */
typedef int (*epsil_lockstep_progress_fn)(void *user, uint64_t cycle, uint64_t total,
                                          const double *row, const epsil_run_table *cols);

/* Run `manoeuvre` for duration_s (<= 0: the manoeuvre's own). If out is non-NULL, the run's
 * columns (DESIGN.md run format plus extras) are appended to it, one row per cycle, and its
 * metadata set (manoeuvre, seed, build revision, params). Returns 0 or negative errno. */
int epsil_lockstep_run(const epsil_params *p, const char *manoeuvre, double duration_s,
                       epsil_run_table *out, epsil_lockstep_result *res,
                       epsil_lockstep_progress_fn progress, void *user, epsil_error *err);

#endif
