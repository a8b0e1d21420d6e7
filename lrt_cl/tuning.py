"""Pilot tuning of fixed dt (variants 5, 7) and dt_max (T = 1 variants).

A short pilot from the exact start measures the acceptance rate at candidate
time steps; bisection in log dt finds the step that hits the target.  The
result is frozen before counting starts: adapting during counting would break
the Markov property (method.md 10).  Deterministic for a given seed."""
from __future__ import annotations

import math

from .chains import Chains
from .variants import PILOT_TARGET_MALA, PILOT_TARGET_RW, Variant

PILOT_CHAINS = 1024
PILOT_STEPS = 20
PILOT_ITERATIONS = 12
DT_BRACKET = (1e-9, 10.0)


def tune_time_step(queue, scene, variant: Variant, start_states, seed: int, precision: str, *, kappa: float,
                   h: float, h2: float, reg: float, target: float | None = None,
                   steps: int = PILOT_STEPS, iterations: int = PILOT_ITERATIONS) -> dict:
    """Returns dict(dt, acceptance, target, trace) for the variant's tuned step
    (dt_fixed for fixed-dt variants, dt_max for adaptive ones)."""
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
                    kappa=kappa, h=h, h2=h2, reg=reg, groups=1)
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
