/* precond.cl - what a state needs before it can propose (method.md 6-8, 11):
 * the constraint Jacobian G by central differences in the state's chart, the
 * preconditioner M = G^T G + eps I (or M = I), its Cholesky factor, the drift
 * b = 1/2 D grad ln I + 1/2 div D, and the time step dt.
 *
 * Variant switches (build options, lrt_cl/variants.py):
 *   LRT_PRECOND  1: M from the constraints; 0: M = I (T = 1)
 *   LRT_GRAD     drift has the gradient term
 *   LRT_DIV      drift has the divergence term (needs LRT_PRECOND)
 *   LRT_ADAPTIVE dt = min(dt_max, kappa^2 / b^T M b); else dt = dt_fixed
 *
 * The assembly from a Jacobian (precond_metric, precond_div_column,
 * precond_finish) is width-generic (real.h); the finite differences that
 * evaluate paths here (stencil_derivatives, precondition: the fused step) are
 * scalar code, at the points of stencil.h.
 */
#ifndef LRT_PRECOND_CL
#define LRT_PRECOND_CL

#include "chart.cl"
#include "linalg4.h"
#if LRT_WIDTH == 1
#include "stencil.h"
#endif

/* Derived switches, set from lrt_cl/variants.py (Variant.needs_stencil,
 * Variant.symmetric_proposal): LRT_NEEDS_STENCIL, a state needs the chart
 * stencil (for G or grad ln I); LRT_SYMMETRIC_PROPOSAL, T = 1 with no drift and a
 * fixed dt (metropolis-T1), q(X' -> X) = q(X -> X') -- the gnomonic charts give
 * |ur| = |u| on each sphere, so the Gaussian and the chart Jacobian are the same
 * both ways. */
#if !defined(LRT_NEEDS_STENCIL) || !defined(LRT_SYMMETRIC_PROPOSAL)
#error "build with a variant's switches (lrt_cl/variants.py Variant.build_options)"
#endif

typedef struct {
    scalar_t h;       /* first-derivative step */
    scalar_t h2;      /* divergence step */
    scalar_t reg;     /* eps = 1 / Delta_max^2 */
    scalar_t dt_fixed;
    scalar_t dt_max;
    scalar_t kappa2;
} step_params_t;

typedef struct {
    real_t L[10];     /* Cholesky factor of M */
    real_t inv_diag[4];  /* 1 / diag L */
    real_t b[4];      /* drift */
    real_t dt;
    real_t grad_w;    /* |L^T b_grad|: gradient part of the whitened drift */
    real_t div_w;     /* |L^T b_div|: divergence part */
    mask_t ok;        /* all finite, M positive definite */
} precond_t;

LRT_FN step_params_t make_params(scalar_t h, scalar_t h2, scalar_t reg, scalar_t dt_fixed, scalar_t dt_max,
                                 scalar_t kappa2)
{
    step_params_t p;
    p.h = h; p.h2 = h2; p.reg = reg; p.dt_fixed = dt_fixed; p.dt_max = dt_max; p.kappa2 = kappa2;
    return p;
}

/* M = G^T G + reg I, packed, summed one constraint row g = dc_k/du at a time
 * (metric_init, then metric_add_row for k = 0 .. N_CONSTRAINTS - 1): the
 * accept kernel adds the rows as it reads them, so G is never held whole. */
LRT_FN void metric_init(scalar_t reg, real_t M[10])
{
#pragma unroll
    for (int i = 0; i < 4; ++i) {
#pragma unroll
        for (int j = 0; j <= i; ++j) M[TRI(i, j)] = RL((i == j) ? reg : SL(0.0));
    }
}

LRT_FN void metric_add_row(real_t M[10], const real_t g[4])
{
#pragma unroll
    for (int i = 0; i < 4; ++i) {
#pragma unroll
        for (int j = 0; j <= i; ++j) M[TRI(i, j)] += g[i] * g[j];
    }
}

LRT_FN void metric_from_jacobian(real_t G[N_CONSTRAINTS][4], scalar_t reg, real_t M[10])
{
    metric_init(reg, M);
#pragma unroll
    for (int k = 0; k < N_CONSTRAINTS; ++k) metric_add_row(M, G[k]);
}

/* M = I: T = 1 */
LRT_FN void metric_identity(real_t M[10])
{
#pragma unroll
    for (int i = 0; i < 10; ++i) M[i] = RL(0.0);
    M[TRI(0, 0)] = M[TRI(1, 1)] = M[TRI(2, 2)] = M[TRI(3, 3)] = RL(1.0);
}

/* The assembly of a preconditioner from finite differences, in three parts so
 * that the fused step (precondition below) and the split step (step_split.cl,
 * whose stencil paths come from a kernel of their own) share every formula:
 *   precond_factor      the Cholesky factor of M (from G, or M = I: precond_metric)
 *   precond_div_column  one column of D~ at u = +-h2 e_k, added to b_div
 *   precond_finish      b = b_grad + b_div, whitened norms, dt, finiteness */
LRT_FN void precond_factor(const real_t M[10], precond_t *pc)
{
    pc->ok = cholesky4(M, pc->L, pc->inv_diag);
}

LRT_FN void precond_metric(real_t G[N_CONSTRAINTS][4], scalar_t reg, precond_t *pc)
{
    real_t M[10];
#if LRT_PRECOND
    metric_from_jacobian(G, reg, M);
#else
    metric_identity(M);
#endif
    precond_factor(M, pc);
}

/* (div D)_i = sum_k dD_ik/du_k: column k of D(u) at u = sgn h2 e_k, from the
 * metric Ms there (in this state's chart), enters with weight sgn / (2 h2). */
LRT_FN void precond_div_column(const real_t Ms[10], int k, scalar_t sgn_inv2h2, real_t b_div[4], mask_t *ok)
{
    real_t Ls[10], inv[4], col[4];
    real_t ek[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
    ek[k] = RL(1.0);
    *ok &= cholesky4(Ms, Ls, inv);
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

#if LRT_WIDTH == 1
/* An identity preconditioner marked not-ok: what a rejected proposal carries. */
LRT_FN precond_t precond_none(void)
{
    precond_t pc;
#pragma unroll
    for (int k = 0; k < 10; ++k) pc.L[k] = RL(0.0);
    pc.L[0] = pc.L[2] = pc.L[5] = pc.L[9] = RL(1.0);
#pragma unroll
    for (int k = 0; k < 4; ++k) pc.b[k] = RL(0.0), pc.inv_diag[k] = RL(1.0);
    pc.dt = RL(1.0);
    pc.grad_w = pc.div_w = RL(0.0);
    pc.ok = 0;
    return pc;
}

/* Central differences of the constraints and of ln I_sm in the chart ch from
 * the 8 stencil points base .. base + 7 (u0 +- h e_j, stencil.h): G[k][j] =
 * dc_k/du_j, grad[j] = d ln I / du_j at u0. */
LRT_FN void stencil_derivatives(const chart_t *ch, int base, scalar_t h, scalar_t h2,
                                real_t G[N_CONSTRAINTS][4], real_t grad[4])
{
    const real_t inv2h = RL(0.5) / h;
#pragma unroll
    for (int j = 0; j < 4; ++j) {
        path_t Pp = stencil_point(ch, base + 2 * j, h, h2);
        path_t Pm = stencil_point(ch, base + 2 * j + 1, h, h2);
#pragma unroll
        for (int k = 0; k < N_CONSTRAINTS; ++k) G[k][j] = (Pp.c[k] - Pm.c[k]) * inv2h;
        grad[j] = (Pp.log_i - Pm.log_i) * inv2h;
    }
}

/* Everything a state needs, its stencil paths evaluated here (the fused step). */
LRT_FN precond_t precondition(vec3 v1, vec3 w, const step_params_t *prm)
{
    precond_t pc;
    chart_t ch = chart_at(v1, w);
    real_t G[N_CONSTRAINTS][4];
    real_t grad[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_NEEDS_STENCIL
    stencil_derivatives(&ch, 0, prm->h, prm->h2, G, grad);
#endif
    precond_metric(G, prm->reg, &pc);
    real_t b_div[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_DIV
    const real_t inv2h2 = RL(0.5) / prm->h2;
#pragma unroll
    for (int blk = 0; blk < 8; ++blk) {        /* around -h2 e_k, then +h2 e_k, k = blk / 2 */
        real_t Gs[N_CONSTRAINTS][4], gs[4], Ms[10];
        stencil_derivatives(&ch, 8 + 8 * blk, prm->h, prm->h2, Gs, gs);
        metric_from_jacobian(Gs, prm->reg, Ms);
        precond_div_column(Ms, blk >> 1, (blk & 1) ? inv2h2 : -inv2h2, b_div, &pc.ok);
    }
#endif
    precond_finish(&pc, grad, b_div, prm);
    return pc;
}

#endif

/* prod L_ii = sqrt(det M) */
LRT_FN real_t diagonal_product(const real_t L[10])
{
    return L[TRI(0, 0)] * L[TRI(1, 1)] * L[TRI(2, 2)] * L[TRI(3, 3)];
}

/* Sum of ln L_ii = 1/2 ln det M */
LRT_FN real_t half_log_det(const real_t L[10]) { return fast_log(diagonal_product(L)); }

#endif
