/* chain/compact.h - the early reject of the split step (entry/step_split.cl, method.md 9):
 * an invalid proposal (I(X') = 0) is refused whatever its preconditioner, so
 * only the valid ones pay for the stencil and the preconditioner.  After
 * propose_step, compact_valid lists the chains whose proposal is valid, in
 * chain order:
 *
 *   order[k]   the chain of compact position k, k < count; the positions up to
 *              the end of the last block of LRT_WIDTH repeat the last chain
 *   count[0]   the number of valid proposals
 *
 * The stencil and accept kernels then work on the blocks of compact positions
 * below count, each work-item a contiguous run of them (a launch of fixed
 * size: no count is read back by the host), gathering and scattering their
 * chains through order.  A chain's numbers do not depend on the lane or block
 * that computes them, so the chains are the same bits as without the
 * compaction (tests/test_chains.py compares the layouts), and the repeated last
 * chain stores the same bits as its first lane.
 */
#ifndef LRT_COMPACT_H
#define LRT_COMPACT_H

#include "chain/state.h"

/* LRT_COMPACT_ITEMS (build option): the work-items of the one work-group that
 * compacts -- 1 where the work-items are vectors of chains (CPUs: a serial pass
 * over the flags, ~1 ns a chain, is cheaper than a parallel scan); a few hundred
 * where they are single chains (lrt_cl/programs/schedules.py compact_items). */
#ifndef LRT_COMPACT_ITEMS
#define LRT_COMPACT_ITEMS 1
#endif

#if !LRT_STORE_FLOAT      /* (not in the float64 program of a float32 step: chain/stencil_kernels.h) */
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
    /* without a branch on the flag (~50 % mispredicted at these invalid rates):
     * every chain is written at the next position, which only a valid one
     * advances; the test on the run's end is predictable, and keeps the last
     * speculative write off the next work-item's first position */
    uint at = offset[t];
    const uint end = at + c;
    for (uint j = lo; j < hi && at < end; ++j) {
        order[at] = (int)j;
        at += valid[j] != SL(0.0);
    }
    /* the rest of the last block: the last valid chain again (written by
     * whichever work-item listed it, hence the barrier) */
    barrier(CLK_GLOBAL_MEM_FENCE);
    if (t == 0) {
        const uint s = count[0];
        for (uint k = s; s > 0 && k % LRT_WIDTH; ++k) order[k] = order[s - 1];
    }
}
#endif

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

#endif
