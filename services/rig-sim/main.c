/* epsil-rig-sim: the clock master. Every period: take ActuatorCommand[k] (non-blocking; a side
 * whose command for k is not there is late: the newest one of the last two cycles not applied yet,
 * else hold), step the plant to k+1, stamp t_source_ns and
 * publish RigSensors[k+1] + ActuatorFeedback[k+1] (left, right), then sleep until the tick. The
 * commands' listener stamps their arrival, so the monitor's ActuatorCommand latency is the
 * chain's (rig-sim -> ... -> controllers -> rig-sim), not the wait until the tick; the thread
 * wakes once a cycle.
 * --lockstep: no clock; cycle 0 starts once armed, and k -> k+1 waits (bounded, 5 s) for both
 * ActuatorCommand[k] and DriverCommand[k+1] (dds/service.h). */
#include <stdio.h>
#include <string.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/service.h"
#include "rig-sim/rig-sim.h"

#define TAG "rig-sim"
#define ARM_SETTLE_NS 500000000LL /* lockstep: after the arm, let it reach every service */
#define LATE_MAX_CYCLES 2 /* a command this many cycles late is still applied (once) */

/* Lockstep: both commands of cycle k and the driver command for k+1 are kept. */
static int cycle_inputs_in(epsil_input *cmd, epsil_input *drv, uint64_t k)
{
    return epsil_input_get(cmd, 0, k) && epsil_input_get(cmd, 1, k) && epsil_input_get(drv, 0, k + 1);
}

/* A cycle's outputs. The readers in this process (rack-fusion, the controllers, when composed)
 * have them at once, and rack-fusion's RackState leaves for the vehicle host from within the
 * last write; the sends to other hosts (the recorder's copies) go after it. */
static void publish(dds_entity_t w_sens, const epsil_writers *w_fb, const epsil_RigSensors *sens,
                    const epsil_ActuatorFeedback fb[2])
{
    epsil_write_later(w_sens, sens, sizeof *sens);
    epsil_writers_write_later(w_fb, &fb[0], sizeof fb[0]);
    epsil_writers_write_later(w_fb, &fb[1], sizeof fb[1]);
    epsil_writers_flush(w_fb); /* the controllers' feedback first: a separate rack-fusion needs all three */
    epsil_flush(w_sens);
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
    epsil_writers w_fb = { 0 }; /* one per side: each controller is sent its own side only */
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

    epsil_RigSensors sens;
    epsil_ActuatorFeedback fb[2];
    epsil_DriverCommand drv;
    memset(&drv, 0, sizeof drv);
    epsil_rigsim_sample(rig, &sens, fb);
    uint64_t k = 0;
    int seen_cmd[2] = { 0, 0 };
    epsil_recent used_cmd[2] = { { 0, 0 }, { 0, 0 } };
    uint64_t timer_late_base = 0;

    epsil_svc_ready(&s);
    if (s.lockstep) {
        epsil_info(TAG, "lockstep: waiting for the arm");
        while (!s.armed && epsil_svc_poll(&s))
            epsil_nap(1000000LL);
        int64_t until = epsil_now_ns() + ARM_SETTLE_NS;
        while (epsil_now_ns() < until && epsil_svc_poll(&s))
            epsil_nap(1000000LL);
        epsil_info(TAG, "lockstep: armed, cycle 0");
    }
    s.counters.state = EPSIL_SVC_STATE_RUNNING;
    epsil_period per;
    epsil_period_init(&per, s.period_ns, epsil_now_ns());
    int64_t t_pub = epsil_now_ns();
    sens.seq = k;
    sens.t_source_ns = t_pub;
    for (int i = 0; i < 2; i++) {
        fb[i].side = (uint8_t)i;
        fb[i].seq = k;
        fb[i].t_source_ns = t_pub;
    }
    publish(w_sens, &w_fb, &sens, fb);

    int exit_code = 0;
    while (epsil_svc_poll(&s)) {
        if (s.lockstep) {
            int64_t until = epsil_now_ns() + EPSIL_LOCKSTEP_WAIT_NS, next_svc = epsil_now_ns() + s.period_ns;
            for (;;) {
                int64_t now = epsil_now_ns();
                epsil_input_poll(&in_cmd, now);
                epsil_input_poll(&in_drv, now);
                if (cycle_inputs_in(&in_cmd, &in_drv, k) || now >= until)
                    break;
                if (now >= next_svc) {
                    if (!epsil_svc_poll(&s))
                        break;
                    next_svc = now + s.period_ns;
                }
                epsil_input *both[2] = { &in_cmd, &in_drv };
                epsil_inputs_block(both, 2, next_svc - now);
            }
            if (s.stop)
                break;
        } else {
            epsil_period_wait(&per); /* (the commands' listener stamps their arrival: no watch) */
        }
        int64_t t0 = epsil_now_ns();
        epsil_input_poll(&in_cmd, t0);
        epsil_input_poll(&in_drv, t0);
        const epsil_ActuatorCommand *cmd[2];
        int late = 0;
        for (int i = 0; i < 2; i++) {
            if (epsil_input_latest(&in_cmd, i)) /* (before the get: both return the key's one copy) */
                seen_cmd[i] = 1;
            /* a drive applies the newest set-point it has: a command that came after its tick is
             * applied at the next one instead of holding the older current (docs/timing.md) */
            cmd[i] = epsil_input_get_recent(&in_cmd, i, k, s.lockstep ? 0 : LATE_MAX_CYCLES, &used_cmd[i]);
            if ((!cmd[i] || cmd[i]->seq != k) && seen_cmd[i])
                late = 1;
        }
        if (late) /* counted once the controllers are up: before that holding is the start-up */
            s.counters.late_cycles++;
        const epsil_DriverCommand *d = s.lockstep ? epsil_input_get(&in_drv, 0, k + 1) : NULL;
        if (!d)
            d = epsil_input_latest(&in_drv, 0);
        if (d)
            drv = *d;
        rc = epsil_rigsim_step(rig, cmd[0], cmd[1], &drv, &sens, fb, &err);
        if (rc < 0) {
            epsil_errorf(TAG, "plant step %llu: %s", (unsigned long long)k, err.msg);
            exit_code = 1;
            break;
        }
        k++;
        t_pub = epsil_now_ns();
        sens.seq = k;
        sens.t_source_ns = t_pub;
        for (int i = 0; i < 2; i++) {
            fb[i].side = (uint8_t)i;
            fb[i].seq = k;
            fb[i].t_source_ns = t_pub;
        }
        publish(w_sens, &w_fb, &sens, fb);
        s.counters.cycles++;
        if (s.stats_reset) { /* first arm: the run's statistics start here */
            timer_late_base = per.late;
            s.stats_reset = 0;
        }
        s.counters.timer_late = per.late - timer_late_base;
        if (epsil_now_ns() - t0 > s.period_ns)
            s.counters.overruns++;
    }
    s.counters.state = EPSIL_SVC_STATE_STOPPING;
    epsil_svc_fini(&s);
    epsil_rigsim_free(rig);
    return exit_code;
}
