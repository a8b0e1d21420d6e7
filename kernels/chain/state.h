/* chain/state.h - a chain in memory (lrt_cl/core/buffers.py): the state X with its cache,
 * and the tally of a chain's steps (counters and statistics), loaded, moved and
 * stored by the fused step (entry/step.cl), the split step's accept kernel
 * (chain/accept.h) and the walk kernel (entry/walk.cl).
 *
 * Width-generic (lib/real.h): with LRT_WIDTH > 1 the "chain index" i of these
 * functions is a block of LRT_WIDTH consecutive chains, loaded and stored as
 * vectors.
 *
 * Structure of arrays: state[field * n + chain] holds X and the cached
 * quantities of X (ln I, L, b, dt, the whitened drift parts); the fields F_*
 * (N_FIELDS), counters C_* (uint) and statistics S_* (real) are generated into
 * the build's header from lrt_cl/core/buffers.py.
 */
#ifndef LRT_STATE_H
#define LRT_STATE_H

#include "model/precond.h"

/* field f of chain (block) i of a structure-of-arrays buffer p of n chains, an lvalue */
#define FIELD(p, f) LANES_REAL(i, (p) + (size_t)(f) * n)
#define COUNTER(p, f) LANES_COUNT(i, (p) + (size_t)(f) * n)
/* the 3-vector in fields f .. f + 2 */
#define FIELD_V3(p, f) v3(FIELD(p, f), FIELD(p, (f) + 1), FIELD(p, (f) + 2))
#define STORE_FIELD_V3(p, f, v) (FIELD(p, f) = (v).x, FIELD(p, (f) + 1) = (v).y, FIELD(p, (f) + 2) = (v).z)
/* field f of the chains L (a lanes_t, lib/real.h), gathered */
#define GATHER_FIELD(p, f, L) GATHER_AT(real_t, (p) + (size_t)(f) * n, L)
#define GATHER_FIELD_V3(p, f, L) v3(GATHER_FIELD(p, f, L), GATHER_FIELD(p, (f) + 1, L), GATHER_FIELD(p, (f) + 2, L))
/* the same from a buffer of store_t (lib/real.h: a float32 program's, in the float64
 * program of its divergence term), converted to real_t */
#define STORED_V3(p, f) v3(STORE_TO_REAL(LANES_STORED(i, (p) + (size_t)(f) * n)), \
                           STORE_TO_REAL(LANES_STORED(i, (p) + (size_t)((f) + 1) * n)), \
                           STORE_TO_REAL(LANES_STORED(i, (p) + (size_t)((f) + 2) * n)))
#define GATHER_STORED(p, f, L) STORE_TO_REAL(GATHER_AT(store_lanes_t, (p) + (size_t)(f) * n, L))
#define GATHER_STORED_V3(p, f, L) v3(GATHER_STORED(p, f, L), GATHER_STORED(p, (f) + 1, L), GATHER_STORED(p, (f) + 2, L))

/* Cached quantities that are constants of the variant are not stored after
 * init_chains, since every move would write the same values back (L = I
 * without the preconditioner, b = 0 without a drift, |L^T b_grad| = 0 without
 * the gradient, |L^T b_div| = 0 without the divergence, dt = dt_fixed without
 * the adaptive step), and all but dt are not loaded either.  Less memory
 * traffic per step, and the compiler folds the arithmetic with the constants
 * (the T = 1 proposal's triangular solve). */
#define CONST_L (!LRT_PRECOND)
#define CONST_B (!LRT_GRAD && !LRT_DIV)
#define CONST_DT (!LRT_ADAPTIVE)

/* The current state of chain i and its cache. */
typedef struct {
    vec3 v1, w;
    real_t log_i, L[10], b[4], dt;
} current_t;

/* X <- X' = (v1n, wn) with its cache where accepted: selected field by field
 * (no branch).  The constant caches (CONST_L, CONST_B) stay as they are; with
 * CONST_DT both sides of the dt select are dt_fixed. */
LRT_FN void move_current(current_t *X, mask_t accept, vec3 v1n, vec3 wn, real_t log_i_new, const precond_t *pn)
{
    X->v1 = v3_select(accept, v1n, X->v1);
    X->w = v3_select(accept, wn, X->w);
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

/* What a chain's steps add up: the counters C_* (accepted, invalid proposals,
 * valid proposals refused for a value that is not finite) and the statistics S_*
 * of the states the steps started from (sum and minimum of dt, the largest
 * whitened drift parts). */
typedef struct {
    count_t c[N_COUNTERS];
    real_t s[N_STATISTICS];
} tally_t;

/* The part of a step's tally known before its decision: whether the proposal
 * is valid, and the state the step started from (dt and the whitened drift
 * parts; without the gradient or the divergence term those stay 0). */
LRT_FN void tally_start(tally_t *t, mask_t valid, real_t dt, real_t grad_w, real_t div_w)
{
    t->c[C_INVALID] += MASK_TO_COUNT(!valid);
    t->s[S_SUM_DT] += dt;
    t->s[S_MIN_DT] = fmin(t->s[S_MIN_DT], dt);
#if LRT_GRAD
    t->s[S_MAX_GRAD] = fmax(t->s[S_MAX_GRAD], grad_w);
#endif
#if LRT_DIV
    t->s[S_MAX_DIV] = fmax(t->s[S_MAX_DIV], div_w);
#endif
}

/* The decision: valid proposals refused as not finite, and accepted ones. */
LRT_FN void tally_decision(tally_t *t, mask_t valid, mask_t bad, mask_t accept)
{
    t->c[C_NAN] += MASK_TO_COUNT(valid & bad);
    t->c[C_ACCEPTED] += MASK_TO_COUNT(accept);
}

/* The expected-value histogram (Veach's expected values, method.md 4): a step
 * from X proposing X' adds a at the bin of X' and 1 - a at the bin of X, a the
 * probability of accepting X' (chain/decide.h), in fixed point: EV_UNIT units per
 * step, a rounded to nearest, the two weights summing to EV_UNIT exactly.  Each
 * step stores the pair the bin after the move does not say: the other bin and
 * its weight, packed as (bin << EV_BIN_SHIFT) | weight (weight 0 .. EV_UNIT,
 * EV_BIN_SHIFT bits; EV_UNIT and EV_BIN_SHIFT from lrt_cl/core/buffers.py).  Where
 * accepted, the other bin is that of X with weight EV_UNIT - w(a); where not,
 * that of X' with weight w(a); the count (entry/hist.cl) adds, in effect, EV_UNIT -
 * weight at the bin after the move and weight at the other bin, which it reads
 * only where the weight is not 0 (an invalid proposal's bin means nothing). */
LRT_FN index_t expected_pair(mask_t accept, index_t bin_old, index_t bin_new, real_t a)
{
    const index_t w = REAL_TO_INDEX(a * RL(EV_UNIT) + RL(0.5));
    const index_t acc = MASK_TO_INDEX(accept);
    return ((acc ? bin_old : bin_new) << EV_BIN_SHIFT) | (acc ? EV_UNIT - w : w);
}

/* The loads and stores of a chain's state and tally (chain/state_io.h), for two kinds
 * of chain index i: a block of LRT_WIDTH consecutive chains (uint i, vector
 * accesses: load_current, ...) and the chains of a compact block (lanes_t i,
 * lib/real.h: gathers and scatters, or one vector access where they are
 * consecutive: load_current_at, ..., for the split step's compacted proposals,
 * chain/compact.h). */
#define IO_FN(name) name
#define IO_INDEX uint
#define AT(p, f) FIELD(p, f)
#define AT_SET(p, f, v) (FIELD(p, f) = (v))
#define AT_COUNT(p, f) COUNTER(p, f)
#define AT_SET_COUNT(p, f, v) (COUNTER(p, f) = (v))
#define AT_BIN(p) LANES_INDEX(i, p)
#define AT_SET_BIN(p, v) (LANES_INDEX(i, p) = (v))
#include "chain/state_io.h"
#define IO_FN(name) name##_at
#define IO_INDEX lanes_t
#define AT(p, f) GATHER_FIELD(p, f, i)
#define AT_SET(p, f, v) SCATTER_AT(real_t, (p) + (size_t)(f) * n, i, v)
#define AT_COUNT(p, f) GATHER_AT(count_t, (p) + (size_t)(f) * n, i)
#define AT_SET_COUNT(p, f, v) SCATTER_AT(count_t, (p) + (size_t)(f) * n, i, v)
#define AT_BIN(p) GATHER_AT(index_t, p, i)
#define AT_SET_BIN(p, v) SCATTER_AT(index_t, p, i, v)
#include "chain/state_io.h"

#endif
