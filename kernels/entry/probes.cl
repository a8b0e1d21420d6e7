/* entry/probes.cl - kernels for the tests and experiments, built only for them
 * (lrt_cl.programs.chain_probes.ChainProbes): the proposal density and the merged
 * Hastings ratio for given pairs of states, from the caches init_chains filled
 * (ChainProbes.cached_states).  They call the functions the steps run.
 */
#include "chain/decide.h"

/* ln q(X -> X') for pairs of states (tests: symmetry of the T = 1 proposal, the
 * merged ratio of proposal_log_ratio, and the density against the oracle of
 * tests/oracle.py): X with its cache in the state buffer of n chains, X' row
 * i of `to` (n x 6). */
kernel void proposal_log_q(uint n, global const real_t *state, global const real_t *to, global real_t *out)
{
    uint i = get_global_id(0);
    current_t X = load_current(state, n, i);
    vec3 v1n, wn;
    state_row(to, i, &v1n, &wn);
    chart_t ch = chart_at(X.v1, X.w);
    real_t u[4];
    chart_inverse(&ch, v1n, wn, u);
    out[i] = log_proposal_density(X.L, X.b, X.dt, u);
}

/* ln q(X' -> X) - ln q(X -> X') as the decision computes it (log_proposal_ratio),
 * for pairs of states X -> X' with their caches in two state buffers (tests:
 * against two proposal_log_q). */
kernel void proposal_log_ratio(uint n, global const real_t *state, global const real_t *state_to,
                               global real_t *out)
{
    uint i = get_global_id(0);
    current_t X = load_current(state, n, i), Xn = load_current(state_to, n, i);
    chart_t ch = chart_at(X.v1, X.w), chn = chart_at(Xn.v1, Xn.w);
    real_t u[4], ur[4];
    chart_inverse(&ch, Xn.v1, Xn.w, u);
    chart_inverse(&chn, X.v1, X.w, ur);
    out[i] = log_proposal_ratio(X.L, X.b, X.dt, u, Xn.L, Xn.b, Xn.dt, ur);
}
