/* chain/decide.h - the proposal density and the Metropolis-Hastings decision with
 * the move (method.md 9), shared by the fused step (entry/step.cl), the split step's
 * accept kernel (chain/accept.h) and the walk kernel (entry/walk.cl).  Width-generic
 * (lib/real.h), as chain/state.h.
 */
#ifndef LRT_DECIDE_H
#define LRT_DECIDE_H

#include "chain/state.h"

/* The broken-Hastings controls (tests only, lrt_cl/core/variants.py BROKEN_TERMS): one
 * term of the ratio left out -- 1 ln det M, 2 the dt normalisation, 3 the
 * reverse proposal's drift. */
#ifndef LRT_BROKEN_TERM
#define LRT_BROKEN_TERM 0
#endif

/* ln q(X -> X(u)) in the solid-angle measure, as method.md 9 writes it (the
 * decision takes the ratio of two of them, log_proposal_ratio below; this form
 * is its reference in the tests, kernel proposal_log_q): the Gaussian
 * N(dt b, dt M^-1) in the chart of X, divided by the chart's Jacobian J(u):
 *   -(u - dt b)^T M (u - dt b) / (2 dt) + 1/2 ln det M - 2 ln(2 pi dt) - ln J(u).
 * LRT_BROKEN_TERM 1 drops 1/2 ln det M: the broken-Hastings control of method.md 13.1. */
LRT_FN real_t log_proposal_density(const real_t L[10], const real_t b[4], real_t dt, const real_t u[4])
{
    real_t r[4], y[4];
#pragma unroll
    for (int k = 0; k < 4; ++k) r[k] = u[k] - dt * b[k];
    mul_upper4(L, r, y);
    real_t lq = RL(-0.5) * sumsq4(y) / dt - RL(2.0) * fast_log(RL(2.0) * PI_R * dt) - chart_log_jacobian(u);
#if LRT_BROKEN_TERM != 1
    lq += half_log_det(L);
#endif
    return lq;
}

/* ln q(X' -> X) - ln q(X -> X'), the two proposal densities of the Hastings
 * ratio (each as log_proposal_density: (L, b, dt) of X with the forward offset
 * u, those of X' with the reverse offset ur), their logarithms merged: a
 * logarithm is the largest piece of a step's vector code (~35 operations with
 * a division), and the two densities took six, eight with ln det M; here none,
 * one with ln det M, one more where dt varies.  The charts' Jacobians cancel
 * exactly: the charts are gnomonic on the spheres of v1 and w, so |ur| = |u| on
 * each and J(ur) = J(u) (tests/test_chains.py holds the merged ratio to the two
 * densities, which each keep ln J, on far pairs).  Without LRT_ADAPTIVE, dt is
 * dt_fixed for every state and -2 ln(dt_r / dt_f) = 0. */
LRT_FN real_t log_proposal_ratio(const real_t Lf[10], const real_t bf[4], real_t dtf, const real_t u[4],
                                 const real_t Lr[10], const real_t br[4], real_t dtr, const real_t ur[4])
{
    real_t rf[4], rr[4], yf[4], yr[4];
#pragma unroll
    for (int k = 0; k < 4; ++k) {
        rf[k] = u[k] - dtf * bf[k];
        rr[k] = (LRT_BROKEN_TERM == 3) ? ur[k] : ur[k] - dtr * br[k];
    }
    mul_upper4(Lf, rf, yf);
    mul_upper4(Lr, rr, yr);
    real_t lr = RL(-0.5) * (sumsq4(yr) / dtr - sumsq4(yf) / dtf);
#if LRT_ADAPTIVE && LRT_BROKEN_TERM != 2
    lr -= RL(2.0) * fast_log(dtr / dtf);
#endif
#if LRT_PRECOND && LRT_BROKEN_TERM != 1
    lr += fast_log(diagonal_product(Lr) / diagonal_product(Lf));   /* 1/2 ln det M_r - 1/2 ln det M_f */
#endif
    return lr;
}

/* A decision: where X' is accepted, where a valid proposal was refused for a
 * value that is not finite, and a, the probability of accepting X' (the
 * expected-value histogram's weight of X', chain/state.h).  Returned by value: an
 * out-pointer forwarded through two inlined calls made Oclgrind's LLVM emit an
 * intrinsic its interpreter lacks (llvm.experimental.noalias.scope.decl). */
typedef struct {
    mask_t accept, bad;
    real_t a;
} decision_t;

/* The Metropolis-Hastings decision (or the unadjusted rule) on X' = (v1n, wn),
 * proposed from X by the chart offset u, with path log_i_new, validity `valid`
 * and preconditioner pn.  a is 0 where the decision refuses whatever the coin,
 * else min(1, alpha) from the log alpha the coin is compared with (+inf gives
 * 1; the unadjusted rule's a is 0 or 1).  Without LRT_EXPECTED nothing reads a
 * and the compiler drops it. */
LRT_FN decision_t decide(const current_t *X, const real_t u[4], vec3 v1n, vec3 wn, mask_t valid, real_t log_i_new,
                         const precond_t *pn, real_t u_acc)
{
    decision_t d;
#if LRT_HASTINGS
#if LRT_SYMMETRIC_PROPOSAL
    /* plain Metropolis: the proposal densities cancel (model/precond.h; the kernel's
     * two densities agree to rounding, tests/test_chains.py) */
    real_t log_alpha = log_i_new - X->log_i;
#else
    /* ln q(X -> X') and ln q(X' -> X), u_rev = X seen from the chart of X' */
    chart_t chn = chart_at(v1n, wn);
    real_t ur[4];
    chart_inverse(&chn, X->v1, X->w, ur);
    real_t log_alpha = log_i_new - X->log_i + log_proposal_ratio(X->L, X->b, X->dt, u, pn->L, pn->b, pn->dt, ur);
#endif
    d.bad = (!pn->ok) | IS_NAN(log_alpha);
    const mask_t open = valid & (!d.bad);
    d.a = open ? fmin(RL(1.0), fast_exp(log_alpha)) : RL(0.0);
    d.accept = open & (fast_log(u_acc) < log_alpha);
#else
    d.bad = (!pn->ok) | IS_NAN(log_i_new);
    d.accept = valid & (!d.bad);
    d.a = d.accept ? RL(1.0) : RL(0.0);
#endif
    return d;
}

/* The decision on X' and its count in the tally, and X moved to X' where
 * accepted: returns the decision (the caller stores X and the tally). */
LRT_FN decision_t decide_step(current_t *X, tally_t *t, const real_t u[4], vec3 v1n, vec3 wn, mask_t valid,
                              real_t log_i_new, const precond_t *pn, real_t u_acc)
{
    const decision_t d = decide(X, u, v1n, wn, valid, log_i_new, pn, u_acc);
    tally_decision(t, valid, d.bad, d.accept);
    move_current(X, d.accept, v1n, wn, log_i_new, pn);
    return d;
}

/* The whole end of a step of chain block i: the tally (the state the step
 * started from, the decision), the decision and the move, stored, with the
 * step's expected-value pair into ev.  bin_new is the histogram bin of X'. */
LRT_FN void decide_and_move(uint n, uint i, global scalar_t *state, global int *bin, global int *ev,
                            global uint *counts, global scalar_t *stats, current_t *X, const real_t u[4], vec3 v1n,
                            vec3 wn, mask_t valid, real_t log_i_new, index_t bin_new, const precond_t *pn,
                            real_t u_acc)
{
    real_t grad_w, div_w;
    load_drift_parts(state, n, i, &grad_w, &div_w);
    tally_t t = load_tally(n, i, counts, stats);
    tally_start(&t, valid, X->dt, grad_w, div_w);
    const decision_t d = decide_step(X, &t, u, v1n, wn, valid, log_i_new, pn, u_acc);
    store_tally(n, i, &t, counts, stats);
    store_move(state, bin, ev, n, i, X, d.accept, pn, grad_w, div_w, bin_new, d.a);
}
#endif
