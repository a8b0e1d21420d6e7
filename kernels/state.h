/* state.h - a chain in memory (lrt_cl/buffers.py): the state X with its cache,
 * and the tally of a chain's steps (counters and statistics), loaded, moved and
 * stored by the fused step (step.cl), the split step's accept kernel
 * (accept.cl) and the walk kernel (walk.cl).
 *
 * Width-generic (real.h): with LRT_WIDTH > 1 the "chain index" i of these
 * functions is a block of LRT_WIDTH consecutive chains, loaded and stored as
 * vectors.
 *
 * Structure of arrays: state[field * n + chain] holds X and the cached
 * quantities of X (ln I, L, b, dt, the whitened drift parts); the fields F_*
 * (N_FIELDS), counters C_* (uint) and statistics S_* (real) are generated into
 * the build's header from lrt_cl/buffers.py.
 */
#ifndef LRT_STATE_H
#define LRT_STATE_H

#include "precond.cl"

/* field f of chain (block) i of a structure-of-arrays buffer p of n chains, an lvalue */
#define FIELD(p, f) LANES_REAL(i, (p) + (size_t)(f) * n)
#define COUNTER(p, f) LANES_COUNT(i, (p) + (size_t)(f) * n)

/* Cached quantities that are constants of the variant are neither loaded nor
 * stored: init_chains writes them once, and every move would write the same
 * values back (L = I without the preconditioner, b = 0 without a drift,
 * |L^T b_grad| = 0 without the gradient, |L^T b_div| = 0 without the
 * divergence).  Less memory traffic per step, and the compiler folds the
 * arithmetic with the constants (the T = 1 proposal's triangular solve). */
#define CONST_L (!LRT_PRECOND)
#define CONST_B (!LRT_GRAD && !LRT_DIV)

/* The current state of chain i and its cache. */
typedef struct {
    vec3 v1, w;
    real_t log_i, L[10], b[4], dt;
} current_t;

LRT_FN current_t load_current(global const scalar_t *state, uint n, uint i)
{
    current_t X;
    X.v1 = v3(FIELD(state, F_V1), FIELD(state, F_V1 + 1), FIELD(state, F_V1 + 2));
    X.w = v3(FIELD(state, F_W), FIELD(state, F_W + 1), FIELD(state, F_W + 2));
    X.log_i = FIELD(state, F_LOGI);
#if CONST_L && LRT_WIDTH > 1
    metric_identity(X.L);                      /* I, packed as L is */
#else
    /* (scalar code loads it: with L = I folded into the T = 1 proposal the four
     * equal offsets u_k break vectoriser rule V2) */
#pragma unroll
    for (int k = 0; k < 10; ++k) X.L[k] = FIELD(state, F_L + k);
#endif
#pragma unroll
    for (int k = 0; k < 4; ++k) X.b[k] = CONST_B ? RL(0.0) : FIELD(state, F_B + k);
    X.dt = FIELD(state, F_DT);
    return X;
}

/* X <- X' = (v1n, wn) with its cache where accepted: selected field by field
 * (no branch).  The constant caches (CONST_L, CONST_B) stay as they are. */
LRT_FN void move_current(current_t *X, mask_t accept, vec3 v1n, vec3 wn, real_t log_i_new, const precond_t *pn)
{
    X->v1.x = accept ? v1n.x : X->v1.x;
    X->v1.y = accept ? v1n.y : X->v1.y;
    X->v1.z = accept ? v1n.z : X->v1.z;
    X->w.x = accept ? wn.x : X->w.x;
    X->w.y = accept ? wn.y : X->w.y;
    X->w.z = accept ? wn.z : X->w.z;
    X->log_i = accept ? log_i_new : X->log_i;
#if !CONST_L
#pragma unroll
    for (int k = 0; k < 10; ++k) X->L[k] = accept ? pn->L[k] : X->L[k];
#endif
#if !CONST_B
#pragma unroll
    for (int k = 0; k < 4; ++k) X->b[k] = accept ? pn->b[k] : X->b[k];
#endif
    X->dt = accept ? pn->dt : X->dt;
}

/* X and the caches a step can change into chain i of the state buffer. */
LRT_FN void store_current(global scalar_t *state, uint n, uint i, const current_t *X)
{
    FIELD(state, F_V1) = X->v1.x;
    FIELD(state, F_V1 + 1) = X->v1.y;
    FIELD(state, F_V1 + 2) = X->v1.z;
    FIELD(state, F_W) = X->w.x;
    FIELD(state, F_W + 1) = X->w.y;
    FIELD(state, F_W + 2) = X->w.z;
    FIELD(state, F_LOGI) = X->log_i;
#if !CONST_L
#pragma unroll
    for (int k = 0; k < 10; ++k) FIELD(state, F_L + k) = X->L[k];
#endif
#if !CONST_B
#pragma unroll
    for (int k = 0; k < 4; ++k) FIELD(state, F_B + k) = X->b[k];
#endif
    FIELD(state, F_DT) = X->dt;
}

/* What a chain's steps add up: the counters (accepted, invalid proposals, valid
 * proposals refused for a value that is not finite) and the statistics of the
 * states the steps started from (sum and minimum of dt, the largest whitened
 * drift parts). */
typedef struct {
    count_t accepted, invalid, not_finite;
    real_t sum_dt, min_dt, max_grad, max_div;
} tally_t;

LRT_FN tally_t load_tally(uint n, uint i, global const uint *counts, global const scalar_t *stats)
{
    tally_t t;
    t.accepted = COUNTER(counts, C_ACCEPTED);
    t.invalid = COUNTER(counts, C_INVALID);
    t.not_finite = COUNTER(counts, C_NAN);
    t.sum_dt = FIELD(stats, S_SUM_DT);
    t.min_dt = FIELD(stats, S_MIN_DT);
    t.max_grad = FIELD(stats, S_MAX_GRAD);
    t.max_div = FIELD(stats, S_MAX_DIV);
    return t;
}

LRT_FN void store_tally(uint n, uint i, const tally_t *t, global uint *counts, global scalar_t *stats)
{
    COUNTER(counts, C_ACCEPTED) = t->accepted;
    COUNTER(counts, C_INVALID) = t->invalid;
    COUNTER(counts, C_NAN) = t->not_finite;
    FIELD(stats, S_SUM_DT) = t->sum_dt;
    FIELD(stats, S_MIN_DT) = t->min_dt;
    FIELD(stats, S_MAX_GRAD) = t->max_grad;
    FIELD(stats, S_MAX_DIV) = t->max_div;
}

/* One step: its decision (valid proposal, refused as not finite, accepted) and
 * the state it started from (dt and the whitened drift parts; without the
 * gradient or the divergence term those stay 0). */
LRT_FN void tally_step(tally_t *t, mask_t valid, mask_t bad, mask_t accept, real_t dt, real_t grad_w,
                       real_t div_w)
{
    t->invalid += MASK_TO_COUNT(!valid);
    t->not_finite += MASK_TO_COUNT(valid & bad);
    t->accepted += MASK_TO_COUNT(accept);
    t->sum_dt += dt;
    t->min_dt = fmin(t->min_dt, dt);
#if LRT_GRAD
    t->max_grad = fmax(t->max_grad, grad_w);
#endif
#if LRT_DIV
    t->max_div = fmax(t->max_div, div_w);
#endif
}

#endif
