/* Path-following driver (see driver.h). */
#include "model/driver.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct epsil_driver {
    epsil_driver_params p;
    const epsil_track *trk;
    epsil_driver_vehicle veh;
    double *v_plan;     /* planned speed per node */
    double lap_time_s;
    /* state */
    int hint, fresh;
    double s_prev, dist;
    double sw_rl;       /* rate-limited target */
    double sw, sw_rate, sw_acc;
};

static void plan(epsil_driver *d)
{
    const epsil_track *t = d->trk;
    const int n = t->n;
    double *v = d->v_plan;
    for (int i = 0; i < n; i++) {
        const double k = fabs(t->kappa_per_m[i]);
        double vl = d->p.speed_max_mps;
        if (k > 1e-9)
            vl = fmin(vl, sqrt(d->p.lat_acc_max_mps2 / k));
        v[i] = vl;
    }
    /* periodic passes: two sweeps around the loop suffice for the limits to propagate */
    for (int pass = 0; pass < 3; pass++) {
        for (int c = 2 * n; c > 0; c--) { /* backward (braking) */
            const int i = c % n, ip = (c + 1) % n;
            const double ds = (ip == 0 ? t->length_m : t->s_m[ip]) - t->s_m[i];
            const double vmax = sqrt(v[ip] * v[ip] + 2 * d->p.brake_max_mps2 * ds);
            if (v[i] > vmax)
                v[i] = vmax;
        }
        for (int c = 0; c < 2 * n; c++) { /* forward (acceleration) */
            const int i = c % n, ip = (c + 1) % n;
            const double ds = (ip == 0 ? t->length_m : t->s_m[ip]) - t->s_m[i];
            const double vmax = sqrt(v[i] * v[i] + 2 * d->p.acc_max_mps2 * ds);
            if (v[ip] > vmax)
                v[ip] = vmax;
        }
    }
    double T = 0;
    for (int i = 0; i < n; i++) {
        const int ip = (i + 1) % n;
        const double ds = (ip == 0 ? t->length_m : t->s_m[ip]) - t->s_m[i];
        T += 2 * ds / (v[i] + v[ip]);
    }
    d->lap_time_s = T;
}

int epsil_driver_new(const epsil_driver_params *dp, const epsil_track *trk,
                     const epsil_driver_vehicle *veh, epsil_driver **ret, epsil_error *err)
{
    *ret = NULL;
    if (!(veh->rw_per_sw > 0) || !(veh->L_m > 0))
        return epsil_fail(err, -EINVAL, "driver: the vehicle's wheelbase and steering ratio must be > 0");
    if (!(dp->lat_acc_max_mps2 > 0) || !(dp->speed_max_mps > 0) || !(dp->acc_max_mps2 > 0) ||
        !(dp->brake_max_mps2 > 0))
        return epsil_fail(err, -EINVAL, "[driver]: speed-planning limits must be > 0");
    epsil_driver *d = calloc(1, sizeof *d);
    if (!d)
        return epsil_fail(err, -ENOMEM, "driver: out of memory");
    d->v_plan = malloc((size_t)trk->n * sizeof(double));
    if (!d->v_plan) {
        free(d);
        return epsil_fail(err, -ENOMEM, "driver: out of memory");
    }
    d->p = *dp;
    d->trk = trk;
    d->veh = *veh;
    plan(d);
    epsil_driver_reset(d, NAN);
    *ret = d;
    return 0;
}

void epsil_driver_free(epsil_driver *d)
{
    if (!d)
        return;
    free(d->v_plan);
    free(d);
}

double epsil_driver_speed_at(const epsil_driver *d, double s_m)
{
    epsil_track_point p;
    epsil_track_at(d->trk, s_m, &p);
    const int i = p.seg, j = (i + 1) % d->trk->n;
    const double s1 = j == 0 ? d->trk->length_m : d->trk->s_m[j];
    const double u = (p.s_m - d->trk->s_m[i]) / (s1 - d->trk->s_m[i]);
    return d->v_plan[i] + u * (d->v_plan[j] - d->v_plan[i]);
}

double epsil_driver_lap_time(const epsil_driver *d)
{
    return d->lap_time_s;
}

void epsil_driver_start(const epsil_driver *d, double *x_m, double *y_m, double *yaw_rad,
                        double *speed_mps)
{
    epsil_track_point p;
    epsil_track_at(d->trk, 0.0, &p);
    *x_m = p.x_m;
    *y_m = p.y_m;
    *yaw_rad = p.heading_rad;
    *speed_mps = d->v_plan[0];
}

void epsil_driver_reset(epsil_driver *d, double sw0_rad)
{
    d->hint = -1;
    d->s_prev = 0;
    d->dist = 0;
    d->fresh = isnan(sw0_rad);
    d->sw_rl = d->sw = isnan(sw0_rad) ? 0.0 : sw0_rad;
    d->sw_rate = d->sw_acc = 0;
}

void epsil_driver_step(epsil_driver *d, double x_m, double y_m, double yaw_rad, double vy_mps,
                       double u_mps, double dt_s, epsil_driver_out *out)
{
    const epsil_track *t = d->trk;
    epsil_track_point near;
    epsil_track_nearest(t, x_m, y_m, d->hint, &near);
    if (d->hint >= 0) {
        double ds = near.s_m - d->s_prev;
        if (ds > t->length_m / 2)
            ds -= t->length_m;
        if (ds < -t->length_m / 2)
            ds += t->length_m;
        d->dist += ds;
    }
    d->hint = near.seg;
    d->s_prev = near.s_m;

    const double u = fmax(u_mps, 0.1);
    const double Lp = fmax(d->p.min_preview_m, d->p.preview_s * u);
    epsil_track_point tp, fp;
    epsil_track_at(t, near.s_m + Lp, &tp);
    /* mean curvature over the preview: heading change / distance */
    epsil_track_point p0;
    epsil_track_at(t, near.s_m, &p0);
    const double dh = remainder(tp.heading_rad - p0.heading_rad, 2 * M_PI);
    const double kappa_m = dh / Lp;
    /* error in the body frame (heading): a course-angle frame (heading + sideslip) would feed
     * the fast, opposite-signed sideslip response at speed straight back into the steering */
    (void)vy_mps;
    const double chi = yaw_rad;
    const double dx = tp.x_m - x_m, dy = tp.y_m - y_m;
    const double y_t = -sin(chi) * dx + cos(chi) * dy;
    const double e = y_t - 0.5 * kappa_m * Lp * Lp;

    epsil_track_at(t, near.s_m + d->p.ff_preview_s * u, &fp);
    const double delta_ff = (d->veh.L_m + d->veh.K_rad_per_mps2 * u * u) * fp.kappa_per_m;
    const double k_pp = d->p.pursuit_gain * 2.0 * (d->veh.L_m + d->veh.K_rad_per_mps2 * u * u) /
                        (Lp * Lp * d->veh.rw_per_sw);
    const double target = delta_ff / d->veh.rw_per_sw + (k_pp + d->p.gain_rad_per_m) * e;

    if (d->fresh) {
        d->sw_rl = d->sw = target;
        d->sw_rate = d->sw_acc = 0;
        d->fresh = 0;
    }
    if (dt_s > 0) {
        const double lim = d->p.max_sw_rate_rad_per_s * dt_s;
        double step = target - d->sw_rl;
        step = step > lim ? lim : (step < -lim ? -lim : step);
        d->sw_rl += step;
        const double w = 2 * M_PI * d->p.robot_bandwidth_hz;
        int nsub = (int)ceil(w * dt_s / 0.05);
        if (nsub < 1)
            nsub = 1;
        const double h = dt_s / nsub;
        for (int k = 0; k < nsub; k++) {
            const double acc = w * w * (d->sw_rl - d->sw) - 2 * w * d->sw_rate;
            d->sw_rate += h * acc;
            d->sw += h * d->sw_rate;
            d->sw_acc = acc;
        }
    }
    out->sw_angle_rad = d->sw;
    out->sw_rate_rad_per_s = d->sw_rate;
    out->sw_acc_rad_per_s2 = d->sw_acc;
    out->speed_mps = epsil_driver_speed_at(d, near.s_m);
    out->s_m = near.s_m;
    out->lateral_m = near.lateral_m;
    out->preview_error_m = e;
    out->laps = d->dist / t->length_m;
}
