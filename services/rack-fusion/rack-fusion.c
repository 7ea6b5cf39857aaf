/* rack-fusion: Kalman filter (constant acceleration) of the rack from the laser position and,
 * optionally, the rack speed each actuator encoder implies through the rocker kinematics. */
#include "rack-fusion/rack-fusion.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "control/kalman.h"
#include "model/rig.h"

struct epsil_fusion {
    epsil_params p;
    epsil_rig_geom geom;
    epsil_kf3 kf;
    double r_laser;      /* laser variance: noise + quantisation */
    double r_encoder;
    double dt;
    int started;
    uint64_t last_seq;
    uint64_t rejected;
    epsil_RigSensors last_sens;
};

int epsil_fusion_new(const epsil_params *p, epsil_fusion **ret, epsil_error *err)
{
    epsil_fusion *f = calloc(1, sizeof *f);
    if (!f)
        return epsil_fail(err, -ENOMEM, "rack-fusion: out of memory");
    f->p = *p;
    int rc = epsil_rig_geom_from_params(&f->geom, &p->rig, err);
    if (rc < 0) {
        free(f);
        return rc;
    }
    f->dt = p->sim.dt_s;
    const double res = p->sensors.laser_res_m;
    f->r_laser = p->sensors.laser_noise_m * p->sensors.laser_noise_m + res * res / 12.0;
    f->r_encoder = p->fusion.encoder_vel_noise_mps * p->fusion.encoder_vel_noise_mps;
    /* for a white-jerk CA filter the position loop bandwidth is about (q/r)^(1/6) */
    const double w = 2.0 * M_PI * p->fusion.bandwidth_hz;
    const double q = f->r_laser * pow(w, 6.0);
    epsil_kf3_init(&f->kf, 0.0, 1e-4, 1e-2, 1.0, q);
    *ret = f;
    return 0;
}

void epsil_fusion_free(epsil_fusion *f) { free(f); }

static int finite_sens(const epsil_RigSensors *s)
{
    return isfinite(s->rack_pos_laser_m) && isfinite(s->sw_angle_rad) && isfinite(s->sw_torque_Nm) &&
           isfinite(s->vehicle_speed_mps);
}

/* rack speed implied by one actuator's encoder through the rocker (model/rig.h): the tie-rod end
 * moves by dp = dX_act / eta, and p = -x_rack on both sides. Chain and load-cell compliance make
 * it differ from the rack speed by the deflection rate: encoder_vel_noise_mps covers that. */
static int encoder_speed(const epsil_fusion *f, const epsil_ActuatorFeedback *fb, double *v)
{
    if (!fb || !isfinite(fb->rod_vel_mps) || !isfinite(fb->rod_pos_m))
        return 0;
    const double eta = epsil_rig_eta_of_rod(&f->geom, fb->rod_pos_m);
    if (!isfinite(eta) || fabs(eta) < 1e-3)
        return 0;
    *v = -fb->rod_vel_mps / eta;
    return 1;
}

int epsil_fusion_step(epsil_fusion *f, const epsil_RigSensors *sens, const epsil_ActuatorFeedback *fb_left,
                      const epsil_ActuatorFeedback *fb_right, epsil_RackState *rack)
{
    int fresh = sens && finite_sens(sens) && (!f->started || sens->seq > f->last_seq);
    if (sens && !fresh)
        f->rejected++;
    if (fresh) {
        if (!f->started) {
            epsil_kf3_init(&f->kf, sens->rack_pos_laser_m, f->r_laser, 1e-2, 1.0, f->kf.q_jerk);
            f->started = 1;
        } else {
            epsil_kf3_predict(&f->kf, f->dt * (double)(sens->seq - f->last_seq));
        }
        const double s2 = f->kf.P[0][0] + f->r_laser;
        const double y = sens->rack_pos_laser_m - f->kf.x[0];
        if (y * y <= f->p.fusion.gate_sigma * f->p.fusion.gate_sigma * s2 || f->kf.P[0][0] > 1e-6)
            epsil_kf3_update(&f->kf, 0, sens->rack_pos_laser_m, f->r_laser);
        else
            f->rejected++;
        if (f->p.fusion.use_encoders) {
            double v;
            if (encoder_speed(f, fb_left, &v))
                epsil_kf3_update(&f->kf, 1, v, f->r_encoder);
            if (encoder_speed(f, fb_right, &v))
                epsil_kf3_update(&f->kf, 1, v, f->r_encoder);
        }
        f->last_seq = sens->seq;
        f->last_sens = *sens;
    }
    /* stale or rejected: hold the last estimate (no extrapolation), same seq as last time */
    memset(rack, 0, sizeof *rack);
    rack->seq = f->last_sens.seq;
    rack->t_source_ns = f->last_sens.t_source_ns;
    rack->rack_pos_m = f->kf.x[0];
    rack->rack_vel_mps = f->kf.x[1];
    rack->rack_acc_mps2 = f->kf.x[2];
    rack->sw_angle_rad = f->last_sens.sw_angle_rad;
    rack->sw_torque_Nm = f->last_sens.sw_torque_Nm;
    rack->vehicle_speed_mps = f->last_sens.vehicle_speed_mps;
    return fresh ? 0 : -EAGAIN;
}
