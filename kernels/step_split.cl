/* step_split.cl - the Markov step of mcmc_step (step.cl) in three kernels, so
 * that the stencil paths -- 8 per proposal, 72 with the divergence term, most
 * of the work -- run in a loop-free kernel that PoCL vectorises across
 * work-items (the fused step runs scalar, docs/performance.md):
 *
 *   propose_step   (block of 16 chains)    draw u, map it to X', the path at X'
 *                  below (propose.cl, path.cl)
 *   stencil_paths  (block of 16 chains     constraints (and ln I where the
 *                   x 8 stencil points)    gradient needs it) around X'
 *                  in stencil.cl
 *   accept_step    (block of 16 chains)    G, M, L, b, dt at X' from the stencil;
 *                  in accept.cl            the decision and the move
 *
 * All three are width-generic vector code (real.h: LRT_WIDTH; 16 on CPUs, 1
 * on GPUs), one program (vectoriser rule V4, docs/performance.md).
 *
 * Same random numbers, same formulas (precond_metric / precond_div_column /
 * precond_finish / decide_and_move are shared), same stencil points: the
 * chains follow the fused step (tests/test_chains.py compares them).
 */
#include "propose.cl"
#include "stencil.cl"
#include "accept.cl"

/* The first kernel: the proposal of chain (block) i and its path, into the
 * scratch prop[field * n + i] (split_layout.h).  Launched with n / LRT_WIDTH
 * work-items. */
kernel void propose_step(uint n, global const scalar_t *state, global scalar_t *prop, uint seed, ulong step)
{
    uint i = get_global_id(0);
    current_t X = load_current(state, n, i);
    real_t u[4], u_acc;
    vec3 v1n, wn;
    draw_proposal(&X, seed, i, step, u, &v1n, &wn, &u_acc);
    path_t Pn = eval_path(v1n, wn);
    PR(P_V1) = v1n.x; PR(P_V1 + 1) = v1n.y; PR(P_V1 + 2) = v1n.z;
    PR(P_W) = wn.x;   PR(P_W + 1) = wn.y;   PR(P_W + 2) = wn.z;
#pragma unroll
    for (int k = 0; k < 4; ++k) PR(P_U + k) = u[k];
    PR(P_LOGI) = Pn.log_i;
    PR(P_BIN) = CONVERT_REAL(alpha_bin(Pn.cos_alpha));
    PR(P_VALID) = Pn.valid ? RL(1.0) : RL(0.0);
    PR(P_UACC) = u_acc;
}
