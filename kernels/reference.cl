/* reference.cl - the independent importance sampler of I (method.md 4).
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
 */
#include "path.cl"
#include "rng.cl"

#define LOBE_LOG_NORM RL(LRT_LOG_LOBE_NORM1)    /* ln((g1 + 1) / (2 pi)) */

inline real_t log_add(real_t a, real_t b)
{
    real_t m = fmax(a, b);
    if (!isfinite(m)) return m;
    return m + log(exp(a - m) + exp(b - m));
}

typedef struct {
    real3 v1, w;
    real_t log_weight;   /* ln(I / p); -INFINITY where V = 0 */
    int bin;
} ref_sample_t;

inline ref_sample_t draw_reference_sample(uint seed, ulong i, real_t hole_frac, real_t theta_frac)
{
    ref_sample_t r;
    uint4 a = rng_words(seed, STREAM_REFERENCE, i, 0, 0);
    uint4 b = rng_words(seed, STREAM_REFERENCE, i, 0, 1);
    uint4 c = rng_words(seed, STREAM_REFERENCE, i, 0, 2);
    real_t u_vstrat = uniform_open(a.x, a.y), u_vpol = uniform_open(a.z, a.w);
    real_t u_vaz = uniform_open(b.x, b.y), u_wstrat = uniform_open(b.z, b.w);
    real_t u_w1 = uniform_open(c.x, c.y), u_w2 = uniform_open(c.z, c.w);

    /* v1 = (-cos th, sin th cos ph, sin th sin ph): polar angle th about -e_x */
    real_t cos_th = (u_vstrat < theta_frac) ? cos(PI_R * u_vpol) : RL(1.0) - RL(2.0) * u_vpol;
    real_t sin_th = sqrt(fmax(RL(1.0) - cos_th * cos_th, RL(0.0)));
    real_t cph, sph = sincos(RL(2.0) * PI_R * u_vaz, &cph);
    r.v1 = (real3)(-cos_th, sin_th * cph, sin_th * sph);
    real_t log_p_v1 = log((RL(1.0) - theta_frac) / (RL(4.0) * PI_R)
                          + theta_frac / (RL(2.0) * PI_R * PI_R * fmax(sin_th, RL(REAL_TINY))));

    /* x1 and the specular frame there (as in path.cl) */
    const real3 S = source_point();
    real3 x1 = S + ellipsoid_exit(S, r.v1, -SCENE_F) * r.v1;
    real3 s1 = unit3(-x1);
    real3 pp, qq;
    rotation_frame(s1, &pp, &qq);

    real_t cw, sw = sincos(RL(2.0) * PI_R * u_w2, &cw);
    real3 om2;
    if (u_wstrat < hole_frac) {          /* aim at a uniform point of the hole */
        real_t rad = SCENE_RA * sqrt(u_w1);
        real3 xh = (real3)(RL(0.0), rad * cw, rad * sw);
        om2 = unit3(xh - x1);
        r.w = (real3)(dot3(om2, s1), dot3(om2, pp), dot3(om2, qq));
    } else {                             /* cos^g1 lobe about the specular direction */
        real_t log_w0 = log(u_w1) / (RL(LRT_G1) + RL(1.0));
        real_t sin_t = sqrt(-expm1(RL(2.0) * log_w0));
        r.w = (real3)(exp(log_w0), sin_t * cw, sin_t * sw);
        om2 = r.w.x * s1 + r.w.y * pp + r.w.z * qq;
    }

    path_t P = eval_path(r.v1, r.w);
    r.bin = alpha_bin(P.cos_alpha);

    /* mixture density of omega2 (solid angle) */
    real_t wperp2 = (r.w.y * r.w.y + r.w.z * r.w.z) / dot3(r.w, r.w);
    real_t log_p_lobe = (r.w.x > RL(0.0))
        ? LOBE_LOG_NORM + RL(0.5) * RL(LRT_G1) * log1p(-fmin(wperp2, RL(1.0) - RL(REAL_TINY)))
        : -INFINITY;
    /* hole: pdf = |x_a - x1|^2 / (pi r_a^2 cos) with |x_a - x1| = -x1_x / om2_x, cos = om2_x;
     * only valid paths (x_a in the hole) are ever weighted */
    real_t log_p_hole = log(x1.x * x1.x / (PI_R * SCENE_RA * SCENE_RA)) - RL(3.0) * log(om2.x);
    real_t log_p_w = log_add(log(RL(1.0) - hole_frac) + log_p_lobe,
                             (hole_frac > RL(0.0)) ? log(hole_frac) + log_p_hole : -INFINITY);

    r.log_weight = P.valid ? P.log_i - log_p_v1 - log_p_w : -INFINITY;
    if (!isfinite(r.log_weight)) r.log_weight = -INFINITY;
    return r;
}

/* Weights and bins of samples offset .. offset + n - 1, for histograms. */
kernel void reference_weights(uint seed, ulong offset, real_t hole_frac, real_t theta_frac,
                              global real_t *weight, global int *bin)
{
    size_t g = get_global_id(0);
    ref_sample_t r = draw_reference_sample(seed, offset + g, hole_frac, theta_frac);
    weight[g] = exp(r.log_weight);
    bin[g] = r.bin;
}

/* States and log-weights, for sampling-importance-resampling starts. */
kernel void reference_states(uint seed, ulong offset, real_t hole_frac, real_t theta_frac,
                             global real_t *states, global real_t *log_weight)
{
    size_t g = get_global_id(0);
    ref_sample_t r = draw_reference_sample(seed, offset + g, hole_frac, theta_frac);
    global real_t *s = states + 6 * g;
    s[0] = r.v1.x; s[1] = r.v1.y; s[2] = r.v1.z;
    s[3] = r.w.x;  s[4] = r.w.y;  s[5] = r.w.z;
    log_weight[g] = r.log_weight;
}
