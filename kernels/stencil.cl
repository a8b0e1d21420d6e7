/* stencil.cl - the second kernel of the split step (step_split.cl): the paths
 * at the chart-stencil points around each proposal X' -- 8 per proposal, 72
 * with the divergence term, most of the work of a step.
 *
 * Width-generic (real.h): built with LRT_WIDTH = 16 on CPUs (as accept.cl),
 * where a work-item evaluates 8 stencil points for 16 consecutive chains as
 * double16 / float16 vector code in 512-bit registers (vectoriser rule V4,
 * docs/performance.md).
 */
#include "stencil.h"
#include "split_layout.h"


/* Stencil points first .. first + STENCIL_BLOCK - 1 of chain (block) i, as the
 * differences of their pairs.  ln I is stored only where the step
 * differentiates it (store_log_i, a constant after inlining): at the 8 points
 * of G when the drift has the gradient term, never at the 64 points of the
 * divergence term, which differentiates only the constraints.  The path's
 * logarithms are then dead code, and are not computed. */
LRT_FN void stencil_block(uint n, uint i, const chart_t *ch, global scalar_t *sten, scalar_t h, scalar_t h2,
                          int first, int store_log_i)
{
#pragma unroll 1
    for (int s = first; s < first + STENCIL_BLOCK; s += 2) {
        path_t Pp = stencil_point(ch, s, h, h2), Pm = stencil_point(ch, s + 1, h, h2);
        /* a walking pointer, not indices computed side by side (rule V2) */
        global scalar_t *out = sten + SR_OFFSET(s, 0);
#pragma unroll
        for (int f = 0; f < N_CONSTRAINTS; ++f) {
            LANES_REAL(i, out) = Pp.c[f] - Pm.c[f];
            out += n;
        }
        if (store_log_i) LANES_REAL(i, out) = Pp.log_i - Pm.log_i;
    }
}

/* Launched as (n / LRT_WIDTH, N_STENCIL / STENCIL_BLOCK): work-item (i, blk)
 * evaluates the STENCIL_BLOCK points blk * STENCIL_BLOCK ... of the proposals
 * of chain (block) i, in the chart of X' (invalid proposals too: no branch
 * on the chains).  A work-item takes several points so that the chart frame
 * at X' (two divisions) is built once for them. */
kernel void stencil_paths(uint n, global const scalar_t *prop, global scalar_t *sten, scalar_t h, scalar_t h2)
{
    uint i = get_global_id(0);
    int blk = (int)get_global_id(1);
    vec3 v1n = v3(PR(P_V1), PR(P_V1 + 1), PR(P_V1 + 2));
    vec3 wn = v3(PR(P_W), PR(P_W + 1), PR(P_W + 2));
    chart_t ch = chart_at(v1n, wn);
    if (blk == 0)                              /* the 8 points of G (and grad ln I) */
        stencil_block(n, i, &ch, sten, h, h2, 0, LRT_GRAD);
    else                                       /* the divergence term's blocks */
        stencil_block(n, i, &ch, sten, h, h2, blk * STENCIL_BLOCK, 0);
}
