/* model/chart.h - the path-space state X = (v1, w) and its local charts (method.md 2, 5).
 * Width-generic (lib/real.h: LRT_WIDTH).
 *
 * v1: unit direction of segment 1 from the source.
 * w:  unit direction of segment 2 in the frame R(s1) = [s1 | p' | q'] of the
 *     specular direction s1; w = (1, 0, 0) is exactly specular.
 * The gnomonic chart at X maps u in R^4 to
 *     v1(u) = normalize(v1 + u1 p1 + u2 q1),  w(u) = normalize(w + u3 e1 + u4 e2).
 */
#ifndef LRT_CHART_H
#define LRT_CHART_H

#include "lib/real.h"
#include "lib/fastmath.h"

/* The minimal rotation taking e_x to unit s: returns its 2nd and 3rd columns.
 * Singular only at s = -e_x. */
LRT_FN void rotation_frame(vec3 s, vec3 *p, vec3 *q)
{
    const real_t k = RL(1.0) / (RL(1.0) + s.x);
    *p = v3(-s.y, RL(1.0) - s.y * s.y * k, -s.y * s.z * k);
    *q = v3(-s.z, -s.y * s.z * k, RL(1.0) - s.z * s.z * k);
}

#if LRT_WIDTH == 1
/* State i of an array of n x 6 rows (v1, w): the layout in which the host
 * passes states to the test and probe kernels (entry/paths.cl, entry/probes.cl). */
LRT_FN void state_row(global const real_t *states, size_t i, vec3 *v1, vec3 *w)
{
    global const real_t *s = states + 6 * i;
    *v1 = v3(s[0], s[1], s[2]);
    *w = v3(s[3], s[4], s[5]);
}
#endif

typedef struct {
    vec3 v1, w;         /* the chart's centre X */
    vec3 p1, q1;        /* tangent basis at v1: (p', q')(-v1) */
    vec3 e1, e2;        /* tangent basis at w:  (p', q')(w)   */
} chart_t;

LRT_FN chart_t chart_at(vec3 v1, vec3 w)
{
    chart_t ch;
    ch.v1 = v1;
    ch.w = w;
    rotation_frame(v3_neg(v1), &ch.p1, &ch.q1);
    rotation_frame(w, &ch.e1, &ch.e2);
    return ch;
}

/* X(u) for the chart centred at X. */
LRT_FN void chart_map(const chart_t *ch, real_t u1, real_t u2, real_t u3, real_t u4, vec3 *v1, vec3 *w)
{
    *v1 = v3_unit(v3_comb(RL(1.0), ch->v1, u1, ch->p1, u2, ch->q1));
    *w  = v3_unit(v3_comb(RL(1.0), ch->w,  u3, ch->e1, u4, ch->e2));
}

/* The lengths of a chart point's sums before normalisation: sqrt(1 + u1^2 + u2^2)
 * and sqrt(1 + u3^2 + u4^2), the chart's frames being orthonormal.  Functions of
 * the offsets alone: lanes that share their offsets (the split step's stencil)
 * compute them once, in scalar operations. */
LRT_FN scalar_t chart_len_v1(scalar_t u1, scalar_t u2) { return sqrt(SL(1.0) + u1 * u1 + u2 * u2); }
LRT_FN scalar_t chart_inv_len_w(scalar_t u3, scalar_t u4) { return SL(1.0) / sqrt(SL(1.0) + u3 * u3 + u4 * u4); }

/* X(u) with v1 left unnormalised (its length is chart_len_v1) and w scaled by
 * inv_len_w = chart_inv_len_w(u3, u4): the stencil's points.  A path's geometry
 * and its constraints do not depend on the length of its first direction, only
 * ln I does (model/path.h), and square roots and divisions are the costly part of a
 * path here. */
LRT_FN void chart_map_stencil(const chart_t *ch, real_t u1, real_t u2, real_t u3, real_t u4, real_t inv_len_w,
                              vec3 *v1, vec3 *w)
{
    *v1 = v3_comb(RL(1.0), ch->v1, u1, ch->p1, u2, ch->q1);
    *w  = v3_scale(v3_comb(RL(1.0), ch->w, u3, ch->e1, u4, ch->e2), inv_len_w);
}

/* u such that X(u) = (v1, w): the inverse gnomonic map. */
LRT_FN void chart_inverse(const chart_t *ch, vec3 v1, vec3 w, real_t u[4])
{
    real_t iv = RL(1.0) / v3_dot(v1, ch->v1);
    real_t iw = RL(1.0) / v3_dot(w, ch->w);
    u[0] = v3_dot(v1, ch->p1) * iv;
    u[1] = v3_dot(v1, ch->q1) * iv;
    u[2] = v3_dot(w, ch->e1) * iw;
    u[3] = v3_dot(w, ch->e2) * iw;
}

/* ln J(u): solid angle per unit chart volume, J = (1+u1^2+u2^2)^-3/2 (1+u3^2+u4^2)^-3/2.
 * fast_log1p, not the builtin log1p: PoCL's is a scalar library call. */
LRT_FN real_t chart_log_jacobian(const real_t u[4])
{
    return RL(-1.5) * (fast_log1p(u[0] * u[0] + u[1] * u[1]) + fast_log1p(u[2] * u[2] + u[3] * u[3]));
}

#endif
