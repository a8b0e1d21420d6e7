/* stencil.cl - the second kernel of the split step (step_split.cl): the paths
 * at the chart-stencil points around each proposal X' -- 8 per proposal, 72
 * with the divergence term, most of the work of a step -- stored as the
 * differences of their pairs (stencil.h).
 *
 * Width-generic (real.h): built with LRT_WIDTH = 16 on CPUs (as accept.cl),
 * where a work-item evaluates 8 stencil points for 16 consecutive chains as
 * double16 / float16 vector code in 512-bit registers (vectoriser rule V4,
 * docs/performance.md).
 */
#include "stencil.h"
#include "state.h"

/* Launched as (n / LRT_WIDTH, N_STENCIL / STENCIL_BLOCK): work-item (i, blk)
 * evaluates the STENCIL_BLOCK points blk * STENCIL_BLOCK ... of the proposals
 * of chain (block) i, in the chart of X' (invalid proposals too: no branch
 * on the chains).  A work-item takes several points so that the chart frame
 * at X' (two divisions) is built once for them. */
kernel void stencil_paths(uint n, global const scalar_t *prop, global scalar_t *sten, scalar_t h, scalar_t h2)
{
    uint i = get_global_id(0);
    int blk = (int)get_global_id(1);
    chart_t ch = chart_at(FIELD_V3(prop, P_V1), FIELD_V3(prop, P_W));
    if (blk == 0)                              /* the 8 points of G (and grad ln I) */
        stencil_pairs(n, i, &ch, sten, h, h2, 0, LRT_GRAD);
    else                                       /* the divergence term's blocks */
        stencil_pairs(n, i, &ch, sten, h, h2, blk * STENCIL_BLOCK, 0);
}
