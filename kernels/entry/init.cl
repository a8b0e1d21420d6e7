/* init.cl - init_chains, which every layout builds: the caches of the starting
 * states (ln I, the preconditioner, the drift, dt; the stencil's differences),
 * the states' bins, and the statistics' starting values.  Width 1: one
 * chain per work-item, in the structure-of-arrays state of chain/state.h.
 */
#include "chain/stencil.h"
#include "chain/state.h"

LRT_FN void store_precond(global real_t *state, uint n, uint i, const precond_t *pc)
{
#pragma unroll
    for (int k = 0; k < 10; ++k) FIELD(state, F_L + k) = pc->L[k];
#pragma unroll
    for (int k = 0; k < 4; ++k) FIELD(state, F_B + k) = pc->b[k];
    FIELD(state, F_DT) = pc->dt;
    FIELD(state, F_GRAD_W) = pc->grad_w;
    FIELD(state, F_DIV_W) = pc->div_w;
}

/* Fill the cached quantities of the states v1, w already in the buffer (the
 * differences of every stencil point, ln I's at the points of G included, into
 * sten: ChainProbes.chart_derivatives reads them).  ok[i] = 1 if the state is valid
 * and its preconditioner finite, 0 if the path is not valid, 2 if its
 * preconditioner is not finite (precision too low for the finite-difference
 * steps, e.g. float32 divergence at a tiny hole). */
kernel void init_chains(__constant cell_t *scene_cell, uint n, global real_t *state, global int *bin, global int *ok, global real_t *stats,
                        global real_t *sten, STEP_PARAM_ARGS)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    const cell_t cell = *scene_cell;
    const step_params_t prm = STEP_PARAMS;
    /* the host normalised the states (core/buffers.prepare_states) */
    vec3 v1 = FIELD_V3(state, F_V1), w = FIELD_V3(state, F_W);
    path_t P = eval_path(&cell, v1, w);
    chart_t ch = chart_at(v1, w);
#if LRT_NEEDS_STENCIL
    stencil_all(&cell, n, i, &ch, sten, h, h_div, h2, 1);
#endif
    precond_t pc = stencil_precondition(sten, n, i, &prm);
    FIELD(state, F_LOGI) = P.log_i;
    store_precond(state, n, i, &pc);
    bin[i] = alpha_bin(P.cos_alpha);
    ok[i] = !P.valid ? 0 : (pc.ok ? 1 : 2);    /* 2: valid path, preconditioner not finite */
    FIELD(stats, S_SUM_DT) = RL(0.0);
    FIELD(stats, S_MIN_DT) = RL(INFINITY);
    FIELD(stats, S_MAX_GRAD) = RL(0.0);
    FIELD(stats, S_MAX_DIV) = RL(0.0);
}
