/* chain/propose.h - the proposal of a step (method.md 9): X' = X(u) in the chart
 * of X, u = dt b + sqrt(dt) T xi, and the uniform of its acceptance test,
 * from the chain's counter-based random numbers (lib/rng.h).
 *
 * Width-generic (lib/real.h): the scalar mcmc_step (entry/step.cl) and the vector
 * propose_step (entry/step_split.cl) and walk_steps (entry/walk.cl) draw the same
 * numbers for a chain.
 */
#ifndef LRT_PROPOSE_H
#define LRT_PROPOSE_H

#include "chain/state.h"
#include "lib/rng.h"

/* The proposal X' = X(u), u = dt b + sqrt(dt) T xi (T xi = z with L^T z = xi),
 * and the uniform of the acceptance test: a pure function of (seed, chain, step). */
LRT_FN void draw_proposal(const current_t *X, uint seed, uint i, ulong step, real_t u[4], vec3 *v1n, vec3 *wn,
                          real_t *u_acc)
{
    /* two Philox blocks, eight words: the Box-Muller radii and the acceptance
     * uniform at full resolution (53 bits in float64: normals to 8.6 sigma), the
     * two Box-Muller angles from one word each (2^-32 of a turn in float64) */
    lanes_uint_t w0[4], w1[4];
    rng_words(seed, STREAM_CHAIN, i, step, 0, w0);
    rng_words(seed, STREAM_CHAIN, i, step, 1, w1);
    real_t xi[4], z[4];
    normal_pair(uniform_open(w0[0], w0[1]), uniform_open_word(w0[2]), &xi[0], &xi[1]);
    normal_pair(uniform_open(w1[0], w1[1]), uniform_open_word(w0[3]), &xi[2], &xi[3]);
    *u_acc = uniform_open(w1[2], w1[3]);
    real_t inv[4];
    inverse_diagonal(X->L, inv);
    solve_upper4(X->L, inv, xi, z);
    real_t sdt = sqrt(X->dt);
#pragma unroll
    for (int k = 0; k < 4; ++k) u[k] = X->dt * X->b[k] + sdt * z[k];
    chart_t ch = chart_at(X->v1, X->w);
    chart_map(&ch, u[0], u[1], u[2], u[3], v1n, wn);
}

#endif
