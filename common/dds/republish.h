/* epsil replay --publish: a recording republished on DDS at its recorded period (for epsil
 * monitor). */
#ifndef EPSIL_DDS_REPUBLISH_H
#define EPSIL_DDS_REPUBLISH_H

#include "core/error.h"
#include "io/recording.h"

typedef struct epsil_republish_opts {
    const char *profile;      /* shm | net (NULL: net) */
    int domain;
    double speed;             /* period / speed (<= 0: 1) */
    double loops;             /* times through the recording */
    int keep_time;            /* 1: the recorded t_source_ns, else restamped with the publish time */
    int with_run_control;     /* 1: RunControl too (a recorded stop ends live services) */
} epsil_republish_opts;

/* Publish every recorded topic cycle by cycle (RigSensors' seq paces it; ServiceStatus and
 * RunControl by their stamps), one period apart, after half a second for discovery. Returns 0
 * or negative errno (err). */
int epsil_republish(epsil_recording *r, const epsil_republish_opts *o, epsil_error *err);

#endif
