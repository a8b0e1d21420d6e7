/* lib/rng.h - counter-based random numbers (Philox4x32-10, Random123).
 *
 * Every draw is a pure function of (seed, stream, index, step, slot), so a
 * run is reproducible and independent of work-group size and of how steps
 * are batched into launches.  Streams keep the reference sampler and the
 * chains from ever sharing a counter.
 */
#ifndef LRT_RNG_H
#define LRT_RNG_H

#include <pyopencl-random123/philox.cl>
#include "lib/fastmath.h"

#define STREAM_REFERENCE 1u
#define STREAM_CHAIN 2u

typedef VN(uint) lanes_uint_t;
#if LRT_WIDTH == 1
#define CONVERT_ULONG(x) ((ulong)(x))
#else
#define CONVERT_ULONG VN(convert_ulong)
#endif

/* Uniform in the open interval (0, 1) from two words (per lane). */
LRT_FN real_t uniform_open(lanes_uint_t hi, lanes_uint_t lo)
{
#if LRT_DOUBLE
    return (CONVERT_REAL((CONVERT_ULONG(hi) << 21) ^ CONVERT_ULONG(lo >> 11)) + RL(0.5))   /* 53 bits */
           * RL(1.1102230246251565e-16);
#else
    return (CONVERT_REAL(hi >> 8) + RL(0.5)) * RL(5.9604644775390625e-08);
#endif
}

/* Uniform in (0, 1) from one word: 32 bits in float64 (24 in float32, as above). */
LRT_FN real_t uniform_open_word(lanes_uint_t w)
{
#if LRT_DOUBLE
    return (CONVERT_REAL(w) + RL(0.5)) * RL(2.3283064365386963e-10);
#else
    return uniform_open(w, w);
#endif
}

#if LRT_WIDTH == 1
/* The four words of Philox4x32-10 block (index, step, slot < 256) under
 * (seed, stream).  An array out, not a uint4 (vectoriser rule V3). */
LRT_FN void rng_words(uint seed, uint stream, ulong index, ulong step, uint slot, uint w[4])
{
    philox4x32_key_t key = {{(uint)index, seed}};
    philox4x32_ctr_t ctr = {{(uint)step, (uint)(step >> 32), slot | ((uint)(index >> 32) << 8), stream}};
    philox4x32_ctr_t r = philox4x32(ctr, key);
#pragma unroll
    for (int k = 0; k < 4; ++k) w[k] = r.v[k];
}

#else
/* The same draws for the LRT_WIDTH chains of block `index` (chains
 * W index .. W index + W - 1), one lane each: Random123's Philox4x32-10
 * written on uint vectors (philox.cl's is scalar), the same bits. */

/* The high and low words of a * m (m < 2^32) for each 32-bit lane of a: the
 * even lanes and the odd ones (shifted down) multiplied as the 64-bit lanes
 * of the same register -- one 32 x 32 -> 64-bit multiply instruction each --
 * and the words put back in place, with no conversion between the widths. */
#if LRT_WIDTH == 16
#define LANE_PAIRS_T ulong8
#define AS_LANE_PAIRS as_ulong8
#define AS_LANES_UINT as_uint16
#else
#define LANE_PAIRS_T ulong4
#define AS_LANE_PAIRS as_ulong4
#define AS_LANES_UINT as_uint8
#endif
LRT_FN void mul_wide_lanes(lanes_uint_t a, ulong m, lanes_uint_t *hi, lanes_uint_t *lo)
{
    const LANE_PAIRS_T pairs = AS_LANE_PAIRS(a);
    const LANE_PAIRS_T low32 = (LANE_PAIRS_T)0xFFFFFFFFul;
    const LANE_PAIRS_T even = (pairs & low32) * m, odd = (pairs >> 32) * m;
    *lo = AS_LANES_UINT((even & low32) | (odd << 32));
    *hi = AS_LANES_UINT((even >> 32) | (odd & ~low32));
}

LRT_FN void philox4x32_10_lanes(lanes_uint_t c[4], lanes_uint_t k0, lanes_uint_t k1)
{
#pragma unroll
    for (int r = 0; r < 10; ++r) {
        if (r > 0) { k0 += 0x9E3779B9u; k1 += 0xBB67AE85u; }          /* PHILOX_W32_0, _1 */
        lanes_uint_t hi0, lo0, hi1, lo1;
        mul_wide_lanes(c[0], 0xD2511F53ul, &hi0, &lo0);      /* PHILOX_M4x32_0 */
        mul_wide_lanes(c[2], 0xCD9E8D57ul, &hi1, &lo1);      /* PHILOX_M4x32_1 */
        c[0] = hi1 ^ c[1] ^ k0;
        c[2] = hi0 ^ c[3] ^ k1;
        c[1] = lo1;
        c[3] = lo0;
    }
}

LRT_FN void rng_words(uint seed, uint stream, ulong index, ulong step, uint slot, lanes_uint_t w[4])
{
#if LRT_WIDTH == 8
    const lanes_uint_t lane = (lanes_uint_t)(0, 1, 2, 3, 4, 5, 6, 7);
#else
    const lanes_uint_t lane = (lanes_uint_t)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
#endif
    /* the lanes' indices W index + lane share their high word (W divides 2^32), which
     * the scalar form puts in the third counter word */
    ulong first = index * LRT_WIDTH;
    w[0] = (lanes_uint_t)(uint)step;
    w[1] = (lanes_uint_t)(uint)(step >> 32);
    w[2] = (lanes_uint_t)(slot | ((uint)(first >> 32) << 8));
    w[3] = (lanes_uint_t)stream;
    philox4x32_10_lanes(w, (lanes_uint_t)(uint)first + lane, (lanes_uint_t)seed);
}

#endif

/* Two uniforms on (0, 1) of full resolution from one block. */
LRT_FN void rng_uniform2(uint seed, uint stream, ulong index, ulong step, uint slot,
                         real_t *u0, real_t *u1)
{
    lanes_uint_t w[4];
    rng_words(seed, stream, index, step, slot, w);
    *u0 = uniform_open(w[0], w[1]);
    *u1 = uniform_open(w[2], w[3]);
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
