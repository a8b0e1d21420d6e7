/* scene.cl - the optical scene of method.md section 1, and nothing more.
 * Width-generic (real.h) but for the histogram bin search (scalar code).
 *
 * Point source S, hole centre A (the common focus) and point detector D on
 * the x axis; mirror E1 (foci S, A; only x <= 0) and mirror E2 (foci A, D;
 * only x >= 0); the diaphragm x = 0 with a hole of radius r_a.
 *
 * Constants come from the generated scene header (lrt_cl/kernel_build.py):
 *   LRT_F, LRT_A, LRT_B2 (b^2), LRT_RA, LRT_G1, LRT_G2, LRT_NBINS, COS_EDGES.
 */
#ifndef LRT_SCENE_CL
#define LRT_SCENE_CL

#include "real.h"

#define SCENE_F RL(LRT_F)
#define SCENE_A RL(LRT_A)
#define SCENE_B2 RL(LRT_B2)
#define SCENE_RA RL(LRT_RA)
#define SCENE_IA2 RL(1.0 / (LRT_A * LRT_A))   /* 1 / a^2 and 1 / b^2: multiplied, not divided by */
#define SCENE_IB2 RL(1.0 / LRT_B2)

LRT_FN vec3 source_point(void)   { return v3(-RL(2.0) * SCENE_F, RL(0.0), RL(0.0)); }
LRT_FN vec3 detector_point(void) { return v3( RL(2.0) * SCENE_F, RL(0.0), RL(0.0)); }

/* Exit distance t > 0 of the ray o + t d from the ellipsoid of revolution
 * centred at (cx, 0, 0) (semi-axes a along x, b across), for an origin
 * inside it.  The quadratic A t^2 + 2 B t + C = 0 has C < 0 there, so the
 * positive root is taken in the form that never subtracts close numbers.
 * Returns a negative value when the ray has no exit (origin outside). */
LRT_FN real_t ellipsoid_exit(vec3 o, vec3 d, real_t cx)
{
    const real_t ia2 = SCENE_IA2, ib2 = SCENE_IB2;
    real_t qx = o.x - cx;
    real_t qa = d.x * d.x * ia2 + (d.y * d.y + d.z * d.z) * ib2;
    real_t qb = qx * d.x * ia2 + (o.y * d.y + o.z * d.z) * ib2;
    real_t qc = qx * qx * ia2 + (o.y * o.y + o.z * o.z) * ib2 - RL(1.0);
    real_t disc = qb * qb - qa * qc;
    real_t sq = sqrt(fmax(disc, RL(0.0)));
#if LRT_WIDTH > 1
    /* vector code: the root's numerator and denominator are selected, then one
     * division (the same bits as dividing in each branch); in scalar code
     * LLVM's SLP vectoriser packs the two selects and PoCL then no longer
     * vectorises the kernel (docs/performance.md) */
    mask_t pos = qb > RL(0.0);
    real_t t = (pos ? -qc : sq - qb) / (pos ? qb + sq : qa);
#else
    real_t t = (qb > RL(0.0)) ? -qc / (qb + sq) : (sq - qb) / qa;
#endif
    return (disc < RL(0.0)) ? RL(-1.0) : t;
}

/* Inward unit normal of that ellipsoid at a point p on it. */
LRT_FN vec3 ellipsoid_inward_normal(vec3 p, real_t cx)
{
    vec3 grad = v3((p.x - cx) * SCENE_IA2, p.y * SCENE_IB2, p.z * SCENE_IB2);
    return v3_scale(grad, RL(-1.0) / v3_norm(grad));
}

/* Mirror reflection of direction d at unit normal n. */
LRT_FN vec3 reflect3(vec3 d, vec3 n) { return v3_axpy(RL(-2.0) * v3_dot(d, n), n, d); }

#if LRT_WIDTH == 1
/* Bin of cos(alpha) among the 1-degree (or LRT_NBINS) bins of alpha:
 * COS_EDGES decreases from 1 to -1; bin i holds COS_EDGES[i] >= c > COS_EDGES[i+1].
 * A fixed-depth binary search: no acos, no data-dependent loop length. */
LRT_FN int alpha_bin(real_t c)
{
    int lo = 0;
#pragma unroll
    for (int step = LRT_BIN_SEARCH_TOP; step > 0; step >>= 1)
        if (lo + step < LRT_NBINS && COS_EDGES[lo + step] >= c) lo += step;
    return lo;
}

#endif

#endif
