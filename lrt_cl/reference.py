"""Reference densities rho_ref(alpha) by independent importance sampling
(method.md 4, kernels/reference.cl), with their own error from independent
batches, cached on disk.

The estimator: v1 from a mixture of the uniform sphere and a polar-uniform
density about -e_x (evens the per-bin error towards alpha = 180 deg), omega2
from a one-sample MIS mixture of the cos^g lobe and hole-point aiming.
Weights I/p are binned by alpha on the host in float64.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time

import numpy as np
import pyopencl as cl
import pyopencl.array as cla

from . import __version__
from .device import get_queue, local_size_for, queue_info
from .kernel_build import build_program, check_precision, real_dtype, sources_hash
from .progress import Progress
from .results_io import ResultFileError, check_writable, load_npz, save_npz_atomic
from .scene import Scene

#: Bump whenever the estimator changes what it computes (cache key).
ESTIMATOR_VERSION = 1
#: Probability of the hole-aiming strategy for omega2 (MIS, balance heuristic).
DEFAULT_HOLE_FRACTION = 0.5
#: Probability of the polar-uniform strategy for v1.
DEFAULT_THETA_FRACTION = 0.8
#: Independent batches for the error estimate.
DEFAULT_BATCHES = 32
#: Samples per kernel launch (memory: 12 bytes each in float64).
LAUNCH_SIZE = 1 << 20

REFERENCE_FIELDS = {"rho": (1,), "rho_err": (1,), "edges_deg": (1,), "samples": (0,),
                    "seconds": (0,), "eps_est": (0,)}


def relative_rms_error(rho, rho_ref, weights=None) -> float:
    """The preprint's relative mean-square deviation (method.md 3):
    sqrt(sum (rho - rho_ref)^2 / sum rho_ref^2), optionally weighted per bin."""
    rho, rho_ref = np.asarray(rho, float), np.asarray(rho_ref, float)
    w = np.ones_like(rho_ref) if weights is None else np.asarray(weights, float)
    return float(np.sqrt(np.sum(w * (rho - rho_ref) ** 2) / np.sum(w * rho_ref ** 2)))


def density_from_sums(sums, solid_angles):
    """Normalised density per steradian from per-bin sums: sum rho dOmega = 1."""
    sums = np.asarray(sums, dtype=np.float64)
    total = sums.sum(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, sums / (total * solid_angles), 0.0)


def _as_count(name, value, minimum=1) -> int:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(f) or f != int(f) or f < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(f)


def _check_fraction(name, x) -> float:
    x = float(x)
    if not 0.0 <= x < 1.0 or not math.isfinite(x):
        raise ValueError(f"{name} must lie in [0, 1), got {x}")
    return x


class ReferenceSampler:
    """The device sampler: weights and bins, or states and log-weights."""

    def __init__(self, queue, scene: Scene, precision: str = "f64",
                 hole_fraction: float = DEFAULT_HOLE_FRACTION, theta_fraction: float = DEFAULT_THETA_FRACTION):
        check_precision(precision)
        self.queue, self.scene, self.precision = queue, scene, precision
        self.dtype = real_dtype(precision)
        self.hole_fraction = _check_fraction("hole_fraction", hole_fraction)
        self.theta_fraction = _check_fraction("theta_fraction", theta_fraction)
        program = build_program(queue.context, scene, precision, "reference.cl")
        self._weights = cl.Kernel(program, "reference_weights")
        self._states_at = cl.Kernel(program, "reference_states_at")

    def _args(self, seed, offset):
        return (np.uint32(seed), np.uint64(offset), self.dtype(self.hole_fraction), self.dtype(self.theta_fraction))

    def _local(self, n: int):
        return local_size_for(self.queue.device, (n,))

    def weights(self, seed: int, offset: int, n: int):
        w = cla.empty(self.queue, n, self.dtype)
        b = cla.empty(self.queue, n, np.int32)
        self._weights(self.queue, (n,), self._local(n), *self._args(seed, offset), w.data, b.data)
        return w.get().astype(np.float64), b.get()

    def states(self, seed: int, offset: int, n: int):
        """States and log-weights of samples offset .. offset + n - 1."""
        return self.states_at(seed, np.arange(offset, offset + n, dtype=np.uint64))

    def states_at(self, seed: int, index) -> tuple:
        """States and log-weights of the given sample indices."""
        index = np.ascontiguousarray(index, dtype=np.uint64)
        n = len(index)
        if n == 0:
            return np.zeros((0, 6)), np.zeros(0)
        d_index = cla.to_device(self.queue, index)
        s = cla.empty(self.queue, 6 * n, self.dtype)
        lw = cla.empty(self.queue, n, self.dtype)
        self._states_at(self.queue, (n,), self._local(n), np.uint32(seed), d_index.data, self.dtype(self.hole_fraction),
                        self.dtype(self.theta_fraction), s.data, lw.data)
        return s.get().reshape(n, 6).astype(np.float64), lw.get().astype(np.float64)


def cache_dir() -> str:
    return os.environ.get("LRT_CL_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "lrt_cl")


def _cache_key(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:20]


def reference(g: float | None = None, ra: float | None = None, samples: float = 1e8, *,
              scene: Scene | None = None, precision: str = "f64", seed: int = 0,
              batches: int = DEFAULT_BATCHES, hole_fraction: float = DEFAULT_HOLE_FRACTION,
              theta_fraction: float = DEFAULT_THETA_FRACTION, queue=None, device: str | None = None,
              cache: bool = True, progress: bool | None = None) -> dict:
    """Reference density of the arrival angle for one scene.

    Give either (g, ra) for a grid cell or a Scene.  Returns a dict with
    ``rho`` (density per steradian, sum rho dOmega = 1), ``rho_err`` (one sigma
    per bin, from independent batches), ``edges_deg``, ``samples``, ``seconds``,
    ``eps_est`` (estimated relative RMS error of rho), ``valid_fraction`` and
    ``config`` (JSON text).  Cached under $LRT_CL_CACHE (default
    ~/.cache/lrt_cl) keyed by everything that changes the result, the kernel
    sources and the package version among them.
    """
    if scene is None:
        if g is None or ra is None:
            raise ValueError("give g and ra, or a Scene")
        scene = Scene.cell(g, ra)
    elif g is not None or ra is not None:
        raise ValueError("give g and ra, or a Scene, not both")
    check_precision(precision)
    samples = _as_count("samples", samples)
    batches = _as_count("batches", batches, minimum=2)
    seed = _as_count("seed", seed, minimum=0)
    if seed >= 2 ** 32:
        raise ValueError(f"seed must be < 2**32, got {seed}")
    per_batch = -(-samples // batches)
    config = dict(scene=scene.as_dict(), precision=precision, seed=seed, samples=per_batch * batches,
                  batches=batches, hole_fraction=float(hole_fraction), theta_fraction=float(theta_fraction),
                  estimator_version=ESTIMATOR_VERSION, kernels=sources_hash(), version=__version__)
    path = os.path.join(cache_dir(), "reference", _cache_key(config) + ".npz")
    if cache and os.path.isfile(path):
        try:
            data = load_npz(path, REFERENCE_FIELDS, "reference")
            if str(data.get("config")) == json.dumps(config, sort_keys=True):
                return _as_result(data)
        except ResultFileError:
            pass  # a damaged cache entry is recomputed and replaced
    queue = queue or get_queue(device)
    sampler = ReferenceSampler(queue, scene, precision, hole_fraction, theta_fraction)
    sums = np.zeros((batches, scene.bins))
    n_valid = 0
    bar = Progress(per_batch * batches, f"reference {scene.label()}", "samples", enabled=progress)
    t0 = time.perf_counter()
    done = 0
    for b in range(batches):
        start = b * per_batch
        while start < (b + 1) * per_batch:
            n = min(LAUNCH_SIZE, (b + 1) * per_batch - start)
            w, bins = sampler.weights(seed, start, n)
            sums[b] += np.bincount(bins, weights=w, minlength=scene.bins)
            n_valid += int(np.count_nonzero(w))
            start += n
            done += n
            bar.update(done)
    seconds = time.perf_counter() - t0
    bar.close()
    res = summarize_batches(sums, scene)
    res.update(samples=np.int64(per_batch * batches), seconds=np.float64(seconds),
               valid_fraction=np.float64(n_valid / (per_batch * batches)),
               sums_by_batch=sums, config=np.str_(json.dumps(config, sort_keys=True)),
               device=np.str_(queue_info(queue).label), version=np.str_(__version__))
    if cache:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        save_npz_atomic(path, **res)
    return _as_result(res)


def check_target_eps(target, name: str = "target eps") -> float:
    """A reference error target: a finite number in (0, 1)."""
    if not (isinstance(target, (int, float)) and math.isfinite(target) and 0 < target < 1):
        raise ValueError(f"{name} must lie in (0, 1), got {target!r}")
    return float(target)


def reference_to_eps(target: float, *, scene: Scene, pilot: float = 2e7, seed: int = 0, max_samples: float = 1e11,
                     **kw) -> dict:
    """A reference with eps_est <= target: a pilot of `pilot` samples, then the
    size projected from eps ~ n^-1/2 (+15 %), repeated until reached.  The sizes
    are deterministic, so a repeated call finds every step in the cache.  Refuses
    (ValueError, before sampling) a target whose projection exceeds max_samples."""
    target = check_target_eps(target)
    n = _as_count("pilot", pilot)
    ref = reference(scene=scene, samples=n, seed=seed, **kw)
    while ref["eps_est"] > target:
        n = math.ceil(n * (ref["eps_est"] / target) ** 2 * 1.15 / 1e6) * 1e6
        if n > max_samples:
            raise ValueError(f"{scene.label()}: eps_est {target:g} needs about {n:.3g} reference samples "
                             f"(pilot eps_est {ref['eps_est']:.3g}), above max_samples {max_samples:.3g}")
        ref = reference(scene=scene, samples=n, seed=seed, **kw)
    return ref


def summarize_batches(sums: np.ndarray, scene: Scene) -> dict:
    """rho, rho_err and eps_est from per-batch weight sums (batches x bins)."""
    dom = scene.bin_solid_angles
    rho = density_from_sums(sums.sum(axis=0), dom)
    rho_b = density_from_sums(sums, dom)
    rho_err = rho_b.std(axis=0, ddof=1) / math.sqrt(sums.shape[0])
    eps_est = float(np.sqrt(np.sum(rho_err ** 2) / np.sum(rho ** 2))) if rho.any() else float("inf")
    return dict(rho=rho, rho_err=rho_err, edges_deg=scene.edges_deg, eps_est=np.float64(eps_est))


def _as_result(data: dict) -> dict:
    out = dict(data)
    for k in ("samples",):
        out[k] = int(out[k])
    for k in ("seconds", "eps_est", "valid_fraction"):
        if k in out:
            out[k] = float(out[k])
    return out


def check_reference(ref, source: str) -> None:
    """A reference (loaded or given as a dict) must hold finite, non-negative
    rho and rho_err of one shape; raises ResultFileError naming `source`."""
    if not hasattr(ref, "get") or ref.get("rho") is None or ref.get("rho_err") is None:
        raise ResultFileError(f"{source}: a reference needs 'rho' and 'rho_err' arrays")
    rho, err = np.asarray(ref["rho"]), np.asarray(ref["rho_err"])
    if rho.ndim != 1 or rho.shape != err.shape:
        raise ResultFileError(f"{source}: rho and rho_err must be 1-D arrays of one shape, got {rho.shape}, "
                              f"{err.shape}")
    if rho.dtype.kind not in "fiu" or err.dtype.kind not in "fiu":
        raise ResultFileError(f"{source}: rho and rho_err must be numeric, got {rho.dtype}, {err.dtype}")
    if not (np.all(np.isfinite(rho)) and np.all(np.isfinite(err)) and rho.min() >= 0 and err.min() >= 0):
        raise ResultFileError(f"{source}: rho and rho_err must be finite and >= 0")


def load_reference(path: str) -> dict:
    """A reference npz written by `lrt-cl reference` (checked, no pickles)."""
    data = load_npz(path, REFERENCE_FIELDS, "reference")
    if data["rho"].shape != data["rho_err"].shape or data["edges_deg"].shape[0] != data["rho"].shape[0] + 1:
        raise ResultFileError(f"{path}: inconsistent shapes of rho, rho_err and edges_deg")
    check_reference(data, path)
    return _as_result(data)


def save_reference(path: str, ref: dict) -> None:
    check_writable(path)
    save_npz_atomic(path, **{k: v for k, v in ref.items()})
