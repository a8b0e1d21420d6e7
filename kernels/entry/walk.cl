/* entry/walk.cl - the step of the variants without the divergence term, many steps
 * per launch with the chains in registers: metropolis-T1 (T = 1, no drift: one
 * path and no preconditioner per step) and, with the 8-point chart stencil
 * around X' evaluated in the loop, metropolis, nodiv, vardt-T1 and nomala-T1.
 * The whole step is one body of vector code, and a launch runs n_steps of them:
 *
 *   load X, its cache and its tally                       (chain/state.h)
 *   n_steps times:  draw u, map it to X'                  (chain/propose.h)
 *                   the path at X'                        (model/path.h)
 *                   with a stencil: the 8 paths around X' into this block's
 *                   own rows of sten, G, M, L, b, dt      (chain/stencil.h)
 *                   the decision; X <- X' where accepted  (chain/decide.h)
 *                   the bin of X into row k of bin_rows, the step's
 *                   expected-value pair (chain/state.h) into row k of ev_rows
 *   store X, its cache and its tally
 *
 * and count_groups / count_bins (entry/hist.cl) add the n_steps rows of bins to the
 * histograms afterwards.  Per step, the split step moves the state through
 * memory twice, gathers the valid proposals' chains and launches three to
 * five kernels; here only the bins go to memory, and the stencil's
 * differences, written and read back by the same work-item, stay in its
 * cache.  The price: every proposal pays for its stencil, the invalid ones
 * too (the split step's early reject skips them), so the walk pays where few
 * proposals are invalid (lrt_cl/mcmc/tuning.py walk_pays chooses by the invalid rate).
 *
 * Width-generic (lib/real.h): LRT_WIDTH = W (16, 8 or 1, as lrt_cl/opencl/probe.py chose;
 * work-item i carries chains W i .. W i + W - 1).  Same random numbers, same formulas as the
 * fused and split steps (draw_proposal, eval_path, stencil_pairs,
 * stencil_precondition, decide are shared): the same chains, bit for bit
 * (tests/test_chains.py).
 */
#include "chain/stencil.h"
#include "chain/propose.h"
#include "chain/decide.h"

#if LRT_DIV
#error "walk.cl is the step of variants without the divergence term (LRT_DIV = 0)"
#endif

/* Step `step` of chain block i, in X, its whitened gradient part grad_w, its bin,
 * its expected-value pair (chain/state.h) and its tally: the proposal, its path, its
 * stencil and preconditioner where the variant has them, the decision, the
 * move.  pn_fixed: without a stencil, the one preconditioner of every proposal. */
LRT_FN void walk_step(const cell_t *cell, uint n, global scalar_t *sten, current_t *X, real_t *grad_w, index_t *bin,
                      index_t *ev, tally_t *t, uint i, uint seed, ulong step, const step_params_t *prm,
                      const precond_t *pn_fixed)
{
    real_t u[4], u_acc;
    vec3 v1n, wn;
    draw_proposal(X, seed, i, step, u, &v1n, &wn, &u_acc);
    path_t Pn = eval_path(cell, v1n, wn);
#if LRT_NEEDS_STENCIL
    /* an invalid X' too (its preconditioner means nothing: the decision refuses
     * it whatever pn is, and counts no bad value for it) */
    chart_t ch = chart_at(v1n, wn);
    stencil_pairs(cell, n, i, &ch, sten, prm->h, prm->h2, 0, LRT_GRAD);
    const precond_t pn_own = stencil_precondition(sten, n, i, prm);
    const precond_t *pn = &pn_own;
#else
    const precond_t *pn = pn_fixed;
#endif
    tally_start(t, Pn.valid, X->dt, *grad_w, RL(0.0));
    const decision_t d = decide_step(X, t, u, v1n, wn, Pn.valid, Pn.log_i, pn, u_acc);
#if LRT_GRAD
    *grad_w = d.accept ? pn->grad_w : *grad_w;
#endif
    const index_t bin_new = alpha_bin(Pn.cos_alpha);
#if LRT_EXPECTED
    *ev = expected_pair(d.accept, *bin, bin_new, d.a);
#endif
    *bin = MASK_TO_INDEX(d.accept) ? bin_new : *bin;
}

/* Launched with n / LRT_WIDTH work-items: work-item i walks chains
 * LRT_WIDTH i .. LRT_WIDTH i + LRT_WIDTH - 1. */
kernel void walk_steps(__constant cell_t *scene_cell, uint n, global scalar_t *state, global int *bin, global int *bin_rows,
                       global int *ev_rows, global uint *counts, global scalar_t *stats, global scalar_t *sten, uint seed,
                       ulong step0, uint n_steps, STEP_PARAM_ARGS)
{
    const uint i = get_global_id(0);
    const cell_t cell = *scene_cell;
    const step_params_t prm = STEP_PARAMS;
#if LRT_NEEDS_STENCIL
    const precond_t *pn_fixed = 0;
#else
    /* T = 1 and no drift: every proposal has the same preconditioner, which
     * reads no stencil */
    const precond_t pn = stencil_precondition(0, n, i, &prm);
    const precond_t *pn_fixed = &pn;
#endif

    current_t X = load_current(state, n, i);
    real_t grad_w, div_w;
    load_drift_parts(state, n, i, &grad_w, &div_w);
    index_t b = LANES_INDEX(i, bin);
    tally_t t = load_tally(n, i, counts, stats);
    for (uint k = 0; k < n_steps; ++k) {
        index_t e = 0;
        walk_step(&cell, n, sten, &X, &grad_w, &b, &e, &t, i, seed, step0 + k, &prm, pn_fixed);
        LANES_INDEX(i, bin_rows + (size_t)k * n) = b;
#if LRT_EXPECTED
        LANES_INDEX(i, ev_rows + (size_t)k * n) = e;
#endif
    }
    store_current(state, n, i, &X);
#if LRT_GRAD
    FIELD(state, F_GRAD_W) = grad_w;
#endif
    LANES_INDEX(i, bin) = b;
    store_tally(n, i, &t, counts, stats);
}
