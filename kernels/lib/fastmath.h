/* lib/fastmath.h - log, log1p, exp and sin/cos of a turn in plain arithmetic.
 *
 * Why: PoCL's log and sincos run scalar inside otherwise vectorised kernels
 * (vectoriser rule V5, docs/performance.md); these versions are polynomials
 * and bit operations, which vectorise.  The polynomials are written out by
 * Horner's rule, float32 starting later (the terms below its resolution
 * left out); coefficient tables in a loop stop PoCL's vectoriser in float64.
 * Accuracy: a few ulp over the whole range (tests/test_fastmath.py).
 *
 * fast_log1p keeps full relative accuracy for tiny arguments, which the lobe
 * terms g ln cos(theta) = (g/2) ln(1 - sin^2 theta) need when g = 1e4..1e6.
 */
#ifndef LRT_FASTMATH_H
#define LRT_FASTMATH_H

#include "lib/real.h"

/* 2 atanh(s) = ln((1+s)/(1-s)) for |s| <= 3 - 2 sqrt 2 = 0.1716 */
LRT_FN real_t log_atanh_series(real_t s)
{
    real_t z = s * s;
#if LRT_DOUBLE
    real_t p = ((((RL(1.0 / 19.0) * z + RL(1.0 / 17.0)) * z + RL(1.0 / 15.0)) * z + RL(1.0 / 13.0)) * z
                + RL(1.0 / 11.0)) * z + RL(1.0 / 9.0);
#else
    real_t p = RL(1.0 / 9.0);
#endif
    p = ((p * z + RL(1.0 / 7.0)) * z + RL(1.0 / 5.0)) * z + RL(1.0 / 3.0);
    return RL(2.0) * s + RL(2.0) * s * z * p;
}

#define LN2_HI RL(6.93147180369123816490e-01)
#define LN2_LO RL(1.90821492927058770002e-10)

/* x = m 2^k with m in [sqrt(1/2), sqrt 2), for x > 0 (subnormals included) */
LRT_FN real_t log_reduce(real_t x, real_t *k)
{
#if LRT_DOUBLE
    mask_t sub = x < 2.2250738585072014e-308;
    real_t xs = sub ? x * 18014398509481984.0 : x;            /* 2^54 */
    bits_t bits = AS_BITS(xs);
    bits_t e = ((bits >> 52) & 0x7ff) - 1023;
    real_t m = AS_REAL((bits & 0x000fffffffffffffL) | 0x3ff0000000000000L);
    mask_t big = m > 1.4142135623730951;
    *k = CONVERT_REAL(e + MASK01(big)) - (sub ? RL(54.0) : RL(0.0));
#else
    mask_t sub = x < 1.17549435e-38f;
    real_t xs = sub ? x * 16777216.0f : x;                      /* 2^24 */
    bits_t bits = AS_BITS(xs);
    bits_t e = ((bits >> 23) & 0xff) - 127;
    real_t m = AS_REAL((bits & 0x007fffff) | 0x3f800000);
    mask_t big = m > 1.41421356f;
    *k = CONVERT_REAL(e + MASK01(big)) - (sub ? RL(24.0) : RL(0.0));
#endif
    return big ? RL(0.5) * m : m;
}

/* ln x from ln x = k ln 2 + 2 atanh((m - 1) / (m + 1)) written as k ln2_hi +
 * (series(num / den) + k ln2_lo), and the values at 0, < 0, NaN and +inf */
LRT_FN real_t log_assemble(real_t x, real_t k, real_t num, real_t den)
{
    real_t r = k * LN2_HI + (log_atanh_series(num / den) + k * LN2_LO);
    r = (x == RL(0.0)) ? RL(-INFINITY) : r;
    r = (x < RL(0.0) || IS_NAN(x)) ? RL(NAN) : r;
    return x == RL(INFINITY) ? RL(INFINITY) : r;
}

/* ln x for x > 0 (x = 0 gives -inf, x < 0 or NaN gives NaN, +inf gives +inf). */
LRT_FN real_t fast_log(real_t x)
{
    real_t k;
    real_t m = log_reduce(x, &k);
    return log_assemble(x, k, m - RL(1.0), m + RL(1.0));
}

/* ln(1 + x), accurate for tiny |x|. */
LRT_FN real_t fast_log1p(real_t x)
{
    /* 1 + x in [sqrt(1/2), sqrt 2]: s = x / (2 + x) has no cancellation */
    mask_t near = (x > RL(-0.2928932188134524)) && (x < RL(0.41421356237309515));
#if LRT_WIDTH == 1
    return near ? log_atanh_series(x / (RL(2.0) + x)) : fast_log(RL(1.0) + x);
#else
    /* vector code computes both sides of a select: here the two forms share one
     * division and one series, s = x / (2 + x) near 0, else fast_log's
     * (m - 1) / (m + 1) of y = 1 + x = m 2^k (the same operations, so the same
     * value as the scalar form but for the sign of a zero result) */
    real_t y = RL(1.0) + x, k;
    real_t m = log_reduce(y, &k);
    return log_assemble(y, near ? RL(0.0) : k, near ? x : m - RL(1.0), near ? RL(2.0) + x : m + RL(1.0));
#endif
}

/* exp(x) for every x: x = k ln 2 + r with |r| <= ln 2 / 2, e^r by its Taylor
 * polynomial (to r^13 in float64, r^7 in float32: below half an ulp), and 2^k
 * as two exact powers of two (their product underflows to subnormals and 0, and
 * overflows to inf, as exp does): plain arithmetic, so vector code (rule V5). */
#if LRT_WIDTH == 1
#define EXP_REAL_TO_BITS(k) ((bits_t)(k))
#elif LRT_DOUBLE
#define EXP_REAL_TO_BITS(k) VN(convert_long)(k)
#else
#define EXP_REAL_TO_BITS(k) VN(convert_int)(k)
#endif
LRT_FN real_t fast_exp(real_t x)
{
#if LRT_DOUBLE
    real_t xc = fmin(fmax(x, RL(-1400.0)), RL(1400.0));       /* each half of k within the exponent range */
    real_t k = floor(xc * RL(1.4426950408889634) + RL(0.5));
    real_t r = (xc - k * LN2_HI) - k * LN2_LO;
    real_t p = ((((((RL(1.0 / 6227020800.0) * r + RL(1.0 / 479001600.0)) * r + RL(1.0 / 39916800.0)) * r
                  + RL(1.0 / 3628800.0)) * r + RL(1.0 / 362880.0)) * r + RL(1.0 / 40320.0)) * r
               + RL(1.0 / 5040.0)) * r + RL(1.0 / 720.0);                   /* 1/13! .. 1/6! */
    p = ((((((p * r + RL(1.0 / 120.0)) * r + RL(1.0 / 24.0)) * r + RL(1.0 / 6.0)) * r + RL(0.5)) * r
          + RL(1.0)) * r) + RL(1.0);
    real_t k1 = floor(RL(0.5) * k);
    real_t two_k1 = AS_REAL((EXP_REAL_TO_BITS(k1) + 1023) << 52);
    real_t two_k2 = AS_REAL((EXP_REAL_TO_BITS(k - k1) + 1023) << 52);
#else
    real_t xc = fmin(fmax(x, RL(-170.0)), RL(170.0));
    real_t k = floor(xc * RL(1.44269504) + RL(0.5));
    real_t r = (xc - k * RL(0.693145751953125)) - k * RL(1.428606765330187e-06);
    real_t p = (((((((RL(1.0 / 5040.0) * r + RL(1.0 / 720.0)) * r + RL(1.0 / 120.0)) * r + RL(1.0 / 24.0)) * r
                  + RL(1.0 / 6.0)) * r + RL(0.5)) * r + RL(1.0)) * r) + RL(1.0);
    real_t k1 = floor(RL(0.5) * k);
    real_t two_k1 = AS_REAL((EXP_REAL_TO_BITS(k1) + 127) << 23);
    real_t two_k2 = AS_REAL((EXP_REAL_TO_BITS(k - k1) + 127) << 23);
#endif
    real_t e = p * two_k1 * two_k2;
    return IS_NAN(x) ? x : e;
}

/* exp(x) - 1, accurate for tiny |x| (PoCL's expm1 is a scalar call). */
LRT_FN real_t fast_expm1(real_t x)
{
    /* Taylor series for |x| <= 0.35; beyond it exp(x) - 1 loses nothing */
#if LRT_DOUBLE
    real_t p = (((((RL(1.0 / 87178291200.0) * x + RL(1.0 / 6227020800.0)) * x + RL(1.0 / 479001600.0)) * x
                 + RL(1.0 / 39916800.0)) * x + RL(1.0 / 3628800.0)) * x + RL(1.0 / 362880.0)) * x
               + RL(1.0 / 40320.0);                                          /* 1/14! .. 1/8! */
#else
    real_t p = RL(1.0 / 40320.0);
#endif
    p = (((((p * x + RL(1.0 / 5040.0)) * x + RL(1.0 / 720.0)) * x + RL(1.0 / 120.0)) * x + RL(1.0 / 24.0)) * x
         + RL(1.0 / 6.0)) * x + RL(0.5);
    real_t series = x + x * x * p;
    return (fabs(x) <= RL(0.35)) ? series : fast_exp(x) - RL(1.0);
}

/* cos and sin of 2 pi t for t in [0, 1) (the random numbers): a polynomial on
 * the octant |th| <= pi / 4 around (q4 + 1/2) pi / 2, then the quarter turns. */
LRT_FN real_t sincos_turn(real_t t, real_t *cosine)
{
    real_t q4 = floor(RL(4.0) * t);
    real_t th = (RL(4.0) * t - q4 - RL(0.5)) * (PI_R * RL(0.5));   /* |th| <= pi/4 */
    real_t z = th * th;
#if LRT_DOUBLE
    real_t sp = ((RL(-1.0 / 1307674368000.0) * z + RL(1.0 / 6227020800.0)) * z + RL(-1.0 / 39916800.0)) * z
                + RL(1.0 / 362880.0);
    real_t cp = ((((RL(1.0 / 6402373705728000.0) * z + RL(-1.0 / 20922789888000.0)) * z
                   + RL(1.0 / 87178291200.0)) * z + RL(-1.0 / 479001600.0)) * z + RL(1.0 / 3628800.0)) * z
                + RL(-1.0 / 40320.0);
#else
    real_t sp = RL(1.0 / 362880.0);
    real_t cp = RL(-1.0 / 40320.0);
#endif
    sp = ((sp * z + RL(-1.0 / 5040.0)) * z + RL(1.0 / 120.0)) * z + RL(-1.0 / 6.0);
    real_t s = th + th * z * sp;
    cp = ((cp * z + RL(1.0 / 720.0)) * z + RL(-1.0 / 24.0)) * z + RL(0.5);
    real_t c = RL(1.0) - z * cp;
    /* rotate by the octant centre (q4 + 1/2) pi / 2 */
    const real_t h = RL(0.70710678118654752440);
    real_t cb = h * (c - s), sb = h * (c + s);     /* angle pi/4 + th */
    /* quarter turns q4 (0..3) as arithmetic, not a switch (which stops PoCL's vectoriser) */
    mask_t odd = (q4 == RL(1.0)) | (q4 == RL(3.0)), turned = q4 >= RL(2.0);
    real_t a = odd ? -sb : cb, b = odd ? cb : sb;        /* rotate by 90 deg if q4 is odd */
    real_t sign = turned ? RL(-1.0) : RL(1.0);             /* and by 180 deg if q4 >= 2 */
    real_t cr = sign * a, sr = sign * b;
    *cosine = cr;
    return sr;
}

#endif
