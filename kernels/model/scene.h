/* model/scene.h - the optical scene of method.md section 1, and nothing more.
 * Width-generic (lib/real.h) but for the histogram bin search (scalar code).
 *
 * Point source S, hole centre A (the common focus) and point detector D on
 * the x axis; mirror E1 (foci S, A; only x <= 0) and mirror E2 (foci A, D;
 * only x >= 0); the diaphragm x = 0 with a hole of radius r_a.
 *
 * The geometry comes from the generated scene header (lrt_cl/opencl/kernel_build.py):
 *   LRT_F, LRT_A, LRT_B2 (b^2), LRT_NBINS, COS_EDGES.
 * The cell -- glossiness g1, g2 and hole radius r_a, with the derived values a
 * path needs -- is a kernel argument, `__constant cell_t *scene_cell`, that each
 * kernel copies into `cell` and hands to the functions that read it: cell_t's
 * fields are generated into the header from kernel_build.CELL_FIELDS, and one
 * program serves every cell of the grid.
 */
#ifndef LRT_SCENE_H
#define LRT_SCENE_H

#include "lib/real.h"

#define SCENE_F RL(LRT_F)
#define SCENE_A RL(LRT_A)
#define SCENE_B2 RL(LRT_B2)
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
     * division (the same bits as dividing in each branch); scalar code keeps
     * the branch, whose two selects would break vectoriser rule V2 */
    mask_t pos = qb > RL(0.0);
    real_t t = (pos ? -qc : sq - qb) / (pos ? qb + sq : qa);
#else
    real_t t = (qb > RL(0.0)) ? -qc / (qb + sq) : (sq - qb) / qa;
#endif
    return (disc < RL(0.0)) ? RL(-1.0) : t;
}

/* An inward normal of that ellipsoid at a point p on it, not normalised (minus
 * half the gradient of its quadric): the path uses normals only in ratios,
 * signs and a reflection that divides by the length squared (model/path.h), so it
 * takes no square root for them. */
LRT_FN vec3 ellipsoid_inward_gradient(vec3 p, real_t cx)
{
    return v3(-(p.x - cx) * SCENE_IA2, -p.y * SCENE_IB2, -p.z * SCENE_IB2);
}

/* Bin of cos(alpha) among the 1-degree (or LRT_NBINS) bins of alpha:
 * COS_EDGES decreases from 1 to -1; bin i holds COS_EDGES[i] >= c > COS_EDGES[i+1].
 * A fixed-depth binary search: no acos, no data-dependent loop length. */
LRT_FN int cos_bin(scalar_t c)
{
    int lo = 0;
#pragma unroll
    for (int step = LRT_BIN_SEARCH_TOP; step > 0; step >>= 1)
        if (lo + step < LRT_NBINS && COS_EDGES[lo + step] >= c) lo += step;
    return lo;
}

#if LRT_WIDTH == 1
LRT_FN int alpha_bin(real_t c) { return cos_bin(c); }
#else
/* COS_EDGES[k] for each lane's k: a gather, as scalar loads */
LRT_FN real_t cos_edge_lanes(index_t k)
{
    int ks[LRT_WIDTH];
    scalar_t e[LRT_WIDTH];
    VN(vstore)(k, 0, ks);
#pragma unroll
    for (int l = 0; l < LRT_WIDTH; ++l) e[l] = COS_EDGES[ks[l]];
    return VN(vload)(0, e);
}

#if LRT_NBINS <= 100000
/* Vector code has no cheap form of the search's dependent table lookups
 * (per lane they are branches, mispredicted on random bins): the bin from
 * an approximate alpha = acos(c), within 2e-8 rad (Abramowitz & Stegun
 * 4.4.46) and so within one bin of the true one while bins are wider than
 * 3e-5 rad, then set exactly by comparing c with the two edges next to it:
 * the search's result bit for bit. */
LRT_FN index_t alpha_bin(real_t c)
{
    real_t x = fmin(fabs(c), RL(1.0));                       /* NaN -> 1: bin 0, as the search */
    real_t p = RL(-0.0012624911);
    p = p * x + RL(0.0066700901);
    p = p * x + RL(-0.0170881256);
    p = p * x + RL(0.0308918810);
    p = p * x + RL(-0.0501743046);
    p = p * x + RL(0.0889789874);
    p = p * x + RL(-0.2145988016);
    p = p * x + RL(1.5707963050);
    real_t a = sqrt(RL(1.0) - x) * p;                         /* acos |c| */
    a = c < RL(0.0) ? PI_R - a : a;
    index_t k = REAL_TO_INDEX(fmin(fmax(a * RL(LRT_NBINS / 3.14159265358979323846), RL(0.0)),
                                   RL(LRT_NBINS - 1)));
    /* bin k holds COS_EDGES[k] >= c > COS_EDGES[k + 1]; bin 0 and the last bin take what lies beyond */
    k = ((k > 0) & MASK_TO_INDEX(cos_edge_lanes(k) < c)) ? k - 1 : k;
    k = ((k < LRT_NBINS - 1) & MASK_TO_INDEX(cos_edge_lanes(k + 1) >= c)) ? k + 1 : k;
    return k;
}
#else
/* bins narrower than the estimate above can resolve: one search per lane */
LRT_FN index_t alpha_bin(real_t c)
{
    scalar_t lanes[LRT_WIDTH];
    int bins[LRT_WIDTH];
    VN(vstore)(c, 0, lanes);
#pragma unroll
    for (int k = 0; k < LRT_WIDTH; ++k) bins[k] = cos_bin(lanes[k]);
    return VN(vload)(0, bins);
}
#endif
#endif

#endif
