#include "control/feedforward.h"

#include <errno.h>
#include <math.h>

static double sgn(double x)
{
    return (x > 0.0) - (x < 0.0);
}

int epsil_ff_friction_init(epsil_ff_friction *f, double s1, double s2, double s3, double s4, double s5)
{
    if (!f || !isfinite(s1) || !isfinite(s2) || !isfinite(s3) || !isfinite(s4) || !isfinite(s5) ||
        s5 < 0.0)
        return -EINVAL;
    f->s1 = s1;
    f->s2 = s2;
    f->s3 = s3;
    f->s4 = s4;
    f->s5 = s5;
    f->z = 0.0;
    return 0;
}

void epsil_ff_friction_reset(epsil_ff_friction *f)
{
    f->z = 0.0;
}

double epsil_ff_friction_force(const epsil_ff_friction *f, double u)
{
    return f->s1 * u * u * u - f->s2 * u * u * sgn(u) + f->s3 * u + f->s4 * f->z;
}

double epsil_ff_friction_step(epsil_ff_friction *f, double u, double dt_s)
{
    if (isfinite(u) && u != 0.0 && dt_s > 0.0) {
        double s = sgn(u);
        f->z = s + (f->z - s) * exp(-f->s5 * fabs(u) * dt_s);
    }
    return epsil_ff_friction_force(f, u);
}

double epsil_ff_friction_steady(const epsil_ff_friction *f, double u)
{
    return f->s1 * u * u * u - f->s2 * u * u * sgn(u) + f->s3 * u + f->s4 * sgn(u);
}
