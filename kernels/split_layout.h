/* split_layout.h - the scratch buffers that pass a step between the split
 * step's kernels (propose_step in step_split.cl; stencil_paths and accept_step
 * in stencil.cl, accept.cl), structure of arrays over the n chains:
 *   prop[field * n + chain]                       the proposal X' and its path
 *   sten[(pair * N_SFIELDS + field) * n + chain]  differences of the constraints
 *                                                 and ln I between the two chart-
 *                                                 stencil points of each pair around X'
 */
#ifndef LRT_SPLIT_LAYOUT_H
#define LRT_SPLIT_LAYOUT_H

/* The proposal's fields P_* (N_PFIELDS), the stencil's size N_STENCIL, its points per
 * work-item STENCIL_BLOCK and N_SFIELDS: generated into the build's header from
 * lrt_cl/buffers.py.
 *
 * stencil points: s < 8 -> u = +-h e_j around 0 (j = s / 2, sign by s % 2);
 * s >= 8 -> around u0 = sgn h2 e_k, block (s - 8) / 8 = 2 k + (sgn > 0) */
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

/* N_SFIELDS = N_CONSTRAINTS + 1 per pair: the constraints, then ln I */
/* field f of the pair of stencil points s, s + 1 (s even: u0 + h e_j and u0 - h e_j)
 * of chain i: x(point s) - x(point s + 1), the numerator of a central difference
 * (stored instead of the two values: half the memory traffic, the same bits) */
#define SR_OFFSET(s, f) (((size_t)((s) / 2) * N_SFIELDS + (f)) * n)

/* field f of the proposal of chain (block) i, an lvalue */
#define PR(f) LANES_REAL(i, prop + (size_t)(f) * n)

#endif
