"""Reference densities rho_ref(alpha), each with its own stated error, by method (method.md 4):

- ``quadrature`` (the default): deterministic graded Gauss-Legendre quadrature in
  the (omega3, y) parametrisation (lrt_cl.references.quadrature), error by node
  doubling, 1e-10 or better in seconds;
- ``mc``: independent importance sampling (lrt_cl.references.monte_carlo).

Both are cached on disk (lrt_cl.references.store)."""
from __future__ import annotations

import json
import os
import warnings

import numpy as np

from lrt_cl.core.cache import cache_dir, code_digest
from lrt_cl.core.errors import UsageError
from lrt_cl.core.scene import Scene, _scene_of
from lrt_cl.core.version import __version__
from lrt_cl.opencl.devices import queue_info
from lrt_cl.opencl.kernel_sources import sources_hash
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references import quadrature
from lrt_cl.references.monte_carlo import (
    DEFAULT_SAMPLES,
    check_finite_result,
    check_target_eps,
    mc_reference,
    reference_to_eps,
)
from lrt_cl.references.store import _as_result, _cache_key, _from_cache, _to_cache

METHODS = ("quadrature", "mc")
#: the host code that decides a quadrature reference besides the kernels (part of its cache key)
QUADRATURE_CODE = ("lrt_cl.references.quadrature", "lrt_cl.programs.integrand")


def reference(g: float | None = None, ra: float | None = None, *, scene: Scene | None = None,
              method: str = "quadrature", eps: float | None = None, samples: float | None = None,
              queue=None, device: str | None = None, cache: bool = True, progress: bool | None = None,
              **mc_options) -> dict:
    """Reference density of the arrival angle for one scene.

    Give either (g, ra) for a grid cell or a Scene.  ``method`` is
    ``"quadrature"`` (eps: its error target, default 1e-10) or ``"mc"`` (samples,
    default monte_carlo.DEFAULT_SAMPLES, or eps: grown until eps_est <= eps; mc_options go to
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
        return mc_reference(scene=scene, samples=DEFAULT_SAMPLES if samples is None else samples, queue=queue,
                            device=device, cache=cache, progress=progress, **mc_options)
    if samples is not None or mc_options:
        raise UsageError(f"samples and {sorted(mc_options) or 'the Monte Carlo options'} apply to method 'mc' only")
    tol = quadrature.DEFAULT_TOL if eps is None else check_target_eps(eps, "eps")
    config = dict(scene=scene.as_dict(), method="quadrature", tol=tol,
                  quadrature_version=quadrature.QUADRATURE_VERSION, rule=code_digest(*QUADRATURE_CODE),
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
