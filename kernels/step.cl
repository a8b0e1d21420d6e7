/* step.cl - one Markov step of many independent chains (method.md 5, 9).
 *
 *   scene.cl -> path.cl -> precond.cl -> decide.cl -> propose.cl -> step.cl
 *   (geometry)  (one path: V, ln I, constraints)  (G, M, L, drift, dt)
 *                                   (density, decision, move)  (draw X')  (the kernels)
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

/* Every step counts the current state of each chain in the histogram of its
 * group (chain i is in group i % n_groups), in a kernel of its own, so that the
 * step kernels hold no atomic and can be vectorised.  Two forms, the same counts:
 * count_bins, one atomic increment per chain (GPUs), and count_groups, one
 * work-item per group that owns its histogram row and needs no atomic (CPUs:
 * the atomics of count_bins cost ~4x more there, their histogram rows
 * bouncing between the cores; docs/performance.md).  bin holds `rows` rows of
 * n bins (one per step of a walk_steps launch, walk.cl; else one): count_bins
 * is launched over (n, rows) work-items. */
kernel void count_bins(uint n, global const int *bin, global uint *hist, uint n_groups)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    atomic_inc(&hist[(i % n_groups) * LRT_NBINS + bin[get_global_id(1) * n + i]]);
}

kernel void count_groups(uint n, global const int *bin, global uint *hist, uint n_groups, uint rows)
{
    uint g = get_global_id(0);
    if (g >= n_groups) return;
    global uint *row = hist + (size_t)g * LRT_NBINS;
    for (uint r = 0; r < rows; ++r) {
        global const int *step_bins = bin + (size_t)r * n;
        for (uint i = g; i < n; i += n_groups) row[step_bins[i]] += 1;
    }
}


/* ln q(X -> X') for pairs of states (tests: symmetry of the T = 1 proposal, the
 * merged ratio of proposal_log_ratio, and the density against the oracle of
 * tests/oracle.py). states: n x 6 each. */
kernel void proposal_log_q(global const real_t *from, global const real_t *to, global real_t *out,
                           real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    size_t i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    vec3 v1, w, v1n, wn;
    state_row(from, i, &v1, &w);
    state_row(to, i, &v1n, &wn);
    precond_t pc = precondition(v1, w, &prm);
    chart_t ch = chart_at(v1, w);
    real_t u[4];
    chart_inverse(&ch, v1n, wn, u);
    out[i] = log_proposal_density(pc.L, pc.b, pc.dt, u);
}

/* ln q(X' -> X) - ln q(X -> X') as the decision computes it (log_proposal_ratio),
 * for pairs of states X -> X' (tests: against two proposal_log_q). states: n x 6 each. */
kernel void proposal_log_ratio(global const real_t *from, global const real_t *to, global real_t *out,
                               real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    size_t i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    vec3 v1, w, v1n, wn;
    state_row(from, i, &v1, &w);
    state_row(to, i, &v1n, &wn);
    precond_t pc = precondition(v1, w, &prm), pn = precondition(v1n, wn, &prm);
    chart_t ch = chart_at(v1, w), chn = chart_at(v1n, wn);
    real_t u[4], ur[4];
    chart_inverse(&ch, v1n, wn, u);
    chart_inverse(&chn, v1, w, ur);
    out[i] = log_proposal_ratio(pc.L, pc.b, pc.dt, u, pn.L, pn.b, pn.dt, ur);
}

/* Constraint Jacobian and gradient of ln I_sm at u = 0 of each state's chart,
 * with step h (the finite-difference study of docs/stability.md), and the
 * drift b of the variant (with LRT_GRAD = 0, LRT_DIV = 1: the divergence term). */
kernel void chart_derivative_probe(global const real_t *states, global real_t *G, global real_t *grad,
                                   global real_t *drift,
                                   real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    size_t i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    vec3 v1, w;
    state_row(states, i, &v1, &w);
    chart_t ch = chart_at(v1, w);
    real_t Gl[N_CONSTRAINTS][4], gl[4];
    chart_derivatives(&ch, RL(0.0), RL(0.0), RL(0.0), RL(0.0), h, Gl, gl);
    for (int k = 0; k < N_CONSTRAINTS; ++k)
        for (int j = 0; j < 4; ++j) G[(N_CONSTRAINTS * i + k) * 4 + j] = Gl[k][j];
    for (int j = 0; j < 4; ++j) grad[4 * i + j] = gl[j];
    precond_t pc = precondition(v1, w, &prm);
    for (int j = 0; j < 4; ++j) drift[4 * i + j] = pc.b[j];
}

/* Diagnostics (experiments/study_divergence.py): per state, the whitened drift
 * parts |L^T b_grad|, |L^T b_div|, the chart-unit |b_div| and the time step. */
kernel void drift_probe(global const real_t *states, global real_t *out,
                        real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    size_t i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    vec3 v1, w;
    state_row(states, i, &v1, &w);
    precond_t pc = precondition(v1, w, &prm);
    out[4 * i + 0] = pc.grad_w;
    out[4 * i + 1] = pc.div_w;
    out[4 * i + 2] = pc.dt;
    out[4 * i + 3] = pc.ok ? RL(1.0) : RL(0.0);
}
