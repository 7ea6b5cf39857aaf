/* Statistics and signal tools for run analysis (thesis 5.1: eqs. 19-21, Table 5). */
#ifndef EPSIL_IO_STATS_H
#define EPSIL_IO_STATS_H

#include <stddef.h>

/* Moments. Population forms (divide by N) are what Table 5-style numbers use (numpy.std,
 * scipy.stats.skew defaults):  sigma = sqrt(m2), skewness = m3 / m2^1.5 (g1).
 * Sample forms: sigma_sample = sqrt(N m2 / (N-1)), skewness_sample = g1 sqrt(N(N-1))/(N-2) (G1,
 * Excel/SAS). Two-pass, so large offsets cost no precision. Empty input gives NaN. */
typedef struct epsil_moments {
    size_t n;
    double mean, sigma, skewness;          /* population */
    double sigma_sample, skewness_sample;  /* bias-corrected */
    double min, max, rms;
} epsil_moments;

void epsil_moments_compute(const double *x, size_t n, epsil_moments *m);
double epsil_mean(const double *x, size_t n);

/* Percentile p in [0, 100], linear interpolation between order statistics (numpy default).
 * Selects on a copy (O(n)); NaN for n == 0 or out of memory. */
double epsil_percentile(const double *x, size_t n, double p);

/* Histogram as a probability density, eq. 20: v_i = c_i / (N w_i), nbins equal bins over
 * [lo, hi] (a value equal to hi falls in the last bin). N is the number of all input values,
 * also those outside the range (eq. 20 literally), so the densities integrate to the fraction
 * inside [lo, hi]. counts may be NULL. Returns the number of values inside, or -EINVAL. */
long epsil_histogram_pdf(const double *x, size_t n, double lo, double hi, size_t nbins,
                         double *density, size_t *counts);
/* Freedman-Diaconis bin count for [lo, hi] (clamped to [10, 200]). */
size_t epsil_histogram_bins_fd(const double *x, size_t n, double lo, double hi);

/* Normal density, eq. 21. */
double epsil_normal_pdf(double x, double mu, double sigma);

/* Gaussian kernel density estimate at xq[m] (Silverman bandwidth if bw <= 0). */
int epsil_kde(const double *x, size_t n, double bw, const double *xq, double *out, size_t m);

/* Least squares y = slope x + intercept; r2 = 1 - SSres/SStot. -EINVAL if n < 2 or x constant. */
typedef struct epsil_linfit {
    double slope, intercept, r2;
    size_t n;
} epsil_linfit;
int epsil_linear_fit(const double *x, const double *y, size_t n, epsil_linfit *out);
/* Least squares through the origin y = slope x (intercept 0); r2 = 1 - SSres/SStot with the
 * centred SStot, comparable with epsil_linear_fit's (can be negative). */
int epsil_slope_origin(const double *x, const double *y, size_t n, epsil_linfit *out);

/* Zero-phase low-pass: 2nd-order Butterworth (bilinear, pre-warped) run forwards and backwards
 * (|H|^2 of the 2nd order: -6 dB at fc, 4th-order roll-off, no phase lag). Edges: odd
 * reflection padding and steady-state initial conditions, as scipy.signal.filtfilt.
 * in and out may alias. -EINVAL unless 0 < fc < fs/2 and n >= 1. */
int epsil_lowpass_zero_phase(const double *in, double *out, size_t n, double fc_Hz, double fs_Hz);

/* Zero-phase 4th-order Butterworth low-pass: two 2nd-order sections (bilinear, pre-warped) run
 * forwards, then backwards (overall |H|^2 = 1 / (1 + (f/fc)^8), no phase lag), each pass
 * started at rest on its first sample; edges: 2 / (fc dt) samples of odd reflection about the
 * edge samples. The diagnose engine's filter (inputs, load-cell band). in and out may alias.
 * n >= 1, 0 < fc < 1 / (2 dt); 0, or -ENOMEM with out = in. */
int epsil_lowpass4_zero_phase(const double *in, double *out, size_t n, double fc_Hz, double dt_s);

/* Derivative, central difference inside, second-order one-sided at both ends. n >= 3
 * (n == 2: plain difference). in and out must not alias. */
int epsil_derivative(const double *in, double *out, size_t n, double dt_s);

/* In-place complex radix-2 FFT (forward: exponent -i; inverse divides by n). n a power of 2. */
int epsil_fft(double *re, double *im, size_t n, int inverse);

/* One-sided power spectral density by Welch's method: Hann window, segments of nseg samples
 * (a power of 2), 50 % overlap, mean removed per segment; psd[nseg/2+1] in unit^2/Hz and
 * freq_Hz[nseg/2+1]. If n < nseg, nseg is reduced to the largest power of 2 <= n; returns the
 * number of bins written (nseg/2+1) or negative errno. */
long epsil_welch_psd(const double *x, size_t n, double fs_Hz, size_t nseg, double *psd,
                     double *freq_Hz);

/* A low-pass corner that keeps the band where x stands above white noise of sigma_white per
 * sample: an octave above the band's top, the highest Welch bin (1024-sample segments) whose
 * three-bin mean is twice the noise's one-sided density, the top at least lo_hz (so 2 lo_hz when
 * nothing stands above the noise, x is shorter than a segment or the noise nil), at most hi_hz. */
double epsil_band_corner_hz(const double *x, size_t n, double dt_s, double sigma_white, double lo_hz,
                            double hi_hz);

/* Lag in samples (|lag| <= max_lag) maximising the normalised cross-correlation of a and b
 * (means removed): positive lag = b lags behind a (b[k] ~ a[k - lag]). corr may be NULL. */
int epsil_xcorr_lag(const double *a, const double *b, size_t n, long max_lag, long *lag,
                    double *corr);

/* Centred difference over +-hw samples, shortened to one side at the ends:
 * out[i] = (x[b] - x[a]) / (t[b] - t[a]) with a = max(0, i - hw), b = min(n - 1, i + hw);
 * without t (NULL) the time step is dt_s: (x[b] - x[a]) / ((b - a) dt_s); 0 where a == b.
 * in and out must not alias. -EINVAL unless hw >= 1 and (t or dt_s > 0). */
int epsil_derivative_window(const double *x, const double *t, size_t n, size_t hw, double dt_s,
                            double *out);

/* Moving mean over +-hw samples, shortened at the ends: out[i] = mean of x[a..b], a and b as
 * above. in and out must not alias. */
int epsil_moving_mean(const double *x, size_t n, size_t hw, double *out);

#endif
