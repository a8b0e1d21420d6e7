/* entry/step_split.cl - the Markov step of mcmc_step (entry/step.cl) in kernels of their
 * own, so that the stencil paths -- 8 per proposal, 72 with the divergence
 * term, most of the work -- run as vector code of 16 chains per work-item (the
 * fused step runs scalar, docs/performance.md), and so that only the valid
 * proposals pay for them (the early reject of method.md 9):
 *
 *   propose_step   (block of 16 chains)    draw u, map it to X', the path at X'
 *                  below (chain/propose.h, model/path.h)
 *   tally_starts   (block of 16 chains)    the step's start and validity in
 *                  below                   each chain's tally
 *   compact_valid  (one work-group)        list the chains whose X' is valid
 *                  in chain/compact.h
 *   stencil_paths  (block of 16 valid      constraints (and ln I where the
 *                   proposals x 8 points)  gradient needs it) around X'
 *                  in chain/stencil_kernels.h
 *   accept_proposals (block of 16 valid    G, M, L, b, dt at X' from the stencil,
 *                  proposals)              the decision and the move
 *                  in chain/accept.h
 *
 * A variant without a stencil runs only propose_step and accept_step (block of
 * 16 chains: the decision and the move).  All are
 * width-generic vector code (lib/real.h: LRT_WIDTH, 16, 8 or 1 as lrt_cl/opencl/probe.py chose), one
 * program (vectoriser rule V4, docs/performance.md).
 *
 * Same random numbers, same stencil, same formulas as the fused step
 * (draw_proposal, stencil_pairs, stencil_precondition, decide_step are
 * shared): the same chains (tests/test_chains.py compares them).
 *
 * The proposal's scratch buffer, structure of arrays over the n chains:
 * prop[field * n + chain], the fields P_* (N_PROPOSAL_FIELDS) generated into the
 * build's header from lrt_cl/core/buffers.py; the stencil's is chain/stencil.h's, at the
 * compact positions (chain/compact.h).
 */
#include "chain/propose.h"
#include "chain/stencil_kernels.h"
#include "chain/accept.h"

/* The first kernel: the proposal of chain (block) i and its path, into prop.
 * Launched with n / LRT_WIDTH work-items. */
kernel void propose_step(__constant cell_t *scene_cell, uint n, global const scalar_t *state, global scalar_t *prop, uint seed, ulong step)
{
    uint i = get_global_id(0);
    const cell_t cell = *scene_cell;
    current_t X = load_current(state, n, i);
    real_t u[4], u_acc;
    vec3 v1n, wn;
    draw_proposal(&X, seed, i, step, u, &v1n, &wn, &u_acc);
    path_t Pn = eval_path(&cell, v1n, wn);
    STORE_FIELD_V3(prop, P_V1, v1n);
    STORE_FIELD_V3(prop, P_W, wn);
#pragma unroll
    for (int k = 0; k < 4; ++k) FIELD(prop, P_U + k) = u[k];
    FIELD(prop, P_LOGI) = Pn.log_i;
    FIELD(prop, P_BIN) = CONVERT_REAL(alpha_bin(Pn.cos_alpha));
    FIELD(prop, P_VALID) = Pn.valid ? RL(1.0) : RL(0.0);
    FIELD(prop, P_UACC) = u_acc;
}

#if LRT_NEEDS_STENCIL
/* The start of the step of every chain (block) i in its tally, from its
 * proposal's validity, and its expected-value pair as a refused proposal's
 * (weight 0: chain/state.h): accept_proposals sees only the valid proposals and
 * overwrites theirs.  Launched with n / LRT_WIDTH work-items. */
kernel void tally_starts(uint n, global const scalar_t *state, global const scalar_t *prop, global int *ev,
                         global uint *counts, global scalar_t *stats)
{
    uint i = get_global_id(0);
    real_t grad_w, div_w;
    load_drift_parts(state, n, i, &grad_w, &div_w);
    tally_t t = load_tally(n, i, counts, stats);
    tally_start(&t, FIELD(prop, P_VALID) != RL(0.0), FIELD(state, F_DT), grad_w, div_w);
    store_tally(n, i, &t, counts, stats);
#if LRT_EXPECTED
    LANES_INDEX(i, ev) = (index_t)0;
#endif
}
#endif
