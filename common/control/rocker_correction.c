#include "control/rocker_correction.h"

#include <errno.h>
#include <math.h>

int epsil_rocker_init(epsil_rocker *r, const epsil_rig_params *rig, epsil_error *err)
{
    if (!r || !rig)
        return epsil_fail(err, -EINVAL, "rocker correction: NULL argument");
    int rc = epsil_rig_geom_from_params(&r->g, rig, err);
    if (rc < 0)
        return rc;
    double s = r->g.stroke_max_m;
    double a = epsil_rig_eta_of_rod(&r->g, -s), b = epsil_rig_eta_of_rod(&r->g, s);
    r->eta_min = 0.5 * (a < b ? a : b);
    if (!(r->eta_min > 0.0))
        return epsil_fail(err, -EINVAL, "rocker correction: [rig] transmission factor not positive over the stroke");
    return 0;
}

double epsil_rocker_angle(const epsil_rocker *r, double X)
{
    return epsil_rig_theta(&r->g, X);
}

double epsil_rocker_factor(const epsil_rocker *r, double X)
{
    double s = r->g.stroke_max_m;
    if (!isfinite(X))
        X = 0.0;
    X = X > s ? s : (X < -s ? -s : X);
    double eta = epsil_rig_eta_of_rod(&r->g, X);
    return eta > r->eta_min ? eta : r->eta_min;
}

double epsil_rocker_correct(const epsil_rocker *r, double F, double X)
{
    return F / epsil_rocker_factor(r, X);
}
