/* model/path.h - one light path S -> x1 (E1) -> x_a (hole) -> x2 (E2) -> D,
 * evaluated from its state X = (v1, w) (method.md 2, 3, 6).
 *
 * Gives: the visibility V(X); the smooth log-contribution ln I_sm, finite
 * wherever the geometry exists (the aperture indicator is never part of it,
 * so finite differences may straddle the hole rim); the scaled constraints c
 * that build the preconditioner; and cos(alpha) = omega3_x for the histogram.
 * Width-generic (lib/real.h: LRT_WIDTH).
 */
#ifndef LRT_PATH_H
#define LRT_PATH_H

#include "model/scene.h"
#include "model/chart.h"
#include "lib/fastmath.h"

/* N_CONSTRAINTS (generated from lrt_cl/core/buffers.py): the vector form's 7 components
 * (method.md 6), or with LRT_SCALAR_CONSTRAINTS the preprint's 4 scalar lobe angles
 * and hole offsets (a cone point at 0). */

/* The cell's tolerances (cell_t): lobe_tol1, lobe_tol2 = 6 / sqrt(g); the
 * constraints are scaled by multiplying with their reciprocals (inv_*): a
 * division costs ~16 multiplications here. */

typedef struct {
    mask_t valid;             /* V(X) */
    real_t log_i;             /* ln I_sm (no C factors, no 1/4pi) */
    real_t cos_alpha;         /* omega3_x */
    real_t c[N_CONSTRAINTS];  /* constraints scaled by their tolerances */
} path_t;

/* The path of X = (v1, w) whose first direction v1 has length len_v1: any
 * length (its geometry does not depend on it), so that callers need not
 * normalise v1: square roots and divisions are the costly part of a path
 * here (its constraints take 2 square roots and 3 divisions given |v1|, ln I
 * 5 more divisions). */
LRT_FN path_t eval_path_scaled(const cell_t *cell, vec3 v1, real_t len_v1, vec3 w)
{
    path_t P;
    const vec3 S = source_point();
    const vec3 D = detector_point();

    /* segment 1: S -> x1 on E1 (centre -f), x1 must lie on the existing part x <= 0.
     * S and A = 0 are E1's foci, |x1 - S| + |x1 - A| = 2a: from the focus the
     * distance is b^2 / (a - f cos theta), so x1 = S + t1 v1 with t1 = b^2 / den,
     * den = a |v1| - f v1.x > 0, and |x1| = l1 = 2a - t1 |v1|.  The path is built
     * from den x1 and den l1 (x1s, l1s: no division), each later quantity up to a
     * positive factor where only its direction or sign matters, and the scales are
     * divided out where a unit vector is needed (divisions and square roots are
     * the costly part of a path; this one takes 3 divisions and 2 square roots) */
    const real_t den = SCENE_A * len_v1 - SCENE_F * v1.x;
    const vec3 x1s = v3_axpy(SCENE_B2, v1, v3_scale(S, den));
    const real_t l1s = RL(2.0) * SCENE_A * den - SCENE_B2 * len_v1;
    const vec3 n1 = ellipsoid_inward_gradient(x1s, -SCENE_F * den);   /* den n(x1): E1's centre -f, scaled */
    /* focal property: the specular ray goes through A, s1 = -x1 / l1.  omega2 =
     * w.x s1 + w.y p' + w.z q' in s1's frame (rotation_frame, 1 / (1 + s1.x) = l1 / (l1 - x1.x)),
     * times Ds = den^2 l1 (l1 - x1.x) > 0: a polynomial of x1s and l1s */
    const real_t ms = l1s - x1s.x;
    const real_t Ds = l1s * ms;
    const real_t yz = x1s.y * x1s.z;
    const vec3 om2 = v3(ms * (w.y * x1s.y + w.z * x1s.z - w.x * x1s.x),
                        w.y * (Ds - x1s.y * x1s.y) - ms * w.x * x1s.y - w.z * yz,
                        w.z * (Ds - x1s.z * x1s.z) - ms * w.x * x1s.z - w.y * yz);   /* Ds omega2 */

    /* segment 2 crosses the diaphragm x = 0 at x_a = x1 - (x1.x / om2.x) om2, then exits E2
     * (centre +f) at x2; ellipsoid_exit takes a direction of any length */
    const real_t ia = RL(1.0) / (den * om2.x);
    vec3 xa = v3_scale(v3_sub(v3_scale(x1s, om2.x), v3_scale(om2, x1s.x)), ia);
    real_t t2 = ellipsoid_exit(xa, om2, SCENE_F);
    vec3 x2 = v3_axpy(t2, om2, xa);
    vec3 n2 = ellipsoid_inward_gradient(x2, SCENE_F);
    vec3 to_d = v3_sub(D, x2);
    real_t r3 = v3_norm(to_d);
    /* one division for 1 / r3 (omega3), 1 / |n2|^2 (the reflection) and 1 / Ds (the unit s2) */
    const real_t nn = v3_dot(n2, n2);
    const real_t rec = RL(1.0) / (nn * r3 * Ds);
    vec3 om3 = v3_scale(to_d, rec * nn * Ds);
    vec3 s2 = v3_axpy(RL(-2.0) * v3_dot(om2, n2) * (rec * r3), n2, v3_scale(om2, rec * nn * r3));

    /* the cosines at the mirrors times positive factors (the lengths of n1, n2 and
     * om2, den, and |v1| for cos_sigma1): used only in the ratios of the geometric
     * factor, where the factors cancel, and in V's signs */
    real_t cos_sigma1 = -v3_dot(v1, n1);
    real_t cos_gamma1 = v3_dot(om2, n1);
    real_t cos_sigma2 = -v3_dot(om2, n2);
    real_t cos_gamma2 = v3_dot(om3, n2);
    real_t cos_theta2 = v3_dot(om3, s2);
    vec3 lobe2 = v3_sub(om3, s2);
    /* lobe logs without cancellation: 1 - cos^2 = |w_perp|^2 and 1 - cos = |om3 - s2|^2 / 2 */
    real_t wperp2 = (w.y * w.y + w.z * w.z) / v3_dot(w, w);
    real_t log_cos_theta1 = RL(0.5) * fast_log1p(-fmin(wperp2, RL(1.0) - RL(REAL_TINY)));
    real_t log_cos_theta2 = fast_log1p(-fmin(RL(0.5) * v3_dot(lobe2, lobe2), RL(1.0) - RL(REAL_TINY)));
    /* one log for the geometric factors (log is the slow part of a path):
     * 1/2 ln(cos g1 / cos s1) + 1/2 ln(cos g2 / cos s2) - 2 ln r3; the products
     * are clamped so that ln I_sm stays finite beyond the valid region (one clamp
     * per product, not per cosine: vectoriser rule V2, docs/performance.md) */
    real_t r3sq = r3 * r3;
    real_t geom = fmax(cos_gamma1 * cos_gamma2 * len_v1, RL(REAL_TINY))
                / fmax(cos_sigma1 * cos_sigma2 * r3sq * r3sq, RL(REAL_TINY));

    P.log_i = cell->g1 * log_cos_theta1 + cell->g2 * log_cos_theta2 + RL(0.5) * fast_log(geom);
    P.cos_alpha = om3.x;

    real_t rho_a2 = xa.y * xa.y + xa.z * xa.z;
    P.valid = (x1s.x <= RL(0.0)) && (cos_gamma1 > RL(0.0)) && (om2.x > RL(0.0))
           && (rho_a2 <= cell->ra * cell->ra) && (t2 > RL(0.0))
           && (cos_gamma2 > RL(0.0)) && (w.x > RL(0.0)) && (cos_theta2 > RL(0.0))
           && IS_FINITE(P.log_i);

#if LRT_SCALAR_CONSTRAINTS
    P.c[0] = atan2(sqrt(w.y * w.y + w.z * w.z), w.x) / cell->lobe_tol1;
    P.c[1] = xa.y / cell->ra;
    P.c[2] = xa.z / cell->ra;
    P.c[3] = RL(2.0) * asin(fmin(RL(0.5) * v3_norm(lobe2), RL(1.0))) / cell->lobe_tol2;
#else
    P.c[0] = w.y * cell->inv_lobe_tol1;
    P.c[1] = w.z * cell->inv_lobe_tol1;
    P.c[2] = xa.y * cell->inv_ra;
    P.c[3] = xa.z * cell->inv_ra;
    P.c[4] = lobe2.x * cell->inv_lobe_tol2;
    P.c[5] = lobe2.y * cell->inv_lobe_tol2;
    P.c[6] = lobe2.z * cell->inv_lobe_tol2;
#endif
    return P;
}

/* The path of a state X = (v1, w): v1 is a unit vector (the host normalises
 * the states it sets, chart_map the proposals), and every evaluation of a
 * state takes it as such -- so that the validity of a state at an edge is the
 * same wherever it is evaluated. */
LRT_FN path_t eval_path(const cell_t *cell, vec3 v1, vec3 w) { return eval_path_scaled(cell, v1, RL(1.0), w); }

#endif
