/* epsil-rig-sim: the clock master. Every period: take ActuatorCommand[k] (non-blocking; a side
 * whose command for k is not there is late: hold), step the plant to k+1, stamp t_source_ns and
 * publish RigSensors[k+1] + ActuatorFeedback[k+1] (left, right). */
#include <stdio.h>
#include <string.h>

#include "core/clock.h"
#include "core/log.h"
#include "dds/service.h"
#include "rig-sim/rig-sim.h"

#define TAG "rig-sim"

int main(int argc, char **argv)
{
    epsil_svc_args args;
    int prc = epsil_svc_parse(argc, argv, TAG, 0, &args);
    if (prc)
        return prc == 1 ? 0 : 2;

    epsil_error err = { 0 };
    epsil_svc s;
    epsil_rigsim *rig = NULL;
    epsil_input in_cmd, in_drv;
    dds_entity_t w_sens = 0, w_fb = 0;
    int rc = epsil_svc_init(&s, TAG, 0, &args, &err);
    if (rc == 0)
        rc = epsil_rigsim_new(&s.params, &rig, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_cmd, EPSIL_T_ACTUATOR_COMMAND, -1, &err);
    if (rc == 0)
        rc = epsil_svc_input(&s, &in_drv, EPSIL_T_DRIVER_COMMAND, -1, &err);
    if (rc == 0 && (w_sens = epsil_svc_writer(&s, EPSIL_T_RIG_SENSORS, &err)) < 0)
        rc = w_sens;
    if (rc == 0 && (w_fb = epsil_svc_writer(&s, EPSIL_T_ACTUATOR_FEEDBACK, &err)) < 0)
        rc = w_fb;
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
    uint64_t timer_late_base = 0;

    epsil_svc_ready(&s);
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
    epsil_write(w_sens, &sens);
    epsil_write(w_fb, &fb[0]);
    epsil_write(w_fb, &fb[1]);

    int exit_code = 0;
    while (epsil_svc_poll(&s)) {
        epsil_period_wait(&per);
        int64_t t0 = epsil_now_ns();
        epsil_input_poll(&in_cmd, t0);
        epsil_input_poll(&in_drv, t0);
        const epsil_ActuatorCommand *cmd[2];
        int late = 0;
        for (int i = 0; i < 2; i++) {
            cmd[i] = epsil_input_get(&in_cmd, i, k);
            if (epsil_input_latest(&in_cmd, i))
                seen_cmd[i] = 1;
            if (!cmd[i] && seen_cmd[i])
                late = 1;
        }
        if (late) /* counted once the controllers are up: before that holding is the start-up */
            s.counters.late_cycles++;
        const epsil_DriverCommand *d = epsil_input_latest(&in_drv, 0);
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
        epsil_write(w_sens, &sens);
        epsil_write(w_fb, &fb[0]);
        epsil_write(w_fb, &fb[1]);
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
