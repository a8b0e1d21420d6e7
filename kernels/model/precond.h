/* model/precond.h - what a state needs before it can propose (method.md 6-8, 11):
 * the constraint Jacobian G by central differences in the state's chart, the
 * preconditioner M = G^T G + eps I (or M = I), its Cholesky factor, the drift
 * b = 1/2 D grad ln I + 1/2 div D, and the time step dt.
 *
 * Variant switches (build options, lrt_cl/core/variants.py):
 *   LRT_PRECOND  1: M from the constraints; 0: M = I (T = 1)
 *   LRT_GRAD     drift has the gradient term
 *   LRT_DIV      drift has the divergence term (needs LRT_PRECOND)
 *   LRT_ADAPTIVE dt = min(dt_max, kappa^2 / b^T M b); else dt = dt_fixed
 *
 * Here the assembly from the rows of G, the divergence columns and the drift;
 * the finite differences that give them are chain/stencil.h's.  Width-generic (lib/real.h).
 */
#ifndef LRT_PRECOND_H
#define LRT_PRECOND_H

#include "model/chart.h"
#include "lib/linalg4.h"

/* Derived switches, set from lrt_cl/core/variants.py (Variant.needs_stencil,
 * Variant.symmetric_proposal): LRT_NEEDS_STENCIL, a state needs the chart
 * stencil (for G or grad ln I); LRT_SYMMETRIC_PROPOSAL, T = 1 with no drift and a
 * fixed dt (metropolis-T1), q(X' -> X) = q(X -> X') -- the gnomonic charts give
 * |ur| = |u| on each sphere, so the Gaussian and the chart Jacobian are the same
 * both ways. */
#if !defined(LRT_NEEDS_STENCIL) || !defined(LRT_SYMMETRIC_PROPOSAL)
#error "build with a variant's switches (lrt_cl/core/variants.py Variant.build_options)"
#endif
#if LRT_DIV && !LRT_PRECOND
#error "the divergence term needs the preconditioner (LRT_DIV without LRT_PRECOND)"
#endif

/* The step parameters (h: first-derivative step, h2: divergence step, reg:
 * eps = 1 / Delta_max^2, dt_fixed, dt_max, kappa2) are generated into the build
 * header from lrt_cl/core/step_params.py STEP_PARAM_FIELDS: step_params_t, the
 * kernels' arguments STEP_PARAM_ARGS and their value STEP_PARAMS. */

typedef struct {
    real_t L[10];     /* Cholesky factor of M */
    real_t inv_diag[4];  /* 1 / diag L */
    real_t b[4];      /* drift */
    real_t dt;
    real_t grad_w;    /* |L^T b_grad|: gradient part of the whitened drift */
    real_t div_w;     /* |L^T b_div|: divergence part */
    mask_t ok;        /* all finite, M positive definite */
} precond_t;

/* M = G^T G + reg I, packed, summed one constraint row g = dc_k/du at a time
 * (scaled_identity4(reg, M), then metric_add_row for k = 0 .. N_CONSTRAINTS - 1),
 * as the rows are read (chain/stencil.h stencil_factor): G is never held whole.
 * scaled_identity4(1, M) is M = I, the metric of T = 1. */
LRT_FN void metric_add_row(real_t M[10], const real_t g[4])
{
#pragma unroll
    for (int i = 0; i < 4; ++i) {
#pragma unroll
        for (int j = 0; j <= i; ++j) M[TRI(i, j)] += g[i] * g[j];
    }
}

/* The assembly of a preconditioner from finite differences, after the Cholesky
 * factor of M (stencil_precondition, chain/stencil.h, calls them in this order):
 *   precond_div_column  one column of D~ at u = +-h2 e_k, added to b_div
 *   precond_finish      b = b_grad + b_div, whitened norms, dt, finiteness */
/* (div D)_i = sum_k dD_ik/du_k: column k of D(u) at u = sgn h2 e_k, from the
 * factor Ls of the metric there (in this state's chart), enters with weight
 * sgn / (2 h2). */
LRT_FN void precond_div_column(const real_t Ls[10], const real_t inv[4], int k, scalar_t sgn_inv2h2, real_t b_div[4])
{
    real_t col[4];
    real_t ek[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
    ek[k] = RL(1.0);
    solve_spd4(Ls, inv, ek, col);
#pragma unroll
    for (int i = 0; i < 4; ++i) b_div[i] += RL(0.5) * sgn_inv2h2 * col[i];
}

LRT_FN void precond_finish(precond_t *pc, const real_t grad[4], const real_t b_div[4], const step_params_t *prm)
{
    real_t b_grad[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_GRAD
    solve_spd4(pc->L, pc->inv_diag, grad, b_grad);
#pragma unroll
    for (int i = 0; i < 4; ++i) b_grad[i] *= RL(0.5);
#endif
    real_t wg[4], wd[4], wb[4];
#pragma unroll
    for (int i = 0; i < 4; ++i) pc->b[i] = b_grad[i] + b_div[i];
    mul_upper4(pc->L, b_grad, wg);
    mul_upper4(pc->L, b_div, wd);
    mul_upper4(pc->L, pc->b, wb);
    pc->grad_w = sqrt(sumsq4(wg));
    pc->div_w = sqrt(sumsq4(wd));
#if LRT_ADAPTIVE
    real_t bmb = sumsq4(wb);
    pc->dt = (bmb * prm->dt_max > prm->kappa2) ? prm->kappa2 / bmb : RL(prm->dt_max);
#else
    pc->dt = RL(prm->dt_fixed);
#endif
    real_t chk = pc->dt + pc->b[0] + pc->b[1] + pc->b[2] + pc->b[3] + pc->L[0] + pc->L[2] + pc->L[5] + pc->L[9];
    pc->ok &= IS_FINITE(chk);
}

/* prod L_ii = sqrt(det M) */
LRT_FN real_t diagonal_product(const real_t L[10])
{
    return L[TRI(0, 0)] * L[TRI(1, 1)] * L[TRI(2, 2)] * L[TRI(3, 3)];
}

/* Sum of ln L_ii = 1/2 ln det M */
LRT_FN real_t half_log_det(const real_t L[10]) { return fast_log(diagonal_product(L)); }

#endif
