/* epsil bench sim: lockstep chain speed, force tracking per manoeuvre, integrator error/work. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "analysis/analyze.h"
#include "rig-sim/rig-sim.h"
#include "tools/bench.h"
#include "sim/lockstep.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* the plant alone, commands at zero, for the cost split */
static double plant_only_rtf(const epsil_params *p, double dur_s)
{
    epsil_rigsim *r;
    epsil_error err = { 0 };
    if (epsil_rigsim_new(p, &r, &err) < 0)
        return NAN;
    epsil_RigSensors s;
    epsil_ActuatorFeedback fb[2];
    epsil_ActuatorCommand cmd[2];
    memset(cmd, 0, sizeof cmd);
    cmd[1].side = 1;
    epsil_DriverCommand drv;
    memset(&drv, 0, sizeof drv);
    epsil_rigsim_sample(r, &s, fb);
    const long n = lround(dur_s / p->sim.dt_s);
    const double t0 = now_s();
    for (long k = 0; k < n; k++) {
        drv.seq = s.seq + 1;
        drv.sw_angle_rad = 0.3 * sin(2 * M_PI * 0.2 * (double)k * p->sim.dt_s);
        cmd[0].seq = cmd[1].seq = s.seq;
        if (epsil_rigsim_step(r, &cmd[0], &cmd[1], &drv, &s, fb, &err) < 0)
            break;
    }
    const double wall = now_s() - t0;
    epsil_rigsim_free(r);
    return dur_s / wall;
}

int epsil_bench_sim(int argc, char **argv, FILE *out)
{
    int quick = 0;
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--quick") == 0)
            quick = 1;
    const double dur = quick ? 5.0 : 20.0;
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_error err = { 0 };
    epsil_lockstep_result res;
    int failures = 0;

    fprintf(out, "== lockstep chain speed (weave60, %.0f s simulated; target >= 200x real time) ==\n", dur);
    fprintf(out, "%-34s %10s %10s %12s\n", "configuration", "wall_s", "x_realtime", "vs_target");
    const char *integ[2] = { "fixed", "cvode" };
    for (int i = 0; i < 2; i++) {
        epsil_params q = p;
        snprintf(q.sim.integrator, sizeof q.sim.integrator, "%s", integ[i]);
        err.code = 0;
        if (epsil_lockstep_run(&q, "weave60", dur, NULL, &res, NULL, NULL, &err) < 0) {
            fprintf(out, "%-34s failed: %s\n", integ[i], err.msg);
            failures++;
            continue;
        }
        char name[64];
        snprintf(name, sizeof name, "full chain, plant %s (0.1 ms)", integ[i]);
        fprintf(out, "%-34s %10.3f %10.0f %11.2fx\n", name, res.wall_s, res.realtime_factor,
                res.realtime_factor / 200.0);
        snprintf(name, sizeof name, "plant alone, %s", integ[i]);
        double rtf = plant_only_rtf(&q, dur);
        fprintf(out, "%-34s %10.3f %10.0f %11.2fx\n", name, dur / rtf, rtf, rtf / 200.0);
    }

    fprintf(out, "\n== force tracking, eq. 19 relative error (targets: sigma <= 0.01, |skewness| <= 0.2;"
                 " thesis bench: sigma 0.14, skewness 0.4 on its own scale) ==\n");
    fprintf(out, "%-12s %8s | %9s %9s %9s | %9s %9s %9s | %s\n", "manoeuvre", "dur_s", "mean_L",
            "sigma_L", "skew_L", "mean_R", "sigma_R", "skew_R", "verdict");
    const struct { const char *m; double d; } cases[] = {
        { "weave60", quick ? 10 : 30 }, { "weave120", quick ? 10 : 30 }, { "lap:Monza", quick ? 20 : 0 },
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        epsil_run_table *t = epsil_run_table_new();
        epsil_analyze_result an;
        err.code = 0;
        if (epsil_lockstep_run(&p, cases[i].m, cases[i].d, t, &res, NULL, NULL, &err) < 0 ||
            epsil_analyze_table(t, &an, &err) < 0) {
            fprintf(out, "%-12s failed: %s\n", cases[i].m, err.msg);
            epsil_run_table_free(t);
            failures++;
            continue;
        }
        const int ok = an.left.sigma <= 0.01 && an.right.sigma <= 0.01 && fabs(an.left.skewness) <= 0.2 &&
                       fabs(an.right.skewness) <= 0.2;
        fprintf(out, "%-12s %8.1f | %9.5f %9.5f %9.3f | %9.5f %9.5f %9.3f | %s\n", cases[i].m,
                res.duration_s, an.left.mean, an.left.sigma, an.left.skewness, an.right.mean,
                an.right.sigma, an.right.skewness, ok ? "meets target" : "MISSES target");
        epsil_run_table_free(t);
    }

    fprintf(out, "\n== plant integrators: error against work (reference: fixed 0.01 ms) ==\n");
    if (epsil_bench_integrators(out) < 0)
        failures++;
    return failures ? 1 : 0;
}
