"""A float64 numpy twin of the path evaluation, written from method.md 1-3 and 6
independently of kernels/model/path.h (different algebra where there is a choice:
explicit Householder-free rotation by Rodrigues' formula, the textbook
quadratic with the numerically safe root, angles from the direct cosines)."""
import numpy as np

F, A_SEMI = 1.0, 1.5


def rodrigues_frame(s):
    """Columns 2 and 3 of the minimal rotation taking e_x to s (Rodrigues)."""
    ex = np.array([1.0, 0.0, 0.0], dtype=s.dtype)
    n = s.shape[0]
    v = np.cross(ex, s)
    K = np.zeros((n, 3, 3), dtype=s.dtype)     # the precision of s (long double for tests/oracle.py)
    K[:, 0, 1], K[:, 0, 2] = -v[:, 2], v[:, 1]
    K[:, 1, 0], K[:, 1, 2] = v[:, 2], -v[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -v[:, 1], v[:, 0]
    R = np.eye(3, dtype=s.dtype) + K + K @ K / (1.0 + s[:, 0])[:, None, None]
    return R[:, :, 1], R[:, :, 2]


def exit_distance(o, d, cx, a, b):
    q = o - np.array([cx, 0.0, 0.0])
    scale = np.array([1 / a ** 2, 1 / b ** 2, 1 / b ** 2])
    qa = np.sum(d * d * scale, axis=1)
    qb = np.sum(q * d * scale, axis=1)
    qc = np.sum(q * q * scale, axis=1) - 1.0
    disc = qb * qb - qa * qc
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(qb > 0, -qc / (qb + sq), (sq - qb) / qa)
    return np.where(disc >= 0, t, -1.0)


def normal_in(p, cx, a, b):
    g = np.stack([(p[:, 0] - cx) / a ** 2, p[:, 1] / b ** 2, p[:, 2] / b ** 2], axis=1)
    return -g / np.linalg.norm(g, axis=1, keepdims=True)


def twin_eval(states, g1, g2, ra, a=A_SEMI, f=F):
    """Returns dict(valid, log_i, cos_alpha, constraints (n x 7))."""
    b = np.sqrt(a * a - f * f)
    v1, w = states[:, :3], states[:, 3:]
    S = np.array([-2 * f, 0.0, 0.0])
    D = np.array([2 * f, 0.0, 0.0])
    n = len(states)
    x1 = S + exit_distance(np.tile(S, (n, 1)), v1, -f, a, b)[:, None] * v1
    n1 = normal_in(x1, -f, a, b)
    # the specular direction as the mirror reflection of v1 (the kernel uses the
    # focal property instead, so agreement tests that property too)
    s1 = v1 - 2 * np.sum(v1 * n1, axis=1, keepdims=True) * n1
    p, q = rodrigues_frame(s1)
    om2 = w[:, :1] * s1 + w[:, 1:2] * p + w[:, 2:3] * q
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = -x1[:, 0] / om2[:, 0]
    xa = x1 + ta[:, None] * om2
    t2 = exit_distance(xa, om2, f, a, b)
    x2 = xa + t2[:, None] * om2
    n2 = normal_in(x2, f, a, b)
    s2 = om2 - 2 * np.sum(om2 * n2, axis=1, keepdims=True) * n2
    to_d = D - x2
    r3 = np.linalg.norm(to_d, axis=1)
    om3 = to_d / r3[:, None]
    cs1 = -np.sum(v1 * n1, axis=1)
    cg1 = np.sum(om2 * n1, axis=1)
    cs2 = -np.sum(om2 * n2, axis=1)
    cg2 = np.sum(om3 * n2, axis=1)
    ct1 = w[:, 0] / np.linalg.norm(w, axis=1)
    ct2 = np.sum(om3 * s2, axis=1)
    valid = ((x1[:, 0] <= 0) & (cg1 > 0) & (om2[:, 0] > 0) & (xa[:, 1] ** 2 + xa[:, 2] ** 2 <= ra * ra)
             & (t2 > 0) & (cg2 > 0) & (ct1 > 0) & (ct2 > 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        # 1 - cos via sin^2 / (1 + cos) keeps the lobe logs accurate for tiny angles
        sin2_t1 = (w[:, 1] ** 2 + w[:, 2] ** 2) / np.sum(w * w, axis=1)
        lc1 = 0.5 * np.log1p(-sin2_t1)
        lc2 = np.log1p(-0.5 * np.sum((om3 - s2) ** 2, axis=1))
        log_i = (g1 * lc1 + 0.5 * np.log(cg1 / cs1) + g2 * lc2 + 0.5 * np.log(cg2 / cs2) - 2 * np.log(r3))
    d1, d2 = 6 / np.sqrt(g1), 6 / np.sqrt(g2)
    cons = np.concatenate([w[:, 1:] / d1, xa[:, 1:] / ra, (om3 - s2) / d2], axis=1)
    return dict(valid=valid, log_i=log_i, cos_alpha=om3[:, 0], constraints=cons,
                x1=x1, n1=n1, v1=v1, s1=s1, p=p, q=q, xa=xa, x2=x2, om2=om2, ct2=ct2, cg1=cg1)


def random_states(rng, n, spread=0.05):
    """Random states around specular paths: v1 uniform, w near (1,0,0) with a mix
    of spreads so that both valid and invalid states are common."""
    v1 = rng.normal(size=(n, 3))
    v1 /= np.linalg.norm(v1, axis=1, keepdims=True)
    sig = spread * np.exp(rng.uniform(-3, 1, size=(n, 1)))
    w = np.concatenate([np.ones((n, 1)), sig * rng.normal(size=(n, 2))], axis=1)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    return np.concatenate([v1, w], axis=1)


# -- states at the edges of path space (issue 6) -----------------------------
EDGE_KINDS = ("cut", "normal", "rim")
#: the distances from the edge the edge tests and experiments/edges.py start at
EDGE_DELTAS = (1e-2, 1e-4, 1e-6, 1e-8, 1e-10)


def _state_aiming(x1, target, a=A_SEMI, f=F):
    """The state (v1, w) of the path S -> x1 on E1 -> towards `target`."""
    S = np.array([-2 * f, 0.0, 0.0])
    v1 = x1 - S
    v1 /= np.linalg.norm(v1, axis=1, keepdims=True)
    b = np.sqrt(a * a - f * f)
    n1 = normal_in(x1, -f, a, b)
    s1 = v1 - 2 * np.sum(v1 * n1, axis=1, keepdims=True) * n1
    p, q = rodrigues_frame(s1)
    om2 = target - x1
    om2 /= np.linalg.norm(om2, axis=1, keepdims=True)
    w = np.stack([np.sum(om2 * s1, axis=1), np.sum(om2 * p, axis=1), np.sum(om2 * q, axis=1)], axis=1)
    return np.concatenate([v1, w], axis=1)


def _e1_point(x, phi, a=A_SEMI, f=F):
    """The point of E1 with abscissa x (-f-a <= x <= 0) at azimuth phi."""
    b = np.sqrt(a * a - f * f)
    r = b * np.sqrt(np.maximum(0.0, 1 - ((x + f) / a) ** 2))
    return np.stack([x, r * np.cos(phi), r * np.sin(phi)], axis=1)


def edge_states(kind, deltas, n_per_delta, ra, rng, a=A_SEMI, f=F):
    """States at distance delta from an edge of path space, aimed through the hole:
    'cut'    -- x1 on E1 at abscissa -delta (grazing at the E1 cut x = 0),
    'normal' -- v1 at angle delta from -e_x (the axial path, alpha -> 180 deg),
    'rim'    -- the aperture crossed at radius r_a (1 - delta).
    Returns (states, delta of each state)."""
    out, dl = [], []
    for d in deltas:
        n = n_per_delta
        phi = rng.uniform(0, 2 * np.pi, n)
        if kind == "cut":
            x1 = _e1_point(np.full(n, -d), phi, a, f)
            hole_r = ra * 0.5 * np.sqrt(rng.uniform(0, 1, n))
        elif kind == "normal":
            S = np.array([-2 * f, 0.0, 0.0])
            v1 = np.stack([-np.cos(d) * np.ones(n), np.sin(d) * np.cos(phi), np.sin(d) * np.sin(phi)], axis=1)
            x1 = S + exit_distance(np.tile(S, (n, 1)), v1, -f, a, np.sqrt(a * a - f * f))[:, None] * v1
            hole_r = ra * d * rng.uniform(0, 1, n)       # the aperture point closes in on the axis too
        elif kind == "rim":
            x1 = _e1_point(rng.uniform(-f - a + 0.05, -0.05, n), phi, a, f)
            hole_r = np.full(n, ra * (1 - d))
        else:
            raise ValueError(kind)
        psi = rng.uniform(0, 2 * np.pi, n)
        target = np.stack([np.zeros(n), hole_r * np.cos(psi), hole_r * np.sin(psi)], axis=1)
        out.append(_state_aiming(x1, target, a, f))
        dl.append(np.full(n, d))
    return np.concatenate(out), np.concatenate(dl)


def all_edge_states(n_per_delta, ra, rng):
    """edge_states of every kind (EDGE_KINDS) at every distance (EDGE_DELTAS), concatenated."""
    return np.concatenate([edge_states(k, EDGE_DELTAS, n_per_delta, ra, rng)[0] for k in EDGE_KINDS])
