/* rng.cl - counter-based random numbers (Philox4x32-10, Random123).
 *
 * Every draw is a pure function of (seed, stream, index, step, slot), so a
 * run is reproducible and independent of work-group size and of how steps
 * are batched into launches.  Streams keep the reference sampler and the
 * chains from ever sharing a counter.
 */
#ifndef LRT_RNG_CL
#define LRT_RNG_CL

#include <pyopencl-random123/philox.cl>

#define STREAM_REFERENCE 1u
#define STREAM_CHAIN 2u

/* 4 random words for (index, step, slot < 256) under (seed, stream). */
inline uint4 rng_words(uint seed, uint stream, ulong index, ulong step, uint slot)
{
    philox4x32_key_t key = {{(uint)index, seed}};
    philox4x32_ctr_t ctr = {{(uint)step, (uint)(step >> 32), slot | ((uint)(index >> 32) << 8), stream}};
    union { philox4x32_ctr_t c; uint4 v; } out;
    out.c = philox4x32(ctr, key);
    return out.v;
}

/* Uniform in the open interval (0, 1) from two words. */
inline real_t uniform_open(uint hi, uint lo)
{
#if LRT_DOUBLE
    ulong bits = (((ulong)hi) << 21) ^ (ulong)(lo >> 11);   /* 53 bits */
    return ((real_t)bits + RL(0.5)) * RL(1.1102230246251565e-16);
#else
    return ((real_t)(hi >> 8) + RL(0.5)) * RL(5.9604644775390625e-08);
#endif
}

/* Two independent standard normals (Box-Muller) from two uniforms. */
inline void normal_pair(real_t u1, real_t u2, real_t *z0, real_t *z1)
{
    real_t r = sqrt(RL(-2.0) * log(u1));
    real_t c;
    real_t s = sincos(RL(2.0) * PI_R * u2, &c);
    *z0 = r * c;
    *z1 = r * s;
}

#endif
