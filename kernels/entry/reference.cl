/* entry/reference.cl - the independent importance sampler of I (method.md 4).
 *
 * Sample i draws
 *   v1 from a mixture: uniform on the sphere (prob 1 - theta_frac), or uniform
 *      in the polar angle about -e_x (prob theta_frac), which puts more samples
 *      where alpha -> 180 deg and the bins' solid angles vanish;
 *   omega2 from a mixture (multiple importance sampling, one-sample balance
 *      heuristic): the cos^g1 lobe about s1 (prob 1 - hole_frac), or the ray
 *      from x1 through a uniform point of the hole (prob hole_frac).
 * Its weight I / p is in the measure mu = domega(v1) domega(omega2), the same as
 * the chains' target, so weighted samples also serve as the chains' exact start.
 * Width-generic: at LRT_WIDTH > 1 the lanes are samples W i .. W i + W - 1 of
 * block i (rule V4), with the same bits as the scalar draws of those samples.
 */
#include "model/path.h"
#include "lib/rng.h"

typedef struct {
    vec3 v1, w;
    real_t log_weight;   /* ln(I / p); -INFINITY where V = 0 */
    index_t bin;
} ref_sample_t;

/* Sample i (block i of LRT_WIDTH samples). */
LRT_FN ref_sample_t draw_reference_sample(const cell_t *cell, uint seed, ulong i, scalar_t hole_frac, scalar_t theta_frac)
{
    ref_sample_t r;
    real_t u_vstrat, u_vpol, u_vaz, u_wstrat, u_w1, u_w2;
    rng_uniform2(seed, STREAM_REFERENCE, i, 0, 0, &u_vstrat, &u_vpol);
    rng_uniform2(seed, STREAM_REFERENCE, i, 0, 1, &u_vaz, &u_wstrat);
    rng_uniform2(seed, STREAM_REFERENCE, i, 0, 2, &u_w1, &u_w2);

    /* v1 = (-cos th, sin th cos ph, sin th sin ph): polar angle th about -e_x */
    real_t cos_pol, sin_pol = sincos_turn(RL(0.5) * u_vpol, &cos_pol);
    real_t cos_th = (u_vstrat < theta_frac) ? cos_pol : RL(1.0) - RL(2.0) * u_vpol;
    real_t sin_th = (u_vstrat < theta_frac) ? sin_pol : sqrt(fmax(RL(1.0) - cos_th * cos_th, RL(0.0)));
    real_t cph, sph = sincos_turn(u_vaz, &cph);
    r.v1 = v3(-cos_th, sin_th * cph, sin_th * sph);
    real_t p_v1 = (RL(1.0) - theta_frac) / (RL(4.0) * PI_R)
                + theta_frac / (RL(2.0) * PI_R * PI_R * fmax(sin_th, RL(REAL_TINY)));

    /* x1 and the specular frame there (as in model/path.h) */
    const vec3 S = source_point();
    vec3 x1 = v3_axpy(ellipsoid_exit(S, r.v1, -SCENE_F), r.v1, S);
    vec3 s1 = v3_unit(v3_neg(x1));
    vec3 pp, qq;
    rotation_frame(s1, &pp, &qq);

    real_t cw, sw = sincos_turn(u_w2, &cw);
    /* both strategies are computed and one is selected (v3_select) */
    /* (a) aim at a uniform point of the hole */
    real_t rad = cell->ra * sqrt(u_w1);
    vec3 om2_hole = v3_unit(v3_sub(v3(RL(0.0), rad * cw, rad * sw), x1));
    vec3 w_hole = v3(v3_dot(om2_hole, s1), v3_dot(om2_hole, pp), v3_dot(om2_hole, qq));
    /* (b) the cos^g1 lobe about the specular direction */
    real_t log_w0 = fast_log(u_w1) / (cell->g1 + RL(1.0));
    real_t sin_t = sqrt(-fast_expm1(RL(2.0) * log_w0));
    vec3 w_lobe = v3(fast_exp(log_w0), sin_t * cw, sin_t * sw);
    mask_t hole = u_wstrat < hole_frac;
    r.w = v3_select(hole, w_hole, w_lobe);
    vec3 om2 = v3_comb(r.w.x, s1, r.w.y, pp, r.w.z, qq);

    path_t P = eval_path(cell, r.v1, r.w);
    r.bin = alpha_bin(P.cos_alpha);

    /* mixture density of omega2 (solid angle), evaluated for valid paths only */
    real_t wperp2 = (r.w.y * r.w.y + r.w.z * r.w.z) / v3_dot(r.w, r.w);
    real_t p_lobe = fast_exp(cell->log_lobe_norm1 + RL(0.5) * cell->g1 * fast_log1p(-fmin(wperp2, RL(1.0) - RL(REAL_TINY))));
    /* hole: pdf = |x_a - x1|^2 / (pi r_a^2 cos) with |x_a - x1| = -x1_x / om2_x, cos = om2_x */
    real_t p_hole = x1.x * x1.x / (PI_R * cell->ra * cell->ra * om2.x * om2.x * om2.x);
    real_t p_w = (RL(1.0) - hole_frac) * p_lobe + hole_frac * p_hole;

    real_t log_weight = P.log_i - fast_log(p_v1 * p_w);
    r.log_weight = (P.valid && IS_FINITE(log_weight)) ? log_weight : RL(-INFINITY);
    return r;
}

/* Weights and bins of samples offset .. offset + n - 1 (offset a multiple of LRT_WIDTH). */
kernel void reference_weights(__constant cell_t *scene_cell, uint seed, ulong offset, scalar_t hole_frac, scalar_t theta_frac,
                              global scalar_t *weight, global int *bin)
{
    size_t g = get_global_id(0);
    const cell_t cell = *scene_cell;
    ref_sample_t r = draw_reference_sample(&cell, seed, offset / LRT_WIDTH + g, hole_frac, theta_frac);
    LANES_REAL(g, weight) = fast_exp(r.log_weight);
    LANES_INDEX(g, bin) = r.bin;
}

/* Per work-item, the sums of per_item consecutive weights (of n) by bin, accumulated in
 * acc_t (double where the device has it, whatever the precision of the
 * weights): partial[item * LRT_NBINS + bin], and the count of valid samples.  A loop, so scalar code; the
 * sampler above stays vector code. */
#if LRT_ACC_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double acc_t;
#else
typedef float acc_t;
#endif
kernel void reference_bin_sums(global const scalar_t *weight, global const int *bin, int n, int per_item,
                               global acc_t *partial, global uint *valid)
{
    size_t item = get_global_id(0);
    acc_t sums[LRT_NBINS];
    for (int b = 0; b < LRT_NBINS; ++b) sums[b] = 0;
    global const scalar_t *w = weight + item * per_item;
    global const int *k = bin + item * per_item;
    uint n_valid = 0;
    int run = min(per_item, n - (int)item * per_item);
    for (int i = 0; i < run; ++i) {
        sums[k[i]] += w[i];
        n_valid += w[i] > 0;
    }
    valid[item] = n_valid;
    global acc_t *out = partial + item * LRT_NBINS;
    for (int b = 0; b < LRT_NBINS; ++b) out[b] = sums[b];
}

#if LRT_WIDTH == 1
/* States and log-weights of chosen sample indices (the starts: ReferenceSampler.states_at). */
kernel void reference_states_at(__constant cell_t *scene_cell, uint seed, global const ulong *index, scalar_t hole_frac, scalar_t theta_frac,
                                global real_t *states, global real_t *log_weight)
{
    size_t g = get_global_id(0);
    const cell_t cell = *scene_cell;
    ref_sample_t r = draw_reference_sample(&cell, seed, index[g], hole_frac, theta_frac);
    global real_t *s = states + 6 * g;
    s[0] = r.v1.x; s[1] = r.v1.y; s[2] = r.v1.z;
    s[3] = r.w.x;  s[4] = r.w.y;  s[5] = r.w.z;
    log_weight[g] = r.log_weight;
}
#endif
