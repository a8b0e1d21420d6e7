/* walk.cl - the step of the variants without a stencil (T = 1 and no drift:
 * metropolis-T1), many steps per launch.  Its proposal needs one path and no
 * preconditioner, so the whole step fits one loop-free body of vector code,
 * and a launch runs n_steps of them with the chain in registers:
 *
 *   load X, its counters and statistics                  (decide.cl)
 *   n_steps times:  draw u, map it to X'                  (propose.cl)
 *                   the path at X'                        (path.cl)
 *                   the decision; X <- X' where accepted  (decide.cl)
 *                   the bin of X into row k of bin_rows
 *   store X, its counters and statistics
 *
 * and count_groups / count_bins (step.cl) add the n_steps rows of bins to the
 * histograms afterwards.  Per step, the split step moves the state through
 * memory twice and launches three kernels; here only the bins go to memory.
 *
 * Width-generic (real.h): LRT_WIDTH = 16 on CPUs (work-item i carries chains
 * 16 i .. 16 i + 15), 1 on GPUs.  Same random numbers, same formulas as the
 * fused and split steps (draw_proposal, eval_path, decide are shared): the
 * same chains, bit for bit (tests/test_chains.py).
 */
#include "path.cl"
#include "propose.cl"

#if NEEDS_STENCIL
#error "walk.cl is the step of variants without a stencil (LRT_PRECOND = LRT_GRAD = 0)"
#endif

kernel void walk_steps(uint n, global scalar_t *state, global int *bin, global int *bin_rows,
                       global uint *counts, global scalar_t *stats, uint seed, ulong step0, uint n_steps,
                       scalar_t h, scalar_t h2, scalar_t reg, scalar_t dt_fixed, scalar_t dt_max,
                       scalar_t kappa2)
{
    uint i = get_global_id(0);
    step_params_t prm = make_params(h, h2, reg, dt_fixed, dt_max, kappa2);
    current_t X = load_current(state, n, i);
    /* T = 1 and no drift: every proposal has the same preconditioner */
    precond_t pn;
    real_t M[10];
    const real_t zero[4] = {RL(0.0), RL(0.0), RL(0.0), RL(0.0)};
    metric_identity(M);
    precond_factor(M, &pn);
    precond_finish(&pn, zero, zero, &prm);

    index_t b = LANES_INDEX(i, bin);
    count_t accepted = COUNTER(counts, C_ACCEPTED), invalid = COUNTER(counts, C_INVALID),
            not_finite = COUNTER(counts, C_NAN);
    /* S_MAX_GRAD and S_MAX_DIV stay 0: no drift */
    real_t sum_dt = FIELD(stats, S_SUM_DT), min_dt = FIELD(stats, S_MIN_DT);

    for (uint k = 0; k < n_steps; ++k) {
        real_t u[4], u_acc;
        vec3 v1n, wn;
        draw_proposal(&X, seed, i, step0 + k, u, &v1n, &wn, &u_acc);
        path_t Pn = eval_path(v1n, wn);
        mask_t bad;
        mask_t accept = decide(&X, u, v1n, wn, Pn.valid, Pn.log_i, &pn, u_acc, &bad);
        invalid += MASK_TO_COUNT(!Pn.valid);
        not_finite += MASK_TO_COUNT(Pn.valid & bad);
        accepted += MASK_TO_COUNT(accept);
        sum_dt += X.dt;                         /* statistics of the state the step started from */
        min_dt = fmin(min_dt, X.dt);
        X.v1.x = accept ? v1n.x : X.v1.x;
        X.v1.y = accept ? v1n.y : X.v1.y;
        X.v1.z = accept ? v1n.z : X.v1.z;
        X.w.x = accept ? wn.x : X.w.x;
        X.w.y = accept ? wn.y : X.w.y;
        X.w.z = accept ? wn.z : X.w.z;
        X.log_i = accept ? Pn.log_i : X.log_i;
        X.dt = accept ? pn.dt : X.dt;
        b = MASK_TO_INDEX(accept) ? alpha_bin(Pn.cos_alpha) : b;
        LANES_INDEX(i, bin_rows + (size_t)k * n) = b;
    }

    FIELD(state, F_V1) = X.v1.x;
    FIELD(state, F_V1 + 1) = X.v1.y;
    FIELD(state, F_V1 + 2) = X.v1.z;
    FIELD(state, F_W) = X.w.x;
    FIELD(state, F_W + 1) = X.w.y;
    FIELD(state, F_W + 2) = X.w.z;
    FIELD(state, F_LOGI) = X.log_i;
    FIELD(state, F_DT) = X.dt;
    LANES_INDEX(i, bin) = b;
    COUNTER(counts, C_ACCEPTED) = accepted;
    COUNTER(counts, C_INVALID) = invalid;
    COUNTER(counts, C_NAN) = not_finite;
    FIELD(stats, S_SUM_DT) = sum_dt;
    FIELD(stats, S_MIN_DT) = min_dt;
}
