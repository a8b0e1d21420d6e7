/* path.cl - one light path S -> x1 (E1) -> x_a (hole) -> x2 (E2) -> D,
 * evaluated from its state X = (v1, w) (method.md 2, 3, 6).
 *
 * Gives: the visibility V(X); the smooth log-contribution ln I_sm, finite
 * wherever the geometry exists (the aperture indicator is never part of it,
 * so finite differences may straddle the hole rim); the scaled constraints c
 * that build the preconditioner; and cos(alpha) = omega3_x for the histogram.
 */
#ifndef LRT_PATH_CL
#define LRT_PATH_CL

#include "scene.cl"
#include "chart.cl"

/* Constraint form (method.md 6): vector (7 components, default) or the
 * preprint's scalar lobe angles (4 components, with a cone point at 0). */
#if LRT_SCALAR_CONSTRAINTS
#define N_CONSTRAINTS 4
#else
#define N_CONSTRAINTS 7
#endif

#define LOBE_TOL_1 RL(LRT_DTHETA1)   /* 6 / sqrt(g1) */
#define LOBE_TOL_2 RL(LRT_DTHETA2)   /* 6 / sqrt(g2) */

typedef struct {
    int valid;                /* V(X) */
    real_t log_i;             /* ln I_sm (no C factors, no 1/4pi) */
    real_t cos_alpha;         /* omega3_x */
    real_t c[N_CONSTRAINTS];  /* constraints scaled by their tolerances */
} path_t;

/* ln of a quantity that is positive on valid paths, kept finite beyond them. */
inline real_t safe_log(real_t x) { return log(fmax(x, RL(REAL_TINY))); }

inline path_t eval_path(real3 v1, real3 w)
{
    path_t P;
    const real3 S = source_point();
    const real3 D = detector_point();

    /* segment 1: S -> x1 on E1 (centre -f), x1 must lie on the existing part x <= 0 */
    real3 x1 = S + ellipsoid_exit(S, v1, -SCENE_F) * v1;
    real3 n1 = ellipsoid_inward_normal(x1, -SCENE_F);
    real3 s1 = unit3(-x1);                 /* focal property: specular ray goes through A = 0 */
    real3 pp, qq;
    rotation_frame(s1, &pp, &qq);
    real3 om2 = w.x * s1 + w.y * pp + w.z * qq;

    /* segment 2 crosses the diaphragm x = 0 at x_a, then exits E2 (centre +f) at x2 */
    real_t t_a = -x1.x / om2.x;
    real3 xa = x1 + t_a * om2;
    real_t t2 = ellipsoid_exit(xa, om2, SCENE_F);
    real3 x2 = xa + t2 * om2;
    real3 n2 = ellipsoid_inward_normal(x2, SCENE_F);
    real3 s2 = reflect3(om2, n2);
    real3 to_d = D - x2;
    real_t r3 = norm3(to_d);
    real3 om3 = to_d / r3;

    real_t cos_sigma1 = -dot3(v1, n1);
    real_t cos_gamma1 = dot3(om2, n1);
    real_t cos_sigma2 = -dot3(om2, n2);
    real_t cos_gamma2 = dot3(om3, n2);
    real_t cos_theta2 = dot3(om3, s2);
    real3 lobe2 = om3 - s2;
    /* lobe logs without cancellation: 1 - cos = |w_perp|^2 ... and |om3 - s2|^2 / 2 */
    real_t wperp2 = (w.y * w.y + w.z * w.z) / dot3(w, w);
    real_t log_cos_theta1 = RL(0.5) * log1p(-fmin(wperp2, RL(1.0) - RL(REAL_TINY)));
    real_t log_cos_theta2 = log1p(-fmin(RL(0.5) * dot3(lobe2, lobe2), RL(1.0) - RL(REAL_TINY)));

    P.log_i = RL(LRT_G1) * log_cos_theta1 + RL(0.5) * (safe_log(cos_gamma1) - safe_log(cos_sigma1))
            + RL(LRT_G2) * log_cos_theta2 + RL(0.5) * (safe_log(cos_gamma2) - safe_log(cos_sigma2))
            - RL(2.0) * log(r3);
    P.cos_alpha = om3.x;

    real_t rho_a2 = xa.y * xa.y + xa.z * xa.z;
    P.valid = (x1.x <= RL(0.0)) && (cos_gamma1 > RL(0.0)) && (om2.x > RL(0.0))
           && (rho_a2 <= SCENE_RA * SCENE_RA) && (t2 > RL(0.0))
           && (cos_gamma2 > RL(0.0)) && (w.x > RL(0.0)) && (cos_theta2 > RL(0.0))
           && isfinite(P.log_i);

#if LRT_SCALAR_CONSTRAINTS
    P.c[0] = atan2(sqrt(w.y * w.y + w.z * w.z), w.x) / LOBE_TOL_1;
    P.c[1] = xa.y / SCENE_RA;
    P.c[2] = xa.z / SCENE_RA;
    P.c[3] = RL(2.0) * asin(fmin(RL(0.5) * norm3(lobe2), RL(1.0))) / LOBE_TOL_2;
#else
    P.c[0] = w.y / LOBE_TOL_1;
    P.c[1] = w.z / LOBE_TOL_1;
    P.c[2] = xa.y / SCENE_RA;
    P.c[3] = xa.z / SCENE_RA;
    P.c[4] = lobe2.x / LOBE_TOL_2;
    P.c[5] = lobe2.y / LOBE_TOL_2;
    P.c[6] = lobe2.z / LOBE_TOL_2;
#endif
    return P;
}

#endif
