"""Benchmark peer, not library code: the Metropolis-with-T chain (variant 5)
written in plain vectorised numpy float64, one array operation over all chains
at a time, so `lrt-cl bench` can state the OpenCL speed-up as a ratio measured
side by side.  It follows method.md 2, 5, 6, 9 directly."""
from __future__ import annotations

import statistics
import time

import numpy as np

from lrt_cl.core.scene import Scene


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _frame(s):
    k = 1.0 / (1.0 + s[..., 0])
    p = np.stack([-s[..., 1], 1 - s[..., 1] ** 2 * k, -s[..., 1] * s[..., 2] * k], -1)
    q = np.stack([-s[..., 2], -s[..., 1] * s[..., 2] * k, 1 - s[..., 2] ** 2 * k], -1)
    return p, q


def _exit(o, d, cx, a, b2):
    qx = o[..., 0] - cx
    qa = d[..., 0] ** 2 / a ** 2 + (d[..., 1] ** 2 + d[..., 2] ** 2) / b2
    qb = qx * d[..., 0] / a ** 2 + (o[..., 1] * d[..., 1] + o[..., 2] * d[..., 2]) / b2
    qc = qx ** 2 / a ** 2 + (o[..., 1] ** 2 + o[..., 2] ** 2) / b2 - 1
    sq = np.sqrt(np.maximum(qb * qb - qa * qc, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(qb > 0, -qc / (qb + sq), (sq - qb) / qa)


def _normal(p, cx, a, b2):
    g = np.stack([(p[..., 0] - cx) / a ** 2, p[..., 1] / b2, p[..., 2] / b2], -1)
    return -_unit(g)


class NumpyPath:
    def __init__(self, scene: Scene):
        self.s = scene
        self.b2 = scene.a ** 2 - scene.f ** 2
        self.d1, self.d2 = scene.lobe_tolerances

    def eval(self, v1, w):
        s, f, a, b2 = self.s, self.s.f, self.s.a, self.b2
        S = np.array([-2 * f, 0, 0])
        D = np.array([2 * f, 0, 0])
        x1 = S + _exit(np.broadcast_to(S, v1.shape), v1, -f, a, b2)[..., None] * v1
        n1 = _normal(x1, -f, a, b2)
        s1 = _unit(-x1)
        p, q = _frame(s1)
        om2 = w[..., :1] * s1 + w[..., 1:2] * p + w[..., 2:3] * q
        with np.errstate(divide="ignore", invalid="ignore"):
            xa = x1 + (-x1[..., 0] / om2[..., 0])[..., None] * om2
        x2 = xa + _exit(xa, om2, f, a, b2)[..., None] * om2
        n2 = _normal(x2, f, a, b2)
        s2 = om2 - 2 * np.sum(om2 * n2, -1, keepdims=True) * n2
        td = D - x2
        r3 = np.linalg.norm(td, axis=-1)
        om3 = td / r3[..., None]
        cs1, cg1 = -np.sum(v1 * n1, -1), np.sum(om2 * n1, -1)
        cs2, cg2 = -np.sum(om2 * n2, -1), np.sum(om3 * n2, -1)
        lobe2 = om3 - s2
        tiny = 1e-300
        with np.errstate(divide="ignore", invalid="ignore"):
            log_i = (0.5 * s.g1 * np.log1p(-np.minimum(w[..., 1] ** 2 + w[..., 2] ** 2, 1 - 1e-16))
                     + s.g2 * np.log1p(-np.minimum(0.5 * np.sum(lobe2 ** 2, -1), 1 - 1e-16))
                     + 0.5 * np.log(np.maximum(cg1, tiny) * np.maximum(cg2, tiny)
                                    / (np.maximum(cs1, tiny) * np.maximum(cs2, tiny) * r3 ** 4)))
        valid = ((x1[..., 0] <= 0) & (cg1 > 0) & (om2[..., 0] > 0) & (xa[..., 1] ** 2 + xa[..., 2] ** 2 <= s.ra ** 2)
                 & (cg2 > 0) & (w[..., 0] > 0) & (np.sum(om3 * s2, -1) > 0) & np.isfinite(log_i))
        c = np.concatenate([w[..., 1:] / self.d1, xa[..., 1:] / s.ra, lobe2 / self.d2], -1)
        return valid, log_i, c


def _chart(v1, w):
    p1, q1 = _frame(-v1)
    e1, e2 = _frame(w)
    return p1, q1, e1, e2


def _map(v1, w, ch, u):
    p1, q1, e1, e2 = ch
    return (_unit(v1 + u[..., :1] * p1 + u[..., 1:2] * q1), _unit(w + u[..., 2:3] * e1 + u[..., 3:4] * e2))


def _cholesky(v1, w, path, h, reg):
    ch = _chart(v1, w)
    cols = []
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        cp = path.eval(*_map(v1, w, ch, np.broadcast_to(e, v1.shape[:-1] + (4,))))[2]
        cm = path.eval(*_map(v1, w, ch, np.broadcast_to(-e, v1.shape[:-1] + (4,))))[2]
        cols.append((cp - cm) / (2 * h))
    G = np.stack(cols, -1)                        # n x 7 x 4
    M = np.einsum("nki,nkj->nij", G, G) + reg * np.eye(4)
    # proposals outside the valid region may have no geometry (NaN): they are
    # rejected anyway; give them the identity so the batched Cholesky runs
    bad = ~np.all(np.isfinite(M), axis=(1, 2))
    M[bad] = np.eye(4)
    return _cholesky4(M)


def _cholesky4(M):
    """Batched 4x4 Cholesky with clamped pivots, as kernels/lib/linalg4.h does
    (numpy's raises for the whole batch when one far-off proposal is singular)."""
    L = np.zeros_like(M)
    for i in range(4):
        for j in range(i + 1):
            s = M[:, i, j] - np.sum(L[:, i, :j] * L[:, j, :j], axis=1)
            if i == j:
                L[:, i, i] = np.sqrt(np.maximum(s, 1e-300))
            else:
                L[:, i, j] = s / L[:, j, j]
    return L


def _log_q(L, u, dt):
    y = np.einsum("nki,nk->ni", L, u)             # L^T u
    lj = -1.5 * (np.log1p(u[:, 0] ** 2 + u[:, 1] ** 2) + np.log1p(u[:, 2] ** 2 + u[:, 3] ** 2))
    return (-0.5 * np.sum(y * y, -1) / dt + np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), -1)
            - 2 * np.log(2 * np.pi * dt) - lj)


def metropolis_steps(scene, v1, w, steps, dt, rng, h=1e-5, reg=4.0):
    """Run `steps` preconditioned Metropolis steps of all chains; returns (v1, w, accepted)."""
    path = NumpyPath(scene)
    valid, log_i, _ = path.eval(v1, w)
    L = _cholesky(v1, w, path, h, reg)
    accepted = 0
    for _ in range(steps):
        xi = rng.standard_normal(v1.shape[:-1] + (4,))
        z = np.linalg.solve(np.swapaxes(L, 1, 2), xi[..., None])[..., 0]
        u = np.sqrt(dt) * z
        v1n, wn = _map(v1, w, _chart(v1, w), u)
        ok, log_in, _ = path.eval(v1n, wn)
        Ln = _cholesky(v1n, wn, path, h, reg)
        p1, q1, e1, e2 = _chart(v1n, wn)
        ur = np.stack([np.sum(v1 * p1, -1) / np.sum(v1 * v1n, -1), np.sum(v1 * q1, -1) / np.sum(v1 * v1n, -1),
                       np.sum(w * e1, -1) / np.sum(w * wn, -1), np.sum(w * e2, -1) / np.sum(w * wn, -1)], -1)
        with np.errstate(invalid="ignore"):
            la = log_in - log_i + _log_q(Ln, ur, dt) - _log_q(L, u, dt)
        acc = ok & (np.log(rng.uniform(size=la.shape)) < la)
        v1 = np.where(acc[:, None], v1n, v1)
        w = np.where(acc[:, None], wn, w)
        log_i = np.where(acc, log_in, log_i)
        L = np.where(acc[:, None, None], Ln, L)
        accepted += int(acc.sum())
    return v1, w, accepted


def bench_numpy_metropolis(scene, chains=16384, steps=5, repeats=5, dt=1.0, seed=0) -> dict:
    """steps/s of the numpy peer, started from specular-ish valid paths."""
    rng = np.random.default_rng(seed)
    path = NumpyPath(scene)
    # valid starting states: near-specular paths through the hole
    v1 = _unit(rng.normal(size=(4 * chains, 3)) - [1.0, 0, 0])
    w = np.tile([1.0, 0, 0], (4 * chains, 1))
    ok = path.eval(v1, w)[0]
    v1, w = v1[ok][:chains], w[ok][:chains]
    metropolis_steps(scene, v1, w, 1, dt, rng)         # warm-up
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        metropolis_steps(scene, v1, w, steps, dt, rng)
        rates.append(steps * len(v1) / (time.perf_counter() - t))
    return dict(steps_per_s=statistics.median(rates), min=min(rates), max=max(rates), chains=len(v1))
