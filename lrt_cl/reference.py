"""Reference densities rho_ref(alpha), each with its own stated error, cached on disk.

Two methods (method.md 4):

- ``quadrature`` (the default): deterministic graded Gauss-Legendre quadrature in
  the (omega3, y) parametrisation (lrt_cl/quadrature.py), error by node
  doubling, 1e-10 or better in seconds;
- ``mc``: independent importance sampling, the cross-check that shares nothing
  with the quadrature but the scene: v1 from a mixture of the uniform sphere and
  a polar-uniform density about -e_x (evens the per-bin error towards alpha =
  180 deg), omega2 from a one-sample MIS mixture of the cos^g lobe and hole-point
  aiming (kernels/reference.cl).  Weights I/p are summed by bin on the device
  (in float64); its error comes from independent batches.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
import warnings

import numpy as np
import pyopencl.array as cla

from . import __version__
from .cache import cache_dir, rule_hash, sources_hash
from .checks import check_seed
from .device import get_queue, local_size_for, queue_info
from .errors import UsageError
from .kernel_build import Launch, build_program, cell_buffer, check_precision, kernel, real_dtype
from .progress import Progress
from .results_io import ResultFileError, check_writable, load_npz, save_npz_atomic
from .scene import Scene
from .stats import density_from_sums

#: Bump whenever the estimator changes what it computes (cache key).
ESTIMATOR_VERSION = 1
#: Probability of the hole-aiming strategy for omega2 (MIS, balance heuristic).
DEFAULT_HOLE_FRACTION = 0.5
#: Probability of the polar-uniform strategy for v1.
DEFAULT_THETA_FRACTION = 0.8
#: Independent batches for the error estimate.
DEFAULT_BATCHES = 32
#: Samples per kernel launch (device memory: 12 bytes each in float64).
LAUNCH_SIZE = 1 << 22
#: Batches are whole multiples of this many samples (the sampler's widest lanes).
SAMPLE_BLOCK = 16
#: Samples per work-item of the device binning (one partial histogram each).
BIN_RUN = 1 << 12

REFERENCE_FIELDS = {"rho": (1,), "rho_err": (1,), "edges_deg": (1,), "seconds": (0,), "eps_est": (0,)}
METHODS = ("quadrature", "mc")
#: How the Monte Carlo weights are binned: on the device (the default) or on the host
#: (np.bincount of every weight: the estimator as it was, kept for the bench's comparison).
BINNINGS = ("device", "host")


def _as_count(name, value, minimum=1) -> int:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(f) or f != int(f) or f < minimum:
        raise UsageError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(f)


def _check_fraction(name, x) -> float:
    x = float(x)
    if not 0.0 <= x < 1.0 or not math.isfinite(x):
        raise UsageError(f"{name} must lie in [0, 1), got {x}")
    return x


class ReferenceSampler:
    """The device sampler: weights and bins, or states and log-weights."""

    def __init__(self, queue, scene: Scene, precision: str = "f64",
                 hole_fraction: float = DEFAULT_HOLE_FRACTION, theta_fraction: float = DEFAULT_THETA_FRACTION,
                 lanes: int | None = None, local_size: int | None = None):
        check_precision(precision)
        self.queue, self.scene, self.precision = queue, scene, precision
        self.dtype = real_dtype(precision)
        self.hole_fraction = _check_fraction("hole_fraction", hole_fraction)
        self.theta_fraction = _check_fraction("theta_fraction", theta_fraction)
        self.acc_dtype = np.float64 if queue.device.double_fp_config else np.float32
        self._acc = {"LRT_ACC_DOUBLE": int(self.acc_dtype == np.float64)}
        # the sampler's work-items hold `lanes` samples (vector code where the device builds it
        # right: lrt_cl/widths.py), chosen and built on the first draw
        self._lanes = lanes
        self.local_size = local_size    # of every launch where it divides it (None: local_size_for)
        self._weights: Launch | None = None
        self._bin_sums: Launch | None = None
        self._cell = cell_buffer(queue, scene, precision)
        scalar = build_program(queue.context, scene, precision, "reference.cl", {**self._acc, "LRT_WIDTH": 1})
        self._states_at = kernel(scalar, "reference_states_at")

    @property
    def lanes(self) -> int:
        """Samples per work-item of the weights kernel (the width probe's choice unless given)."""
        if self._lanes is None:
            from .widths import Program, width_for
            self._lanes = width_for(self.queue.device, Program("reference", self.precision))
        return self._lanes

    def _wide(self):
        if self._weights is None:
            program = build_program(self.queue.context, self.scene, self.precision, "reference.cl",
                                    {**self._acc, "LRT_WIDTH": self.lanes})
            self._weights = kernel(program, "reference_weights")
            self._bin_sums = kernel(program, "reference_bin_sums")
        return self._weights, self._bin_sums

    def _args(self, seed, offset):
        return (np.uint32(seed), np.uint64(offset), self.dtype(self.hole_fraction), self.dtype(self.theta_fraction))

    def _local(self, n: int):
        return local_size_for(self.queue.device, (n,), self.local_size)

    def _draw(self, seed: int, offset: int, n: int):
        if offset % self.lanes or n % self.lanes:
            raise UsageError(f"offset and n must be multiples of {self.lanes}, got {offset}, {n}")
        w = cla.empty(self.queue, n, self.dtype)
        b = cla.empty(self.queue, n, np.int32)
        blocks = n // self.lanes
        self._wide()[0](self.queue, (blocks,), self._local(blocks), self._cell, *self._args(seed, offset), w.data,
                        b.data)
        return w, b

    def weights(self, seed: int, offset: int, n: int):
        """Weights (float64) and bins of samples offset .. offset + n - 1, on the host."""
        w, b = self._draw(seed, offset, n)
        return w.get().astype(np.float64), b.get()

    def bin_sums(self, seed: int, offset: int, n: int):
        """The sums of the weights of samples offset .. offset + n - 1 by bin, and how
        many are valid, binned on the device (acc_dtype sums of BIN_RUN samples each,
        added in float64 here)."""
        w, b = self._draw(seed, offset, n)
        items = -(-n // BIN_RUN)
        partial = cla.empty(self.queue, items * self.scene.bins, self.acc_dtype)
        valid = cla.empty(self.queue, items, np.uint32)
        self._wide()[1](self.queue, (items,), self._local(items), w.data, b.data, np.int32(n), np.int32(BIN_RUN),
                        partial.data, valid.data)
        sums = partial.get().reshape(items, self.scene.bins).astype(np.float64).sum(axis=0)
        return sums, int(valid.get().astype(np.int64).sum())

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
        self._states_at(self.queue, (n,), self._local(n), self._cell, np.uint32(seed), d_index.data,
                        self.dtype(self.hole_fraction), self.dtype(self.theta_fraction), s.data, lw.data)
        return s.get().reshape(n, 6).astype(np.float64), lw.get().astype(np.float64)


def _cache_key(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:20]


def _scene_of(g, ra, scene) -> Scene:
    if scene is None:
        if g is None or ra is None:
            raise UsageError("give g and ra, or a Scene")
        return Scene.cell(g, ra)
    if g is not None or ra is not None:
        raise UsageError("give g and ra, or a Scene, not both")
    return scene


def _from_cache(path: str, config: dict):
    if os.path.isfile(path):
        try:
            data = load_npz(path, REFERENCE_FIELDS, "reference")
            if str(data.get("config")) == json.dumps(config, sort_keys=True):
                return _as_result(data)
        except ResultFileError:
            pass  # a damaged cache entry is recomputed and replaced
    return None


def _to_cache(path: str, res: dict) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    save_npz_atomic(path, **res)


def reference(g: float | None = None, ra: float | None = None, *, scene: Scene | None = None,
              method: str = "quadrature", eps: float | None = None, samples: float | None = None,
              queue=None, device: str | None = None, cache: bool = True, progress: bool | None = None,
              **mc_options) -> dict:
    """Reference density of the arrival angle for one scene.

    Give either (g, ra) for a grid cell or a Scene.  ``method`` is
    ``"quadrature"`` (eps: its error target, default 1e-10) or ``"mc"`` (samples,
    default 1e8, or eps: grown until eps_est <= eps; mc_options go to
    mc_reference).  Returns a dict with ``rho`` (density per steradian,
    sum rho dOmega = 1), ``rho_err`` (per bin: the quadrature's error estimate, or
    one sigma of Monte Carlo), ``edges_deg``, ``eps_est`` (the relative RMS error
    of rho so estimated), ``method``, ``seconds`` and ``config`` (JSON text), and
    the method's own fields (quadrature: ``nodes``, ``converged``, ``smooth``;
    mc: ``samples``, ``valid_fraction``).  Cached under $LRT_CL_CACHE (default
    ~/.cache/lrt_cl) keyed by everything that changes the result, the kernel
    sources and the package version among them.  A quadrature that cannot state
    an error within eps says so (a warning, ``converged`` False).
    """
    scene = _scene_of(g, ra, scene)
    if method not in METHODS:
        raise UsageError(f"method must be one of {METHODS}, got {method!r}")
    if method == "mc":
        if eps is not None:
            if samples is not None:
                raise UsageError("give samples or eps for method 'mc', not both")
            return reference_to_eps(eps, scene=scene, queue=queue, device=device, cache=cache, progress=progress,
                                    **mc_options)
        return mc_reference(scene=scene, samples=1e8 if samples is None else samples, queue=queue, device=device,
                            cache=cache, progress=progress, **mc_options)
    if samples is not None or mc_options:
        raise UsageError(f"samples and {sorted(mc_options) or 'the Monte Carlo options'} apply to method 'mc' only")
    from . import quadrature
    tol = quadrature.DEFAULT_TOL if eps is None else check_target_eps(eps, "eps")
    config = dict(scene=scene.as_dict(), method="quadrature", tol=tol,
                  quadrature_version=quadrature.QUADRATURE_VERSION, rule=rule_hash(quadrature),
                  kernels=sources_hash(), version=__version__)
    path = os.path.join(cache_dir(), "reference", _cache_key(config) + ".npz")
    res = _from_cache(path, config) if cache else None
    if res is None:
        queue = queue or get_queue(device)
        res = quadrature.quadrature_reference(scene, queue, tol=tol, progress=progress)
        check_finite_result(res, queue, "the quadrature")
        res.update(method=np.str_("quadrature"), config=np.str_(json.dumps(config, sort_keys=True)),
                   device=np.str_(queue_info(queue).label), version=np.str_(__version__))
        if cache:
            _to_cache(path, res)
        res = _as_result(res)
    if not (res["converged"] and res["smooth"]):
        why = (f"a lobe cosine is <= 0 at {res['outside_nodes']} nodes (the integrand is not analytic there)"
               if not res["smooth"] else f"eps_est {res['eps_est']:.3g} after {res['levels']} levels")
        warnings.warn(f"{scene.label()}: the quadrature reference does not reach eps {tol:g}: {why}; "
                      f"compare with method='mc'", stacklevel=2)
    return res


def mc_reference(g: float | None = None, ra: float | None = None, samples: float = 1e8, *,
                 scene: Scene | None = None, precision: str = "f64", seed: int = 0,
                 batches: int = DEFAULT_BATCHES, hole_fraction: float = DEFAULT_HOLE_FRACTION,
                 theta_fraction: float = DEFAULT_THETA_FRACTION, binning: str = "device", queue=None,
                 device: str | None = None, cache: bool = True, progress: bool | None = None) -> dict:
    """The Monte Carlo reference (importance sampling with MIS) of one scene: the
    fields of ``reference`` with ``rho_err`` one sigma per bin from ``batches``
    independent batches, ``samples``, ``valid_fraction`` and ``sums_by_batch``."""
    scene = _scene_of(g, ra, scene)
    check_precision(precision)
    if binning not in BINNINGS:
        raise UsageError(f"binning must be one of {BINNINGS}, got {binning!r}")
    samples = _as_count("samples", samples)
    batches = _as_count("batches", batches, minimum=2)
    seed = check_seed(seed)
    # whole blocks of SAMPLE_BLOCK samples per batch (the sampler's lanes on any device)
    per_batch = -(-samples // (batches * SAMPLE_BLOCK)) * SAMPLE_BLOCK
    config = dict(scene=scene.as_dict(), precision=precision, seed=seed, samples=per_batch * batches,
                  batches=batches, hole_fraction=float(hole_fraction), theta_fraction=float(theta_fraction),
                  estimator_version=ESTIMATOR_VERSION, sampler=rule_hash(sys.modules[__name__]),
                  kernels=sources_hash(), version=__version__)
    path = os.path.join(cache_dir(), "reference", _cache_key(config) + ".npz")
    cached = _from_cache(path, config) if cache else None
    if cached is not None:
        return cached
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
            if binning == "device":
                part, valid = sampler.bin_sums(seed, start, n)
            else:
                w, bins = sampler.weights(seed, start, n)
                part, valid = np.bincount(bins, weights=w, minlength=scene.bins), int(np.count_nonzero(w))
            sums[b] += part
            n_valid += valid
            start += n
            done += n
            bar.update(done)
    seconds = time.perf_counter() - t0
    bar.close()
    res = summarize_batches(sums, scene)
    check_finite_result(res, queue, "the Monte Carlo reference")
    res.update(method=np.str_("mc"), samples=np.int64(per_batch * batches), seconds=np.float64(seconds),
               valid_fraction=np.float64(n_valid / (per_batch * batches)),
               sums_by_batch=sums, config=np.str_(json.dumps(config, sort_keys=True)),
               device=np.str_(queue_info(queue).label), version=np.str_(__version__))
    if cache:
        _to_cache(path, res)
    return _as_result(res)


def check_finite_result(res: dict, queue, what: str) -> None:
    """A reference whose density or error is not finite is a device fault (the kernels give
    finite values wherever the device computes them right): refused before it is cached."""
    bad = [k for k in ("rho", "rho_err", "eps_est") if res.get(k) is not None and not np.all(np.isfinite(res[k]))]
    if bad:
        from .device import DeviceFault
        raise DeviceFault(f"{what} of {queue_info(queue).label} gave non-finite {', '.join(bad)}: the device "
                          "computes the kernels wrongly (nothing was cached; try another device, `lrt-cl devices`)")


def check_target_eps(target, name: str = "target eps") -> float:
    """A reference error target: a finite number in (0, 1)."""
    if not (isinstance(target, (int, float)) and math.isfinite(target) and 0 < target < 1):
        raise UsageError(f"{name} must lie in (0, 1), got {target!r}")
    return float(target)


def reference_to_eps(target: float, *, scene: Scene, pilot: float = 2e7, seed: int = 0, max_samples: float = 1e11,
                     **kw) -> dict:
    """A reference with eps_est <= target: a pilot of `pilot` samples, then the
    size projected from eps ~ n^-1/2 (+15 %), repeated until reached.  The sizes
    are deterministic, so a repeated call finds every step in the cache.  Refuses
    (ValueError, before sampling) a target whose projection exceeds max_samples."""
    target = check_target_eps(target)
    n = _as_count("pilot", pilot)
    ref = mc_reference(scene=scene, samples=n, seed=seed, **kw)
    while ref["eps_est"] > target:
        n = math.ceil(n * (ref["eps_est"] / target) ** 2 * 1.15 / 1e6) * 1e6
        if n > max_samples:
            raise UsageError(f"{scene.label()}: eps_est {target:g} needs about {n:.3g} reference samples "
                             f"(pilot eps_est {ref['eps_est']:.3g}), above max_samples {max_samples:.3g}")
        ref = mc_reference(scene=scene, samples=n, seed=seed, **kw)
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
    out["method"] = str(out.get("method", "mc"))       # files from before the quadrature are Monte Carlo
    for k in ("samples", "nodes", "levels", "outside_nodes"):
        if k in out:
            out[k] = int(out[k])
    for k in ("seconds", "eps_est", "valid_fraction", "tol", "cutoff_deg"):
        if k in out:
            out[k] = float(out[k])
    for k in ("converged", "smooth"):
        if k in out:
            out[k] = bool(out[k])
    return out


def describe_reference(ref: dict) -> str:
    """One line: the method, its size, its time and its stated error."""
    method = ref.get("method", "mc")
    if method == "quadrature":
        size = f"quadrature, {ref.get('nodes', 0):.3g} nodes"
    else:
        size = f"Monte Carlo, {ref.get('samples', 0):.3g} samples"
    return f"{size} in {ref.get('seconds', float('nan')):.1f} s, eps_est {ref['eps_est']:.3g}"


def reference_record(ref: dict) -> dict:
    """What a run records of its reference: method, eps_est and size."""
    rec = dict(method=str(ref.get("method", "mc")), eps_est=float(ref.get("eps_est", float("nan"))))
    for k in ("samples", "nodes"):
        if k in ref:
            rec[k] = int(ref[k])
    return rec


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
