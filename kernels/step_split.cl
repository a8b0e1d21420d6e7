/* step_split.cl - the Markov step of mcmc_step (step.cl) in three kernels, so
 * that the stencil paths -- 8 per proposal, 72 with the divergence term, most
 * of the work -- run in a loop-free kernel that PoCL vectorises across
 * work-items (the fused step runs scalar, docs/performance.md):
 *
 *   propose_step   (chain)                 draw u, map it to X', the path at X'
 *   stencil_paths  (chain x stencil point) constraints and ln I around X'
 *   accept_step    (chain, or 8 chains)    G, M, L, b, dt at X' from the stencil;
 *                  in accept.cl            the decision and the move
 *
 * Same random numbers, same formulas (precond_metric / precond_div_column /
 * precond_finish / decide_and_move are shared), same stencil points: the
 * chains follow the fused step (tests/test_chains.py compares them).
 */
#include "step.cl"
#include "split_layout.h"

#define PR(f) prop[(f) * n + i]

kernel void propose_step(uint n, global const real_t *state, global real_t *prop, uint seed, ulong step)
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
    PR(P_BIN) = (real_t)alpha_bin(Pn.cos_alpha);
    PR(P_VALID) = (real_t)Pn.valid;
    PR(P_UACC) = u_acc;
}

/* Launched as (n, N_STENCIL): work-item (i, s) evaluates stencil point s of the
 * proposal of chain i, in the chart of X' (invalid proposals too: no branch). */
kernel void stencil_paths(uint n, global const real_t *prop, global real_t *sten, real_t h, real_t h2)
{
    uint i = get_global_id(0);
    int s = (int)get_global_id(1);
    vec3 v1n = v3(PR(P_V1), PR(P_V1 + 1), PR(P_V1 + 2));
    vec3 wn = v3(PR(P_W), PR(P_W + 1), PR(P_W + 2));
    chart_t ch = chart_at(v1n, wn);
    /* the offset of point s, one dimension at a time from a strided table (four
     * adjacent loads would be packed by LLVM's SLP vectoriser into one 4-vector,
     * which stops PoCL's vectoriser across work-items) */
    real_t o[4];
#pragma unroll
    for (int m = 0; m < 4; ++m)
        o[m] = (real_t)STENCIL_H2[m * N_STENCIL + s] * h2 + (real_t)STENCIL_H[m * N_STENCIL + s] * h;
    vec3 v1p, wp;
    chart_map(&ch, o[0], o[1], o[2], o[3], &v1p, &wp);
    path_t P = eval_path(v1p, wp);
    /* a walking pointer: indices computed side by side are packed into an
     * integer 4-vector by SLP, which again stops the vectoriser */
    global real_t *out = sten + (size_t)s * N_SFIELDS * n + i;
#pragma unroll
    for (int f = 0; f < N_CONSTRAINTS; ++f) {
        *out = P.c[f];
        out += n;
    }
    *out = P.log_i;
}

