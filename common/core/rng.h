/* Seeded pseudo-random numbers for the plant's sensor noise and the fault injectors: xoshiro256**
 * (Blackman & Vigna), seeded through splitmix64. The state is the caller's (no global state):
 * the same seed gives the same sequence on every run and machine. */
#ifndef EPSIL_CORE_RNG_H
#define EPSIL_CORE_RNG_H

#include <stdint.h>

typedef struct epsil_rng {
    uint64_t s[4];
} epsil_rng;

static inline uint64_t epsil_splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static inline void epsil_rng_seed(epsil_rng *r, uint64_t seed)
{
    for (int i = 0; i < 4; i++)
        r->s[i] = epsil_splitmix64(&seed);
}

static inline uint64_t epsil_rng_rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

static inline uint64_t epsil_rng_u64(epsil_rng *r)
{
    uint64_t *s = r->s;
    uint64_t x = epsil_rng_rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = epsil_rng_rotl(s[3], 45);
    return x;
}

/* uniform in [0, 1) from the top 53 bits */
static inline double epsil_rng_unit(epsil_rng *r)
{
    return (double)(epsil_rng_u64(r) >> 11) * 0x1.0p-53;
}

/* uniform in (0, 1]: safe for log() (Box-Muller) */
static inline double epsil_rng_unit_open0(epsil_rng *r)
{
    return ((double)(epsil_rng_u64(r) >> 11) + 1.0) * 0x1.0p-53;
}

#endif
