/* The generators' seeded draws (not public): splitmix64 (core/rng.h), uniform numbers from its
 * top 53 bits, normal ones by Box-Muller, quantisation to a sensor's resolution. The steering
 * generator draws its uniforms at k 2^-53 (0 included), the actuator generator at the bin
 * centres (k + 1/2) 2^-53 (never 0): both kept, so that every seed gives the case it always
 * gave. */
#ifndef EPSIL_ANALYSIS_GENERATOR_DRAW_H
#define EPSIL_ANALYSIS_GENERATOR_DRAW_H

#include <math.h>
#include <stdint.h>

#include "core/rng.h"

/* uniform in [a, b): a + (b - a) (k + centre) 2^-53, k the top 53 bits of the next draw */
static inline double epsil_gen_uniform(uint64_t *s, double centre, double a, double b)
{
    return a + (b - a) * (((double)(epsil_splitmix64(s) >> 11) + centre) * 0x1.0p-53);
}

/* standard normal from two uniforms, the first in [lo, 1) */
static inline double epsil_gen_gauss(uint64_t *s, double centre, double lo)
{
    double u1 = epsil_gen_uniform(s, centre, lo, 1.0), u2 = epsil_gen_uniform(s, centre, 0.0, 1.0);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

/* v on the grid of a sensor of resolution res (none: res <= 0) */
static inline double epsil_gen_quantize(double v, double res)
{
    return res > 0.0 ? res * nearbyint(v / res) : v;
}

#endif
