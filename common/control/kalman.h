/* Constant-acceleration Kalman filter on [position, speed, acceleration] with scalar position and
 * speed measurements applied one at a time (rack-fusion: laser position, encoder speeds). */
#ifndef EPSIL_CONTROL_KALMAN_H
#define EPSIL_CONTROL_KALMAN_H

typedef struct epsil_kf3 {
    double x[3];     /* position, speed, acceleration */
    double P[3][3];  /* covariance */
    double q_jerk;   /* white-jerk spectral density [(m/s^3)^2 s] */
} epsil_kf3;

void epsil_kf3_init(epsil_kf3 *kf, double x0, double var_pos, double var_vel, double var_acc,
                    double q_jerk);
void epsil_kf3_predict(epsil_kf3 *kf, double dt);
/* Measurement of state component idx (0 position, 1 speed) with variance r. Returns the
 * normalised innovation squared (for gating and sanity checks). */
double epsil_kf3_update(epsil_kf3 *kf, int idx, double z, double r);

#endif
