/* accept.cl - the last two kernels of the split step (step_split.cl): from the
 * stencil differences around each valid proposal X', its preconditioner (G, M,
 * L, b, dt: stencil_precondition), then for every chain the Hastings decision
 * and the move (decide.cl).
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
#include "stencil.h"
#include "compact.cl"
#include "decide.cl"

/* Launched with K <= n / LRT_WIDTH work-items: work-item k builds the
 * preconditioners of the valid proposals at compact blocks k, k + K, ...
 * (compact.cl) from their stencil differences, and stores each at its chain's
 * place in pcbuf. */
kernel void precondition_proposals(uint n, global const scalar_t *sten, global const int *order,
                                   global const uint *count, global scalar_t *pcbuf, scalar_t h, scalar_t h2,
                                   scalar_t reg, scalar_t dt_fixed, scalar_t dt_max, scalar_t kappa2)
{
    const step_params_t prm = {h, h2, reg, dt_fixed, dt_max, kappa2};
    uint first, end;
    compact_blocks(count, &first, &end);
    for (uint k = first; k < end; ++k) {
        precond_t pc = stencil_precondition(sten, n, k, &prm);
        scatter_precond(pcbuf, n, LANES_INDEX(k, order), &pc);
    }
}

/* Launched with n / LRT_WIDTH work-items: work-item i decides chains
 * LRT_WIDTH i .. LRT_WIDTH i + LRT_WIDTH - 1, each valid proposal with the
 * preconditioner at its place in pcbuf (an invalid one is refused whatever
 * that place holds).  A variant without a stencil (metropolis-T1 in the split
 * layout) has no compaction: pcbuf is not read, and its constant
 * preconditioner comes from the step parameters. */
kernel void accept_step(uint n, global scalar_t *state, global int *bin, global uint *counts,
                        global scalar_t *stats, global const scalar_t *prop, global const scalar_t *pcbuf,
                        scalar_t h, scalar_t h2, scalar_t reg, scalar_t dt_fixed, scalar_t dt_max, scalar_t kappa2)
{
    uint i = get_global_id(0);
    current_t X = load_current(state, n, i);
    real_t u[4];
#pragma unroll
    for (int k = 0; k < 4; ++k) u[k] = FIELD(prop, P_U + k);
#if LRT_NEEDS_STENCIL
    precond_t pn = load_proposal_precond(pcbuf, n, i);
#else
    const step_params_t prm = {h, h2, reg, dt_fixed, dt_max, kappa2};
    precond_t pn = stencil_precondition(pcbuf, n, i, &prm);
#endif
    decide_and_move(n, i, state, bin, counts, stats, &X, u, FIELD_V3(prop, P_V1), FIELD_V3(prop, P_W),
                    FIELD(prop, P_VALID) != RL(0.0), FIELD(prop, P_LOGI), REAL_TO_INDEX(FIELD(prop, P_BIN)), &pn,
                    FIELD(prop, P_UACC));
}
