/* chain/stencil.h - the chart stencil of a state (method.md 7) and the preconditioner
 * from it, written once for every schedule: the points (a table and
 * stencil_point), the differences of their pairs in a structure-of-arrays
 * buffer (stencil_pairs), and G, M, grad ln I, div D from those differences
 * (stencil_precondition).  The split step's stencil and accept kernels run the
 * two halves (chain/stencil_kernels.h, chain/accept.h); the fused step and init_chains run both
 * in one work-item (entry/step.cl).
 *
 * Points, N_STENCIL of them (lrt_cl/core/buffers.py): s < 8 -> u = +-h e_j around 0
 * (j = s / 2, + for even s), for G and grad ln I; with the divergence term,
 * s >= 8 -> +-h_div e_j around u0 = sgn h2 e_k, block (s - 8) / 8 = 2 k + (sgn > 0),
 * for the Jacobians at u0.  Width-generic (lib/real.h).
 *
 * LRT_DIV_F64 (build option of a float32 step with the divergence term): the
 * divergence term -- its 64 points, their 8 metrics and factors, div D -- is
 * computed by the float64 program of chain/stencil_kernels.h (LRT_STORE_FLOAT: on this
 * program's buffers), at float64's steps, and stored as four shares rounded
 * to float (DIV_SHARE_OFFSET): float32 evaluates each point's constraints with
 * an absolute error of eps32 times their scale, which a difference of
 * differences over 2 h h2 multiplies by 1 / (h h2), and factors in float32
 * the metrics of the narrowest holes, whose condition reaches 1 / eps32
 * (docs/stability.md, "Float32 divergence term").
 */
#ifndef LRT_STENCIL_H
#define LRT_STENCIL_H

#include "model/path.h"
#include "model/precond.h"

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
LRT_FN path_t stencil_point(const cell_t *cell, const chart_t *ch, int s, scalar_t h, scalar_t h2)
{
    /* the offset of point s, one dimension at a time from a strided table, not
     * four adjacent loads (vectoriser rule V2, in the width-1 build) */
    scalar_t o[4];
#pragma unroll
    for (int m = 0; m < 4; ++m)
        o[m] = (scalar_t)STENCIL_H2[m * N_STENCIL + s] * h2 + (scalar_t)STENCIL_H[m * N_STENCIL + s] * h;
    /* the lengths, shared by the lanes: scalar operations */
    vec3 v1, w;
    chart_map_stencil(ch, RL(o[0]), RL(o[1]), RL(o[2]), RL(o[3]), RL(chart_inv_len_w(o[2], o[3])), &v1, &w);
    return eval_path_scaled(cell, v1, RL(chart_len_v1(o[0], o[1])), w);
}

/* The differences buffer, structure of arrays over the n chains: field f of the
 * pair of points s, s + 1 (s even: u0 + h e_j and u0 - h e_j) of chain i is
 * x(point s) - x(point s + 1), the numerator of a central difference (stored
 * instead of the two values: half the memory traffic, the same bits), at
 * sten[(s / 2 * N_SFIELDS + f) * n + i]; N_SFIELDS = N_CONSTRAINTS + 1 per pair,
 * the constraints and then ln I. */
#define SR_OFFSET(s, f) (((size_t)((s) / 2) * N_SFIELDS + (f)) * n)

/* Points first .. first + STENCIL_BLOCK - 1 of chain (block) i into the buffer,
 * as the differences of their pairs.  ln I is stored only where store_log_i (a
 * constant after inlining): where the step differentiates it, at the 8 points
 * of G when the drift has the gradient term, never at the 64 points of the
 * divergence term, which differentiates only the constraints -- the path's
 * logarithms are then dead code, and are not computed. */
LRT_FN void stencil_pairs(const cell_t *cell, uint n, uint i, const chart_t *ch, global scalar_t *sten, scalar_t h, scalar_t h2,
                          int first, int store_log_i)
{
    /* the pairs unrolled in scalar code; in vector code one pair's 16-lane paths
     * at a time (their registers) */
#if LRT_WIDTH == 1
#pragma unroll
#else
#pragma unroll 1
#endif
    for (int s = first; s < first + STENCIL_BLOCK; s += 2) {
        path_t Pp = stencil_point(cell, ch, s, h, h2), Pm = stencil_point(cell, ch, s + 1, h, h2);
        /* a walking pointer, not indices computed side by side (rule V2) */
        global scalar_t *out = sten + SR_OFFSET(s, 0);
#pragma unroll
        for (int f = 0; f < N_CONSTRAINTS; ++f) {
            LANES_REAL(i, out) = Pp.c[f] - Pm.c[f];
            out += n;
        }
        if (store_log_i) LANES_REAL(i, out) = Pp.log_i - Pm.log_i;
    }
}

/* The central differences (x(u0 + h e_j) - x(u0 - h e_j)) / 2h, j = 0 .. 3, of
 * one field from the numerators pt[j] that stencil_pairs stored. */
LRT_FN void stencil_difference(global const scalar_t *const pt[4], uint n, uint i, scalar_t inv2h, real_t d[4])
{
#pragma unroll
    for (int j = 0; j < 4; ++j) d[j] = LANES_REAL(i, pt[j]) * inv2h;
}

/* The factor L (and inv = 1 / diag L) of M = G^T G + reg I (or I for T = 1)
 * and, if with_grad, grad ln I at the centre of stencil points base .. base + 7
 * (u0 +- h e_j, j = 0 .. 3), G by central differences, each row of G taken in
 * as it is read (G's 28 vectors would not fit the registers with M, and
 * spilled).  LRT_FACTOR_ROTATIONS (build option, lrt_cl/core/variants.py: float32)
 * rotates the rows into the factor (lib/linalg4.h factor_add_row), else M is
 * summed and factored (cholesky4).  The mask is false where M has no factor. */
LRT_FN mask_t stencil_factor(global const scalar_t *sten, uint n, uint i, int base, scalar_t h, scalar_t reg,
                             int with_grad, real_t L[10], real_t inv[4], real_t grad[4])
{
    const scalar_t inv2h = SL(0.5) / h;
    /* field 0 of each of the 4 pairs of points; a step of n to the next field */
    global const scalar_t *pt[4];
#pragma unroll
    for (int j = 0; j < 4; ++j) pt[j] = sten + SR_OFFSET(base + 2 * j, 0);
#if LRT_FACTOR_ROTATIONS
    scaled_identity4(LRT_PRECOND ? sqrt(reg) : SL(1.0), L);
#else
    real_t M[10];
    scaled_identity4(LRT_PRECOND ? reg : SL(1.0), M);
#endif
#pragma unroll
    for (int f = 0; f < N_CONSTRAINTS; ++f) {  /* the rows of G */
        real_t g[4];
        stencil_difference(pt, n, i, inv2h, g);
#if LRT_PRECOND && LRT_FACTOR_ROTATIONS
        factor_add_row(L, g);
#elif LRT_PRECOND
        metric_add_row(M, g);
#endif
#pragma unroll
        for (int j = 0; j < 4; ++j) pt[j] += n;
    }
    if (with_grad) stencil_difference(pt, n, i, inv2h, grad);   /* the last field, ln I */
#if LRT_FACTOR_ROTATIONS
    inverse_diagonal(L, inv);
    return MASK_TRUE;           /* the diagonal is >= sqrt(reg); precond_finish tests finiteness */
#else
    return cholesky4(M, L, inv);
#endif
}

/* The divergence term's share of the centres -h2 e_k and +h2 e_k (blocks 2 k
 * and 2 k + 1 of the divergence term, after G's), added to b_div: column k of
 * D(u) at each, from the metric there, with weight -+1 / (2 h2). */
LRT_FN void stencil_div_share(global const scalar_t *sten, uint n, uint i, int k, const step_params_t *prm,
                              real_t b_div[4], mask_t *ok)
{
    const scalar_t inv2h2 = SL(0.5) / prm->h2;
#pragma unroll
    for (int s = 0; s < 2; ++s) {
        real_t Ls[10], inv[4], gs[4];
        *ok &= stencil_factor(sten, n, i, 8 + 8 * (2 * k + s), prm->h_div, prm->reg, 0, Ls, inv, gs);
        precond_div_column(Ls, inv, k, s ? inv2h2 : -inv2h2, b_div);
    }
}

/* With LRT_DIV_F64 the float64 program stores the four shares of each chain,
 * each rounded once to float, in the stencil buffer after G's pairs: share k's
 * component c at DIV_SHARE_OFFSET(k, c) (NaN where its metrics had no factor). */
#define DIV_SHARE_OFFSET(k, c) (((size_t)(STENCIL_BLOCK / 2) * N_SFIELDS + 4 * (k) + (c)) * n)

/* The preconditioner of the state whose stencil differences are chain (block) i
 * of sten (M = I and no stencil read where the variant needs none). */
LRT_FN precond_t stencil_precondition(global const scalar_t *sten, uint n, uint i, const step_params_t *prm)
{
    precond_t pc;
    real_t grad[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_NEEDS_STENCIL
    pc.ok = stencil_factor(sten, n, i, 0, prm->h, prm->reg, LRT_GRAD, pc.L, pc.inv_diag, grad);
#else
    real_t M[10];
    scaled_identity4(SL(1.0), M);
    pc.ok = cholesky4(M, pc.L, pc.inv_diag);
#endif
    real_t b_div[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_DIV_F64
#pragma unroll
    for (int k = 0; k < 4; ++k) {
#pragma unroll
        for (int c = 0; c < 4; ++c) b_div[c] += LANES_REAL(i, sten + DIV_SHARE_OFFSET(k, c));
    }
#elif LRT_DIV
#pragma unroll
    for (int k = 0; k < 4; ++k) stencil_div_share(sten, n, i, k, prm, b_div, &pc.ok);
#endif
    precond_finish(&pc, grad, b_div, prm);
    return pc;
}

#if LRT_WIDTH == 1
/* Every point of chain i's stencil in the chart ch, in one work-item (the fused
 * step, init_chains), unrolled as scalar code is: the points of G with step h
 * (ln I there where store_log_i), the divergence term's with h_div and h2. */
LRT_FN void stencil_all(const cell_t *cell, uint n, uint i, const chart_t *ch, global scalar_t *sten, scalar_t h,
                        scalar_t h_div, scalar_t h2, int store_log_i)
{
    stencil_pairs(cell, n, i, ch, sten, h, h2, 0, store_log_i);
#if !LRT_DIV_F64        /* else the float64 program's kernels store the divergence term's shares */
#pragma unroll
    for (int first = STENCIL_BLOCK; first < N_STENCIL; first += STENCIL_BLOCK)
        stencil_pairs(cell, n, i, ch, sten, h_div, h2, first, 0);
#endif
}
#endif

#endif
