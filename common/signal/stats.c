/* Statistics and signal tools: moments, percentiles, histogram PDF (eq. 20), normal pdf
 * (eq. 21), KDE, regressions, zero-phase Butterworth (2nd and 4th order), derivative, FFT, Welch
 * PSD, xcorr. */
#include "signal/stats.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

double epsil_mean(const double *x, size_t n)
{
    if (n == 0)
        return NAN;
    double s = 0.0;
    for (size_t i = 0; i < n; i++)
        s += x[i];
    return s / (double)n;
}

void epsil_moments_compute(const double *x, size_t n, epsil_moments *m)
{
    memset(m, 0, sizeof *m);
    m->n = n;
    if (n == 0) {
        m->mean = m->sigma = m->skewness = m->sigma_sample = m->skewness_sample = NAN;
        m->min = m->max = m->rms = NAN;
        return;
    }
    m->mean = epsil_mean(x, n);
    double m2 = 0.0, m3 = 0.0, sq = 0.0;
    m->min = m->max = x[0];
    for (size_t i = 0; i < n; i++) {
        double d = x[i] - m->mean;
        m2 += d * d;
        m3 += d * d * d;
        sq += x[i] * x[i];
        if (x[i] < m->min)
            m->min = x[i];
        if (x[i] > m->max)
            m->max = x[i];
    }
    double N = (double)n;
    m2 /= N;
    m3 /= N;
    m->rms = sqrt(sq / N);
    m->sigma = sqrt(m2);
    m->sigma_sample = n > 1 ? sqrt(m2 * N / (N - 1.0)) : NAN;
    m->skewness = m2 > 0.0 ? m3 / pow(m2, 1.5) : 0.0;
    m->skewness_sample = n > 2 ? m->skewness * sqrt(N * (N - 1.0)) / (N - 2.0) : NAN;
}

/* k-th smallest of a[0..n-1] (0-based), partially reordering a: Hoare quickselect with a
 * median-of-three pivot, O(n) on average. */
static double select_kth(double *a, size_t n, size_t k)
{
    size_t lo = 0, hi = n - 1;
    while (hi > lo) {
        size_t mid = lo + (hi - lo) / 2;
        double x = a[lo], y = a[mid], z = a[hi];
        double pivot = x < y ? (y < z ? y : (x < z ? z : x)) : (x < z ? x : (y < z ? z : y));
        size_t i = lo, j = hi;
        while (i <= j) {
            while (a[i] < pivot)
                i++;
            while (a[j] > pivot)
                j--;
            if (i <= j) {
                double t = a[i];
                a[i] = a[j];
                a[j] = t;
                i++;
                if (j == 0)
                    break;
                j--;
            }
        }
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            return a[k];
    }
    return a[k];
}

double epsil_percentile(const double *x, size_t n, double p)
{
    if (n == 0)
        return NAN;
    double *s = malloc(n * sizeof(double));
    if (!s)
        return NAN;
    memcpy(s, x, n * sizeof(double));
    if (p < 0.0)
        p = 0.0;
    if (p > 100.0)
        p = 100.0;
    double pos = p / 100.0 * (double)(n - 1);
    size_t i = (size_t)floor(pos);
    double f = pos - (double)i;
    double v = select_kth(s, n, i);
    if (i + 1 < n && f > 0.0) {
        /* after selection everything above index i is >= s[i]: the next order statistic is
         * their minimum */
        double nxt = s[i + 1];
        for (size_t k = i + 2; k < n; k++)
            if (s[k] < nxt)
                nxt = s[k];
        v += f * (nxt - v);
    }
    free(s);
    return v;
}

long epsil_histogram_pdf(const double *x, size_t n, double lo, double hi, size_t nbins,
                         double *density, size_t *counts)
{
    if (nbins == 0 || !(hi > lo) || n == 0)
        return -EINVAL;
    size_t *c = counts ? counts : calloc(nbins, sizeof(size_t));
    if (!c)
        return -ENOMEM;
    memset(c, 0, nbins * sizeof(size_t));
    double w = (hi - lo) / (double)nbins;
    long inside = 0;
    for (size_t i = 0; i < n; i++) {
        if (!(x[i] >= lo && x[i] <= hi))
            continue;
        size_t b = (size_t)((x[i] - lo) / w);
        if (b >= nbins)
            b = nbins - 1;
        c[b]++;
        inside++;
    }
    for (size_t b = 0; b < nbins; b++)
        density[b] = (double)c[b] / ((double)n * w); /* eq. 20 */
    if (!counts)
        free(c);
    return inside;
}

size_t epsil_histogram_bins_fd(const double *x, size_t n, double lo, double hi)
{
    if (n < 4 || !(hi > lo))
        return 10;
    double iqr = epsil_percentile(x, n, 75.0) - epsil_percentile(x, n, 25.0);
    if (!(iqr > 0.0))
        return 50;
    double w = 2.0 * iqr / cbrt((double)n);
    double b = ceil((hi - lo) / w);
    return b < 10 ? 10 : b > 200 ? 200 : (size_t)b;
}

double epsil_normal_pdf(double x, double mu, double sigma)
{
    double z = (x - mu) / sigma;
    return exp(-0.5 * z * z) / (sigma * sqrt(2.0 * M_PI)); /* eq. 21 */
}

int epsil_kde(const double *x, size_t n, double bw, const double *xq, double *out, size_t m)
{
    if (n < 2)
        return -EINVAL;
    epsil_moments mo;
    epsil_moments_compute(x, n, &mo);
    if (bw <= 0.0) {
        double iqr = epsil_percentile(x, n, 75.0) - epsil_percentile(x, n, 25.0);
        double s = mo.sigma_sample;
        if (iqr > 0.0 && iqr / 1.34 < s)
            s = iqr / 1.34;
        bw = 0.9 * s * pow((double)n, -0.2);
        if (!(bw > 0.0))
            bw = 1e-12;
    }
    /* bin the data on a fine grid first: O(n + m * grid) instead of O(n m) */
    enum { GRID = 4096 };
    double lo = mo.min - 4.0 * bw, hi = mo.max + 4.0 * bw, w = (hi - lo) / GRID;
    double *g = calloc(GRID, sizeof(double));
    if (!g)
        return -ENOMEM;
    for (size_t i = 0; i < n; i++) {
        long b = (long)((x[i] - lo) / w);
        g[b < 0 ? 0 : b >= GRID ? GRID - 1 : b] += 1.0;
    }
    for (size_t j = 0; j < m; j++) {
        double s = 0.0;
        for (int b = 0; b < GRID; b++) {
            if (g[b] == 0.0)
                continue;
            double z = (xq[j] - (lo + (b + 0.5) * w)) / bw;
            if (fabs(z) < 8.0)
                s += g[b] * exp(-0.5 * z * z);
        }
        out[j] = s / ((double)n * bw * sqrt(2.0 * M_PI));
    }
    free(g);
    return 0;
}

int epsil_linear_fit(const double *x, const double *y, size_t n, epsil_linfit *out)
{
    memset(out, 0, sizeof *out);
    out->n = n;
    if (n < 2)
        return -EINVAL;
    double mx = epsil_mean(x, n), my = epsil_mean(y, n), sxx = 0, sxy = 0, syy = 0;
    for (size_t i = 0; i < n; i++) {
        double dx = x[i] - mx, dy = y[i] - my;
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if (!(sxx > 0.0))
        return -EINVAL;
    out->slope = sxy / sxx;
    out->intercept = my - out->slope * mx;
    double ssres = syy - out->slope * sxy;
    out->r2 = syy > 0.0 ? 1.0 - (ssres < 0 ? 0 : ssres) / syy : 1.0;
    return 0;
}

int epsil_slope_origin(const double *x, const double *y, size_t n, epsil_linfit *out)
{
    memset(out, 0, sizeof *out);
    out->n = n;
    if (n < 1)
        return -EINVAL;
    double sxx = 0, sxy = 0;
    for (size_t i = 0; i < n; i++) {
        sxx += x[i] * x[i];
        sxy += x[i] * y[i];
    }
    if (!(sxx > 0.0))
        return -EINVAL;
    out->slope = sxy / sxx;
    double my = epsil_mean(y, n), ssres = 0, sstot = 0;
    for (size_t i = 0; i < n; i++) {
        double r = y[i] - out->slope * x[i], d = y[i] - my;
        ssres += r * r;
        sstot += d * d;
    }
    out->r2 = sstot > 0.0 ? 1.0 - ssres / sstot : 1.0;
    return 0;
}

/* ---- filters ---------------------------------------------------------------------------- */

typedef struct {
    double b0, b1, b2, a1, a2;
} biquad;

static void butter2(double fc, double fs, biquad *q)
{
    double K = tan(M_PI * fc / fs), K2 = K * K, norm = 1.0 / (1.0 + M_SQRT2 * K + K2);
    q->b0 = K2 * norm;
    q->b1 = 2.0 * q->b0;
    q->b2 = q->b0;
    q->a1 = 2.0 * (K2 - 1.0) * norm;
    q->a2 = (1.0 - M_SQRT2 * K + K2) * norm;
}

/* Direct form II transposed, started in the steady state of input x[0] (DC gain 1). */
static void biquad_run(const biquad *q, double *x, size_t n)
{
    double z1 = (1.0 - q->b0) * x[0], z2 = (q->b2 - q->a2) * x[0];
    for (size_t i = 0; i < n; i++) {
        double u = x[i], y = q->b0 * u + z1;
        z1 = q->b1 * u - q->a1 * y + z2;
        z2 = q->b2 * u - q->a2 * y;
        x[i] = y;
    }
}

/* e[0, pad + n + pad): in with pad samples of odd reflection about e0 before and e1 after */
static void pad_odd(const double *in, size_t n, size_t pad, double e0, double e1, double *e)
{
    for (size_t i = 0; i < pad; i++) {
        e[i] = 2.0 * e0 - in[pad - i];
        e[pad + n + i] = 2.0 * e1 - in[n - 2 - i];
    }
    memcpy(e + pad, in, n * sizeof(double));
}

int epsil_lowpass_zero_phase(const double *in, double *out, size_t n, double fc_Hz, double fs_Hz)
{
    if (n == 0 || !(fc_Hz > 0.0) || !(fs_Hz > 2.0 * fc_Hz))
        return -EINVAL;
    if (n == 1) {
        out[0] = in[0];
        return 0;
    }
    /* pad by a few time constants of the filter (about fs/fc samples each) */
    size_t pad = (size_t)ceil(3.0 * fs_Hz / fc_Hz);
    if (pad < 9)
        pad = 9;
    if (pad > n - 1)
        pad = n - 1;
    size_t m = n + 2 * pad;
    double *e = malloc(m * sizeof(double));
    if (!e)
        return -ENOMEM;
    /* odd reflection about the edge value of a least-squares line through the first (last)
     * ~fs/fc samples, not about the raw edge sample: reflecting about in[0] doubles that one
     * sample's noise into the whole padding and leaves a transient of ~2 sigma_noise at the
     * run's start, which alone sets the skewness of a well-tracked run */
    size_t w = (size_t)ceil(fs_Hz / fc_Hz);
    if (w < 2)
        w = 2;
    if (w > n)
        w = n;
    double edge[2];
    for (int s = 0; s < 2; s++) {
        double sx = 0, sy = 0, sxx = 0, sxy = 0;
        for (size_t j = 0; j < w; j++) {
            double y = s == 0 ? in[j] : in[n - 1 - j];
            sx += (double)j;
            sy += y;
            sxx += (double)j * (double)j;
            sxy += (double)j * y;
        }
        double den = (double)w * sxx - sx * sx;
        edge[s] = den > 0.0 ? (sy * sxx - sx * sxy) / den : sy / (double)w;
    }
    pad_odd(in, n, pad, edge[0], edge[1], e);
    biquad q;
    butter2(fc_Hz, fs_Hz, &q);
    biquad_run(&q, e, m);
    for (size_t i = 0; i < m / 2; i++) { /* reverse, filter, reverse */
        double t = e[i];
        e[i] = e[m - 1 - i];
        e[m - 1 - i] = t;
    }
    biquad_run(&q, e, m);
    for (size_t i = 0; i < n; i++)
        out[i] = e[m - 1 - pad - i];
    free(e);
    return 0;
}

/* One 2nd-order Butterworth section of the 4th-order cascade (pole quality Q), direct form I,
 * started at rest on the first sample it meets; backward: run from the last sample to the first. */
static void butter_section(double *w, size_t m, double K, double Q, int backward)
{
    double norm = 1.0 / (1.0 + K / Q + K * K);
    double b0 = K * K * norm, b1 = 2.0 * b0, b2 = b0;
    double a1 = 2.0 * (K * K - 1.0) * norm, a2 = (1.0 - K / Q + K * K) * norm;
    double init = backward ? w[m - 1] : w[0];
    double x1 = init, x2 = init, y1 = init, y2 = init;
    for (size_t k = 0; k < m; k++) {
        size_t i = backward ? m - 1 - k : k;
        double u = w[i];
        double v = b0 * u + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
        x2 = x1; x1 = u; y2 = y1; y1 = v;
        w[i] = v;
    }
}

int epsil_lowpass4_zero_phase(const double *in, double *out, size_t n, double fc_Hz, double dt_s)
{
    double K = tan(M_PI * fc_Hz * dt_s);
    size_t pad = (size_t)(2.0 / (fc_Hz * dt_s));
    if (pad > n - 1)
        pad = n - 1;
    size_t m = n + 2 * pad;
    double *w = malloc(m * sizeof *w);
    if (!w) {
        if (out != in)
            memcpy(out, in, n * sizeof *out);
        return -ENOMEM;
    }
    pad_odd(in, n, pad, in[0], in[n - 1], w);
    for (int dir = 0; dir < 2; dir++) {
        butter_section(w, m, K, 0.54119610, dir);
        butter_section(w, m, K, 1.30656296, dir);
    }
    memcpy(out, w + pad, n * sizeof *out);
    free(w);
    return 0;
}

int epsil_derivative(const double *in, double *out, size_t n, double dt_s)
{
    if (n < 2 || !(dt_s > 0.0))
        return -EINVAL;
    if (n == 2) {
        out[0] = out[1] = (in[1] - in[0]) / dt_s;
        return 0;
    }
    for (size_t i = 1; i + 1 < n; i++)
        out[i] = (in[i + 1] - in[i - 1]) / (2.0 * dt_s);
    out[0] = (-3.0 * in[0] + 4.0 * in[1] - in[2]) / (2.0 * dt_s);
    out[n - 1] = (3.0 * in[n - 1] - 4.0 * in[n - 2] + in[n - 3]) / (2.0 * dt_s);
    return 0;
}

/* ---- spectra ---------------------------------------------------------------------------- */

int epsil_fft(double *re, double *im, size_t n, int inverse)
{
    if (n == 0 || (n & (n - 1)))
        return -EINVAL;
    for (size_t i = 1, j = 0; i < n; i++) { /* bit reversal */
        size_t bit = n >> 1;
        for (; j & bit; bit >>= 1)
            j ^= bit;
        j ^= bit;
        if (i < j) {
            double t = re[i]; re[i] = re[j]; re[j] = t;
            t = im[i]; im[i] = im[j]; im[j] = t;
        }
    }
    for (size_t len = 2; len <= n; len <<= 1) {
        double ang = (inverse ? 2.0 : -2.0) * M_PI / (double)len;
        double wr = cos(ang), wi = sin(ang);
        for (size_t i = 0; i < n; i += len) {
            double cr = 1.0, ci = 0.0;
            for (size_t k = 0; k < len / 2; k++) {
                size_t a = i + k, b = a + len / 2;
                double xr = re[b] * cr - im[b] * ci, xi = re[b] * ci + im[b] * cr;
                re[b] = re[a] - xr;
                im[b] = im[a] - xi;
                re[a] += xr;
                im[a] += xi;
                double t = cr * wr - ci * wi;
                ci = cr * wi + ci * wr;
                cr = t;
            }
        }
    }
    if (inverse)
        for (size_t i = 0; i < n; i++) {
            re[i] /= (double)n;
            im[i] /= (double)n;
        }
    return 0;
}

long epsil_welch_psd(const double *x, size_t n, double fs_Hz, size_t nseg, double *psd,
                     double *freq_Hz)
{
    if (n < 4 || !(fs_Hz > 0.0) || nseg < 4 || (nseg & (nseg - 1)))
        return -EINVAL;
    while (nseg > n)
        nseg >>= 1;
    double *re = malloc(nseg * sizeof(double)), *im = malloc(nseg * sizeof(double)),
           *w = malloc(nseg * sizeof(double));
    if (!re || !im || !w) {
        free(re);
        free(im);
        free(w);
        return -ENOMEM;
    }
    double wss = 0.0;
    for (size_t k = 0; k < nseg; k++) { /* periodic Hann */
        w[k] = 0.5 * (1.0 - cos(2.0 * M_PI * (double)k / (double)nseg));
        wss += w[k] * w[k];
    }
    size_t nb = nseg / 2 + 1, segs = 0;
    for (size_t b = 0; b < nb; b++) {
        psd[b] = 0.0;
        freq_Hz[b] = (double)b * fs_Hz / (double)nseg;
    }
    for (size_t s = 0; s + nseg <= n; s += nseg / 2) {
        double mu = epsil_mean(x + s, nseg);
        for (size_t k = 0; k < nseg; k++) {
            re[k] = (x[s + k] - mu) * w[k];
            im[k] = 0.0;
        }
        epsil_fft(re, im, nseg, 0);
        for (size_t b = 0; b < nb; b++) {
            double p = (re[b] * re[b] + im[b] * im[b]) / (fs_Hz * wss);
            psd[b] += (b == 0 || b == nseg / 2) ? p : 2.0 * p;
        }
        segs++;
    }
    for (size_t b = 0; b < nb; b++)
        psd[b] /= (double)segs;
    free(re);
    free(im);
    free(w);
    return (long)nb;
}

double epsil_band_corner_hz(const double *x, size_t n, double dt_s, double sigma_white, double lo_hz,
                            double hi_hz)
{
    enum { NSEG = 1024 };
    double psd[NSEG / 2 + 1], f[NSEG / 2 + 1];
    const double N0 = 2.0 * sigma_white * sigma_white * dt_s; /* white: one-sided density */
    long nb = n >= NSEG && N0 > 0.0 ? epsil_welch_psd(x, n, 1.0 / dt_s, NSEG, psd, f) : -1;
    double top = lo_hz; /* the band's top: at least lo_hz */
    if (nb < 4)
        return fmin(2.0 * top, hi_hz);
    for (long k = 1; k + 1 < nb && f[k] <= hi_hz; k++)
        if ((psd[k - 1] + psd[k] + psd[k + 1]) / 3.0 > 2.0 * N0 && f[k] > top)
            top = f[k];
    return fmin(2.0 * top, hi_hz); /* an octave above: the band kept flat */
}

int epsil_xcorr_lag(const double *a, const double *b, size_t n, long max_lag, long *lag,
                    double *corr)
{
    if (n < 2 || max_lag < 0)
        return -EINVAL;
    if ((size_t)max_lag >= n)
        max_lag = (long)n - 1;
    double ma = epsil_mean(a, n), mb = epsil_mean(b, n), saa = 0, sbb = 0;
    for (size_t i = 0; i < n; i++) {
        saa += (a[i] - ma) * (a[i] - ma);
        sbb += (b[i] - mb) * (b[i] - mb);
    }
    double norm = sqrt(saa * sbb);
    if (!(norm > 0.0))
        return -EINVAL;
    long best = 0;
    double bestc = -INFINITY;
    for (long L = -max_lag; L <= max_lag; L++) {
        double s = 0.0;
        /* b[k] against a[k - L] over the overlap */
        size_t k0 = L > 0 ? (size_t)L : 0, k1 = L < 0 ? n - (size_t)(-L) : n;
        for (size_t k = k0; k < k1; k++)
            s += (a[(size_t)((long)k - L)] - ma) * (b[k] - mb);
        s /= norm;
        if (s > bestc) {
            bestc = s;
            best = L;
        }
    }
    *lag = best;
    if (corr)
        *corr = bestc;
    return 0;
}

/* ---- windowed derivative and mean ------------------------------------------------------- */

int epsil_derivative_window(const double *x, const double *t, size_t n, size_t hw, double dt_s,
                            double *out)
{
    if (hw < 1 || (!t && !(dt_s > 0.0)))
        return -EINVAL;
    for (size_t i = 0; i < n; i++) {
        size_t a = i >= hw ? i - hw : 0, b = i + hw < n ? i + hw : n - 1;
        if (b == a)
            out[i] = 0.0;
        else if (t)
            out[i] = (x[b] - x[a]) / (t[b] - t[a]);
        else
            out[i] = (x[b] - x[a]) / ((double)(b - a) * dt_s);
    }
    return 0;
}

int epsil_moving_mean(const double *x, size_t n, size_t hw, double *out)
{
    for (size_t i = 0; i < n; i++) {
        size_t a = i >= hw ? i - hw : 0, b = i + hw < n ? i + hw : n - 1;
        double sum = 0.0;
        for (size_t k = a; k <= b; k++)
            sum += x[k];
        out[i] = sum / (double)(b - a + 1);
    }
    return 0;
}
