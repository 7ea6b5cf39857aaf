/* Feed-forward of the actuator force controller (thesis 4.4.1):
 *   inertia:  F_i = M_eq * a_filtered
 *   friction (eq. 15):  F_f = s1 u^3 - s2 u^2 sign(u) + s3 u + s4 z,   dz/dt = s5 (u - |u| z)
 * u is the speed the friction acts on [m/s], z is dimensionless (|z| <= 1), s5 in 1/m.
 * z is integrated exactly over a period with u held: z -> sign(u) + (z - sign u) e^{-s5 |u| dt},
 * so at constant u the steady state is F = s1 u^3 - s2 u^2 sign u + s3 u + s4 sign u.
 * Pure, public state structs. */
#ifndef EPSIL_CONTROL_FEEDFORWARD_H
#define EPSIL_CONTROL_FEEDFORWARD_H

typedef struct epsil_ff_friction {
    double s1, s2, s3, s4, s5;
    double z;
} epsil_ff_friction;

/* Returns 0 or -EINVAL (non-finite coefficient or s5 < 0). z starts at 0. */
int epsil_ff_friction_init(epsil_ff_friction *f, double s1, double s2, double s3, double s4, double s5);
void epsil_ff_friction_reset(epsil_ff_friction *f);
/* Force of eq. 15 at the present state and speed (no state change). */
double epsil_ff_friction_force(const epsil_ff_friction *f, double u_mps);
/* Advance z over dt at speed u, then return the force with the new z. */
double epsil_ff_friction_step(epsil_ff_friction *f, double u_mps, double dt_s);
/* Steady state of eq. 15 at constant u (z = sign u). */
double epsil_ff_friction_steady(const epsil_ff_friction *f, double u_mps);

/* Inertia term M_eq a. */
static inline double epsil_ff_inertia(double mass_eq_kg, double acc_mps2)
{
    return mass_eq_kg * acc_mps2;
}

#endif
