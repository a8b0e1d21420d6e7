/* probes.cl - kernels for the tests and experiments, built only for them
 * (lrt_cl.chains.Chains.probe_program): the proposal density and the merged
 * Hastings ratio for given pairs of states, the chart derivatives and the
 * drift's parts at given states.  They call the functions the steps run.
 */
#include "propose.cl"
#include "decide.cl"

/* The preconditioner of state i of `at` and, in its chart, the offset u of state i of `to`. */
LRT_FN precond_t precondition_and_offset(global const real_t *at, global const real_t *to, size_t i,
                                         const step_params_t *prm, real_t u[4])
{
    vec3 v1, w, v1n, wn;
    state_row(at, i, &v1, &w);
    state_row(to, i, &v1n, &wn);
    chart_t ch = chart_at(v1, w);
    chart_inverse(&ch, v1n, wn, u);
    return precondition(v1, w, prm);
}

/* ln q(X -> X') for pairs of states (tests: symmetry of the T = 1 proposal, the
 * merged ratio of proposal_log_ratio, and the density against the oracle of
 * tests/oracle.py). states: n x 6 each. */
kernel void proposal_log_q(global const real_t *from, global const real_t *to, global real_t *out,
                           real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    size_t i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    real_t u[4];
    precond_t pc = precondition_and_offset(from, to, i, &prm, u);
    out[i] = log_proposal_density(pc.L, pc.b, pc.dt, u);
}

/* ln q(X' -> X) - ln q(X -> X') as the decision computes it (log_proposal_ratio),
 * for pairs of states X -> X' (tests: against two proposal_log_q). states: n x 6 each. */
kernel void proposal_log_ratio(global const real_t *from, global const real_t *to, global real_t *out,
                               real_t h, real_t h2, real_t reg, real_t dt_fixed, real_t dt_max, real_t kappa2)
{
    size_t i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    real_t u[4], ur[4];
    precond_t pc = precondition_and_offset(from, to, i, &prm, u);
    precond_t pn = precondition_and_offset(to, from, i, &prm, ur);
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
    stencil_derivatives(&ch, 0, h, h2, Gl, gl);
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
