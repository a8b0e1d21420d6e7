/* lib/linalg4.h - the 4x4 symmetric positive-definite algebra of one step:
 * Cholesky M = L L^T and the triangular solves, on packed lower triangles
 * (index of (i, j), i >= j: i (i + 1) / 2 + j; 10 numbers).  Width-generic (lib/real.h). */
#ifndef LRT_LINALG4_H
#define LRT_LINALG4_H

#include "lib/real.h"

#define TRI(i, j) ((i) * ((i) + 1) / 2 + (j))

/* Divisions are by the diagonal of L only, through its reciprocals: a division
 * costs ~16 multiplications here, and the divergence term factors 9 matrices. */

/* s I, packed: the start of a metric summed from rows (s = reg; model/precond.h),
 * of a factor rotated from rows (s = sqrt(reg); factor_add_row), or I. */
LRT_FN void scaled_identity4(scalar_t s, real_t A[10])
{
#pragma unroll
    for (int i = 0; i < 4; ++i) {
#pragma unroll
        for (int j = 0; j <= i; ++j) A[TRI(i, j)] = RL((i == j) ? s : SL(0.0));
    }
}

/* L from M, and inv = 1 / diag L; the mask is false where M is not
 * (numerically) positive definite. */
LRT_FN mask_t cholesky4(const real_t M[10], real_t L[10], real_t inv[4])
{
    mask_t ok = MASK_TRUE;
#pragma unroll
    for (int i = 0; i < 4; ++i) {
#pragma unroll
        for (int j = 0; j <= i; ++j) {
            real_t s = M[TRI(i, j)];
#pragma unroll
            for (int k = 0; k < j; ++k) s -= L[TRI(i, k)] * L[TRI(j, k)];
            if (i == j) {
                ok &= (s > RL(0.0));
                L[TRI(i, i)] = sqrt(fmax(s, RL(REAL_TINY)));
                inv[i] = RL(1.0) / L[TRI(i, i)];
            } else {
                L[TRI(i, j)] = s * inv[j];
            }
        }
    }
    return ok;
}

/* The factor L of M = G^T G + reg I from the rows g of G as they are read,
 * without forming M: L^T starts as sqrt(reg) I and each row is rotated into it
 * (Givens rotations: a stable rank-one update of the factor).  Forming M
 * squares G's condition, and float32 cannot hold M where |G|^2 / reg nears
 * 1 / eps32 (the narrowest holes: its Cholesky pivots then fail); rotated in,
 * the factor keeps G's own condition.  scaled_identity4(sqrt(reg), L), then
 * factor_add_row for each row; the diagonal stays >= sqrt(reg) > 0. */
LRT_FN void factor_add_row(real_t L[10], const real_t g[4])
{
    real_t x[4] = {g[0], g[1], g[2], g[3]};
#pragma unroll
    for (int j = 0; j < 4; ++j) {
        /* the rotation of (row j of L^T, x) that zeroes x_j */
        const real_t d = L[TRI(j, j)];
        const real_t r = sqrt(d * d + x[j] * x[j]);
        const real_t ir = RL(1.0) / r;
        const real_t c = d * ir, s = x[j] * ir;
        L[TRI(j, j)] = r;
#pragma unroll
        for (int k = j + 1; k < 4; ++k) {
            const real_t l = L[TRI(k, j)];
            L[TRI(k, j)] = c * l + s * x[k];
            x[k] = c * x[k] - s * l;
        }
    }
}

LRT_FN void inverse_diagonal(const real_t L[10], real_t inv[4])
{
#pragma unroll
    for (int i = 0; i < 4; ++i) inv[i] = RL(1.0) / L[TRI(i, i)];
}

/* x = L^-1 r, inv = 1 / diag L */
LRT_FN void solve_lower4(const real_t L[10], const real_t inv[4], const real_t r[4], real_t x[4])
{
#pragma unroll
    for (int i = 0; i < 4; ++i) {
        real_t s = r[i];
#pragma unroll
        for (int k = 0; k < i; ++k) s -= L[TRI(i, k)] * x[k];
        x[i] = s * inv[i];
    }
}

/* x = L^-T r */
LRT_FN void solve_upper4(const real_t L[10], const real_t inv[4], const real_t r[4], real_t x[4])
{
#pragma unroll
    for (int i = 3; i >= 0; --i) {
        real_t s = r[i];
#pragma unroll
        for (int k = i + 1; k < 4; ++k) s -= L[TRI(k, i)] * x[k];
        x[i] = s * inv[i];
    }
}

/* x = M^-1 r = L^-T L^-1 r */
LRT_FN void solve_spd4(const real_t L[10], const real_t inv[4], const real_t r[4], real_t x[4])
{
    real_t y[4];
    solve_lower4(L, inv, r, y);
    solve_upper4(L, inv, y, x);
}

/* y = L^T x (whitening: |L^T x|^2 = x^T M x) */
LRT_FN void mul_upper4(const real_t L[10], const real_t x[4], real_t y[4])
{
#pragma unroll
    for (int i = 0; i < 4; ++i) {
        real_t s = RL(0.0);
#pragma unroll
        for (int k = i; k < 4; ++k) s += L[TRI(k, i)] * x[k];
        y[i] = s;
    }
}

LRT_FN real_t sumsq4(const real_t x[4]) { return x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]; }

#endif
