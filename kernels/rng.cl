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
#include "fastmath.h"

#define STREAM_REFERENCE 1u
#define STREAM_CHAIN 2u

/* Uniform in the open interval (0, 1) from two words. */
LRT_FN real_t uniform_open(uint hi, uint lo)
{
#if LRT_DOUBLE
    ulong bits = (((ulong)hi) << 21) ^ (ulong)(lo >> 11);   /* 53 bits */
    return ((real_t)bits + RL(0.5)) * RL(1.1102230246251565e-16);
#else
    return ((real_t)(hi >> 8) + RL(0.5)) * RL(5.9604644775390625e-08);
#endif
}

/* Two uniforms on (0, 1) for (index, step, slot < 256) under (seed, stream):
 * one Philox4x32-10 block.  Scalars out, not a uint4: a vector-typed value
 * stops PoCL's vectoriser across work-items. */
LRT_FN void rng_uniform2(uint seed, uint stream, ulong index, ulong step, uint slot,
                         real_t *u0, real_t *u1)
{
    philox4x32_key_t key = {{(uint)index, seed}};
    philox4x32_ctr_t ctr = {{(uint)step, (uint)(step >> 32), slot | ((uint)(index >> 32) << 8), stream}};
    philox4x32_ctr_t r = philox4x32(ctr, key);
    *u0 = uniform_open(r.v[0], r.v[1]);
    *u1 = uniform_open(r.v[2], r.v[3]);
}

/* Two independent standard normals (Box-Muller) from two uniforms. */
LRT_FN void normal_pair(real_t u1, real_t u2, real_t *z0, real_t *z1)
{
    real_t r = sqrt(RL(-2.0) * fast_log(u1));
    real_t c;
    real_t s = sincos_turn(u2, &c);
    *z0 = r * c;
    *z1 = r * s;
}

#endif
