/* step.cl - the fused step: one Markov step of many independent chains in one
 * kernel (method.md 5, 9), and init_chains, which fills the caches of the
 * starting states for every layout.
 *
 *   scene.cl -> path.cl -> precond.cl -> stencil.h -> state.h -> propose.cl -> decide.cl
 *   (geometry)  (one path: V, ln I, constraints)  (L, drift, dt from G's rows)
 *   (the chart stencil, G, M)  (X, its cache, the tally)  (draw X')
 *   (density, decision, move) -> step.cl
 *
 * The split step (step_split.cl) and the walk (walk.cl) run the same step in
 * other schedules; hist.cl counts the bins after any of them; probes.cl holds
 * the kernels of the tests and experiments.
 *
 * Each work-item is one chain.  Its state and the cached quantities of that
 * state (ln I, L, b, dt) live in one structure-of-arrays buffer:
 * state[field * n + chain]; its stencil's differences in the scratch sten
 * (stencil.h), as in the split step.  Random numbers are a pure function of
 * (seed, chain, step), so results do not depend on work-group size or on how
 * steps are grouped into launches.
 *
 * Extra switches: LRT_HASTINGS (0: the unadjusted rule, take every valid
 * proposal), LRT_BROKEN_TERM (the broken-Hastings controls: one term of the ratio dropped).
 */
#include "stencil.h"
#include "propose.cl"
#include "decide.cl"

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
 * sten: Chains.chart_derivatives reads them).  ok[i] = 1 if the state is valid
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
    /* the host normalised the states (chains.prepare_states) */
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

#if !LRT_DIV_F64
/* (with LRT_DIV_F64 a step takes the float64 program's stencil kernel between
 * its proposal and its decision: the split step alone) */
kernel void mcmc_step(__constant cell_t *scene_cell, uint n, global real_t *state, global int *bin, global int *ev,
                      global uint *counts, global real_t *stats,
                      global real_t *sten, uint seed, ulong step,
                      STEP_PARAM_ARGS)
{
    /* launched with exactly n work-items: no bounds test (a branch around
     * the stores would stop the vectoriser) */
    uint i = get_global_id(0);
    const cell_t cell = *scene_cell;
    const step_params_t prm = STEP_PARAMS;

    current_t X = load_current(state, n, i);
    real_t u[4], u_acc;
    vec3 v1n, wn;
    draw_proposal(&X, seed, i, step, u, &v1n, &wn, &u_acc);
    path_t Pn = eval_path(&cell, v1n, wn);
#if LRT_NEEDS_STENCIL
    /* I(X') = 0 rejects before the stencil at X' is evaluated: the decision
     * refuses an invalid X' whatever its preconditioner (here zeros, ok = 0) */
    precond_t pn = {{RL(0.0)}};
    if (Pn.valid) {
        chart_t ch = chart_at(v1n, wn);
        stencil_all(&cell, n, i, &ch, sten, h, h_div, h2, LRT_GRAD);
        pn = stencil_precondition(sten, n, i, &prm);
    }
#else
    const precond_t pn = stencil_precondition(sten, n, i, &prm);
#endif
    decide_and_move(n, i, state, bin, ev, counts, stats, &X, u, v1n, wn, Pn.valid, Pn.log_i, alpha_bin(Pn.cos_alpha),
                    &pn, u_acc);
}
#endif
