/* Race track: closed centre line from a CSV (data/tracks/NAME.csv, TUMFTM racetrack-database
 * format): '#' comment/header lines ("# x_m,y_m,w_tr_right_m,w_tr_left_m"), then rows
 * "x,y,w_right,w_left" [m]. The line is closed: the last point joins the first. The driving
 * direction is the order of the rows. A bad row is an error naming FILE:LINE (and the column).
 *
 * Per node: arc length s (0 at the first row), heading (atan2 of the centred chord), curvature
 * (d heading / ds by centred differences, then smoothed by a periodic Gaussian of sigma
 * smooth_m), track widths to the right and left of the centre line. */
#ifndef EPSIL_MODEL_TRACK_H
#define EPSIL_MODEL_TRACK_H

#include "core/error.h"

typedef struct epsil_track {
    int n;                       /* nodes */
    double *x_m, *y_m, *w_right_m, *w_left_m;
    double *s_m;                 /* arc length at each node */
    double *heading_rad;         /* unwrapped */
    double *kappa_per_m;         /* smoothed curvature, + = turning left */
    double length_m;             /* closed polyline length */
    char name[128];              /* file stem */
} epsil_track;

typedef struct epsil_track_point {
    double s_m;                  /* arc length, wrapped to [0, length) */
    double x_m, y_m, heading_rad, kappa_per_m, w_right_m, w_left_m;
    double lateral_m;            /* query only: signed offset of the query point, + = left */
    int seg;                     /* segment index (node seg -> seg+1) */
} epsil_track_point;

/* smooth_m <= 0: no smoothing. */
int epsil_track_load(const char *path, double smooth_m, epsil_track **ret, epsil_error *err);
void epsil_track_free(epsil_track *t);

/* Interpolated point at arc length s (any real s, wrapped). */
void epsil_track_at(const epsil_track *t, double s_m, epsil_track_point *p);

/* Nearest point of the centre line to (x, y). hint_seg >= 0: search 40 segments either side
 * of it first and fall back to the whole line when the result lies at the window's edge;
 * hint_seg < 0: whole line. */
void epsil_track_nearest(const epsil_track *t, double x_m, double y_m, int hint_seg,
                         epsil_track_point *p);

/* Wrap an arc length to [0, length). */
double epsil_track_wrap(const epsil_track *t, double s_m);

#endif
