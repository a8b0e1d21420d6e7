/* step.cl - the fused step: one Markov step of many independent chains in one
 * kernel (method.md 5, 9), and init_chains, which fills the caches of the
 * starting states for every layout.
 *
 *   scene.cl -> path.cl -> stencil.h -> precond.cl -> state.h -> propose.cl -> decide.cl
 *   (geometry)  (one path: V, ln I, constraints)  (the chart stencil)  (G, M, L, drift,
 *   dt)  (X, its cache, the tally)  (draw X')  (density, decision, move) -> step.cl
 *
 * The split step (step_split.cl) and the walk (walk.cl) run the same step in
 * other schedules; hist.cl counts the bins after any of them; probes.cl holds
 * the kernels of the tests and experiments.
 *
 * Each work-item is one chain.  Its state and the cached quantities of that
 * state (ln I, L, b, dt) live in one structure-of-arrays buffer:
 * state[field * n + chain].  Random numbers are a pure function of
 * (seed, chain, step), so results do not depend on work-group size or on how
 * steps are grouped into launches.
 *
 * Extra switches: LRT_HASTINGS (0: the unadjusted rule, take every valid
 * proposal), LRT_BROKEN_TERM (the broken-Hastings controls: one term of the ratio dropped).
 */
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

/* Fill the cached quantities of the states v1, w already in the buffer.
 * ok[i] = 1 if the state is valid and its preconditioner finite, 0 if the
 * path is not valid, 2 if its preconditioner is not finite (precision too low
 * for the finite-difference steps, e.g. float32 divergence at a tiny hole). */
kernel void init_chains(uint n, global real_t *state, global int *bin, global int *ok,
                        global real_t *stats,
                        real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    /* the host normalised the states (chains.prepare_states) */
    vec3 v1 = v3(FIELD(state, F_V1), FIELD(state, F_V1 + 1), FIELD(state, F_V1 + 2));
    vec3 w = v3(FIELD(state, F_W), FIELD(state, F_W + 1), FIELD(state, F_W + 2));
    path_t P = eval_path(v1, w);
    precond_t pc = precondition(v1, w, &prm);
    FIELD(state, F_LOGI) = P.log_i;
    store_precond(state, n, i, &pc);
    bin[i] = alpha_bin(P.cos_alpha);
    ok[i] = !P.valid ? 0 : (pc.ok ? 1 : 2);    /* 2: valid path, preconditioner not finite */
    FIELD(stats, S_SUM_DT) = RL(0.0);
    FIELD(stats, S_MIN_DT) = RL(INFINITY);
    FIELD(stats, S_MAX_GRAD) = RL(0.0);
    FIELD(stats, S_MAX_DIV) = RL(0.0);
}

kernel void mcmc_step(uint n, global real_t *state, global int *bin, global uint *counts,
                      global real_t *stats, uint seed, ulong step,
                      real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    /* launched with exactly n work-items: no bounds test (a branch around
     * the stores would stop the vectoriser) */
    uint i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);

    current_t X = load_current(state, n, i);
    real_t u[4], u_acc;
    vec3 v1n, wn;
    draw_proposal(&X, seed, i, step, u, &v1n, &wn, &u_acc);
    path_t Pn = eval_path(v1n, wn);

    /* I(X') = 0 rejects before anything else is computed at X' */
    int valid = Pn.valid;
    precond_t pn = precond_none();
    if (valid) pn = precondition(v1n, wn, &prm);
    decide_and_move(n, i, state, bin, counts, stats, &X, u, v1n, wn, valid, Pn.log_i, alpha_bin(Pn.cos_alpha), &pn,
                    u_acc);
}
