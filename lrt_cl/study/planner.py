"""Time to accuracy: how long each variant needs to reach an error eps, predicted from a
short pilot run (`lrt-cl plan`, `lrt-cl bench --time-to-eps`).

Once a run's error falls like steps^-1/2, eps^2 * seconds is a constant of the variant, the
cell, the precision and the device.  The pilot measures it with the reference-free error
estimate (the MCSE from independent groups of chains, stats.group_error; calibrated against
exact references in docs/results.md 5), so no reference is needed for the prediction:

    seconds(eps) = mcse^2 * seconds_pilot / eps^2,   steps(eps) = mcse^2 * steps_pilot / eps^2.

A pilot is *settled* when mcse^2 * steps at its end is within SETTLED_RATIO of its value at
half the steps: before the chains have forgotten their start, or while a slow chain has not
yet been seen to move, the product still drifts and the prediction is a guess.  Only the
Hastings variants are planned by default: the MCSE of an unadjusted chain says nothing of
its bias."""
from __future__ import annotations

import json
import math

import numpy as np

from lrt_cl.core.errors import UsageError
from lrt_cl.core.estimators import ESTIMATORS, estimator_series
from lrt_cl.core.precision import PRECISIONS, Precision
from lrt_cl.core.step_params import DELTA_MAX
from lrt_cl.core.variants import HASTINGS_VARIANTS, StepBuild, Variant, f32_unadjusted_refusal, get_variant
from lrt_cl.mcmc.run import RunSession
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS, RunSpec

#: device seconds of a pilot run
DEFAULT_PILOT_SECONDS = 5.0
#: a settled pilot's mcse^2 * steps at the end and at half its steps differ by at most this factor:
#: of eight pilots checked against runs to the target (docs/results.md 6), the five within 1.06
#: predicted the time within 0.78-1.25x, the three at 1.21-1.28 within 0.69-2.46x
SETTLED_RATIO = 1.2


def planned_cases(scene, variants: list[Variant], precisions=PRECISIONS) -> list[tuple[Variant, str]]:
    """(variant, precision) pairs worth a pilot: every one that a run takes, float32's divergence
    term being the float64 drift on every cell (step_params.DIV_PRECISION), but float32 for
    nomala where it is refused (variants.f32_unadjusted_refusal)."""
    return [(v, p) for v in variants for p in precisions
            if not (p == Precision.F32 and f32_unadjusted_refusal(StepBuild(v, p), scene))]


def cost_from_series(steps, seconds, mcse) -> dict:
    """The constants eps^2 * seconds and eps^2 * steps at the end of a run's error series
    (err_steps, err_seconds, err_mcse), and whether they have settled (SETTLED_RATIO)."""
    steps, seconds, mcse = (np.asarray(x, np.float64) for x in (steps, seconds, mcse))
    if len(steps) == 0 or not np.isfinite(mcse[-1]) or mcse[-1] <= 0:
        return dict(eps2_seconds=math.inf, eps2_steps=math.inf, settled=False, drift=math.inf)
    c_steps = mcse ** 2 * steps
    half = int(np.searchsorted(steps, steps[-1] / 2))
    drift = float(c_steps[-1] / c_steps[half]) if c_steps[half] > 0 else math.inf
    return dict(eps2_seconds=float(mcse[-1] ** 2 * seconds[-1]), eps2_steps=float(c_steps[-1]),
                settled=bool(1 / SETTLED_RATIO <= drift <= SETTLED_RATIO), drift=drift)


def predict(cost: dict, eps: float) -> dict:
    """Seconds and chain-steps to reach eps from a pilot's constants."""
    return dict(seconds=cost["eps2_seconds"] / eps ** 2, steps=cost["eps2_steps"] / eps ** 2)


def pilot(variant: Variant, scene, precision="f64", *, seconds=DEFAULT_PILOT_SECONDS, chains=DEFAULT_CHAINS, seed=0,
          reference=None, queue=None, progress=False, estimator: str | None = None, step_scale: float = 1.0,
          delta_max: float = DELTA_MAX) -> dict:
    """A pilot run of `seconds` device seconds: its rate, MCSE and the constants of
    cost_from_series, of `estimator` (None: the variant's default, lrt_cl.core.estimators), and
    ``by_estimator``: those constants of each estimator, from the same chains; at the
    variant's time step times `step_scale` (RunSpec), which ``time_step`` gives (dt, or
    dt_max where dt adapts), and the preconditioner's `delta_max`.  ``reference`` only
    feeds the run record (the prediction does not use it)."""
    spec = RunSpec(variant, scene, steps=None, seconds=seconds, chains=chains, seed=seed, precision=precision,
                   estimator=estimator, step_scale=step_scale, delta_max=delta_max)
    variant = spec.variant                      # a name given to the Python API, resolved by RunSpec
    session = RunSession.new(spec, reference=reference, queue=queue)
    session.advance(progress=progress, label=f"pilot {variant.name} {precision}")
    rec = session.record()
    by_estimator = {}
    for name in ESTIMATORS:
        series = estimator_series(rec, name)
        by_estimator[name] = dict(cost_from_series(series["err_steps"], series["err_seconds"], series["err_mcse"]),
                                  mcse=float(series["err_mcse"][-1]))
    cost = {k: v for k, v in by_estimator[spec.chosen_estimator].items() if k != "mcse"}
    config = json.loads(str(rec["config"]))          # RunConfig.to_json: the step parameters at its top level
    return dict(variant=variant.name, precision=precision, estimator=spec.chosen_estimator, by_estimator=by_estimator,
                cell=scene.label(), step_scale=spec.step_scale, delta_max=spec.delta_max,
                time_step=float(config["dt_max"] if variant.adaptive else config["dt_fixed"]),
                layout=config.get("layout"),
                chains=chains, pilot_steps=int(rec["steps"]), pilot_seconds=float(rec["seconds"]),
                steps_per_s=float(rec["steps_per_s"]), acceptance=float(rec["acceptance"]),
                invalid_rate=float(rec["invalid_rate"]), mcse=by_estimator[spec.chosen_estimator]["mcse"], **cost)


def _positive_list(name: str, values) -> list[float]:
    """`values` as floats, refused unless there is one at least and all are finite and > 0."""
    values = [float(x) for x in values]
    if not values or not all(math.isfinite(x) and x > 0 for x in values):
        raise UsageError(f"{name} must be positive numbers, got {values!r}")
    return values


def plan(scene, eps: float, *, budget: float | None = None, variants=HASTINGS_VARIANTS, precisions=PRECISIONS,
         pilot_seconds=DEFAULT_PILOT_SECONDS, chains=DEFAULT_CHAINS, seed=0, reference=None, queue=None,
         progress=False, on_pilot=None, estimator: str | None = None, step_scales=(1.0,),
         delta_maxes=(DELTA_MAX,)) -> list[dict]:
    """Pilot every planned (variant, precision) at each of `step_scales` (multiples of its
    time step, RunSpec.step_scale) and, where it has the preconditioner, each of
    `delta_maxes` (M = G^T G + I / delta_max^2; a T = 1 variant at DELTA_MAX alone), and
    rank them by predicted seconds to eps (settled pilots first); each row adds
    ``predicted_seconds``, ``predicted_steps`` and ``fits`` (within `budget` seconds, where
    one is given).  on_pilot(row) after each.  ``estimator``: the histogram whose MCSE is
    predicted (None: each variant's default)."""
    eps = float(eps)
    if not (math.isfinite(eps) and 0 < eps < 1):
        raise UsageError(f"eps must lie in (0, 1), got {eps!r}")
    if budget is not None and not (math.isfinite(budget) and budget > 0):
        raise UsageError(f"budget must be a positive number of seconds, got {budget!r}")
    cases = planned_cases(scene, [get_variant(v) for v in variants], precisions)    # names resolved here
    step_scales, delta_maxes = _positive_list("step_scales", step_scales), _positive_list("delta_maxes", delta_maxes)
    settings = [(v, p, scale, dm) for v, p in cases for scale in step_scales
                for dm in (delta_maxes if v.precond else [DELTA_MAX])]
    if not cases:
        raise UsageError("nothing to plan: no variant and precision left (float32 is planned only where "
                         "its divergence term is known to be right)")
    rows = []
    for variant, precision, scale, dm in settings:
        row = pilot(variant, scene, precision, seconds=pilot_seconds, chains=chains, seed=seed,
                    reference=reference, queue=queue, progress=progress, estimator=estimator, step_scale=scale,
                    delta_max=dm)
        p = predict(row, eps)
        row.update(eps=eps, predicted_seconds=p["seconds"], predicted_steps=p["steps"],
                   fits=None if budget is None else bool(p["seconds"] <= budget))
        for c in row["by_estimator"].values():
            c["predicted_seconds"] = predict(c, eps)["seconds"]
        rows.append(row)
        if on_pilot is not None:
            on_pilot(row)
    rows.sort(key=lambda r: (not r["settled"], r["predicted_seconds"]))
    return rows


def best(rows: list[dict]) -> dict | None:
    """The first settled row that fits the budget (rows as plan() ranks them), else None."""
    return next((r for r in rows if r["settled"] and r["fits"] is not False), None)
