"""Benchmark peer, not library code: what a researcher would write instead of the
kernels -- the same target, chart and steps (method.md 2, 4) in JAX, jit-compiled and
vmapped over the chains, with automatic derivatives (jax.jacfwd) where the kernels take
central differences: G and grad ln I at u = 0 of the chart, and the divergence of
D(u) = M(u)^-1 from the derivative of D.  `lrt-cl bench` times it beside the kernels
(rows with "peer": "jax"); tests/test_jax_peer.py holds it to the stationarity test.

Every proposal pays for its derivatives (no early reject: under vmap a branch per chain
runs both sides).  Needs the optional extra ``lrt_cl[peers]`` (jax).

The peer runs in a child process of its own (`run_in_child`): jaxlib and PoCL each carry
an LLVM, and a process that had used the PoCL device hung in its first jitted step (all
threads asleep, measured with jax 0.10.2 and Debian's PoCL 3.1)."""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from lrt_cl.core.child_process import module_command
from lrt_cl.core.errors import UsageError
from lrt_cl.core.precision import Precision
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import get_variant

try:
    import jax
    import jax.numpy as jnp
except ImportError as e:                # pragma: no cover - the optional extra
    raise ImportError("the JAX peer needs jax: pip install 'lrt_cl[peers]'") from e


#: the variants the peer implements: T (the preconditioner) with no drift, the gradient
#: drift, and the full drift (method.md 4)
PEER_VARIANTS = ("metropolis", "nodiv", "full")


def _unit(x):
    return x / jnp.linalg.norm(x)


def _frame(s):
    """(p', q') of the minimal rotation taking e_x to s (method.md 2)."""
    k = 1.0 / (1.0 + s[0])
    p = jnp.stack([-s[1], 1 - s[1] ** 2 * k, -s[1] * s[2] * k])
    q = jnp.stack([-s[2], -s[1] * s[2] * k, 1 - s[2] ** 2 * k])
    return p, q


def _exit(o, d, cx, a, b2):
    """Distance along d from o (inside) to the ellipsoid of centre (cx, 0, 0)."""
    qx = o[0] - cx
    qa = d[0] ** 2 / a ** 2 + (d[1] ** 2 + d[2] ** 2) / b2
    qb = qx * d[0] / a ** 2 + (o[1] * d[1] + o[2] * d[2]) / b2
    qc = qx ** 2 / a ** 2 + (o[1] ** 2 + o[2] ** 2) / b2 - 1
    sq = jnp.sqrt(jnp.maximum(qb * qb - qa * qc, 0))
    return jnp.where(qb > 0, -qc / (qb + sq), (sq - qb) / qa)


def _normal(p, cx, a, b2):
    return -_unit(jnp.stack([(p[0] - cx) / a ** 2, p[1] / b2, p[2] / b2]))


# 4x4 linear algebra written out: under vmap over 16384 chains jnp.linalg's batched
# cholesky / triangular solves ran ~10x slower per chain than at 256 chains, and a batch
# of 16384 did not finish its first step in minutes (jax 0.10.2, CPU)
def _cholesky(M):
    """L lower with M = L L^T."""
    L: list[list[Any]] = [[None] * 4 for _ in range(4)]
    for i in range(4):
        for j in range(i + 1):
            s = M[i, j] - sum(L[i][k] * L[j][k] for k in range(j))
            L[i][j] = jnp.sqrt(s) if i == j else s / L[j][j]
    zero = jnp.zeros_like(M[0, 0])
    return jnp.stack([jnp.stack([L[i][j] if j <= i else zero for j in range(4)]) for i in range(4)])


def _solve_lower(L, y):
    x: list[Any] = []
    for i in range(4):
        x.append((y[i] - sum(L[i, k] * x[k] for k in range(i))) / L[i, i])
    return jnp.stack(x)


def _solve_upper_t(L, y):
    """x with L^T x = y."""
    x: list[Any] = [None] * 4
    for i in reversed(range(4)):
        x[i] = (y[i] - sum(L[k, i] * x[k] for k in range(i + 1, 4))) / L[i, i]
    return jnp.stack(x)


def _spd_solve(M, y):
    L = _cholesky(M)
    return _solve_upper_t(L, _solve_lower(L, y))


def _spd_inverse(M):
    eye = jnp.eye(4, dtype=M.dtype)
    return jnp.stack([_spd_solve(M, eye[k]) for k in range(4)], axis=1)


class JaxChains:
    """One variant's chains in one scene: `steps(state, key, k)` advances every chain k steps."""

    def __init__(self, scene, variant, *, dt_fixed, dt_max, kappa=1.0, reg=4.0, precision="f64",
                 drop_det_m=False):
        v = get_variant(variant)
        if v.name not in PEER_VARIANTS:
            raise UsageError(f"the JAX peer implements {PEER_VARIANTS}, not {v.name}")
        if precision == Precision.F64:
            jax.config.update("jax_enable_x64", True)
        self.dtype = jnp.float64 if precision == Precision.F64 else jnp.float32
        self.scene, self.variant = scene, v
        self.dt_fixed, self.dt_max, self.kappa2, self.reg = dt_fixed, dt_max, kappa ** 2, reg
        self.drop_det_m = bool(drop_det_m)      # the broken-Hastings control (tests only)
        self._steps = jax.jit(self._run, static_argnums=2)
        self._init = jax.jit(self._init_states)

    # -- the path (method.md 1-2) ---------------------------------------------
    def path(self, v1, w):
        """(valid, ln I_sm, constraints c (7)) of the path X = (v1, w)."""
        s = self.scene
        f, a, b2 = s.f, s.a, s.a ** 2 - s.f ** 2
        d1, d2 = s.lobe_tolerances
        S = jnp.array([-2 * f, 0.0, 0.0], self.dtype)
        D = jnp.array([2 * f, 0.0, 0.0], self.dtype)
        x1 = S + _exit(S, v1, -f, a, b2) * v1
        n1 = _normal(x1, -f, a, b2)
        s1 = _unit(-x1)
        p, q = _frame(s1)
        om2 = w[0] * s1 + w[1] * p + w[2] * q
        xa = x1 + (-x1[0] / om2[0]) * om2
        x2 = xa + _exit(xa, om2, f, a, b2) * om2
        n2 = _normal(x2, f, a, b2)
        s2 = om2 - 2 * jnp.dot(om2, n2) * n2
        td = D - x2
        r3 = jnp.linalg.norm(td)
        om3 = td / r3
        cs1, cg1 = -jnp.dot(v1, n1), jnp.dot(om2, n1)
        cs2, cg2 = -jnp.dot(om2, n2), jnp.dot(om3, n2)
        lobe2 = om3 - s2
        tiny = 1e-300 if self.dtype == jnp.float64 else 1e-37
        one = 1 - (1e-16 if self.dtype == jnp.float64 else 1e-7)
        log_i = (0.5 * s.g1 * jnp.log1p(-jnp.minimum(w[1] ** 2 + w[2] ** 2, one))
                 + s.g2 * jnp.log1p(-jnp.minimum(0.5 * jnp.dot(lobe2, lobe2), one))
                 + 0.5 * jnp.log(jnp.maximum(cg1, tiny) * jnp.maximum(cg2, tiny)
                                 / (jnp.maximum(cs1, tiny) * jnp.maximum(cs2, tiny) * r3 ** 4)))
        valid = ((x1[0] <= 0) & (cg1 > 0) & (om2[0] > 0) & (xa[1] ** 2 + xa[2] ** 2 <= s.ra ** 2)
                 & (cg2 > 0) & (w[0] > 0) & (jnp.dot(om3, s2) > 0) & jnp.isfinite(log_i))
        c = jnp.concatenate([w[1:] / d1, xa[1:] / s.ra, lobe2 / d2])
        return valid, log_i, c

    # -- the chart (method.md 4) ------------------------------------------------
    @staticmethod
    def chart(v1, w):
        p1, q1 = _frame(-v1)
        e1, e2 = _frame(w)
        return p1, q1, e1, e2

    def chart_map(self, v1, w, u):
        p1, q1, e1, e2 = self.chart(v1, w)
        return _unit(v1 + u[0] * p1 + u[1] * q1), _unit(w + u[2] * e1 + u[3] * e2)

    def chart_inverse(self, v1, w, v1x, wx):
        """u with X(u) = (v1x, wx) in the chart of (v1, w)."""
        p1, q1, e1, e2 = self.chart(v1, w)
        return jnp.stack([jnp.dot(v1x, p1) / jnp.dot(v1x, v1), jnp.dot(v1x, q1) / jnp.dot(v1x, v1),
                          jnp.dot(wx, e1) / jnp.dot(wx, w), jnp.dot(wx, e2) / jnp.dot(wx, w)])

    @staticmethod
    def log_jacobian(u):
        return -1.5 * (jnp.log1p(u[0] ** 2 + u[1] ** 2) + jnp.log1p(u[2] ** 2 + u[3] ** 2))

    # -- the preconditioner, drift and time step (method.md 4) -------------------
    def metric(self, v1, w, u):
        """M(u) = G(u)^T G(u) + eps I in the chart of (v1, w), G = dc/du."""
        G = jax.jacfwd(lambda x: self.path(*self.chart_map(v1, w, x))[2])(u)
        return G.T @ G + self.reg * jnp.eye(4, dtype=self.dtype)

    def local(self, v1, w):
        """(M, b, dt) of the state (v1, w)."""
        v = self.variant
        zero = jnp.zeros(4, self.dtype)
        M = self.metric(v1, w, zero)
        b = zero
        if v.grad:
            grad = jax.grad(lambda x: self.path(*self.chart_map(v1, w, x))[1])(zero)
            b = 0.5 * _spd_solve(M, grad)
        if v.div:
            dD = jax.jacfwd(lambda x: _spd_inverse(self.metric(v1, w, x)))(zero)   # [j, k, l] = dD_jk / du_l
            b = b + 0.5 * jnp.trace(dD, axis1=1, axis2=2)
        if v.adaptive:
            bmb = b @ M @ b
            dt = jnp.where(bmb * self.dt_max > self.kappa2, self.kappa2 / bmb, self.dt_max)
        else:
            dt = jnp.asarray(self.dt_fixed, self.dtype)
        return M, b, dt

    def log_q(self, M, b, dt, u):
        """ln q(X -> X(u)) with (M, b, dt) of X (method.md 4)."""
        r = u - dt * b
        half_log_det = 0.0 if self.drop_det_m else jnp.sum(jnp.log(jnp.diagonal(_cholesky(M))))
        return -0.5 * (r @ M @ r) / dt + half_log_det - 2 * jnp.log(2 * jnp.pi * dt) - self.log_jacobian(u)

    # -- the step ---------------------------------------------------------------------
    def init(self, states):
        """The chains' state (with each state's ln I, M, b, dt) at states (n x 6)."""
        return self._init(jnp.asarray(np.asarray(states, np.float64), self.dtype))

    def _init_states(self, x):
        v1 = x[:, :3] / jnp.linalg.norm(x[:, :3], axis=1, keepdims=True)
        w = x[:, 3:] / jnp.linalg.norm(x[:, 3:], axis=1, keepdims=True)
        log_i = jax.vmap(lambda a, c: self.path(a, c)[1])(v1, w)
        M, b, dt = jax.vmap(self.local)(v1, w)
        return (v1, w, log_i, M, b, dt, jnp.zeros(len(v1), jnp.int32))

    def _step_one(self, chain, key):
        v1, w, log_i, M, b, dt, accepted = chain
        k_xi, k_u = jax.random.split(key)
        xi = jax.random.normal(k_xi, (4,), self.dtype)
        z = _solve_upper_t(_cholesky(M), xi)                         # z ~ N(0, M^-1)
        u = dt * b + jnp.sqrt(dt) * z
        v1n, wn = self.chart_map(v1, w, u)
        valid, log_in, _ = self.path(v1n, wn)
        Mn, bn, dtn = self.local(v1n, wn)
        ur = self.chart_inverse(v1n, wn, v1, w)
        log_alpha = log_in - log_i + self.log_q(Mn, bn, dtn, ur) - self.log_q(M, b, dt, u)
        acc = valid & (jnp.log(jax.random.uniform(k_u, (), self.dtype)) < log_alpha)   # NaN refuses

        def pick(new, old):
            return jnp.where(acc, new, old)
        return (pick(v1n, v1), pick(wn, w), pick(log_in, log_i), pick(Mn, M), pick(bn, b), pick(dtn, dt),
                accepted + acc.astype(jnp.int32))

    def _run(self, chain, key, steps: int):
        n = chain[0].shape[0]

        def body(k, c):
            keys = jax.random.split(jax.random.fold_in(key, k), n)
            return jax.vmap(self._step_one)(c, keys)
        return jax.lax.fori_loop(0, steps, body, chain)

    def steps(self, chain, key, steps: int):
        """Advance every chain `steps` steps (compiled once per step count)."""
        out = self._steps(chain, key, int(steps))
        jax.block_until_ready(out)
        return out

    @staticmethod
    def states(chain) -> np.ndarray:
        return np.concatenate([np.asarray(chain[0], np.float64), np.asarray(chain[1], np.float64)], axis=1)


def bench_jax(scene, variant, states, *, dt_fixed, dt_max, precision="f64", steps=10, repeats=5, seed=0) -> dict:
    """steps/s of the JAX peer (compilation and a warm-up batch excluded), in this process."""
    peer = JaxChains(scene, variant, dt_fixed=dt_fixed, dt_max=dt_max, precision=precision)
    chain = peer.init(states)
    key = jax.random.PRNGKey(seed)
    chain = peer.steps(chain, key, steps)           # compiles
    rates = []
    for r in range(repeats):
        t = time.perf_counter()
        chain = peer.steps(chain, jax.random.fold_in(key, r + 1), steps)
        rates.append(steps * len(states) / (time.perf_counter() - t))
    acc = float(np.asarray(chain[6]).sum()) / ((repeats + 1) * steps * len(states))
    return dict(steps_per_s=statistics.median(rates), min=min(rates), max=max(rates), chains=len(states),
                acceptance=acc, jax_version=jax.__version__)


def run_in_child(scene, variant, states, *, dt_fixed, dt_max, precision="f64", steps=10, repeats=0, seed=0,
                 drop_det_m=False, timeout=3600) -> dict:
    """The peer in a child process (see the module's note): with repeats = 0, `steps` steps
    of every chain from `states` -> dict(states=final states, accepted=per chain); with
    repeats > 0, bench_jax's row."""
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        args = dict(scene=scene.as_dict(), variant=variant, dt_fixed=float(dt_fixed), dt_max=float(dt_max),
                    precision=precision, steps=int(steps), repeats=int(repeats), seed=int(seed),
                    drop_det_m=bool(drop_det_m))
        np.savez(src, states=np.asarray(states, np.float64), args=json.dumps(args))
        subprocess.run(module_command("lrt_cl.study.jax_peer", src, dst), check=True, timeout=timeout)
        with np.load(dst) as out:
            return {k: (json.loads(str(out[k])) if k == "row" else np.asarray(out[k])) for k in out.files}


def _child(src: str, dst: str) -> None:
    with np.load(src) as f:
        states, args = f["states"], json.loads(str(f["args"]))
    scene = Scene(**args["scene"])
    if args["repeats"]:
        row = bench_jax(scene, args["variant"], states, dt_fixed=args["dt_fixed"], dt_max=args["dt_max"],
                        precision=args["precision"], steps=args["steps"], repeats=args["repeats"], seed=args["seed"])
        np.savez(dst, row=json.dumps(row))
        return
    peer = JaxChains(scene, args["variant"], dt_fixed=args["dt_fixed"], dt_max=args["dt_max"],
                     precision=args["precision"], drop_det_m=args["drop_det_m"])
    chain = peer.steps(peer.init(states), jax.random.PRNGKey(args["seed"]), args["steps"])
    np.savez(dst, states=peer.states(chain), accepted=np.asarray(chain[6]))


if __name__ == "__main__":
    _child(sys.argv[1], sys.argv[2])
