/* stencil.cl - the second kernel of the split step (step_split.cl): the paths
 * at the chart-stencil points around each proposal X' -- 8 per proposal, 72
 * with the divergence term, most of the work of a step -- stored as the
 * differences of their pairs (stencil.h).
 *
 * Width-generic (real.h): built at the width of accept.cl, where a work-item
 * evaluates 8 stencil points for W consecutive chains as vector code (W = 16:
 * double16 / float16 in 512-bit registers) (vectoriser rule V4,
 * docs/performance.md).
 */
#include "stencil.h"
#include "compact.cl"

/* Launched as (K, N_STENCIL / STENCIL_BLOCK), K <= n / LRT_WIDTH: work-item
 * (k, blk) evaluates the STENCIL_BLOCK points blk * STENCIL_BLOCK ... of the
 * valid proposals at compact blocks k, k + K, ... (compact.cl), in the chart of
 * X', into the same blocks of sten.  A work-item takes several points so that
 * the chart frame at X' (two divisions) is built once for them. */
kernel void stencil_paths(__constant cell_t *scene_cell, uint n, global const scalar_t *prop, global const int *order, global const uint *count,
                          global scalar_t *sten, scalar_t h, scalar_t h2)
{
    int blk = (int)get_global_id(1);
    const cell_t cell = *scene_cell;
    uint first, end;
    compact_blocks(count, &first, &end);
    for (uint k = first; k < end; ++k) {
        const lanes_t chain = lanes_of(k, order);
        chart_t ch = chart_at(GATHER_FIELD_V3(prop, P_V1, chain), GATHER_FIELD_V3(prop, P_W, chain));
        if (blk == 0)                              /* the 8 points of G (and grad ln I) */
            stencil_pairs(&cell, n, k, &ch, sten, h, h2, 0, LRT_GRAD);
        else                                       /* the divergence term's blocks */
            stencil_pairs(&cell, n, k, &ch, sten, h, h2, blk * STENCIL_BLOCK, 0);
    }
}
