/* stencil.h - the chart stencil of a state (method.md 7), written once for
 * both schedules: the fused step evaluates its points in precondition()
 * (precond.cl), the split step in the stencil kernel (stencil.cl); both take
 * the same points in the same order, and the same differences of them.
 *
 * Points, N_STENCIL of them (lrt_cl/buffers.py): s < 8 -> u = +-h e_j around 0
 * (j = s / 2, + for even s), for G and grad ln I; with the divergence term,
 * s >= 8 -> the same 8 around u0 = sgn h2 e_k, block (s - 8) / 8 = 2 k + (sgn > 0),
 * for the Jacobians at u0.  Width-generic (real.h).
 */
#ifndef LRT_STENCIL_H
#define LRT_STENCIL_H

#include "path.cl"

/* multiples of h2 and h of each stencil point, dimension-major: [m * N_STENCIL + s] */
#define STENCIL_ROW(m) \
    /* s < 8: +-h e_j */ \
    (m == 0 ? 1 : 0), (m == 0 ? -1 : 0), (m == 1 ? 1 : 0), (m == 1 ? -1 : 0), \
    (m == 2 ? 1 : 0), (m == 2 ? -1 : 0), (m == 3 ? 1 : 0), (m == 3 ? -1 : 0)
__constant char STENCIL_H[4 * N_STENCIL] = {
#if LRT_DIV
#define H_ROW(m) STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), \
                 STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m)
#else
#define H_ROW(m) STENCIL_ROW(m)
#endif
    H_ROW(0), H_ROW(1), H_ROW(2), H_ROW(3)
};
/* block b = 2 k + (sgn > 0) of 8 points around sgn h2 e_k */
#define BLOCK(m, b) ((b) / 2 == (m) ? ((b) % 2 ? 1 : -1) : 0)
#define B8(m, b) BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b)
#if LRT_DIV
#define H2_ROW(m) 0, 0, 0, 0, 0, 0, 0, 0, B8(m, 0), B8(m, 1), B8(m, 2), B8(m, 3), B8(m, 4), B8(m, 5), B8(m, 6), B8(m, 7)
#else
#define H2_ROW(m) 0, 0, 0, 0, 0, 0, 0, 0
#endif
__constant char STENCIL_H2[4 * N_STENCIL] = {H2_ROW(0), H2_ROW(1), H2_ROW(2), H2_ROW(3)};

/* The path at stencil point s in the chart ch. */
LRT_FN path_t stencil_point(const chart_t *ch, int s, scalar_t h, scalar_t h2)
{
    /* the offset of point s, one dimension at a time from a strided table, not
     * four adjacent loads (vectoriser rule V2, in the width-1 build) */
    scalar_t o[4];
#pragma unroll
    for (int m = 0; m < 4; ++m)
        o[m] = (scalar_t)STENCIL_H2[m * N_STENCIL + s] * h2 + (scalar_t)STENCIL_H[m * N_STENCIL + s] * h;
    /* the lengths, shared by the lanes: scalar operations */
    return eval_path_stencil(ch, RL(o[0]), RL(o[1]), RL(o[2]), RL(o[3]), RL(chart_len_v1(o[0], o[1])),
                             RL(chart_inv_len_w(o[2], o[3])));
}

#endif
