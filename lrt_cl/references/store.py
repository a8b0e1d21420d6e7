"""Reference densities on disk: the cache of computed references (keyed by everything that
changes a result: lrt_cl.references.methods and monte_carlo make the keys), and the reference
files that `lrt-cl reference` writes and runs read, checked as they are loaded (no pickles).
A reference's fields: rho (density per steradian), rho_err, edges_deg, eps_est, seconds and
the method's own."""
from __future__ import annotations

import hashlib
import json
import os

import numpy as np

from lrt_cl.core.errors import ResultFileError
from lrt_cl.core.results_io import check_writable, load_npz, save_npz_atomic

REFERENCE_FIELDS = {"rho": (1,), "rho_err": (1,), "edges_deg": (1,), "seconds": (0,), "eps_est": (0,)}


def _cache_key(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:20]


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
