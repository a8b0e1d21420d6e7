/* stencil.cl - the second kernel of the split step (step_split.cl): the paths
 * at the chart-stencil points around each proposal X' -- 8 per proposal, 72
 * with the divergence term, most of the work of a step -- stored as the
 * differences of their pairs (stencil.h).
 *
 * Width-generic (real.h): built at the width of accept.cl, where a work-item
 * evaluates 8 stencil points for W consecutive chains as vector code (W = 16:
 * double16 / float16 in 512-bit registers) (vectoriser rule V4,
 * docs/performance.md).
 *
 * Built alone with LRT_DOUBLE and LRT_STORE_FLOAT, this file is the float64
 * program of a float32 step's divergence term (stencil.h, LRT_DIV_F64): its
 * stencil_paths takes the blocks >= 1 of the float32 split step, and
 * stencil_states those of init_chains, on the float32 buffers.
 */
#include "stencil.h"
#include "compact.cl"

/* Launched as (K, blocks), K <= n / LRT_WIDTH: work-item (k, b) evaluates the
 * STENCIL_BLOCK points blk * STENCIL_BLOCK ... (blk = first_block + b) of the
 * valid proposals at compact blocks k, k + K, ... (compact.cl), in the chart of
 * X', into the same blocks of sten.  A work-item takes several points so that
 * the chart frame at X' (two divisions) is built once for them.  Every block
 * from block 0, N_STENCIL / STENCIL_BLOCK of them; in an LRT_DIV_F64 step the
 * float32 program's block 0 and the float64 program's from block 1. */
kernel void stencil_paths(__constant cell_t *scene_cell, uint n, global const store_t *prop, global const int *order,
                          global const uint *count, global store_t *sten, int first_block, scalar_t h, scalar_t h_div,
                          scalar_t h2)
{
    int blk = first_block + (int)get_global_id(1);
    const cell_t cell = *scene_cell;
    uint first, end;
    compact_blocks(count, &first, &end);
    for (uint k = first; k < end; ++k) {
        const lanes_t chain = lanes_of(k, order);
        chart_t ch = chart_at(GATHER_STORED_V3(prop, P_V1, chain), GATHER_STORED_V3(prop, P_W, chain));
        if (blk == 0)                              /* the 8 points of G (and grad ln I) */
            stencil_pairs(&cell, n, k, &ch, sten, h, h2, 0, LRT_GRAD);
        else                                       /* the divergence term's blocks */
            stencil_pairs(&cell, n, k, &ch, sten, h_div, h2, blk * STENCIL_BLOCK, 0);
    }
}

#if LRT_STORE_FLOAT
/* The divergence term's blocks of the states (v1, w) of a float32 state buffer
 * of n chains, for its init_chains (stencil.h LRT_DIV_F64).  Launched as
 * (n / LRT_WIDTH, N_STENCIL / STENCIL_BLOCK - 1) work-items: work-item (i, b)
 * evaluates block b + 1 of chain (block) i. */
kernel void stencil_states(__constant cell_t *scene_cell, uint n, global const store_t *state, global store_t *sten,
                           scalar_t h_div, scalar_t h2)
{
    uint i = get_global_id(0);
    int blk = 1 + (int)get_global_id(1);
    const cell_t cell = *scene_cell;
    chart_t ch = chart_at(STORED_V3(state, F_V1), STORED_V3(state, F_W));
    stencil_pairs(&cell, n, i, &ch, sten, h_div, h2, blk * STENCIL_BLOCK, 0);
}
#endif
