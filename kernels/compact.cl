/* compact.cl - the early reject of the split step (step_split.cl, method.md 9):
 * an invalid proposal (I(X') = 0) is refused whatever its preconditioner, so
 * only the valid ones pay for the stencil and the preconditioner.  After
 * propose_step, compact_valid lists the chains whose proposal is valid, in
 * chain order:
 *
 *   order[k]   the chain of compact position k, k < count; the positions up to
 *              the end of the last block of LRT_WIDTH repeat the last chain
 *   count[0]   the number of valid proposals
 *
 * The stencil and preconditioner kernels then work on the blocks of compact
 * positions below count, each work-item a contiguous run of them (a launch of
 * fixed size: no count is read back by the host), and the preconditioner
 * kernel stores each preconditioner at its chain's place in pcbuf, where
 * accept_step reads it.  A chain's numbers do not depend on the lane or
 * block that computes them, so the chains are the same bits as without the
 * compaction (tests/test_chains.py compares the layouts), and the repeated last
 * chain stores the same bits as its first lane.  An invalid proposal's place in
 * pcbuf holds what an earlier step left there; accept_step refuses it unread.
 */
#ifndef LRT_COMPACT_CL
#define LRT_COMPACT_CL

#include "state.h"

/* LRT_COMPACT_ITEMS (build option): the work-items of the one work-group that
 * compacts -- 1 on CPUs, where a serial pass over the flags (~1 ns a chain) is
 * cheaper than a parallel scan; a few hundred on GPUs. */
#ifndef LRT_COMPACT_ITEMS
#define LRT_COMPACT_ITEMS 1
#endif

/* Launched as one work-group of LRT_COMPACT_ITEMS work-items: work-item t takes
 * a contiguous run of chains, counts its valid proposals, and after an
 * exclusive scan of the counts writes its run's entries of order. */
kernel void compact_valid(uint n, global const scalar_t *prop, global int *order, global uint *count)
{
    local uint offset[LRT_COMPACT_ITEMS];
    const uint t = get_local_id(0);
    const uint per = (n + LRT_COMPACT_ITEMS - 1) / LRT_COMPACT_ITEMS;
    const uint lo = min(n, t * per), hi = min(n, lo + per);
    global const scalar_t *valid = prop + (size_t)P_VALID * n;
    uint c = 0;
    for (uint j = lo; j < hi; ++j) c += valid[j] != SL(0.0);
    offset[t] = c;
    barrier(CLK_LOCAL_MEM_FENCE);
    if (t == 0) {
        uint s = 0;
        for (uint k = 0; k < LRT_COMPACT_ITEMS; ++k) {
            uint v = offset[k];
            offset[k] = s;
            s += v;
        }
        count[0] = s;
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    uint at = offset[t];
    for (uint j = lo; j < hi; ++j) {
        if (valid[j] != SL(0.0)) order[at++] = (int)j;
    }
    /* the rest of the last block: the last valid chain again */
    if (t == LRT_COMPACT_ITEMS - 1 && at > 0) {
        for (uint k = at; k % LRT_WIDTH; ++k) order[k] = order[at - 1];
    }
}

/* The compact blocks (of LRT_WIDTH positions) that hold valid proposals, shared
 * out among the launch's work-items along dimension 0 in contiguous runs: this
 * work-item's run is [*first, *end). */
LRT_FN void compact_blocks(global const uint *count, uint *first, uint *end)
{
    const uint blocks = (count[0] + LRT_WIDTH - 1) / LRT_WIDTH;
    const uint items = get_global_size(0), per = (blocks + items - 1) / items;
    *first = min(blocks, (uint)get_global_id(0) * per);
    *end = min(blocks, *first + per);
}

/* The preconditioners of the valid proposals of chains `chain` (lane by lane),
 * each at its chain's place in pcbuf (the fields Q_* of lrt_cl/buffers.py
 * PRECOND_FIELDS), which accept_step reads as the chains' block. */
#define SCATTER_Q(f, v) SCATTER_REAL(pcbuf + (size_t)(f) * n, chain, v)
LRT_FN void scatter_precond(global scalar_t *pcbuf, uint n, index_t chain, const precond_t *pc)
{
#pragma unroll
    for (int k = 0; k < 10; ++k) SCATTER_Q(Q_L + k, pc->L[k]);
#pragma unroll
    for (int k = 0; k < 4; ++k) SCATTER_Q(Q_B + k, pc->b[k]);
    SCATTER_Q(Q_DT, pc->dt);
    SCATTER_Q(Q_GRAD_W, pc->grad_w);
    SCATTER_Q(Q_DIV_W, pc->div_w);
    SCATTER_Q(Q_OK, pc->ok ? RL(1.0) : RL(0.0));
}

/* What accept_step needs of the preconditioners of chain (block) i (not inv_diag). */
LRT_FN precond_t load_proposal_precond(global const scalar_t *pcbuf, uint n, uint i)
{
    precond_t pc;
#pragma unroll
    for (int k = 0; k < 10; ++k) pc.L[k] = FIELD(pcbuf, Q_L + k);
#pragma unroll
    for (int k = 0; k < 4; ++k) {
        pc.b[k] = FIELD(pcbuf, Q_B + k);
        pc.inv_diag[k] = RL(0.0);
    }
    pc.dt = FIELD(pcbuf, Q_DT);
    pc.grad_w = FIELD(pcbuf, Q_GRAD_W);
    pc.div_w = FIELD(pcbuf, Q_DIV_W);
    pc.ok = FIELD(pcbuf, Q_OK) != RL(0.0);
    return pc;
}

#endif
