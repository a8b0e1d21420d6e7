"""One run: an ensemble of chains of one variant in one scene, with its error
series (method.md 3) and run statistics.  `lrt_cl.run(...)` and `lrt-cl run`."""
from __future__ import annotations

import json
import math
import time

import numpy as np

from . import __version__
from .chains import DEFAULT_GROUPS, Chains
from .device import get_queue, queue_info
from .kernel_build import check_precision
from .progress import Progress
from .reference import load_reference, reference as compute_reference
from .results_io import ResultFileError, json_field, load_npz, save_npz_atomic
from .scene import Scene
from .start import START_MODES, start_states
from .stats import errors_against, group_error
from .tuning import PILOT_CHAINS, tune_time_step
from .variants import (DELTA_MAX, DT_FIXED_PREPRINT, DT_MAX, FD_STEPS, KAPPA, get_variant)

DEFAULT_CHAINS = 16384
#: error-series points per decade of steps
RECORD_PER_DECADE = 10
#: samples of the reference computed when a run is given none
DEFAULT_REFERENCE_SAMPLES = 2e7

RUN_FIELDS = {"counts": (1,), "counts_by_group": (2,), "steps": (0,), "seconds": (0,), "acceptance": (0,),
              "err_steps": (1,), "err_eps": (1,), "err_eps_omega": (1,), "err_seconds": (1,), "config": (0,)}


def record_points(n_iter: int, per_decade: int = RECORD_PER_DECADE) -> np.ndarray:
    """Iteration counts (1..n_iter) at which the error is recorded, log-spaced."""
    if n_iter < 1:
        return np.zeros(0, np.int64)
    k = max(1, int(math.ceil(per_decade * math.log10(max(n_iter, 1)))))
    pts = np.unique(np.round(np.logspace(0, math.log10(n_iter), k + 1)).astype(np.int64))
    return pts[(pts >= 1) & (pts <= n_iter)]


def _positive(name, x, integer=False):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {x!r}") from None
    if not math.isfinite(v) or v <= 0 or (integer and v != int(v)):
        raise ValueError(f"{name} must be a positive {'integer' if integer else 'number'}, got {x!r}")
    return int(v) if integer else v


def resolve_time_steps(variant, scene, queue, states, seed, precision, kappa, h, h2, reg,
                       dt=None, dt_max=None) -> dict:
    """dt_fixed, dt_max and the pilot record for a variant (method.md 8, 10)."""
    pilot = None
    rule = variant.dt_rule
    dt_fixed = dt if dt is not None else DT_FIXED_PREPRINT
    dmax = dt_max if dt_max is not None else DT_MAX
    if rule == "pilot" and dt is None:
        pilot = tune_time_step(queue, scene, variant, states[:PILOT_CHAINS], seed, precision,
                               kappa=kappa, h=h, h2=h2, reg=reg)
        dt_fixed = pilot["dt"]
    elif rule.startswith("pilot-max") and dt_max is None:
        twin = get_variant(rule.split(":", 1)[1]) if ":" in rule else variant
        pilot = tune_time_step(queue, scene, twin, states[:PILOT_CHAINS], seed, precision,
                               kappa=kappa, h=h, h2=h2, reg=reg)
        pilot["tuned_variant"] = twin.name
        dmax = pilot["dt"]
    return dict(dt_fixed=dt_fixed, dt_max=dmax, pilot=pilot)


def run(variant, g=None, ra=None, steps=1e6, *, chains: int | None = None, seed: int = 0,
        precision: str = "f64", reference=None, scene: Scene | None = None, start: str = "exact",
        groups: int = DEFAULT_GROUPS, dt: float | None = None, dt_max: float | None = None,
        kappa: float = KAPPA, h: float | None = None, h2: float | None = None, delta_max: float = DELTA_MAX,
        drop_det_m: bool = False, scalar_constraints: bool = False, record_per_decade: int = RECORD_PER_DECADE,
        queue=None, device: str | None = None, progress: bool | None = None) -> dict:
    """Run `steps` total chain-steps of a variant; returns the run record.

    The record has ``counts`` (bins, uint64), ``counts_by_group``, ``steps``,
    ``seconds``, ``acceptance``, the error series ``err_steps``, ``err_eps``,
    ``err_eps_omega``, ``err_mcse``, ``err_seconds``, the run statistics and
    ``config`` (JSON text of every parameter).  ``reference`` is a reference
    dict, a path to a reference npz, or None (computed and cached)."""
    v = get_variant(variant)
    check_precision(precision)
    if scene is None:
        if g is None or ra is None:
            raise ValueError("give g and ra, or a Scene")
        scene = Scene.cell(g, ra)
    if start not in START_MODES:
        raise ValueError(f"start must be one of {START_MODES}, got {start!r}")
    chains = DEFAULT_CHAINS if chains is None else _positive("chains", chains, integer=True)
    steps = _positive("steps", steps)
    seed = int(seed)
    if not 0 <= seed < 2 ** 32:
        raise ValueError(f"seed must lie in [0, 2**32), got {seed}")
    kappa = _positive("kappa", kappa)
    h = FD_STEPS[precision][0] if h is None else _positive("h", h)
    h2 = FD_STEPS[precision][1] if h2 is None else _positive("h2", h2)
    delta_max = _positive("delta_max", delta_max)
    if dt is not None:
        dt = _positive("dt", dt)
    if dt_max is not None:
        dt_max = _positive("dt_max", dt_max)
    reg = 1.0 / delta_max ** 2
    n_iter = max(1, int(math.ceil(steps / chains)))

    if reference is None:
        ref = compute_reference(scene=scene, samples=DEFAULT_REFERENCE_SAMPLES, seed=0, queue=queue, device=device)
    elif isinstance(reference, str):
        ref = load_reference(reference)
    else:
        ref = reference
    rho_ref = np.asarray(ref["rho"], np.float64)
    if rho_ref.shape != (scene.bins,):
        raise ValueError(f"reference has {rho_ref.shape[0]} bins, the scene {scene.bins}")

    queue = queue or get_queue(device)
    states, start_info = start_states(queue, scene, chains, seed, precision, start)
    ts = resolve_time_steps(v, scene, queue, states, seed, precision, kappa, h, h2, reg, dt, dt_max)
    ens = Chains(queue, scene, v, chains, seed, precision, dt_fixed=ts["dt_fixed"], dt_max=ts["dt_max"],
                 kappa=kappa, h=h, h2=h2, reg=reg, groups=groups, drop_det_m=drop_det_m,
                 scalar_constraints=scalar_constraints)
    ens.set_states(states)
    ens.finish()

    dom = scene.bin_solid_angles
    points = record_points(n_iter, record_per_decade)
    series = {k: [] for k in ("err_steps", "err_eps", "err_eps_omega", "err_mcse", "err_seconds")}
    bar = Progress(n_iter * chains, f"{v.name} {scene.label()}", "steps", enabled=progress)
    seconds = 0.0
    done = 0
    for p in points:
        t0 = time.perf_counter()
        ens.advance(int(p) - done)
        ens.finish()
        seconds += time.perf_counter() - t0
        done = int(p)
        cbg = ens.flush()
        eps, eps_o = errors_against(cbg.sum(axis=0), dom, rho_ref)
        ge = group_error(cbg, dom)
        series["err_steps"].append(done * chains)
        series["err_eps"].append(eps)
        series["err_eps_omega"].append(eps_o)
        series["err_mcse"].append(ge["eps_mcse"])
        series["err_seconds"].append(seconds)
        bar.update(done * chains, f"eps {eps:.3g}")
    bar.close()

    cbg = ens.counts_by_group
    counts = cbg.sum(axis=0).astype(np.uint64)
    stats = ens.statistics()
    ge = group_error(cbg, dom)
    total_steps = n_iter * chains
    config = dict(variant=v.name, variant_number=v.number, scene=scene.as_dict(), steps=total_steps,
                  steps_requested=steps, chains=chains, iterations=n_iter, seed=seed, precision=precision,
                  start=start_info, groups=groups, dt_fixed=ts["dt_fixed"], dt_max=ts["dt_max"],
                  kappa=kappa, h=h, h2=h2, delta_max=delta_max, reg=reg, drop_det_m=drop_det_m,
                  scalar_constraints=scalar_constraints, pilot=ts["pilot"],
                  reference=dict(eps_est=float(ref.get("eps_est", float("nan"))),
                                 samples=int(ref.get("samples", 0))),
                  device=queue_info(queue).label, version=__version__)
    out = dict(counts=counts, counts_by_group=cbg.copy(), steps=np.int64(total_steps),
               seconds=np.float64(seconds), acceptance=np.float64(stats["acceptance"]),
               rho=ge["rho"], rho_err=ge["rho_err"], rho_ref=rho_ref,
               eps=np.float64(series["err_eps"][-1]), eps_omega=np.float64(series["err_eps_omega"][-1]),
               eps_mcse=np.float64(ge["eps_mcse"]), ess=np.float64(ge["ess"]),
               ess_per_s=np.float64(ge["ess"] / seconds if seconds > 0 else float("inf")),
               steps_per_s=np.float64(total_steps / seconds if seconds > 0 else float("inf")),
               config=np.str_(json.dumps(config, sort_keys=True)))
    for k, val in stats.items():
        out[k] = np.float64(val) if isinstance(val, float) else np.int64(val)
    for k, val in series.items():
        out[k] = np.asarray(val, np.int64 if k == "err_steps" else np.float64)
    return out


def save_run(path: str, record: dict) -> None:
    save_npz_atomic(path, **record)


def load_run(path: str) -> dict:
    """A run npz (checked, no pickles); ``config`` is parsed into a dict."""
    data = load_npz(path, RUN_FIELDS, "run")
    data["config"] = json_field(data, "config", path)
    if data["counts_by_group"].shape[1] != data["counts"].shape[0]:
        raise ResultFileError(f"{path}: counts_by_group does not match counts")
    return data
