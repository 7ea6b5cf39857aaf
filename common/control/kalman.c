#include "control/kalman.h"

#include <string.h>

void epsil_kf3_init(epsil_kf3 *kf, double x0, double var_pos, double var_vel, double var_acc,
                    double q_jerk)
{
    memset(kf, 0, sizeof *kf);
    kf->x[0] = x0;
    kf->P[0][0] = var_pos;
    kf->P[1][1] = var_vel;
    kf->P[2][2] = var_acc;
    kf->q_jerk = q_jerk;
}

void epsil_kf3_predict(epsil_kf3 *kf, double dt)
{
    const double F[3][3] = { { 1, dt, 0.5 * dt * dt }, { 0, 1, dt }, { 0, 0, 1 } };
    double x[3] = { 0 };
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            x[i] += F[i][j] * kf->x[j];
    memcpy(kf->x, x, sizeof x);
    double FP[3][3] = { { 0 } }, P[3][3] = { { 0 } };
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                FP[i][j] += F[i][k] * kf->P[k][j];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                P[i][j] += FP[i][k] * F[j][k];
    /* discrete white-jerk process noise */
    const double q = kf->q_jerk, t2 = dt * dt, t3 = t2 * dt, t4 = t3 * dt, t5 = t4 * dt;
    const double Q[3][3] = { { t5 / 20, t4 / 8, t3 / 6 }, { t4 / 8, t3 / 3, t2 / 2 }, { t3 / 6, t2 / 2, dt } };
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            kf->P[i][j] = P[i][j] + q * Q[i][j];
}

double epsil_kf3_update(epsil_kf3 *kf, int idx, double z, double r)
{
    const double y = z - kf->x[idx];
    const double s = kf->P[idx][idx] + r;
    double K[3];
    for (int i = 0; i < 3; i++)
        K[i] = kf->P[i][idx] / s;
    for (int i = 0; i < 3; i++)
        kf->x[i] += K[i] * y;
    double P[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            P[i][j] = kf->P[i][j] - K[i] * kf->P[idx][j];
    /* keep the covariance symmetric against round-off */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            kf->P[i][j] = 0.5 * (P[i][j] + P[j][i]);
    return y * y / s;
}
