/* Rocker kinematics (eq. 1) and the output-arm geometry. See rig.h. */
#include "model/rig.h"

#include <math.h>

int epsil_rig_geom_from_params(epsil_rig_geom *g, const epsil_rig_params *p, epsil_error *err)
{
    double R = p->rocker_arm_m;
    double OA = hypot(p->pivot_x_m, p->pivot_y_m);
    if (!(OA > R * (1.0 + 1e-9)))
        return epsil_fail(err, -EINVAL,
                          "[rig] pivot_x_m/pivot_y_m: rotating centre distance OA = %g m must exceed "
                          "rocker_arm_m R = %g m (eq. 1)", OA, R);
    g->R_m = R;
    g->OA_m = OA;
    g->gamma_rad = acos(R / OA);
    g->L_m = sqrt(OA * OA - R * R);
    g->r_out_m = p->tierod_arm_m;
    g->L_tr_m = p->tierod_length_m;
    g->h0_m = p->tierod_length_m * sin(p->tierod_angle0_rad);
    g->stroke_max_m = p->stroke_max_m;
    /* the whole stroke must map into alpha in (0, pi) and |theta| < pi/2 */
    /* 10 % beyond the stroke (into the end stops) must still be inside the range of eq. 1 */
    double xmin = OA - R - g->L_m, xmax = OA + R - g->L_m;
    if (!(-1.1 * p->stroke_max_m > xmin && 1.1 * p->stroke_max_m < xmax))
        return epsil_fail(err, -EINVAL,
                          "[rig] stroke_max_m = %g m (+10 %% end-stop margin) leaves the range of eq. 1 (%g .. %g m) for "
                          "rocker_arm_m/pivot_x_m/pivot_y_m", p->stroke_max_m, xmin, xmax);
    double th_lo = epsil_rig_theta(g, -1.1 * p->stroke_max_m), th_hi = epsil_rig_theta(g, 1.1 * p->stroke_max_m);
    if (!(th_lo > -0.5 * M_PI && th_hi < 0.5 * M_PI))
        return epsil_fail(err, -EINVAL,
                          "[rig] stroke_max_m = %g m turns the rocker past 90 deg (theta %g .. %g rad)",
                          p->stroke_max_m, th_lo, th_hi);
    return 0;
}

double epsil_rig_xact(const epsil_rig_geom *g, double theta_rad)
{
    double R = g->R_m, OA = g->OA_m;
    double d2 = R * R + OA * OA - 2.0 * R * OA * cos(g->gamma_rad + theta_rad);
    return sqrt(d2 > 0.0 ? d2 : 0.0) - g->L_m;
}

double epsil_rig_theta(const epsil_rig_geom *g, double xact_m)
{
    double R = g->R_m, OA = g->OA_m;
    double ac = g->L_m + xact_m;
    double c = (R * R + OA * OA - ac * ac) / (2.0 * R * OA);
    if (c > 1.0)
        c = 1.0;
    if (c < -1.0)
        c = -1.0;
    return acos(c) - g->gamma_rad;
}

double epsil_rig_ratio(const epsil_rig_geom *g, double theta_rad)
{
    double a = g->gamma_rad + theta_rad;
    double ac = epsil_rig_xact(g, theta_rad) + g->L_m;
    if (ac <= 0.0)
        return 0.0;
    return g->R_m * g->OA_m * sin(a) / ac;
}

double epsil_rig_torque_factor(const epsil_rig_geom *g, double theta_rad)
{
    return epsil_rig_ratio(g, theta_rad) / g->R_m;
}

double epsil_rig_tierod_pos(const epsil_rig_geom *g, double theta_rad)
{
    return g->r_out_m * sin(theta_rad);
}

double epsil_rig_theta_of_tierod(const epsil_rig_geom *g, double p_m)
{
    double s = p_m / g->r_out_m;
    if (s > 1.0)
        s = 1.0;
    if (s < -1.0)
        s = -1.0;
    return asin(s);
}

double epsil_rig_eta_theta(const epsil_rig_geom *g, double theta_rad)
{
    return epsil_rig_ratio(g, theta_rad) / (g->r_out_m * cos(theta_rad));
}

double epsil_rig_eta(const epsil_rig_geom *g, double p_m)
{
    return epsil_rig_eta_theta(g, epsil_rig_theta_of_tierod(g, p_m));
}

double epsil_rig_eta_of_rod(const epsil_rig_geom *g, double xact_m)
{
    return epsil_rig_eta_theta(g, epsil_rig_theta(g, xact_m));
}

double epsil_rig_rod_to_tierod(const epsil_rig_geom *g, double xact_m)
{
    return epsil_rig_tierod_pos(g, epsil_rig_theta(g, xact_m));
}

double epsil_rig_tierod_to_rod(const epsil_rig_geom *g, double p_m)
{
    return epsil_rig_xact(g, epsil_rig_theta_of_tierod(g, p_m));
}

double epsil_rig_tierod_angle(const epsil_rig_geom *g, double theta_rad)
{
    double s = (g->h0_m - g->r_out_m * (1.0 - cos(theta_rad))) / g->L_tr_m;
    if (s > 1.0)
        s = 1.0;
    if (s < -1.0)
        s = -1.0;
    return asin(s);
}
