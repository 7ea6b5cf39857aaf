/* Track centre line (see track.h). */
#include "model/track.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void epsil_track_free(epsil_track *t)
{
    if (!t)
        return;
    free(t->x_m);
    free(t->y_m);
    free(t->w_right_m);
    free(t->w_left_m);
    free(t->s_m);
    free(t->heading_rad);
    free(t->kappa_per_m);
    free(t);
}

static int grow(epsil_track *t, int cap)
{
    double **arr[] = { &t->x_m, &t->y_m, &t->w_right_m, &t->w_left_m };
    for (int i = 0; i < 4; i++) {
        double *n = realloc(*arr[i], (size_t)cap * sizeof(double));
        if (!n)
            return -ENOMEM;
        *arr[i] = n;
    }
    return 0;
}

static void set_name(epsil_track *t, const char *path)
{
    const char *b = strrchr(path, '/');
    b = b ? b + 1 : path;
    snprintf(t->name, sizeof t->name, "%s", b);
    char *dot = strrchr(t->name, '.');
    if (dot)
        *dot = '\0';
}

int epsil_track_load(const char *path, double smooth_m, epsil_track **ret, epsil_error *err)
{
    *ret = NULL;
    FILE *fp = fopen(path, "r");
    if (!fp)
        return epsil_fail(err, -errno, "%s: cannot open track file: %s", path, strerror(errno));
    epsil_track *t = calloc(1, sizeof *t);
    if (!t) {
        fclose(fp);
        return epsil_fail(err, -ENOMEM, "%s: out of memory", path);
    }
    set_name(t, path);
    int cap = 0, rc = 0, lineno = 0;
    char *line = NULL;
    size_t lcap = 0;
    while (getline(&line, &lcap, fp) >= 0) {
        lineno++;
        char *s = line;
        while (*s && isspace((unsigned char)*s))
            s++;
        if (*s == '\0' || *s == '#')
            continue;
        double v[4];
        char *p = s;
        for (int c = 0; c < 4; c++) {
            char *end;
            errno = 0;
            v[c] = strtod(p, &end);
            if (end == p || errno == ERANGE || !isfinite(v[c])) {
                rc = epsil_fail(err, -EINVAL, "%s:%d: column %d: expected a number", path, lineno,
                                c + 1);
                goto done;
            }
            p = end;
            while (*p == ' ' || *p == '\t')
                p++;
            if (c < 3) {
                if (*p != ',') {
                    rc = epsil_fail(err, -EINVAL, "%s:%d: expected 4 comma-separated columns "
                                                  "(x_m,y_m,w_tr_right_m,w_tr_left_m)", path, lineno);
                    goto done;
                }
                p++;
            }
        }
        while (*p && isspace((unsigned char)*p))
            p++;
        if (*p != '\0') {
            rc = epsil_fail(err, -EINVAL, "%s:%d: junk after the 4th column", path, lineno);
            goto done;
        }
        if (v[2] < 0 || v[3] < 0) {
            rc = epsil_fail(err, -EINVAL, "%s:%d: negative track width", path, lineno);
            goto done;
        }
        if (t->n == cap) {
            cap = cap ? 2 * cap : 1024;
            if (grow(t, cap) < 0) {
                rc = epsil_fail(err, -ENOMEM, "%s: out of memory", path);
                goto done;
            }
        }
        if (t->n > 0 && hypot(v[0] - t->x_m[t->n - 1], v[1] - t->y_m[t->n - 1]) < 1e-6) {
            rc = epsil_fail(err, -EINVAL, "%s:%d: point repeats the previous one", path, lineno);
            goto done;
        }
        t->x_m[t->n] = v[0];
        t->y_m[t->n] = v[1];
        t->w_right_m[t->n] = v[2];
        t->w_left_m[t->n] = v[3];
        t->n++;
    }
    if (t->n < 4) {
        rc = epsil_fail(err, -EINVAL, "%s:%d: a closed track needs at least 4 points (got %d)", path,
                        lineno, t->n);
        goto done;
    }
    if (hypot(t->x_m[0] - t->x_m[t->n - 1], t->y_m[0] - t->y_m[t->n - 1]) < 1e-6)
        t->n--; /* explicit closing point: drop it */
    const int n = t->n;
    t->s_m = malloc((size_t)n * sizeof(double));
    t->heading_rad = malloc((size_t)n * sizeof(double));
    t->kappa_per_m = malloc((size_t)n * sizeof(double));
    double *raw = malloc((size_t)n * sizeof(double));
    if (!t->s_m || !t->heading_rad || !t->kappa_per_m || !raw) {
        free(raw);
        rc = epsil_fail(err, -ENOMEM, "%s: out of memory", path);
        goto done;
    }
    double s = 0;
    for (int i = 0; i < n; i++) {
        t->s_m[i] = s;
        const int j = (i + 1) % n;
        s += hypot(t->x_m[j] - t->x_m[i], t->y_m[j] - t->y_m[i]);
    }
    t->length_m = s;
    /* heading from the centred chord, unwrapped */
    for (int i = 0; i < n; i++) {
        const int ip = (i + 1) % n, im = (i + n - 1) % n;
        double h = atan2(t->y_m[ip] - t->y_m[im], t->x_m[ip] - t->x_m[im]);
        if (i > 0) {
            while (h - t->heading_rad[i - 1] > M_PI)
                h -= 2 * M_PI;
            while (h - t->heading_rad[i - 1] < -M_PI)
                h += 2 * M_PI;
        }
        t->heading_rad[i] = h;
    }
    /* curvature: turning angle at node i over the half-lengths of its two segments */
    for (int i = 0; i < n; i++) {
        const int ip = (i + 1) % n, im = (i + n - 1) % n;
        const double h1 = atan2(t->y_m[i] - t->y_m[im], t->x_m[i] - t->x_m[im]);
        const double h2 = atan2(t->y_m[ip] - t->y_m[i], t->x_m[ip] - t->x_m[i]);
        double dh = remainder(h2 - h1, 2 * M_PI);
        const double l = 0.5 * (hypot(t->x_m[i] - t->x_m[im], t->y_m[i] - t->y_m[im]) +
                                hypot(t->x_m[ip] - t->x_m[i], t->y_m[ip] - t->y_m[i]));
        raw[i] = dh / l;
    }
    if (smooth_m > 0) {
        for (int i = 0; i < n; i++) {
            double sw = 0, acc = 0;
            for (int sgn = -1; sgn <= 1; sgn += 2) {
                for (int k = (sgn < 0 ? 0 : 1); k < n; k++) {
                    const int j = ((i + sgn * k) % n + n) % n;
                    double d = fabs(t->s_m[j] - t->s_m[i]);
                    if (d > t->length_m / 2)
                        d = t->length_m - d;
                    if (d > 4 * smooth_m)
                        break;
                    const double w = exp(-0.5 * d * d / (smooth_m * smooth_m));
                    sw += w;
                    acc += w * raw[j];
                }
            }
            t->kappa_per_m[i] = acc / sw;
        }
    } else {
        memcpy(t->kappa_per_m, raw, (size_t)n * sizeof(double));
    }
    free(raw);
done:
    free(line);
    fclose(fp);
    if (rc < 0) {
        epsil_track_free(t);
        return rc;
    }
    *ret = t;
    return 0;
}

double epsil_track_wrap(const epsil_track *t, double s_m)
{
    double s = fmod(s_m, t->length_m);
    if (s < 0)
        s += t->length_m;
    if (s >= t->length_m)
        s = 0;
    return s;
}

static int seg_of(const epsil_track *t, double s)
{
    int lo = 0, hi = t->n - 1;
    while (lo < hi) { /* last node with s_m <= s */
        const int mid = (lo + hi + 1) / 2;
        if (t->s_m[mid] <= s)
            lo = mid;
        else
            hi = mid - 1;
    }
    return lo;
}

static void fill(const epsil_track *t, int i, double u, double s, epsil_track_point *p)
{
    const int j = (i + 1) % t->n;
    p->seg = i;
    p->s_m = s;
    p->x_m = t->x_m[i] + u * (t->x_m[j] - t->x_m[i]);
    p->y_m = t->y_m[i] + u * (t->y_m[j] - t->y_m[i]);
    double hj = t->heading_rad[j];
    hj = t->heading_rad[i] + remainder(hj - t->heading_rad[i], 2 * M_PI);
    p->heading_rad = t->heading_rad[i] + u * (hj - t->heading_rad[i]);
    p->kappa_per_m = t->kappa_per_m[i] + u * (t->kappa_per_m[j] - t->kappa_per_m[i]);
    p->w_right_m = t->w_right_m[i] + u * (t->w_right_m[j] - t->w_right_m[i]);
    p->w_left_m = t->w_left_m[i] + u * (t->w_left_m[j] - t->w_left_m[i]);
    p->lateral_m = 0;
}

void epsil_track_at(const epsil_track *t, double s_m, epsil_track_point *p)
{
    const double s = epsil_track_wrap(t, s_m);
    const int i = seg_of(t, s);
    const double seg_len = (i + 1 < t->n ? t->s_m[i + 1] : t->length_m) - t->s_m[i];
    fill(t, i, (s - t->s_m[i]) / seg_len, s, p);
}

/* distance^2 of (x,y) to segment i, with its parameter */
static double seg_dist2(const epsil_track *t, int i, double x, double y, double *u)
{
    const int j = (i + 1) % t->n;
    const double dx = t->x_m[j] - t->x_m[i], dy = t->y_m[j] - t->y_m[i];
    double q = ((x - t->x_m[i]) * dx + (y - t->y_m[i]) * dy) / (dx * dx + dy * dy);
    q = q < 0 ? 0 : (q > 1 ? 1 : q);
    *u = q;
    const double ex = t->x_m[i] + q * dx - x, ey = t->y_m[i] + q * dy - y;
    return ex * ex + ey * ey;
}

void epsil_track_nearest(const epsil_track *t, double x_m, double y_m, int hint_seg,
                         epsil_track_point *p)
{
    const int W = 40;
    int best = -1;
    double bd = INFINITY, bu = 0;
    if (hint_seg >= 0 && t->n > 2 * W + 1) {
        int bk = 0;
        for (int k = -W; k <= W; k++) {
            const int i = ((hint_seg + k) % t->n + t->n) % t->n;
            double u;
            const double d = seg_dist2(t, i, x_m, y_m, &u);
            if (d < bd) {
                bd = d;
                best = i;
                bu = u;
                bk = k;
            }
        }
        if (bk == -W || bk == W)
            best = -1;
    }
    if (best < 0) {
        bd = INFINITY;
        for (int i = 0; i < t->n; i++) {
            double u;
            const double d = seg_dist2(t, i, x_m, y_m, &u);
            if (d < bd) {
                bd = d;
                best = i;
                bu = u;
            }
        }
    }
    const double seg_len = (best + 1 < t->n ? t->s_m[best + 1] : t->length_m) - t->s_m[best];
    fill(t, best, bu, epsil_track_wrap(t, t->s_m[best] + bu * seg_len), p);
    const int j = (best + 1) % t->n;
    const double dx = t->x_m[j] - t->x_m[best], dy = t->y_m[j] - t->y_m[best];
    const double len = hypot(dx, dy);
    /* signed offset: + left of the segment direction */
    p->lateral_m = (dx * (y_m - p->y_m) - dy * (x_m - p->x_m)) / len;
}
