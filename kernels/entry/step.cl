/* entry/step.cl - the fused step: one Markov step of many independent chains in one
 * kernel (method.md 5, 9).  init_chains (init.cl), built by every layout,
 * fills the caches of the starting states.
 *
 *   model/scene.h -> model/path.h -> model/precond.h -> chain/stencil.h -> chain/state.h -> chain/propose.h -> chain/decide.h
 *   (geometry)  (one path: V, ln I, constraints)  (L, drift, dt from G's rows)
 *   (the chart stencil, G, M)  (X, its cache, the tally)  (draw X')
 *   (density, decision, move) -> entry/step.cl
 *
 * The split step (entry/step_split.cl) and the walk (entry/walk.cl) run the same step in
 * other schedules; entry/hist.cl counts the bins after any of them; entry/probes.cl holds
 * the kernels of the tests and experiments.
 *
 * Each work-item is one chain.  Its state and the cached quantities of that
 * state (ln I, L, b, dt) live in one structure-of-arrays buffer:
 * state[field * n + chain]; its stencil's differences in the scratch sten
 * (chain/stencil.h), as in the split step.  Random numbers are a pure function of
 * (seed, chain, step), so results do not depend on work-group size or on how
 * steps are grouped into launches.
 *
 * Extra switches: LRT_HASTINGS (0: the unadjusted rule, take every valid
 * proposal), LRT_BROKEN_TERM (the broken-Hastings controls: one term of the ratio dropped).
 */
#include "chain/stencil.h"
#include "chain/propose.h"
#include "chain/decide.h"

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
