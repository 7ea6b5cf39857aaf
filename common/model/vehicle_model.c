/* Nonlinear single track with lateral load transfer (see vehicle_model.h). */
#include "model/vehicle_model.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct epsil_vehicle {
    epsil_vehicle_params p;
    epsil_tyre *tyre;
    double L, track_r;
    double xw[4], yw[4];
    epsil_vehicle_state s;
};

#define NSTATE 9 /* vy, r, x, y, yaw, alpha_lag[4] */

static int check_params(const epsil_vehicle_params *vp, epsil_error *err)
{
    if (!(vp->mass_kg > 0) || !(vp->Izz_kgm2 > 0) || !(vp->a_m > 0) || !(vp->b_m > 0) ||
        !(vp->track_front_m > 0) || !(vp->steering_arm_m > 0))
        return epsil_fail(err, -EINVAL, "[vehicle]: mass_kg, Izz_kgm2, a_m, b_m, track_front_m and "
                                        "steering_arm_m must be > 0");
    return 0;
}

int epsil_vehicle_new_tyre(const epsil_vehicle_params *vp, const epsil_tyre *t,
                           epsil_vehicle **ret, epsil_error *err)
{
    *ret = NULL;
    int rc = check_params(vp, err);
    if (rc < 0)
        return rc;
    epsil_vehicle *v = calloc(1, sizeof *v);
    if (!v)
        return epsil_fail(err, -ENOMEM, "vehicle: out of memory");
    v->p = *vp;
    rc = epsil_tyre_new_coeffs(epsil_tyre_coeffs_get(t), &v->tyre, err);
    if (rc < 0) {
        free(v);
        return rc;
    }
    v->L = vp->a_m + vp->b_m;
    v->track_r = vp->track_front_m;
    v->xw[0] = v->xw[1] = vp->a_m;
    v->xw[2] = v->xw[3] = -vp->b_m;
    v->yw[0] = vp->track_front_m / 2;
    v->yw[1] = -vp->track_front_m / 2;
    v->yw[2] = v->track_r / 2;
    v->yw[3] = -v->track_r / 2;
    epsil_vehicle_reset(v, 0, 0, 0, 0);
    *ret = v;
    return 0;
}

int epsil_vehicle_new(const epsil_vehicle_params *vp, epsil_vehicle **ret, epsil_error *err)
{
    *ret = NULL;
    char path[1024];
    epsil_resolve_data_path(vp->tire_file, path, sizeof path);
    epsil_tyre *t;
    int rc = epsil_tyre_load(path, &t, err);
    if (rc < 0)
        return rc;
    rc = epsil_vehicle_new_tyre(vp, t, ret, err);
    epsil_tyre_free(t);
    return rc;
}

void epsil_vehicle_free(epsil_vehicle *v)
{
    if (!v)
        return;
    epsil_tyre_free(v->tyre);
    free(v);
}

const epsil_vehicle_params *epsil_vehicle_params_get(const epsil_vehicle *v)
{
    return &v->p;
}

const epsil_tyre *epsil_vehicle_tyre(const epsil_vehicle *v)
{
    return v->tyre;
}

void epsil_vehicle_reset(epsil_vehicle *v, double x_m, double y_m, double yaw_rad, double u_mps)
{
    memset(&v->s, 0, sizeof v->s);
    v->s.x_m = x_m;
    v->s.y_m = y_m;
    v->s.yaw_rad = yaw_rad;
    v->s.u_mps = u_mps;
}

const epsil_vehicle_state *epsil_vehicle_state_get(const epsil_vehicle *v)
{
    return &v->s;
}

double epsil_vehicle_delta(const epsil_vehicle *v, double rack_pos_m)
{
    return rack_pos_m / v->p.steering_arm_m;
}

static void static_loads(const epsil_vehicle *v, double ay, double Fz[4])
{
    const epsil_vehicle_params *p = &v->p;
    const double W = p->mass_kg * EPSIL_G_MPS2;
    const double ff = W * p->b_m / (2 * v->L), fr = W * p->a_m / (2 * v->L);
    const double dF = p->roll_split_front * p->mass_kg * ay * p->h_cg_m / p->track_front_m;
    const double dR = (1 - p->roll_split_front) * p->mass_kg * ay * p->h_cg_m / v->track_r;
    Fz[0] = fmax(0.0, ff - dF);
    Fz[1] = fmax(0.0, ff + dF);
    Fz[2] = fmax(0.0, fr - dR);
    Fz[3] = fmax(0.0, fr + dR);
}

/* derivative of the state vector y at speed u, steer delta, load-transfer acceleration ay_lt */
static void deriv(const epsil_vehicle *v, const double y[NSTATE], double u, double delta,
                  double ay_lt, double dy[NSTATE], epsil_vehicle_forces *f)
{
    const epsil_vehicle_params *p = &v->p;
    const double vy = y[0], r = y[1], yaw = y[4];
    const double vxlow = epsil_tyre_coeffs_get(v->tyre)->VXLOW > 0 ? epsil_tyre_coeffs_get(v->tyre)->VXLOW : 1.0;
    double Fz[4];
    static_loads(v, ay_lt, Fz);
    double FxB = 0, FyB = 0, Mz = 0;
    for (int i = 0; i < 4; i++) {
        const double d = i < 2 ? delta : 0.0;
        const double vcx = u - r * v->yw[i], vcy = vy + r * v->xw[i];
        const double cd = cos(d), sd = sin(d);
        const double vwx = cd * vcx + sd * vcy, vwy = -sd * vcx + cd * vcy;
        const double vx_abs = fmax(fabs(vwx), vxlow);
        const double alpha = atan(vwy / vx_abs);
        double a_used = alpha;
        if (p->relax_length_m > 0) {
            a_used = y[5 + i];
            dy[5 + i] = vx_abs / p->relax_length_m * (alpha - a_used);
        } else {
            dy[5 + i] = 0.0;
        }
        epsil_tyre_out o;
        epsil_tyre_eval(v->tyre, a_used, Fz[i], 0.0, (i % 2 == 0) ? EPSIL_TYRE_LEFT : EPSIL_TYRE_RIGHT,
                        &o);
        const double fx = -sd * o.Fy_N, fy = cd * o.Fy_N;
        FxB += fx;
        FyB += fy;
        Mz += v->xw[i] * fy - v->yw[i] * fx;
        if (p->yaw_tyre_mz)
            Mz += o.Mz_Nm;
        if (f) {
            f->alpha_rad[i] = alpha;
            f->alpha_used_rad[i] = a_used;
            f->Fz_N[i] = Fz[i];
            f->Fy_N[i] = o.Fy_N;
            f->Mz_Nm[i] = o.Mz_Nm;
        }
    }
    (void)FxB; /* the drive holds the speed: no longitudinal balance */
    dy[0] = FyB / p->mass_kg - u * r;
    dy[1] = Mz / p->Izz_kgm2;
    dy[2] = u * cos(yaw) - vy * sin(yaw);
    dy[3] = u * sin(yaw) + vy * cos(yaw);
    dy[4] = r;
    if (f) {
        f->delta_rad = delta;
        f->vy_dot_mps2 = dy[0];
        f->r_dot_radps2 = dy[1];
        f->ay_mps2 = FyB / p->mass_kg;
    }
}

static void pack(const epsil_vehicle_state *s, double y[NSTATE])
{
    y[0] = s->vy_mps;
    y[1] = s->r_radps;
    y[2] = s->x_m;
    y[3] = s->y_m;
    y[4] = s->yaw_rad;
    for (int i = 0; i < 4; i++)
        y[5 + i] = s->alpha_lag_rad[i];
}

void epsil_vehicle_eval(const epsil_vehicle *v, double rack_pos_m, double u_mps,
                        epsil_vehicle_forces *f)
{
    double y[NSTATE], dy[NSTATE];
    pack(&v->s, y);
    deriv(v, y, u_mps, epsil_vehicle_delta(v, rack_pos_m), v->s.ay_mps2, dy, f);
}

void epsil_vehicle_step(epsil_vehicle *v, double rack_pos_m, double u_mps, double dt_s)
{
    const double delta = epsil_vehicle_delta(v, rack_pos_m);
    const double ay = v->s.ay_mps2;
    double y[NSTATE], k1[NSTATE], k2[NSTATE], k3[NSTATE], k4[NSTATE], yt[NSTATE];
    pack(&v->s, y);
    deriv(v, y, u_mps, delta, ay, k1, NULL);
    for (int i = 0; i < NSTATE; i++)
        yt[i] = y[i] + 0.5 * dt_s * k1[i];
    deriv(v, yt, u_mps, delta, ay, k2, NULL);
    for (int i = 0; i < NSTATE; i++)
        yt[i] = y[i] + 0.5 * dt_s * k2[i];
    deriv(v, yt, u_mps, delta, ay, k3, NULL);
    for (int i = 0; i < NSTATE; i++)
        yt[i] = y[i] + dt_s * k3[i];
    deriv(v, yt, u_mps, delta, ay, k4, NULL);
    for (int i = 0; i < NSTATE; i++)
        y[i] += dt_s / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    v->s.vy_mps = y[0];
    v->s.r_radps = y[1];
    v->s.x_m = y[2];
    v->s.y_m = y[3];
    v->s.yaw_rad = y[4];
    for (int i = 0; i < 4; i++)
        v->s.alpha_lag_rad[i] = y[5 + i];
    v->s.t_s += dt_s;
    v->s.u_mps = u_mps;
    /* lateral acceleration at the new state (drives the next step's load transfer) */
    epsil_vehicle_forces f;
    deriv(v, y, u_mps, delta, ay, k1, &f);
    v->s.ay_mps2 = f.ay_mps2;
}

void epsil_vehicle_linear_get(const epsil_vehicle *v, epsil_vehicle_linear *lin)
{
    double Fz[4];
    static_loads(v, 0.0, Fz);
    lin->L_m = v->L;
    lin->Cf_N_per_rad = 2 * epsil_tyre_cornering_stiffness(v->tyre, Fz[0]);
    lin->Cr_N_per_rad = 2 * epsil_tyre_cornering_stiffness(v->tyre, Fz[2]);
    lin->trail_f_m = lin->trail_r_m = 0.0;
    if (v->p.yaw_tyre_mz) {
        epsil_tyre_out o;
        epsil_tyre_eval(v->tyre, 0.0, Fz[0], 0.0, EPSIL_TYRE_LEFT, &o);
        lin->trail_f_m = o.trail_m;
        epsil_tyre_eval(v->tyre, 0.0, Fz[2], 0.0, EPSIL_TYRE_LEFT, &o);
        lin->trail_r_m = o.trail_m;
    }
    const double af = v->p.a_m - lin->trail_f_m, br = v->p.b_m + lin->trail_r_m;
    lin->K_rad_per_mps2 = v->p.mass_kg / (af + br) * (br / lin->Cf_N_per_rad - af / lin->Cr_N_per_rad);
}

double epsil_vehicle_ay_gain(const epsil_vehicle *v, double u_mps)
{
    epsil_vehicle_linear lin;
    epsil_vehicle_linear_get(v, &lin);
    return u_mps * u_mps / (lin.L_m + lin.K_rad_per_mps2 * u_mps * u_mps);
}
