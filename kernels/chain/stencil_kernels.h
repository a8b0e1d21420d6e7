/* chain/stencil_kernels.h - the second kernel of the split step (entry/step_split.cl): the paths
 * at the chart-stencil points around each proposal X' -- 8 per proposal, 72
 * with the divergence term, most of the work of a step -- stored as the
 * differences of their pairs (chain/stencil.h).
 *
 * Width-generic (lib/real.h): built at the width of chain/accept.h, where a work-item
 * evaluates 8 stencil points for W consecutive chains as vector code (W = 16:
 * double16 / float16 in 512-bit registers) (vectoriser rule V4,
 * docs/performance.md).
 *
 * Built alone with LRT_DOUBLE and LRT_STORE_FLOAT, this file is the float64
 * program of a float32 step's divergence term (chain/stencil.h, LRT_DIV_F64):
 * divergence_paths for the float32 split step's proposals, divergence_states
 * for its init_chains, on the float32 buffers.
 */
#ifndef LRT_STENCIL_KERNELS_H
#define LRT_STENCIL_KERNELS_H

#include "chain/stencil.h"
#include "chain/compact.h"

/* Launched as (K, blocks), K <= n / LRT_WIDTH: work-item (k, blk) evaluates
 * the STENCIL_BLOCK points blk * STENCIL_BLOCK ... of the valid proposals at
 * compact blocks k, k + K, ... (chain/compact.h), in the chart of X', into the same
 * blocks of sten.  A work-item takes several points so that the chart frame
 * at X' (two divisions) is built once for them.  Every block, N_STENCIL /
 * STENCIL_BLOCK of them; block 0 alone in an LRT_DIV_F64 step. */
kernel void stencil_paths(__constant cell_t *scene_cell, uint n, global const scalar_t *prop, global const int *order,
                          global const uint *count, global scalar_t *sten, scalar_t h, scalar_t h_div, scalar_t h2)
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
            stencil_pairs(&cell, n, k, &ch, sten, h_div, h2, blk * STENCIL_BLOCK, 0);
    }
}

#if LRT_STORE_FLOAT
/* Share kd of the divergence term of chain (block) i, in the chart ch: its 16
 * points into this program's own stencil scratch sten64 (float64), their two
 * metrics, factors and columns (stencil_div_share), rounded once into the
 * float32 step's stencil buffer at DIV_SHARE_OFFSET (NaN where not finite). */
LRT_FN void divergence_share(const cell_t *cell, uint n, uint i, const chart_t *ch, int kd, global scalar_t *sten64,
                             global store_t *sten, const step_params_t *prm)
{
    const int first = STENCIL_BLOCK * (1 + 2 * kd);
    stencil_pairs(cell, n, i, ch, sten64, prm->h_div, prm->h2, first, 0);
    stencil_pairs(cell, n, i, ch, sten64, prm->h_div, prm->h2, first + STENCIL_BLOCK, 0);
    real_t b[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
    mask_t ok = MASK_TRUE;
    stencil_div_share(sten64, n, i, kd, prm, b, &ok);
#pragma unroll
    for (int c = 0; c < 4; ++c) LANES_STORED(i, sten + DIV_SHARE_OFFSET(kd, c)) = REAL_TO_STORE(ok ? b[c] : RL(NAN));
}

/* The divergence term of the valid proposals of a float32 split step, after its
 * compaction.  Launched as (K, 4): work-item (k, kd) takes share kd of the
 * compact blocks k, k + K, ... (as stencil_paths). */
kernel void divergence_paths(__constant cell_t *scene_cell, uint n, global const store_t *prop, global const int *order,
                             global const uint *count, global scalar_t *sten64, global store_t *sten, STEP_PARAM_ARGS)
{
    const int kd = (int)get_global_id(1);
    const cell_t cell = *scene_cell;
    const step_params_t prm = STEP_PARAMS;
    uint first, end;
    compact_blocks(count, &first, &end);
    for (uint k = first; k < end; ++k) {
        const lanes_t chain = lanes_of(k, order);
        chart_t ch = chart_at(GATHER_STORED_V3(prop, P_V1, chain), GATHER_STORED_V3(prop, P_W, chain));
        divergence_share(&cell, n, k, &ch, kd, sten64, sten, &prm);
    }
}

/* The divergence term of the states (v1, w) of a float32 state buffer of n
 * chains, for its init_chains.  Launched as (n / LRT_WIDTH, 4): work-item
 * (i, kd) takes share kd of chain (block) i. */
kernel void divergence_states(__constant cell_t *scene_cell, uint n, global const store_t *state, global scalar_t *sten64,
                              global store_t *sten, STEP_PARAM_ARGS)
{
    const uint i = get_global_id(0);
    const int kd = (int)get_global_id(1);
    const cell_t cell = *scene_cell;
    const step_params_t prm = STEP_PARAMS;
    chart_t ch = chart_at(STORED_V3(state, F_V1), STORED_V3(state, F_W));
    divergence_share(&cell, n, i, &ch, kd, sten64, sten, &prm);
}
#endif

#endif
