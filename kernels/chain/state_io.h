/* chain/state_io.h - the loads and stores of a chain's state and tally, written once
 * for the two kinds of chain index of chain/state.h, which includes this file twice
 * with the accessors defined (and undefines them here):
 *   IO_FN(name)                the function's name for this kind
 *   IO_INDEX                   the type of the chain index i
 *   AT(p, f), AT_SET(p, f, v)  field f of the chains i of a structure-of-arrays buffer
 *   AT_COUNT, AT_SET_COUNT     the same for the counters
 *   AT_BIN(p), AT_SET_BIN(p, v) the chains' histogram bins
 * No include guard: meant to be included once per kind.
 */

/* The current state of chains i and its cache. */
LRT_FN current_t IO_FN(load_current)(global const scalar_t *state, uint n, IO_INDEX i)
{
    current_t X;
    X.v1 = v3(AT(state, F_V1), AT(state, F_V1 + 1), AT(state, F_V1 + 2));
    X.w = v3(AT(state, F_W), AT(state, F_W + 1), AT(state, F_W + 2));
    X.log_i = AT(state, F_LOGI);
#if CONST_L && LRT_WIDTH > 1
    scaled_identity4(SL(1.0), X.L);                 /* I, packed as L is */
#else
    /* (scalar code loads it: with L = I folded into the T = 1 proposal the four
     * equal offsets u_k break vectoriser rule V2) */
#pragma unroll
    for (int k = 0; k < 10; ++k) X.L[k] = AT(state, F_L + k);
#endif
#pragma unroll
    for (int k = 0; k < 4; ++k) X.b[k] = CONST_B ? RL(0.0) : AT(state, F_B + k);
    X.dt = AT(state, F_DT);
    return X;
}

/* The whitened drift parts of chains i (0 without the term). */
LRT_FN void IO_FN(load_drift_parts)(global const scalar_t *state, uint n, IO_INDEX i, real_t *grad_w,
                                    real_t *div_w)
{
    *grad_w = LRT_GRAD ? AT(state, F_GRAD_W) : RL(0.0);
    *div_w = LRT_DIV ? AT(state, F_DIV_W) : RL(0.0);
}

/* X and the caches a step can change into chains i of the state buffer. */
LRT_FN void IO_FN(store_current)(global scalar_t *state, uint n, IO_INDEX i, const current_t *X)
{
    AT_SET(state, F_V1, X->v1.x);
    AT_SET(state, F_V1 + 1, X->v1.y);
    AT_SET(state, F_V1 + 2, X->v1.z);
    AT_SET(state, F_W, X->w.x);
    AT_SET(state, F_W + 1, X->w.y);
    AT_SET(state, F_W + 2, X->w.z);
    AT_SET(state, F_LOGI, X->log_i);
#if !CONST_L
#pragma unroll
    for (int k = 0; k < 10; ++k) AT_SET(state, F_L + k, X->L[k]);
#endif
#if !CONST_B
#pragma unroll
    for (int k = 0; k < 4; ++k) AT_SET(state, F_B + k, X->b[k]);
#endif
#if !CONST_DT
    AT_SET(state, F_DT, X->dt);
#endif
}

/* The state X a step moved chains i to (move_current), with the drift parts of
 * X' where accepted (else grad_w, div_w as loaded), the histogram bin (bin_new,
 * of X', where accepted) and, with LRT_EXPECTED, the step's expected-value pair
 * (chain/state.h; a the probability of accepting X'). */
LRT_FN void IO_FN(store_move)(global scalar_t *state, global int *bin, global int *ev, uint n, IO_INDEX i,
                              const current_t *X, mask_t accept, const precond_t *pn, real_t grad_w, real_t div_w,
                              index_t bin_new, real_t a)
{
    IO_FN(store_current)(state, n, i, X);
#if LRT_GRAD
    AT_SET(state, F_GRAD_W, accept ? pn->grad_w : grad_w);
#endif
#if LRT_DIV
    AT_SET(state, F_DIV_W, accept ? pn->div_w : div_w);
#endif
    const index_t bin_old = AT_BIN(bin);
    AT_SET_BIN(bin, MASK_TO_INDEX(accept) ? bin_new : bin_old);
#if LRT_EXPECTED
    AT_SET_BIN(ev, expected_pair(accept, bin_old, bin_new, a));
#endif
}

LRT_FN tally_t IO_FN(load_tally)(uint n, IO_INDEX i, global const uint *counts, global const scalar_t *stats)
{
    tally_t t;
#pragma unroll
    for (int k = 0; k < N_COUNTERS; ++k) t.c[k] = AT_COUNT(counts, k);
#pragma unroll
    for (int k = 0; k < N_STATISTICS; ++k) t.s[k] = AT(stats, k);
    return t;
}

LRT_FN void IO_FN(store_tally)(uint n, IO_INDEX i, const tally_t *t, global uint *counts, global scalar_t *stats)
{
#pragma unroll
    for (int k = 0; k < N_COUNTERS; ++k) AT_SET_COUNT(counts, k, t->c[k]);
#pragma unroll
    for (int k = 0; k < N_STATISTICS; ++k) AT_SET(stats, k, t->s[k]);
}

/* The counters of a step's decision alone (tally_decision): the split step's
 * accept kernel sees only valid proposals and adds just these, tally_starts
 * having tallied every chain's start. */
LRT_FN void IO_FN(load_decision_counts)(uint n, IO_INDEX i, global const uint *counts, tally_t *t)
{
    t->c[C_NAN] = AT_COUNT(counts, C_NAN);
    t->c[C_ACCEPTED] = AT_COUNT(counts, C_ACCEPTED);
}

LRT_FN void IO_FN(store_decision_counts)(uint n, IO_INDEX i, const tally_t *t, global uint *counts)
{
    AT_SET_COUNT(counts, C_NAN, t->c[C_NAN]);
    AT_SET_COUNT(counts, C_ACCEPTED, t->c[C_ACCEPTED]);
}

#undef IO_FN
#undef IO_INDEX
#undef AT
#undef AT_SET
#undef AT_COUNT
#undef AT_SET_COUNT
#undef AT_BIN
#undef AT_SET_BIN
