/* step_split.cl - the Markov step of mcmc_step (step.cl) in three kernels, so
 * that the stencil paths -- 8 per proposal, 72 with the divergence term, most
 * of the work -- run in a loop-free kernel that PoCL vectorises across
 * work-items (the fused step runs scalar, docs/performance.md):
 *
 *   propose_step   (chain)                draw u, map it to X', the path at X'
 *   stencil_paths  (chain x stencil point) constraints and ln I around X'
 *   accept_step    (chain)                G, M, L, b, dt at X' from the stencil;
 *                                         the decision and the move
 *
 * Same random numbers, same formulas (precond_metric / precond_div_column /
 * precond_finish / decide_and_move are shared), same stencil points: the
 * chains follow the fused step (tests/test_chains.py compares them).
 */
#include "step.cl"

/* the proposal of chain i: prop[field * n + i] */
#define P_V1 0
#define P_W 3
#define P_U 6
#define P_LOGI 10
#define P_COSA 11
#define P_VALID 12
#define P_UACC 13
#define N_PFIELDS 14
#define PR(f) prop[(f) * n + i]

/* stencil points: s < 8 -> u = +-h e_j around 0 (j = s / 2, sign by s % 2);
 * s >= 8 -> around u0 = sgn h2 e_k, block (s - 8) / 8 = 2 k + (sgn > 0) */
#if LRT_DIV
#define N_STENCIL 72
#else
#define N_STENCIL 8
#endif
/* multiples of h2 and h of each stencil point, dimension-major: [m * N_STENCIL + s] */
#define STENCIL_ROW(m) \
    /* s < 8: +-h e_j */ \
    (m == 0 ? 1 : 0), (m == 0 ? -1 : 0), (m == 1 ? 1 : 0), (m == 1 ? -1 : 0), \
    (m == 2 ? 1 : 0), (m == 2 ? -1 : 0), (m == 3 ? 1 : 0), (m == 3 ? -1 : 0)
__constant char STENCIL_H[4 * N_STENCIL] = {
#if LRT_DIV
#define H_ROW(m) STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), \
                 STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m), STENCIL_ROW(m)
#else
#define H_ROW(m) STENCIL_ROW(m)
#endif
    H_ROW(0), H_ROW(1), H_ROW(2), H_ROW(3)
};
/* block b = 2 k + (sgn > 0) of 8 points around sgn h2 e_k */
#define BLOCK(m, b) ((b) / 2 == (m) ? ((b) % 2 ? 1 : -1) : 0)
#define B8(m, b) BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b), BLOCK(m, b)
#if LRT_DIV
#define H2_ROW(m) 0, 0, 0, 0, 0, 0, 0, 0, B8(m, 0), B8(m, 1), B8(m, 2), B8(m, 3), B8(m, 4), B8(m, 5), B8(m, 6), B8(m, 7)
#else
#define H2_ROW(m) 0, 0, 0, 0, 0, 0, 0, 0
#endif
__constant char STENCIL_H2[4 * N_STENCIL] = {H2_ROW(0), H2_ROW(1), H2_ROW(2), H2_ROW(3)};

#define N_SFIELDS (N_CONSTRAINTS + 1)     /* the constraints, then ln I */
#define SR(s, f) sten[((s) * N_SFIELDS + (f)) * n + i]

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
    PR(P_COSA) = Pn.cos_alpha;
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

/* G and grad ln I by central differences from stencil points base .. base + 7
 * (the arithmetic of chart_derivatives in precond.cl) */
LRT_FN void stencil_derivatives(global const real_t *sten, uint n, uint i, int base, real_t h,
                                real_t G[N_CONSTRAINTS][4], real_t grad[4])
{
    const real_t inv2h = RL(0.5) / h;
#pragma unroll
    for (int j = 0; j < 4; ++j) {
        int sp = base + 2 * j, sm = sp + 1;
#pragma unroll
        for (int f = 0; f < N_CONSTRAINTS; ++f) G[f][j] = (SR(sp, f) - SR(sm, f)) * inv2h;
        grad[j] = (SR(sp, N_CONSTRAINTS) - SR(sm, N_CONSTRAINTS)) * inv2h;
    }
}

kernel void accept_step(uint n, global real_t *state, global int *bin, global uint *counts,
                        global real_t *stats, global const real_t *prop, global const real_t *sten,
                        real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    uint i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    current_t X = load_current(state, n, i);
    vec3 v1n = v3(PR(P_V1), PR(P_V1 + 1), PR(P_V1 + 2));
    vec3 wn = v3(PR(P_W), PR(P_W + 1), PR(P_W + 2));
    real_t u[4];
#pragma unroll
    for (int k = 0; k < 4; ++k) u[k] = PR(P_U + k);
    int valid = PR(P_VALID) != RL(0.0);
    precond_t pn;
#if NEEDS_STENCIL
    real_t G[N_CONSTRAINTS][4], grad[4];
    stencil_derivatives(sten, n, i, 0, h, G, grad);
    precond_metric(G, reg, &pn);
    real_t b_div[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
#if LRT_DIV
    const real_t inv2h2 = RL(0.5) / h2;
#pragma unroll
    for (int blk = 0; blk < 8; ++blk) {        /* k = blk / 2, sgn = -1 then +1: the fused order */
        real_t Gs[N_CONSTRAINTS][4], gs[4];
        stencil_derivatives(sten, n, i, 8 + 8 * blk, h, Gs, gs);
        precond_div_column(Gs, reg, blk >> 1, (blk & 1) ? inv2h2 : -inv2h2, b_div, &pn.ok);
    }
#endif
    precond_finish(&pn, grad, b_div, &prm);
#else
    pn = precondition(v1n, wn, &prm);          /* T = 1, no drift: nothing to difference */
#endif
    decide_and_move(n, i, state, bin, counts, stats, &X, u, v1n, wn, valid, PR(P_LOGI), PR(P_COSA), &pn,
                    PR(P_UACC));
}
