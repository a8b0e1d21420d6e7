/* entry/quadrature.cl - the integrand of the deterministic reference (docs/method.md 3a)
 * and its sums over the graded nodes that lrt_cl/references/quadrature.py places.
 * Float64, in LRT_WIDTH lanes (rule V4): the lanes of a work-item are nodes of one
 * alpha node, so everything of alpha is a scalar.
 *
 * A path is parametrised by its arrival direction omega3 and its hole point
 * y = (0, y_y, y_z): x2 is the hit of the ray from D along -omega3 on E2 (the
 * host gives it per alpha, with omega3 in the x-y plane by the axial
 * symmetry), omega2 = (x2 - y) / |x2 - y|, and x1 is the hit of the ray from y
 * along -omega2 on E1.  In these variables the target measure is
 *
 *   I dmu = F domega(omega3) dA(y),
 *   F = cos^g1 th1 cos^g2 th2 sqrt(cos s1 / cos g1) sqrt(cos s2 / cos g2) omega2_x / (|x1 - S|^2 |x2 - y|^2)
 *
 * (the area form of method.md 2 with dA(x1) = omega2_x |x1 - x2|^2 dA(y) / (cos g1 |x2 - y|^2) and
 * dA(x2) = r3^2 domega(omega3) / cos g2; the constant C^2 of the lobes cancels in rho).
 * Every other condition of V holds by the geometry for alpha above the cut-off
 * (rays from interior points); the lobe cosines are tested, and a node where
 * one is <= 0 contributes 0 and is counted (the integrand is not smooth there).
 */
#include "model/scene.h"
#include "lib/fastmath.h"

#if !LRT_DOUBLE
#error "quadrature.cl is float64 only"
#endif

/* per alpha node, from the host: cos alpha, sin alpha, x2 (x, y), unit inward normal n2 (x, y), omega3 . n2 */
#define ARRIVAL_FIELDS 7
typedef struct { scalar_t ca, sa, x2x, x2y, n2x, n2y, cos_g2; } arrival_t;

LRT_FN arrival_t arrival_at(global const scalar_t *geom, size_t k)
{
    global const scalar_t *p = geom + ARRIVAL_FIELDS * k;
    arrival_t r = {p[0], p[1], p[2], p[3], p[4], p[5], p[6]};
    return r;
}

/* F at the hole points (0, yy, yz) as exp(lobes) * rest: lobes = g1 ln cos th1 + g2 ln cos th2,
 * -inf where a lobe cosine is <= 0 (*outside true there), and rest the other factors. */
LRT_FN real_t arrival_integrand(const cell_t *cell, arrival_t ar, real_t yy, real_t yz, real_t *rest, mask_t *outside)
{
    const vec3 y = v3(RL(0.0), yy, yz);
    vec3 d2 = v3(RL(ar.x2x), ar.x2y - yy, -yz);
    real_t len2 = v3_norm(d2);
    vec3 om2 = v3_scale(d2, RL(1.0) / len2);
    vec3 x1 = v3_axpy(-ellipsoid_exit(y, v3_neg(om2), -SCENE_F), om2, y);
    vec3 n1 = ellipsoid_inward_gradient(x1, -SCENE_F);           /* unnormalised: used in a ratio */
    vec3 from_s = v3_sub(x1, source_point());
    real_t len1 = v3_norm(from_s);
    real_t cos_s1_over_g1 = -v3_dot(from_s, n1) / (len1 * v3_dot(om2, n1));
    /* the lobe angles from chord lengths: 1 - cos th = |u - s|^2 / 2 keeps tiny angles exact */
    vec3 e1 = v3_axpy(RL(1.0) / v3_norm(x1), x1, om2);              /* omega2 - s1, s1 = -x1 / |x1| */
    real_t on2 = om2.x * ar.n2x + om2.y * ar.n2y;
    vec3 e2 = v3(ar.ca - (om2.x - RL(2.0) * on2 * ar.n2x), ar.sa - (om2.y - RL(2.0) * on2 * ar.n2y), -om2.z);
    real_t h1 = RL(0.5) * v3_dot(e1, e1), h2 = RL(0.5) * v3_dot(e2, e2);
    *outside = (h1 >= RL(1.0)) | (h2 >= RL(1.0));
    h1 = *outside ? RL(0.0) : h1;
    h2 = *outside ? RL(0.0) : h2;
    /* equal glossiness (a build switch of the scene): one log, (1 - h1)(1 - h2) = 1 - (h1 + h2 - h1 h2) */
#if LRT_SAME_GLOSS
    real_t lobes = cell->g1 * fast_log1p(h1 * h2 - (h1 + h2));
#else
    real_t lobes = cell->g1 * fast_log1p(-h1) + cell->g2 * fast_log1p(-h2);
#endif
    *rest = sqrt(cos_s1_over_g1 * -on2 / ar.cos_g2) * om2.x / (len1 * len1 * len2 * len2);
    return *outside ? RL(-INFINITY) : lobes;
}

/* ln F at points, LRT_WIDTH consecutive points of one alpha node per work-item
 * (the width probes of the host, and the tests): points_per_alpha is a multiple of LRT_WIDTH. */
kernel void arrival_log_integrand_at(__constant cell_t *scene_cell, global const scalar_t *geom, int points_per_alpha, global const scalar_t *yy,
                                     global const scalar_t *yz, global scalar_t *log_f)
{
    size_t b = get_global_id(0);
    const cell_t cell = *scene_cell;
    arrival_t ar = arrival_at(geom, b * LRT_WIDTH / points_per_alpha);
    mask_t outside;
    real_t rest, lobes = arrival_integrand(&cell, ar, LANES_REAL(b, yy), LANES_REAL(b, yz), &rest, &outside);
    LANES_REAL(b, log_f) = lobes + fast_log(rest);
}

/* F times its weight at the nodes of LRT_WIDTH consecutive (alpha node, theta node)
 * rows of one alpha node (n_theta is a multiple of LRT_WIDTH), at one z node:
 * a row has y_y = r_a sin theta (row_y), and z on the alpha node's panels
 * (z_breaks) clipped to z_max = r_a cos theta (row_z_max; the upper half disc),
 * at the Gauss-Legendre nodes gl_x, gl_w of [0, 1].  value[(p n_z + j) n_rows + row]
 * for panel p and node j (the lanes are consecutive), and outside the same. */
kernel void quadrature_nodes(__constant cell_t *scene_cell, global const scalar_t *geom, int n_theta, global const scalar_t *row_y,
                             global const scalar_t *row_z_max, global const scalar_t *z_breaks, int z_panels,
                             global const scalar_t *gl_x, global const scalar_t *gl_w, int n_z,
                             global scalar_t *value, global scalar_t *outside)
{
    size_t b = get_global_id(0), n_blocks = get_global_size(0), pj = get_global_id(1);
    size_t p = pj / n_z, j = pj - p * n_z, k = b * LRT_WIDTH / n_theta;
    const cell_t cell = *scene_cell;
    arrival_t ar = arrival_at(geom, k);
    global const scalar_t *zb = z_breaks + (z_panels + 1) * k;
    real_t z_max = LANES_REAL(b, row_z_max);
    real_t lo = fmin(RL(zb[p]), z_max), width = fmin(RL(zb[p + 1]), z_max) - lo;
    mask_t out;
    real_t rest, lobes = arrival_integrand(&cell, ar, LANES_REAL(b, row_y), lo + width * gl_x[j], &rest, &out);
    size_t at = pj * n_blocks + b;
    LANES_REAL(at, value) = width * gl_w[j] * fast_exp(lobes) * rest;     /* a panel clipped away (width 0) adds nothing */
    LANES_REAL(at, outside) = CONVERT_REAL(MASK01((width > RL(0.0)) & out));
}

/* Per row: the sums of value and outside over the per_row (panel, node) entries. */
kernel void quadrature_row_sums(global const scalar_t *value, global const scalar_t *outside, int per_row,
                                global scalar_t *row_sum, global scalar_t *row_outside)
{
    size_t b = get_global_id(0), n_blocks = get_global_size(0);
    real_t sum = RL(0.0), count = RL(0.0);
    for (int i = 0; i < per_row; ++i) {
        sum += LANES_REAL(i * n_blocks + b, value);
        count += LANES_REAL(i * n_blocks + b, outside);
    }
    LANES_REAL(b, row_sum) = sum;
    LANES_REAL(b, row_outside) = count;
}
