/* step.cl - one Markov step of many independent chains (method.md 5, 9).
 *
 *   scene.cl -> path.cl -> precond.cl -> step.cl
 *   (geometry)  (one path: V, ln I, constraints)  (G, M, L, drift, dt)  (propose, accept)
 *
 * Each work-item is one chain.  Its state and the cached quantities of that
 * state (ln I, L, b, dt) live in one structure-of-arrays buffer:
 * state[field * n + chain].  Random numbers are a pure function of
 * (seed, chain, step), so results do not depend on work-group size or on how
 * steps are grouped into launches.
 *
 * Extra switches: LRT_HASTINGS (0: the unadjusted rule, take every valid
 * proposal), LRT_DROP_DETM (the broken-Hastings control: det M terms dropped).
 */
#include "precond.cl"
#include "rng.cl"

#define F_V1 0
#define F_W 3
#define F_LOGI 6
#define F_L 7
#define F_B 17
#define F_DT 21
#define F_GRAD_W 22   /* |L^T b_grad| */
#define F_DIV_W 23    /* |L^T b_div| */
#define N_FIELDS 24

/* per-chain counters (uint) and statistics (real) */
#define C_ACCEPTED 0
#define C_INVALID 1
#define C_NAN 2
#define S_SUM_DT 0
#define S_MIN_DT 1
#define S_MAX_GRAD 2
#define S_MAX_DIV 3

#define LN_2PI RL(1.8378770664093454836)

#define ST(f) state[(f) * n + i]

/* ln q(X -> X(u)) in the solid-angle measure: the Gaussian N(dt b, dt M^-1) in
 * the chart of X, divided by the chart's Jacobian J(u):
 *   -(u - dt b)^T M (u - dt b) / (2 dt) + 1/2 ln det M - 2 ln(2 pi dt) - ln J(u).
 * LRT_DROP_DETM drops 1/2 ln det M: the broken-Hastings control of method.md 13.1. */
LRT_FN real_t log_proposal_density(const real_t L[10], const real_t b[4], real_t dt, const real_t u[4])
{
    real_t r[4], y[4];
#pragma unroll
    for (int k = 0; k < 4; ++k) r[k] = u[k] - dt * b[k];
    mul_upper4(L, r, y);
    real_t lq = RL(-0.5) * sumsq4(y) / dt - RL(2.0) * fast_log(RL(2.0) * PI_R * dt) - chart_log_jacobian(u);
#if !LRT_DROP_DETM
    lq += half_log_det(L);
#endif
    return lq;
}

LRT_FN step_params_t make_params(real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    step_params_t p;
    p.h = h; p.h2 = h2; p.reg = reg; p.dt_fixed = dt_fixed; p.dt_max = dt_max; p.kappa2 = kappa2;
    return p;
}

LRT_FN void store_precond(global real_t *state, uint n, uint i, const precond_t *pc)
{
#pragma unroll
    for (int k = 0; k < 10; ++k) ST(F_L + k) = pc->L[k];
#pragma unroll
    for (int k = 0; k < 4; ++k) ST(F_B + k) = pc->b[k];
    ST(F_DT) = pc->dt;
    ST(F_GRAD_W) = pc->grad_w;
    ST(F_DIV_W) = pc->div_w;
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
    vec3 v1 = v3(ST(F_V1), ST(F_V1 + 1), ST(F_V1 + 2));
    vec3 w = v3(ST(F_W), ST(F_W + 1), ST(F_W + 2));
    path_t P = eval_path(v1, w);
    precond_t pc = precondition(v1, w, &prm);
    ST(F_LOGI) = P.log_i;
    store_precond(state, n, i, &pc);
    bin[i] = alpha_bin(P.cos_alpha);
    ok[i] = !P.valid ? 0 : (pc.ok ? 1 : 2);    /* 2: valid path, preconditioner not finite */
    stats[S_SUM_DT * n + i] = RL(0.0);
    stats[S_MIN_DT * n + i] = INFINITY;
    stats[S_MAX_GRAD * n + i] = RL(0.0);
    stats[S_MAX_DIV * n + i] = RL(0.0);
}

/* The current state of chain i and its cache. */
typedef struct {
    vec3 v1, w;
    real_t log_i, L[10], b[4], dt;
} current_t;

LRT_FN current_t load_current(global const real_t *state, uint n, uint i)
{
    current_t X;
    X.v1 = v3(ST(F_V1), ST(F_V1 + 1), ST(F_V1 + 2));
    X.w = v3(ST(F_W), ST(F_W + 1), ST(F_W + 2));
    X.log_i = ST(F_LOGI);
#pragma unroll
    for (int k = 0; k < 10; ++k) X.L[k] = ST(F_L + k);
#pragma unroll
    for (int k = 0; k < 4; ++k) X.b[k] = ST(F_B + k);
    X.dt = ST(F_DT);
    return X;
}

/* The proposal X' = X(u), u = dt b + sqrt(dt) T xi (T xi = z with L^T z = xi),
 * and the uniform of the acceptance test: a pure function of (seed, chain, step). */
LRT_FN void draw_proposal(const current_t *X, uint seed, uint i, ulong step, real_t u[4], vec3 *v1n, vec3 *wn,
                          real_t *u_acc)
{
    real_t ua, ub, uc, ud, u_spare;
    rng_uniform2(seed, STREAM_CHAIN, i, step, 0, &ua, &ub);
    rng_uniform2(seed, STREAM_CHAIN, i, step, 1, &uc, &ud);
    rng_uniform2(seed, STREAM_CHAIN, i, step, 2, u_acc, &u_spare);
    real_t xi[4], z[4];
    normal_pair(ua, ub, &xi[0], &xi[1]);
    normal_pair(uc, ud, &xi[2], &xi[3]);
    solve_upper4(X->L, xi, z);
    real_t sdt = sqrt(X->dt);
#pragma unroll
    for (int k = 0; k < 4; ++k) u[k] = X->dt * X->b[k] + sdt * z[k];
    chart_t ch = chart_at(X->v1, X->w);
    chart_map(&ch, u[0], u[1], u[2], u[3], v1n, wn);
}

/* The decision and the move (shared by the fused and the split step): the
 * Hastings ratio (or the unadjusted rule), the counters, the statistics of
 * the state the step started from, and the next state with its cache. */
LRT_FN void decide_and_move(uint n, uint i, global real_t *state, global int *bin, global uint *counts,
                            global real_t *stats, const current_t *X, const real_t u[4], vec3 v1n, vec3 wn,
                            int valid, real_t log_i_new, real_t cos_alpha_new, const precond_t *pn,
                            real_t u_acc)
{
    const vec3 v1 = X->v1, w = X->w;
    const real_t log_i = X->log_i, dt = X->dt;
    const real_t *L = X->L, *b = X->b;
#if LRT_HASTINGS
    /* ln q(X -> X') and ln q(X' -> X), u_rev = X seen from the chart of X' */
    real_t lq_fwd = log_proposal_density(L, b, dt, u);
    chart_t chn = chart_at(v1n, wn);
    real_t ur[4];
    chart_inverse(&chn, v1, w, ur);
    real_t lq_rev = log_proposal_density(pn->L, pn->b, pn->dt, ur);
    real_t log_alpha = log_i_new - log_i + lq_rev - lq_fwd;
    int bad = (!pn->ok) | IS_NAN(log_alpha);
    int accept = valid & (!bad) & (fast_log(u_acc) < log_alpha);
#else
    int bad = (!pn->ok) | IS_NAN(log_i_new);
    int accept = valid & (!bad);
#endif
    counts[C_INVALID * n + i] += !valid;
    counts[C_NAN * n + i] += valid & bad;
    counts[C_ACCEPTED * n + i] += accept;

    /* statistics of the state the step started from */
    stats[S_SUM_DT * n + i] += dt;
    stats[S_MIN_DT * n + i] = fmin(stats[S_MIN_DT * n + i], dt);
    stats[S_MAX_GRAD * n + i] = fmax(stats[S_MAX_GRAD * n + i], ST(F_GRAD_W));
    stats[S_MAX_DIV * n + i] = fmax(stats[S_MAX_DIV * n + i], ST(F_DIV_W));

    /* the next state: selected field by field (no branch around the stores) */
    ST(F_V1) = accept ? v1n.x : v1.x; ST(F_V1 + 1) = accept ? v1n.y : v1.y; ST(F_V1 + 2) = accept ? v1n.z : v1.z;
    ST(F_W) = accept ? wn.x : w.x;    ST(F_W + 1) = accept ? wn.y : w.y;    ST(F_W + 2) = accept ? wn.z : w.z;
    ST(F_LOGI) = accept ? log_i_new : log_i;
#pragma unroll
    for (int k = 0; k < 10; ++k) ST(F_L + k) = accept ? pn->L[k] : L[k];
#pragma unroll
    for (int k = 0; k < 4; ++k) ST(F_B + k) = accept ? pn->b[k] : b[k];
    ST(F_DT) = accept ? pn->dt : dt;
    ST(F_GRAD_W) = accept ? pn->grad_w : ST(F_GRAD_W);
    ST(F_DIV_W) = accept ? pn->div_w : ST(F_DIV_W);
    int nb = alpha_bin(cos_alpha_new);
    bin[i] = accept ? nb : bin[i];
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

    /* I(X') = 0 rejects before anything else is computed at X' -- unless
     * LRT_BRANCHLESS: then every lane computes the preconditioner and the
     * decision is a select */
    int valid = Pn.valid;
    precond_t pn = precond_none();
#if !LRT_BRANCHLESS
    if (valid)
#endif
        pn = precondition(v1n, wn, &prm);
    decide_and_move(n, i, state, bin, counts, stats, &X, u, v1n, wn, valid, Pn.log_i, Pn.cos_alpha, &pn, u_acc);
}

/* Every step counts the current state: one atomic increment per chain in the
 * histogram of its group (a kernel of its own, so that the step kernel holds no
 * atomic and can be vectorised). */
kernel void count_bins(uint n, global const int *bin, global uint *hist, uint n_groups)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    atomic_inc(&hist[(i % n_groups) * LRT_NBINS + bin[i]]);
}


/* ln q(X -> X') for pairs of states (tests: symmetry of the T = 1 proposal,
 * and the Hastings ratio against the numpy twin). states: n x 6 each. */
kernel void proposal_log_q(global const real_t *from, global const real_t *to, global real_t *out,
                           real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    size_t i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    global const real_t *a = from + 6 * i;
    global const real_t *c = to + 6 * i;
    vec3 v1 = v3(a[0], a[1], a[2]), w = v3(a[3], a[4], a[5]);
    precond_t pc = precondition(v1, w, &prm);
    chart_t ch = chart_at(v1, w);
    real_t u[4];
    chart_inverse(&ch, v3(c[0], c[1], c[2]), v3(c[3], c[4], c[5]), u);
    out[i] = log_proposal_density(pc.L, pc.b, pc.dt, u);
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
    global const real_t *a = states + 6 * i;
    vec3 v1 = v3(a[0], a[1], a[2]), w = v3(a[3], a[4], a[5]);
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
    global const real_t *a = states + 6 * i;
    precond_t pc = precondition(v3(a[0], a[1], a[2]), v3(a[3], a[4], a[5]), &prm);
    out[4 * i + 0] = pc.grad_w;
    out[4 * i + 1] = pc.div_w;
    out[4 * i + 2] = pc.dt;
    out[4 * i + 3] = pc.ok ? RL(1.0) : RL(0.0);
}
