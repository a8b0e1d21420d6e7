/* chain/accept.h - the last kernel of the split step (entry/step_split.cl): for each
 * valid proposal X' its preconditioner (G, M, L, b, dt) from the stencil
 * differences around it (stencil_precondition), the Hastings decision and the
 * move of its chain (chain/decide.h); for a variant without a stencil the decision
 * and the move of every chain.
 *
 * Width-generic (lib/real.h): built with LRT_WIDTH = 16 or 8 where the device
 * builds that right and it divides the chain count (lrt_cl/opencl/probe.py), each
 * work-item carrying that many chains as vectors.  PoCL vectorises a scalar kernel across
 * work-items only when LLVM's SLP vectoriser has packed nothing into 2-vectors
 * first, and in this kernel it always packs something (the forward and reverse
 * densities, the metric sums, the logs); written for lanes, the kernel is vector
 * code by construction.  With LRT_WIDTH = 1 it is the scalar kernel;
 * every width gives the same bits (tests/test_chains.py).
 */
#ifndef LRT_ACCEPT_H
#define LRT_ACCEPT_H

#include "chain/stencil.h"
#include "chain/compact.h"
#include "chain/decide.h"

#if LRT_NEEDS_STENCIL
/* Launched with K <= n / LRT_WIDTH work-items: work-item k takes the valid
 * proposals at its run of compact blocks (chain/compact.h), their chains gathered
 * and scattered through order.  tally_starts has tallied the start of every
 * chain's step (and stored its expected-value pair as that of a refused
 * proposal), so only the decision's counters are added here; a chain whose
 * proposal is invalid stays as it is. */
kernel void accept_proposals(uint n, global scalar_t *state, global int *bin, global int *ev, global uint *counts,
                             global const scalar_t *prop, global const scalar_t *sten,
                             global const int *order, global const uint *count, STEP_PARAM_ARGS)
{
    const step_params_t prm = STEP_PARAMS;
    uint first, end;
    compact_blocks(count, &first, &end);
    for (uint k = first; k < end; ++k) {
        const lanes_t c = lanes_of(k, order);
        const precond_t pn = stencil_precondition(sten, n, k, &prm);
        current_t X = load_current_at(state, n, c);
        real_t u[4], grad_w, div_w;
#pragma unroll
        for (int j = 0; j < 4; ++j) u[j] = GATHER_FIELD(prop, P_U + j, c);
        load_drift_parts_at(state, n, c, &grad_w, &div_w);
        tally_t t;
        load_decision_counts_at(n, c, counts, &t);
        const decision_t d = decide_step(&X, &t, u, GATHER_FIELD_V3(prop, P_V1, c), GATHER_FIELD_V3(prop, P_W, c),
                                         MASK_TRUE, GATHER_FIELD(prop, P_LOGI, c), &pn, GATHER_FIELD(prop, P_UACC, c));
        store_decision_counts_at(n, c, &t, counts);
        store_move_at(state, bin, ev, n, c, &X, d.accept, &pn, grad_w, div_w,
                      REAL_TO_INDEX(GATHER_FIELD(prop, P_BIN, c)), d.a);
    }
}
#else
/* Launched with n / LRT_WIDTH work-items: work-item i decides and moves chains
 * LRT_WIDTH i .. LRT_WIDTH i + LRT_WIDTH - 1 (T = 1 and no drift: every
 * proposal has the same preconditioner, from the step parameters). */
kernel void accept_step(uint n, global scalar_t *state, global int *bin, global int *ev, global uint *counts,
                        global scalar_t *stats, global const scalar_t *prop, STEP_PARAM_ARGS)
{
    uint i = get_global_id(0);
    const step_params_t prm = STEP_PARAMS;
    const precond_t pn = stencil_precondition(0, n, i, &prm);
    current_t X = load_current(state, n, i);
    real_t u[4];
#pragma unroll
    for (int k = 0; k < 4; ++k) u[k] = FIELD(prop, P_U + k);
    decide_and_move(n, i, state, bin, ev, counts, stats, &X, u, FIELD_V3(prop, P_V1), FIELD_V3(prop, P_W),
                    FIELD(prop, P_VALID) != RL(0.0), FIELD(prop, P_LOGI), REAL_TO_INDEX(FIELD(prop, P_BIN)), &pn,
                    FIELD(prop, P_UACC));
}
#endif

#endif
