/* walk.cl - the step of the variants without a stencil (T = 1 and no drift:
 * metropolis-T1), many steps per launch.  Its proposal needs one path and no
 * preconditioner, so the whole step fits one loop-free body of vector code,
 * and a launch runs n_steps of them with the chain in registers:
 *
 *   load X and its tally                                 (state.h)
 *   n_steps times:  draw u, map it to X'                  (propose.cl)
 *                   the path at X'                        (path.cl)
 *                   the decision; X <- X' where accepted  (decide.cl)
 *                   the bin of X into row k of bin_rows, the step's
 *                   expected-value pair (state.h) into row k of ev_rows
 *   store X and its tally
 *
 * and count_groups / count_bins (hist.cl) add the n_steps rows of bins to the
 * histograms afterwards.  Per step, the split step moves the state through
 * memory twice and launches three kernels; here only the bins go to memory.
 *
 * Width-generic (real.h): LRT_WIDTH = W (16, 8 or 1, as lrt_cl/widths.py chose;
 * work-item i carries chains W i .. W i + W - 1).  Same random numbers, same formulas as the
 * fused and split steps (draw_proposal, eval_path, decide are shared): the
 * same chains, bit for bit (tests/test_chains.py).
 */
#include "stencil.h"
#include "propose.cl"
#include "decide.cl"

#if LRT_NEEDS_STENCIL
#error "walk.cl is the step of variants without a stencil (LRT_PRECOND = LRT_GRAD = 0)"
#endif

/* Step `step` of chain block i, in X, its bin, its expected-value pair (state.h)
 * and its tally: the proposal, its path, the decision, the move. */
LRT_FN void walk_step(const cell_t *cell, current_t *X, index_t *bin, index_t *ev, tally_t *t, uint i, uint seed,
                      ulong step, const precond_t *pn)
{
    real_t u[4], u_acc;
    vec3 v1n, wn;
    draw_proposal(X, seed, i, step, u, &v1n, &wn, &u_acc);
    path_t Pn = eval_path(cell, v1n, wn);
    tally_start(t, Pn.valid, X->dt, RL(0.0), RL(0.0));   /* no drift */
    const decision_t d = decide_step(X, t, u, v1n, wn, Pn.valid, Pn.log_i, pn, u_acc);
    const index_t bin_new = alpha_bin(Pn.cos_alpha);
#if LRT_EXPECTED
    *ev = expected_pair(d.accept, *bin, bin_new, d.a);
#endif
    *bin = MASK_TO_INDEX(d.accept) ? bin_new : *bin;
}

/* Launched with n / LRT_WIDTH work-items: work-item i walks chains
 * LRT_WIDTH i .. LRT_WIDTH i + LRT_WIDTH - 1. */
kernel void walk_steps(__constant cell_t *scene_cell, uint n, global scalar_t *state, global int *bin, global int *bin_rows,
                       global int *ev_rows, global uint *counts, global scalar_t *stats, uint seed, ulong step0, uint n_steps,
                       STEP_PARAM_ARGS)
{
    const uint i = get_global_id(0);
    const cell_t cell = *scene_cell;
    const step_params_t prm = STEP_PARAMS;
    /* T = 1 and no drift: every proposal has the same preconditioner, which
     * reads no stencil */
    const precond_t pn = stencil_precondition(0, n, i, &prm);

    current_t X = load_current(state, n, i);
    index_t b = LANES_INDEX(i, bin);
    tally_t t = load_tally(n, i, counts, stats);
    for (uint k = 0; k < n_steps; ++k) {
        index_t e = 0;
        walk_step(&cell, &X, &b, &e, &t, i, seed, step0 + k, &pn);
        LANES_INDEX(i, bin_rows + (size_t)k * n) = b;
#if LRT_EXPECTED
        LANES_INDEX(i, ev_rows + (size_t)k * n) = e;
#endif
    }
    store_current(state, n, i, &X);
    LANES_INDEX(i, bin) = b;
    store_tally(n, i, &t, counts, stats);
}
