/* Replaying a recording through a service's step function (common/sim/replay.c): the inputs the
 * live step used (the outputs' record, epsil_rig.idl INPUTS_*) fed to its step, its outputs
 * compared with the recorded ones. */
#ifndef EPSIL_SIM_REPLAY_H
#define EPSIL_SIM_REPLAY_H

#include <stddef.h>
#include <stdint.h>

#include "core/error.h"
#include "core/params.h"
#include "io/recording.h"


#define EPSIL_REPLAY_MAX_FIELDS 64

typedef struct epsil_replay_field {
    char topic[32], field[48];
    double max_abs_diff;
    uint64_t mismatches;      /* cycles where |diff| > tolerance */
} epsil_replay_field;

typedef struct epsil_replay_result {
    uint64_t cycles;          /* steps replayed */
    uint64_t compared;        /* recorded output samples compared */
    uint64_t mismatch_cycles; /* steps with any field beyond the tolerance */
    uint64_t first_mismatch_seq;
    uint64_t null_inputs;     /* inputs fed NULL (stale in the live run) */
    uint64_t held_inputs;     /* inputs missing in the recording, previous one fed */
    uint64_t skipped;         /* outputs not replayable (an input never seen) */
    uint64_t missing_inputs;  /* inputs the live step used that the recording lacks (fed NULL) */
    size_t nfields;
    epsil_replay_field fields[EPSIL_REPLAY_MAX_FIELDS];
} epsil_replay_result;

typedef struct epsil_replay_opts {
    double tolerance;         /* 0: identical */
    const char *manoeuvre;    /* vehicle-gateway: NULL = from the recorded RunControl arm */
    double duration_s;
    int default_arm;          /* without the outputs' record: the arm when no RunControl was
                               * recorded (0, as the shells) */
    int lockstep;             /* the run was --lockstep: the shells' lockstep semantics (dds/service.h):
                               * controllers armed from cycle 0 without an edge, the gateway's pre-roll */
} epsil_replay_opts;

/* Feed the recorded inputs of `service` (rack-fusion, vehicle-gateway, shaper,
 * actuator-controller:left|right, rig-sim) through its step function with parameters p and
 * compare with its recorded outputs. opts may be NULL. Returns 0 (see res) or negative errno. */
int epsil_replay_service(epsil_recording *r, const char *service, const epsil_params *p,
                         const epsil_replay_opts *opts, epsil_replay_result *res, epsil_error *err);

#endif
