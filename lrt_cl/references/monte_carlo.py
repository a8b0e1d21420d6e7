"""The Monte Carlo reference: independent importance sampling with MIS (the lobe sampler,
lrt_cl.programs.lobe_sampler), the cross-check that shares nothing with the quadrature but the
scene.  Weights I/p are summed by bin on the device (in float64); its error comes from
independent batches."""
from __future__ import annotations

import json
import math
import os
import time

import numpy as np

from lrt_cl.core.cache import cache_dir, code_digest
from lrt_cl.core.checks import check_seed
from lrt_cl.core.errors import DeviceFault, UsageError
from lrt_cl.core.precision import Precision
from lrt_cl.core.progress import Progress
from lrt_cl.core.scene import Scene, _scene_of
from lrt_cl.core.stats import density_from_sums
from lrt_cl.core.version import __version__
from lrt_cl.opencl.devices import queue_info
from lrt_cl.opencl.kernel_sources import sources_hash
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.lobe_sampler import (
    DEFAULT_HOLE_FRACTION,
    DEFAULT_THETA_FRACTION,
    LAUNCH_SIZE,
    SAMPLE_BLOCK,
    ReferenceSampler,
)
from lrt_cl.references.store import _as_result, _cache_key, _from_cache, _to_cache

#: the host code that decides a Monte Carlo reference besides the kernels (part of its cache key)
SAMPLER_CODE = ("lrt_cl.programs.lobe_sampler:ReferenceSampler", "lrt_cl.programs.lobe_sampler:BIN_RUN",
                "lrt_cl.programs.lobe_sampler:LAUNCH_SIZE",
                "lrt_cl.references.monte_carlo:mc_reference", "lrt_cl.references.monte_carlo:summarize_batches")
#: the Monte Carlo reference's samples where none are given
DEFAULT_SAMPLES = 1e8
#: Bump whenever the estimator changes what it computes (cache key).
ESTIMATOR_VERSION = 1


#: Independent batches for the error estimate.
DEFAULT_BATCHES = 32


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


def mc_reference(g: float | None = None, ra: float | None = None, samples: float = DEFAULT_SAMPLES, *,
                 scene: Scene | None = None, precision: str = "f64", seed: int = 0,
                 batches: int = DEFAULT_BATCHES, hole_fraction: float = DEFAULT_HOLE_FRACTION,
                 theta_fraction: float = DEFAULT_THETA_FRACTION, binning: str = "device", queue=None,
                 device: str | None = None, cache: bool = True, progress: bool | None = None) -> dict:
    """The Monte Carlo reference (importance sampling with MIS) of one scene: the
    fields of ``reference`` with ``rho_err`` one sigma per bin from ``batches``
    independent batches, ``samples``, ``valid_fraction`` and ``sums_by_batch``."""
    scene = _scene_of(g, ra, scene)
    precision = Precision.of(precision)
    if binning not in BINNINGS:
        raise UsageError(f"binning must be one of {BINNINGS}, got {binning!r}")
    samples = _as_count("samples", samples)
    batches = _as_count("batches", batches, minimum=2)
    seed = check_seed(seed)
    # whole blocks of SAMPLE_BLOCK samples per batch (the sampler's lanes on any device)
    per_batch = -(-samples // (batches * SAMPLE_BLOCK)) * SAMPLE_BLOCK
    config = dict(scene=scene.as_dict(), precision=precision, seed=seed, samples=per_batch * batches,
                  batches=batches, hole_fraction=float(hole_fraction), theta_fraction=float(theta_fraction),
                  estimator_version=ESTIMATOR_VERSION, sampler=code_digest(*SAMPLER_CODE),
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
