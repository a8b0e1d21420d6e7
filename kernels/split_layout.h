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
 */

/* N_SFIELDS = N_CONSTRAINTS + 1 per pair: the constraints, then ln I */
/* field f of the pair of stencil points s, s + 1 (s even: u0 + h e_j and u0 - h e_j)
 * of chain i: x(point s) - x(point s + 1), the numerator of a central difference
 * (stored instead of the two values: half the memory traffic, the same bits) */
#define SR_OFFSET(s, f) (((size_t)((s) / 2) * N_SFIELDS + (f)) * n)

/* field f of the proposal of chain (block) i, an lvalue */
#define PR(f) LANES_REAL(i, prop + (size_t)(f) * n)

#endif
