"""Pilot tuning of fixed dt (variants 5, 7) and dt_max (T = 1 variants).

A short pilot from the exact start measures the acceptance rate at candidate
time steps; bisection in log dt finds the step that hits the target.  The
result is frozen before counting starts: adapting during counting would break
the Markov property (method.md 10).  Deterministic for a given seed."""
from __future__ import annotations

import math

from .chains import Chains
from .widths import choose_split
from .variants import (DELTA_MAX, DT_FIXED_PREPRINT, DT_MAX, FD_STEPS, KAPPA, PILOT_TARGET_MALA,
                       PILOT_TARGET_RW, Variant, get_variant, resolve_broken_term)

PILOT_CHAINS = 1024
PILOT_STEPS = 20
PILOT_ITERATIONS = 12
DT_BRACKET = (1e-9, 10.0)


def tune_time_step(queue, scene, variant: Variant, start_states, seed: int, precision: str, *, kappa: float,
                   h: float, h2: float, reg: float, target: float | None = None,
                   steps: int = PILOT_STEPS, iterations: int = PILOT_ITERATIONS,
                   broken_term: str | None = None) -> dict:
    """Returns dict(dt, acceptance, target, trace) for the variant's tuned step
    (dt_fixed for fixed-dt variants, dt_max for adaptive ones).  ``broken_term``: the
    pilot runs the broken control's kernel (variants.BROKEN_TERMS), as a bug would."""
    if not variant.hastings:
        raise ValueError("the pilot needs an acceptance rate: tune the Hastings twin instead")
    if target is None:
        target = PILOT_TARGET_MALA if variant.grad else PILOT_TARGET_RW
    n = len(start_states)
    lo, hi = (math.log(x) for x in DT_BRACKET)
    trace = []
    best = None
    for it in range(iterations):
        dt = math.exp(0.5 * (lo + hi))
        ch = Chains(queue, scene, variant, n, seed + 7919 * (it + 1), precision, dt_fixed=dt, dt_max=dt,
                    kappa=kappa, h=h, h2=h2, reg=reg, groups=1, broken_term=broken_term)
        ch.set_states(start_states)
        ch.advance(steps)
        acc = ch.statistics()["acceptance"]
        trace.append((dt, acc))
        if best is None or abs(acc - target) < abs(best[1] - target):
            best = (dt, acc)
        if acc > target:
            lo = math.log(dt)
        else:
            hi = math.log(dt)
    return dict(dt=best[0], acceptance=best[1], target=target, trace=trace, chains=n, steps=steps)


def resolve_time_steps(variant, scene, queue, states, seed, precision, kappa, h, h2, reg,
                       dt=None, dt_max=None, broken_term: str | None = None) -> dict:
    """dt_fixed, dt_max and the pilot record for a variant (method.md 8, 10)."""
    pilot = None
    rule = variant.dt_rule
    dt_fixed = dt if dt is not None else DT_FIXED_PREPRINT
    dmax = dt_max if dt_max is not None else DT_MAX
    if rule == "pilot" and dt is None:
        pilot = tune_time_step(queue, scene, variant, states[:PILOT_CHAINS], seed, precision,
                               kappa=kappa, h=h, h2=h2, reg=reg, broken_term=broken_term)
        dt_fixed = pilot["dt"]
    elif rule.startswith("pilot-max") and dt_max is None:
        twin = get_variant(rule.split(":", 1)[1]) if ":" in rule else variant
        pilot = tune_time_step(queue, scene, twin, states[:PILOT_CHAINS], seed, precision,
                               kappa=kappa, h=h, h2=h2, reg=reg, broken_term=broken_term)
        pilot["tuned_variant"] = twin.name
        dmax = pilot["dt"]
    return dict(dt_fixed=dt_fixed, dt_max=dmax, pilot=pilot)


def tuned_chains(queue, scene, variant, states, seed: int, precision: str = "f64", *, groups: int = 1,
                 dt=None, dt_max=None, kappa: float = KAPPA, delta_max: float = DELTA_MAX,
                 drop_det_m: bool = False, scalar_constraints: bool = False, broken_term: str | None = None,
                 split: bool | None = None, **layout) -> tuple[Chains, dict]:
    """An ensemble of a variant placed at `states`, its time steps tuned as a
    run tunes them (default FD steps of the precision); returns (chains, time steps).
    ``split=None``: the layout chooser's choice (widths.choose_split).
    `layout`: Chains' keywords that change only the speed (local_size, width, atomic_count)."""
    v = get_variant(variant)
    h, h2 = FD_STEPS[precision]
    reg = 1.0 / delta_max ** 2
    broken_term = resolve_broken_term(drop_det_m, broken_term)
    ts = resolve_time_steps(v, scene, queue, states, seed, precision, kappa, h, h2, reg, dt, dt_max,
                            broken_term=broken_term)
    kw = dict(dt_fixed=ts["dt_fixed"], dt_max=ts["dt_max"], kappa=kappa, h=h, h2=h2, reg=reg, groups=groups,
              scalar_constraints=scalar_constraints, broken_term=broken_term)
    if split is None:
        split = choose_split(queue.device, v.name, precision, scalar_constraints)
    ens = Chains(queue, scene, v, len(states), seed, precision, split=split, **kw, **layout)
    ens.set_states(states)
    return ens, ts
