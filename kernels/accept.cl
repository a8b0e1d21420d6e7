/* accept.cl - the last kernel of the split step (step_split.cl): from the
 * stencil paths around each proposal X', its preconditioner (G, M, L, b, dt),
 * then the Hastings decision and the move (decide.cl).
 *
 * Width-generic (real.h): built with LRT_WIDTH = 16 on CPUs (8 where 16 does
 * not divide the chain count), each work-item carrying that many consecutive
 * chains as double16 / float16 vectors.  PoCL vectorises a scalar kernel
 * across work-items only when LLVM's SLP vectoriser has packed nothing into
 * 2-vectors first, and in this kernel it always packs something (the forward
 * and reverse densities, the metric sums, the logs); written for lanes, the
 * kernel is vector code by construction.  With LRT_WIDTH = 1 (GPUs) it is the
 * scalar kernel; every width gives the same bits (tests/test_chains.py).
 */
#include "decide.cl"
#include "split_layout.h"


/* The central differences (x(u0 + h e_j) - x(u0 - h e_j)) / 2h, j = 0 .. 3, of
 * one field from the numerators pt[j] that stencil_paths stored. */
LRT_FN void stencil_difference(global const scalar_t *const pt[4], uint n, uint i, scalar_t inv2h, real_t d[4])
{
#pragma unroll
    for (int j = 0; j < 4; ++j) d[j] = LANES_REAL(i, pt[j]) * inv2h;
}

/* M = G^T G + reg I (or I for T = 1) and, if with_grad, grad ln I at the centre
 * of stencil points base .. base + 7 (u0 +- h e_j, j = 0 .. 3), G by central
 * differences: the arithmetic of stencil_derivatives and metric_from_jacobian
 * (precond.cl), with each row of G added to M as it is read, so G is never
 * held whole (its 28 vectors would not fit the registers with M, and spilled).
 * Without with_grad the ln I field is not read: stencil_paths stores it only
 * where the step uses the gradient. */
LRT_FN void stencil_metric(global const scalar_t *sten, uint n, uint i, int base, scalar_t h, scalar_t reg,
                           int with_grad, real_t M[10], real_t grad[4])
{
    const scalar_t inv2h = SL(0.5) / h;
    /* field 0 of each of the 4 pairs of points; a step of n to the next field */
    global const scalar_t *pt[4];
#pragma unroll
    for (int j = 0; j < 4; ++j) pt[j] = sten + SR_OFFSET(base + 2 * j, 0);
#if LRT_PRECOND
    metric_init(reg, M);
#else
    metric_identity(M);
#endif
#pragma unroll
    for (int f = 0; f < N_CONSTRAINTS; ++f) {  /* the rows of G */
        real_t g[4];
        stencil_difference(pt, n, i, inv2h, g);
#if LRT_PRECOND
        metric_add_row(M, g);
#endif
#pragma unroll
        for (int j = 0; j < 4; ++j) pt[j] += n;
    }
    if (with_grad) stencil_difference(pt, n, i, inv2h, grad);   /* the last field, ln I */
}

/* Launched with n / LRT_WIDTH work-items: work-item i decides chains
 * LRT_WIDTH i .. LRT_WIDTH i + LRT_WIDTH - 1. */
kernel void accept_step(uint n, global scalar_t *state, global int *bin, global uint *counts,
                        global scalar_t *stats, global const scalar_t *prop, global const scalar_t *sten,
                        scalar_t h, scalar_t h2, scalar_t reg, scalar_t dt_fixed, scalar_t dt_max,
                        scalar_t kappa2)
{
    uint i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    current_t X = load_current(state, n, i);
    vec3 v1n = v3(PR(P_V1), PR(P_V1 + 1), PR(P_V1 + 2));
    vec3 wn = v3(PR(P_W), PR(P_W + 1), PR(P_W + 2));
    real_t u[4];
#pragma unroll
    for (int k = 0; k < 4; ++k) u[k] = PR(P_U + k);
    mask_t valid = PR(P_VALID) != RL(0.0);

    /* the preconditioner at X' */
    precond_t pn;
    real_t M[10];
    real_t grad[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_NEEDS_STENCIL
    stencil_metric(sten, n, i, 0, h, reg, LRT_GRAD, M, grad);
#else
    metric_identity(M);                        /* T = 1, no gradient: no stencil */
#endif
    precond_factor(M, &pn);
    real_t b_div[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_DIV
    const scalar_t inv2h2 = SL(0.5) / h2;
#pragma unroll
    for (int blk = 0; blk < 8; ++blk) {        /* k = blk / 2, sgn = -1 then +1: the fused order */
        real_t Ms[10], gs[4];
        stencil_metric(sten, n, i, 8 + 8 * blk, h, reg, 0, Ms, gs);
        precond_div_column(Ms, blk >> 1, (blk & 1) ? inv2h2 : -inv2h2, b_div, &pn.ok);
    }
#endif
    precond_finish(&pn, grad, b_div, &prm);

    decide_and_move(n, i, state, bin, counts, stats, &X, u, v1n, wn, valid, PR(P_LOGI),
                    REAL_TO_INDEX(PR(P_BIN)), &pn, PR(P_UACC));
}
