/* Statistics and signal tools against closed forms and known distributions (seeded). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "signal/stats.h"

/* xorshift64*: seeded, platform independent */
static uint64_t rng = 0x9E3779B97F4A7C15ull;
static double uniform01(void)
{
    rng ^= rng >> 12;
    rng ^= rng << 25;
    rng ^= rng >> 27;
    return ((rng * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0) + 0x1p-54;
}
static double gauss(void)
{
    return sqrt(-2.0 * log(uniform01())) * cos(2.0 * M_PI * uniform01());
}

static void test_normal_moments(void **state)
{
    (void)state;
    enum { N = 200000 };
    const double mu = 1.5, sd = 0.3;
    double *x = malloc(N * sizeof(double));
    rng = 12345;
    for (int i = 0; i < N; i++)
        x[i] = mu + sd * gauss();
    epsil_moments m;
    epsil_moments_compute(x, N, &m);
    /* 5 standard errors: mean sd/sqrt(N), sigma sd/sqrt(2N), skewness sqrt(6/N) */
    assert_true(fabs(m.mean - mu) < 5 * sd / sqrt(N));
    assert_true(fabs(m.sigma - sd) < 5 * sd / sqrt(2.0 * N));
    assert_true(fabs(m.skewness) < 5 * sqrt(6.0 / N));
    /* bias corrections are exact functions of N */
    assert_true(fabs(m.sigma_sample - m.sigma * sqrt((double)N / (N - 1))) < 1e-12);
    assert_true(fabs(m.skewness_sample - m.skewness * sqrt((double)N * (N - 1)) / (N - 2)) < 1e-12);
    /* median of a normal is its mean; the 84.13th percentile is mean + sigma */
    assert_true(fabs(epsil_percentile(x, N, 50.0) - mu) < 0.01);
    assert_true(fabs(epsil_percentile(x, N, 84.134) - (mu + sd)) < 0.01);
    free(x);
}

static void test_exponential_skewness(void **state)
{
    (void)state;
    enum { N = 1000000 };
    double *x = malloc(N * sizeof(double));
    rng = 777;
    for (int i = 0; i < N; i++)
        x[i] = -log(uniform01()) / 2.0; /* rate 2: mean 0.5, sigma 0.5, skewness 2 */
    epsil_moments m;
    epsil_moments_compute(x, N, &m);
    assert_true(fabs(m.mean - 0.5) < 0.005);
    assert_true(fabs(m.sigma - 0.5) < 0.005);
    assert_true(fabs(m.skewness - 2.0) < 0.05);
    free(x);
}

static void test_moments_small_exact(void **state)
{
    (void)state;
    const double x[] = { 1, 2, 3, 10 };
    epsil_moments m;
    epsil_moments_compute(x, 4, &m);
    /* mean 4; deviations -3 -2 -1 6: m2 = 50/4, m3 = (-27-8-1+216)/4 = 45 */
    assert_true(fabs(m.mean - 4.0) < 1e-15);
    assert_true(fabs(m.sigma - sqrt(12.5)) < 1e-14);
    assert_true(fabs(m.skewness - 45.0 / pow(12.5, 1.5)) < 1e-14);
    double v[100];
    for (int i = 0; i < 100; i++)
        v[99 - i] = i + 1; /* unsorted on purpose */
    assert_true(fabs(epsil_percentile(v, 100, 50.0) - 50.5) < 1e-12);
    assert_true(fabs(epsil_percentile(v, 100, 25.0) - 25.75) < 1e-12);
    assert_true(fabs(epsil_percentile(v, 100, 0.0) - 1.0) < 1e-12);
    assert_true(fabs(epsil_percentile(v, 100, 100.0) - 100.0) < 1e-12);
}

static void test_histogram_pdf(void **state)
{
    (void)state;
    /* eq. 20 by hand: 3 values, 2 bins of width 0.5 */
    const double x[] = { 0.1, 0.2, 0.6 };
    double d[2];
    size_t c[2];
    assert_int_equal(epsil_histogram_pdf(x, 3, 0.0, 1.0, 2, d, c), 3);
    assert_int_equal(c[0], 2);
    assert_int_equal(c[1], 1);
    assert_true(fabs(d[0] - 2.0 / (3 * 0.5)) < 1e-15);
    assert_true(fabs(d[1] - 1.0 / (3 * 0.5)) < 1e-15);
    /* a range covering the data integrates to 1 */
    enum { N = 100000, B = 73 };
    double *g = malloc(N * sizeof(double)), dens[B];
    rng = 99;
    for (int i = 0; i < N; i++)
        g[i] = gauss();
    epsil_moments m;
    epsil_moments_compute(g, N, &m);
    assert_int_equal(epsil_histogram_pdf(g, N, m.min, m.max, B, dens, NULL), N);
    double w = (m.max - m.min) / B, integral = 0;
    for (int b = 0; b < B; b++)
        integral += dens[b] * w;
    assert_true(fabs(integral - 1.0) < 1e-12);
    /* and it follows the normal pdf (eq. 21) in the centre */
    assert_true(epsil_histogram_pdf(g, N, -0.5, 0.5, 10, dens, NULL) > 0);
    for (int b = 0; b < 10; b++) {
        double xc = -0.45 + 0.1 * b;
        assert_true(fabs(dens[b] - epsil_normal_pdf(xc, 0, 1)) < 0.03);
    }
    assert_true(fabs(epsil_normal_pdf(0, 0, 1) - 1.0 / sqrt(2 * M_PI)) < 1e-15);
    assert_true(fabs(epsil_normal_pdf(3, 1, 2) - exp(-0.5) / (2 * sqrt(2 * M_PI))) < 1e-15);
    /* KDE integrates to ~1 and is near the pdf */
    double xq[201], kq[201];
    for (int i = 0; i < 201; i++)
        xq[i] = -6 + 0.06 * i;
    assert_int_equal(epsil_kde(g, N, 0, xq, kq, 201), 0);
    double ki = 0;
    for (int i = 0; i < 201; i++)
        ki += kq[i] * 0.06;
    assert_true(fabs(ki - 1.0) < 0.01);
    assert_true(fabs(kq[100] - epsil_normal_pdf(0, 0, 1)) < 0.01);
    assert_true(epsil_histogram_pdf(g, N, 1, 1, 10, dens, NULL) < 0);
    free(g);
}

static void test_regression_exact(void **state)
{
    (void)state;
    double x[50], y[50];
    for (int i = 0; i < 50; i++) {
        x[i] = -3.0 + 0.17 * i;
        y[i] = 3.0 * x[i] - 2.0;
    }
    epsil_linfit f;
    assert_int_equal(epsil_linear_fit(x, y, 50, &f), 0);
    assert_true(fabs(f.slope - 3.0) < 1e-12);
    assert_true(fabs(f.intercept + 2.0) < 1e-12);
    assert_true(fabs(f.r2 - 1.0) < 1e-12);
    for (int i = 0; i < 50; i++)
        y[i] = 2.5 * x[i];
    assert_int_equal(epsil_slope_origin(x, y, 50, &f), 0);
    assert_true(fabs(f.slope - 2.5) < 1e-12);
    assert_true(fabs(f.r2 - 1.0) < 1e-12);
    /* y uncorrelated with x: slope 0, r2 0 (symmetric design) */
    for (int i = 0; i < 50; i++)
        y[i] = (i % 2) ? 1.0 : -1.0;
    double xs[4] = { -1, -1, 1, 1 }, ys[4] = { 1, -1, 1, -1 };
    assert_int_equal(epsil_linear_fit(xs, ys, 4, &f), 0);
    assert_true(fabs(f.slope) < 1e-15 && fabs(f.r2) < 1e-15);
    double c[3] = { 2, 2, 2 };
    assert_true(epsil_linear_fit(c, c, 3, &f) < 0);
}

static void test_fft(void **state)
{
    (void)state;
    /* against a direct DFT */
    enum { N = 64 };
    double re[N], im[N], r0[N], i0[N];
    rng = 5;
    for (int i = 0; i < N; i++) {
        re[i] = r0[i] = gauss();
        im[i] = i0[i] = gauss();
    }
    assert_int_equal(epsil_fft(re, im, N, 0), 0);
    for (int k = 0; k < N; k++) {
        double sr = 0, si = 0;
        for (int n = 0; n < N; n++) {
            double a = -2 * M_PI * k * n / N;
            sr += r0[n] * cos(a) - i0[n] * sin(a);
            si += r0[n] * sin(a) + i0[n] * cos(a);
        }
        assert_true(fabs(re[k] - sr) < 1e-10 && fabs(im[k] - si) < 1e-10);
    }
    assert_int_equal(epsil_fft(re, im, N, 1), 0);
    for (int i = 0; i < N; i++)
        assert_true(fabs(re[i] - r0[i]) < 1e-12 && fabs(im[i] - i0[i]) < 1e-12);
    assert_true(epsil_fft(re, im, 48, 0) < 0);
}

static void test_psd_sine_peak(void **state)
{
    (void)state;
    enum { N = 16384, SEG = 1024 };
    const double fs = 1000.0, f0 = 37.0, A = 2.0;
    double *x = malloc(N * sizeof(double)), psd[SEG / 2 + 1], fr[SEG / 2 + 1];
    rng = 42;
    for (int i = 0; i < N; i++)
        x[i] = 5.0 + A * sin(2 * M_PI * f0 * i / fs) + 0.1 * gauss();
    assert_int_equal(epsil_welch_psd(x, N, fs, SEG, psd, fr), SEG / 2 + 1);
    int best = 0;
    for (int b = 1; b <= SEG / 2; b++)
        if (psd[b] > psd[best])
            best = b;
    assert_true(fabs(fr[best] - f0) <= fs / SEG);
    /* Parseval: the integral of the PSD is the variance, A^2/2 + 0.01 */
    double var = 0;
    for (int b = 0; b <= SEG / 2; b++)
        var += psd[b] * fs / SEG;
    assert_true(fabs(var - (A * A / 2 + 0.01)) < 0.05 * (A * A / 2));
    free(x);
}

/* The band corner: sines at 3, 9 and 14 Hz over white noise of sigma 0.05 (each sine's Welch
 * peak ~ A^2/4 x 1024 ms, far above the noise's 2 sigma^2 dt = 5e-6): the corner is an octave
 * above the highest, from 28 Hz to twice 14 Hz plus the Hann window's half main lobe (2 bins)
 * and the three-bin mean's one; the noise alone an octave above the lower bound (10 Hz: 20), a
 * noise-free line at 40 Hz the cap (60 Hz), a run shorter than a segment 20 Hz again. */
static void test_band_corner(void **state)
{
    (void)state;
    enum { N = 20000 };
    const double dt = 1e-3, sg = 0.05;
    double *x = malloc(N * sizeof(double));
    rng = 7;
    for (int i = 0; i < N; i++) {
        const double t = i * dt;
        x[i] = sin(2 * M_PI * 3 * t) + 0.3 * sin(2 * M_PI * 9 * t) + 0.1 * sin(2 * M_PI * 14 * t) + sg * gauss();
    }
    double fc = epsil_band_corner_hz(x, N, dt, sg, 10.0, 60.0);
    printf("  corner %.3f Hz\n", fc);
    const double bin = 1000.0 / 1024.0;
    assert_true(fc >= 28.0 && fc <= 2.0 * (14.0 + 3.0 * bin));
    for (int i = 0; i < N; i++)
        x[i] = sg * gauss();
    assert_true(epsil_band_corner_hz(x, N, dt, sg, 10.0, 60.0) == 20.0);
    for (int i = 0; i < N; i++)
        x[i] = sin(2 * M_PI * 40 * i * dt);
    assert_true(epsil_band_corner_hz(x, N, dt, sg, 10.0, 60.0) == 60.0);
    assert_true(epsil_band_corner_hz(x, 500, dt, sg, 10.0, 60.0) == 20.0); /* shorter than a segment */
    free(x);
}

static void test_lowpass_and_derivative(void **state)
{
    (void)state;
    enum { N = 5000 };
    const double fs = 1000.0, dt = 1.0 / fs;
    double *x = malloc(N * sizeof(double)), *y = malloc(N * sizeof(double));
    /* DC passes exactly, edges included */
    for (int i = 0; i < N; i++)
        x[i] = 3.25;
    assert_int_equal(epsil_lowpass_zero_phase(x, y, N, 20.0, fs), 0);
    for (int i = 0; i < N; i++)
        assert_true(fabs(y[i] - 3.25) < 1e-12);
    /* 1 Hz through 20 Hz: |H|^2 = 1/(1+(1/20)^4), no phase lag */
    for (int i = 0; i < N; i++)
        x[i] = sin(2 * M_PI * 1.0 * i * dt);
    epsil_lowpass_zero_phase(x, y, N, 20.0, fs);
    for (int i = 500; i < N - 500; i++)
        assert_true(fabs(y[i] - x[i]) < 1e-4);
    /* 200 Hz is removed: pre-warped |H|^2 = 1/(1 + (tan(pi 0.2)/tan(pi 0.02))^4) ~ 5.6e-5 */
    for (int i = 0; i < N; i++)
        x[i] = sin(2 * M_PI * 200.0 * i * dt);
    epsil_lowpass_zero_phase(x, x, N, 20.0, fs); /* in place */
    for (int i = 500; i < N - 500; i++)
        assert_true(fabs(x[i]) < 1.5e-4);
    /* derivative of a quadratic is exact everywhere (2nd-order formulas) */
    for (int i = 0; i < N; i++)
        x[i] = 4.0 * (i * dt) * (i * dt) - i * dt;
    assert_int_equal(epsil_derivative(x, y, N, dt), 0);
    for (int i = 0; i < N; i++)
        assert_true(fabs(y[i] - (8.0 * i * dt - 1.0)) < 1e-9);
    free(x);
    free(y);
}

static void test_xcorr_lag(void **state)
{
    (void)state;
    enum { N = 4000 };
    double *a = malloc(N * sizeof(double)), *b = malloc(N * sizeof(double));
    rng = 3;
    double s = 0;
    for (int i = 0; i < N; i++) {
        s = 0.95 * s + gauss(); /* coloured noise: a unique correlation peak */
        a[i] = s;
    }
    for (int i = 0; i < N; i++)
        b[i] = i >= 7 ? a[i - 7] : 0.0;
    long lag;
    double c;
    assert_int_equal(epsil_xcorr_lag(a, b, N, 50, &lag, &c), 0);
    assert_int_equal(lag, 7);
    assert_true(c > 0.95);
    assert_int_equal(epsil_xcorr_lag(b, a, N, 50, &lag, &c), 0);
    assert_int_equal(lag, -7);
    free(a);
    free(b);
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* selection-based percentiles agree with sorting, duplicates and all */
static void test_percentile_vs_sort(void **state)
{
    (void)state;
    rng = 31;
    double x[257], s[257];
    for (int trial = 0; trial < 200; trial++) {
        size_t n = 1 + (size_t)(uniform01() * 256);
        int dup = trial % 3 == 0;
        for (size_t i = 0; i < n; i++)
            x[i] = dup ? floor(uniform01() * 5) : gauss();
        memcpy(s, x, n * sizeof(double));
        qsort(s, n, sizeof(double), cmp_d);
        const double ps[] = { 0, 0.5, 1, 13.7, 25, 50, 75, 99, 99.5, 100 };
        for (size_t j = 0; j < sizeof ps / sizeof ps[0]; j++) {
            double pos = ps[j] / 100 * (n - 1);
            size_t i = (size_t)floor(pos);
            double want = i + 1 < n ? s[i] + (pos - i) * (s[i + 1] - s[i]) : s[n - 1];
            assert_true(fabs(epsil_percentile(x, n, ps[j]) - want) <= 1e-12 * (1 + fabs(want)));
        }
    }
}

/* windowed derivative and moving mean against chords and means of closed-form signals */
static void test_window_derivative_and_mean(void **state)
{
    (void)state;
    enum { N = 200 };
    const double dt = 0.01, c = 3.0;
    const size_t hw = 5;
    double x[N], t[N], d[N], m[N];
    for (int i = 0; i < N; i++) {
        t[i] = i * dt;
        x[i] = c * t[i] * t[i];
    }
    assert_int_equal(epsil_derivative_window(x, NULL, N, hw, dt, d), 0);
    for (size_t i = 0; i < N; i++) {
        /* a symmetric chord of c t^2 has slope 2 c t; a shortened one the chord's slope
         * c (ta + tb) */
        size_t a = i >= hw ? i - hw : 0, b = i + hw < N ? i + hw : N - 1;
        double want = c * (a + b) * dt;
        assert_true(fabs(d[i] - want) < 1e-9);
        if (i >= hw && i + hw < N)
            assert_true(fabs(d[i] - 2.0 * c * t[i]) < 1e-9);
    }
    /* with a time column: uneven steps, a line is differentiated exactly */
    for (int i = 0; i < N; i++) {
        t[i] = i * dt + 0.004 * sin(0.7 * i);
        x[i] = -2.5 * t[i] + 1.0;
    }
    assert_int_equal(epsil_derivative_window(x, t, N, 3, 0.0, d), 0);
    for (int i = 0; i < N; i++)
        assert_true(fabs(d[i] + 2.5) < 1e-9);
    assert_true(epsil_derivative_window(x, NULL, N, 0, dt, d) < 0);
    assert_true(epsil_derivative_window(x, NULL, N, 2, 0.0, d) < 0);
    /* one sample: no chord, 0 */
    assert_int_equal(epsil_derivative_window(x, NULL, 1, 2, dt, d), 0);
    assert_true(d[0] == 0.0);
    /* moving mean of a line: the line inside, the mid-point of the shortened window at the ends */
    for (int i = 0; i < N; i++)
        x[i] = 0.5 * i - 7.0;
    assert_int_equal(epsil_moving_mean(x, N, hw, m), 0);
    for (size_t i = 0; i < N; i++) {
        size_t a = i >= hw ? i - hw : 0, b = i + hw < N ? i + hw : N - 1;
        assert_true(fabs(m[i] - 0.5 * (x[a] + x[b])) < 1e-12);
    }
    /* hw = 0 is the identity */
    assert_int_equal(epsil_moving_mean(x, N, 0, m), 0);
    for (int i = 0; i < N; i++)
        assert_true(m[i] == x[i]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_normal_moments),
        cmocka_unit_test(test_exponential_skewness),
        cmocka_unit_test(test_moments_small_exact),
        cmocka_unit_test(test_percentile_vs_sort),
        cmocka_unit_test(test_histogram_pdf),
        cmocka_unit_test(test_regression_exact),
        cmocka_unit_test(test_fft),
        cmocka_unit_test(test_psd_sine_peak),
        cmocka_unit_test(test_band_corner),
        cmocka_unit_test(test_lowpass_and_derivative),
        cmocka_unit_test(test_xcorr_lag),
        cmocka_unit_test(test_window_derivative_and_mean),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
