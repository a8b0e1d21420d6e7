"""An independent oracle of everything a state needs before it proposes (method.md
5-9, 11), in long double numpy, written from the spec and sharing no code with
kernels/: the chart X(u), the constraint Jacobian G and the gradient of ln I_sm by
central differences in the chart, M = G^T G + eps I, its Cholesky factor, the drift
b = 1/2 D grad ln I + 1/2 div D~, the time step and ln q(X -> X').

Paths come from the numpy twin (tests/twin.py, itself independent of kernels/model/path.h).
Long double (x86: 64-bit mantissa) makes the oracle's own rounding ~2000x smaller
than a float64 kernel's, so that the difference between the two is the kernel's
rounding alone: both difference at the same points, so the truncation errors of the
central differences are the same and cancel.
"""
import numpy as np
from twin import rodrigues_frame, twin_eval

LD = np.longdouble


def chart_basis(states):
    """(p1, q1, e1, e2): the tangent bases of method.md 5, (p', q')(-v1) and (p', q')(w)."""
    v1, w = states[:, :3], states[:, 3:]
    p1, q1 = rodrigues_frame(-v1)
    e1, e2 = rodrigues_frame(w)
    return p1, q1, e1, e2


def chart_point(states, basis, u):
    """X(u) of each state's chart for offsets u (n x 4)."""
    p1, q1, e1, e2 = basis
    v = states[:, :3] + u[:, :1] * p1 + u[:, 1:2] * q1
    w = states[:, 3:] + u[:, 2:3] * e1 + u[:, 3:4] * e2
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    return np.concatenate([v, w], axis=1)


def chart_offsets(states, basis, targets):
    """u with X(u) = target: the inverse gnomonic map."""
    p1, q1, e1, e2 = basis
    v, w = targets[:, :3], targets[:, 3:]
    dv = np.sum(v * states[:, :3], axis=1)
    dw = np.sum(w * states[:, 3:], axis=1)
    return np.stack([np.sum(v * p1, axis=1) / dv, np.sum(v * q1, axis=1) / dv,
                     np.sum(w * e1, axis=1) / dw, np.sum(w * e2, axis=1) / dw], axis=1)


def _values(states, scene):
    r = twin_eval(states, LD(scene.g1), LD(scene.g2), LD(scene.ra), a=LD(scene.a), f=LD(scene.f))
    return r["constraints"], r["log_i"]


def derivatives(states, basis, scene, h, u0=None):
    """(G (n x 7 x 4), grad ln I_sm (n x 4), scale of c, scale of ln I) by central
    differences with step h around u0 (default 0) in each state's chart."""
    n = len(states)
    u0 = np.zeros((n, 4), LD) if u0 is None else u0
    G = np.zeros((n, 7, 4), LD)
    grad = np.zeros((n, 4), LD)
    c_scale = np.zeros(n, LD)
    l_scale = np.zeros(n, LD)
    for j in range(4):
        step = np.zeros((n, 4), LD)
        step[:, j] = h
        cp, lp = _values(chart_point(states, basis, u0 + step), scene)
        cm, lm = _values(chart_point(states, basis, u0 - step), scene)
        G[:, :, j] = (cp - cm) / (2 * h)
        grad[:, j] = (lp - lm) / (2 * h)
        c_scale = np.maximum(c_scale, np.maximum(np.abs(cp).max(axis=1), np.abs(cm).max(axis=1)))
        l_scale = np.maximum(l_scale, np.maximum(np.abs(lp), np.abs(lm)))
    return G, grad, c_scale, l_scale


def metric(G, reg):
    return np.einsum("nki,nkj->nij", G, G) + reg * np.eye(4, dtype=LD)


def preconditioner(states, scene, variant, *, h, h2, reg, dt_fixed, dt_max, kappa, h_div=None):
    """Everything method.md 6-8 defines at each state (G and grad ln I with step h, the
    divergence term's Jacobians at +-h2 e_k with step h_div, default h), as a dict of arrays:
    M, D, L (lower Cholesky factor), grad, b_grad, b_div, b, dt, and the whitened
    drift parts |L^T b_grad|, |L^T b_div|; plus the rounding scales of c and ln I."""
    states = np.asarray(states, LD)
    n = len(states)
    basis = chart_basis(states)
    G, grad, c_scale, l_scale = derivatives(states, basis, scene, LD(h))
    M = metric(G, LD(reg)) if variant.precond else np.broadcast_to(np.eye(4, dtype=LD), (n, 4, 4)).copy()
    D = np.linalg.inv(M.astype(np.float64)).astype(LD)
    # one Newton step on the inverse brings it to long double accuracy
    D = D + D @ (np.eye(4, dtype=LD) - M @ D)
    b_grad = 0.5 * np.einsum("nij,nj->ni", D, grad) if variant.grad else np.zeros((n, 4), LD)
    b_div = np.zeros((n, 4), LD)
    if variant.div:
        # (div D~)_i = sum_k d D~_ik / du_k: D~(u) from the Jacobian at u in X's own chart
        for k in range(4):
            for sgn in (1, -1):
                u0 = np.zeros((n, 4), LD)
                u0[:, k] = sgn * LD(h2)
                Gk, _, _, _ = derivatives(states, basis, scene, LD(h if h_div is None else h_div), u0)
                Mk = metric(Gk, LD(reg))
                Dk = np.linalg.inv(Mk.astype(np.float64)).astype(LD)
                Dk = Dk + Dk @ (np.eye(4, dtype=LD) - Mk @ Dk)
                b_div += 0.5 * sgn * Dk[:, :, k] / (2 * LD(h2))
    b = b_grad + b_div
    if variant.adaptive:
        bmb = np.einsum("ni,nij,nj->n", b, M, b)
        with np.errstate(divide="ignore"):
            dt = np.minimum(LD(dt_max), LD(kappa) ** 2 / bmb)
    else:
        dt = np.full(n, LD(dt_fixed))
    L = _cholesky(M)
    whiten = lambda x: np.linalg.norm(np.einsum("nji,nj->ni", L, x), axis=1)     # noqa: E731  |L^T x|
    _, log_i = _values(states, scene)
    return dict(G=G, grad=grad, M=M, D=D, L=L, b_grad=b_grad, b_div=b_div, b=b, dt=dt, log_i=log_i,
                grad_w=whiten(b_grad), div_w=whiten(b_div), c_scale=c_scale, l_scale=l_scale, basis=basis)


def _cholesky(M):
    """Lower Cholesky factor in long double (numpy's is float64 only)."""
    L = np.zeros_like(M)
    for i in range(4):
        for j in range(i + 1):
            s = M[:, i, j] - np.sum(L[:, i, :j] * L[:, j, :j], axis=1)
            L[:, i, j] = np.sqrt(s) if i == j else s / L[:, j, j]
    return L


def log_q(pre, states, targets):
    """ln q(X -> X') of method.md 9 for each pair, with X's preconditioner `pre`."""
    states, targets = np.asarray(states, LD), np.asarray(targets, LD)
    u = chart_offsets(states, pre["basis"], targets)
    r = u - pre["dt"][:, None] * pre["b"]
    quad = np.einsum("ni,nij,nj->n", r, pre["M"], r)
    logdet = 2 * np.sum(np.log(np.diagonal(pre["L"], axis1=1, axis2=2)), axis=1)
    log_j = -1.5 * (np.log1p(u[:, 0] ** 2 + u[:, 1] ** 2) + np.log1p(u[:, 2] ** 2 + u[:, 3] ** 2))
    return -quad / (2 * pre["dt"]) + 0.5 * logdet - 2 * np.log(2 * np.pi * pre["dt"]) - log_j
