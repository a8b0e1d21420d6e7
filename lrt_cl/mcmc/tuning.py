"""Pilot tuning of fixed dt (variants 5, 7) and dt_max (T = 1 variants).

A short pilot from the exact start measures the acceptance rate at candidate
time steps; bisection in log dt finds the step that hits the target.  The
result is frozen before counting starts: adapting during counting would break
the Markov property (method.md 10).  Deterministic for a given seed."""
from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable

from lrt_cl.core.errors import DeviceChoiceError, UsageError
from lrt_cl.core.step_params import StepParams
from lrt_cl.core.variants import PILOT_TARGET_MALA, PILOT_TARGET_RW, DtRule, StepBuild, f32_divergence_warning
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.layout import Layout, choose_split, walks, walks_by_default
from lrt_cl.programs.schedules import FusedSchedule, SplitSchedule, WalkSchedule, layout_of_schedule

PILOT_CHAINS = 1024
PILOT_STEPS = 20
PILOT_ITERATIONS = 12
DT_BRACKET = (1e-9, 10.0)

#: the walk kernel evaluates the stencil of every proposal, the split step only of the valid
#: ones: the walk is chosen where at most this share of the proposals is invalid (the measured
#: crossover lies at 0.25-0.4 invalid, docs/performance.md "The walk with the stencil")
WALK_MAX_INVALID = 0.3
#: steps of the probe that measures the invalid rate (PILOT_CHAINS chains)
WALK_PROBE_STEPS = 8


def tune_time_step(queue, scene, build: StepBuild, params: StepParams, start_states, seed: int, *,
                   target: float | None = None, steps: int = PILOT_STEPS,
                   iterations: int = PILOT_ITERATIONS) -> dict:
    """Returns dict(dt, acceptance, target, trace) for the build's tuned step (dt_fixed for
    fixed-dt variants, dt_max for adaptive ones), the other step parameters as `params`
    give them.  A broken control's build (StepBuild.broken_term) pilots its own kernel, as
    a bug would."""
    variant = build.variant
    # the pilot runs the constraints' default arithmetic (scalar_constraints is a layout of the same
    # math): a run's time step does not depend on it
    build = dataclasses.replace(build, scalar_constraints=False)
    if not variant.hastings:
        raise UsageError("the pilot needs an acceptance rate: tune the Hastings twin instead")
    if target is None:
        target = PILOT_TARGET_MALA if variant.grad else PILOT_TARGET_RW
    n = len(start_states)
    lo, hi = (math.log(x) for x in DT_BRACKET)
    trace = []
    best: tuple[float, float] | None = None
    for it in range(iterations):
        dt = math.exp(0.5 * (lo + hi))
        ch = Chains(queue, scene, build, n, seed + 7919 * (it + 1), params.with_time_steps(dt, dt), groups=1)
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
    assert best is not None
    return dict(dt=best[0], acceptance=best[1], target=target, trace=trace, chains=n, steps=steps)


def resolve_time_steps(build: StepBuild, params: StepParams, scene, queue, states, seed: int,
                       dt: float | None = None, dt_max: float | None = None) -> tuple[StepParams, dict | None]:
    """The step parameters with the variant's time steps set (method.md 8, 10): `dt` and
    `dt_max` where given, else a pilot's where the variant's rule asks for one, else those of
    `params`; returns (parameters, the pilot's record or None)."""
    pilot = None
    rule = build.variant.dt_rule
    params = params.with_time_steps(dt, dt_max)
    if rule is DtRule.PILOT and dt is None:
        pilot = tune_time_step(queue, scene, build, params, states[:PILOT_CHAINS], seed)
        params = params.with_time_steps(dt_fixed=pilot["dt"])
    elif rule is DtRule.PILOT_MAX and dt_max is None:
        twin = build.variant.tuned_variant
        pilot = tune_time_step(queue, scene, build.with_variant(twin), params, states[:PILOT_CHAINS], seed)
        pilot["tuned_variant"] = twin.name
        params = params.with_time_steps(dt_max=pilot["dt"])
    return params, pilot


def scale_time_step(variant, params: StepParams, scale: float) -> StepParams:
    """The variant's time step times `scale`: dt_max where dt adapts, else dt_fixed."""
    if scale == 1:
        return params
    if variant.adaptive:
        return params.with_time_steps(dt_max=params.dt_max * scale)
    return params.with_time_steps(dt_fixed=params.dt_fixed * scale)


def walk_pays(queue, scene, build: StepBuild, params: StepParams, start_states, seed: int) -> bool:
    """Whether the split layout should run the variant as the walk kernel (kernels/entry/walk.cl):
    always where it has no stencil, never with the divergence term, else where a probe of
    WALK_PROBE_STEPS steps from `start_states` (their first PILOT_CHAINS) finds at most
    WALK_MAX_INVALID of the proposals invalid.  Deterministic for a given seed."""
    variant = build.variant
    if walks_by_default(variant) or not walks(variant):
        return walks_by_default(variant)
    n = min(PILOT_CHAINS, len(start_states))
    # the split step with the expected values, as the time step's pilot runs it: the same program
    probe = Chains(queue, scene, build, n, (seed + 104729) % 2 ** 32, params, groups=1,
                   layout=Layout.named("split"))
    probe.set_states(start_states[:probe.n])
    probe.advance(WALK_PROBE_STEPS)
    return probe.statistics()["invalid_rate"] <= WALK_MAX_INVALID


def chosen_schedule(queue, scene, build: StepBuild, params: StepParams, start_states, seed: int) -> str:
    """The schedule a run takes on this device (the name a run records, schedules.SCHEDULES):
    fused where the layout chooser finds the split step wrong here (layout.choose_split), else
    the walk where it pays (walk_pays), else the split step."""
    if not choose_split(queue.device, build):
        return FusedSchedule.name
    return WalkSchedule.name if walk_pays(queue, scene, build, params, start_states, seed) else SplitSchedule.name


def tuned_chains(queue, scene, build: StepBuild, states, seed: int, *, groups: int = 1,
                 params: StepParams | Callable[[StepBuild], StepParams] | None = None, dt: float | None = None,
                 dt_max: float | None = None, layout: Layout | None = None, expected: bool = True,
                 pilot_twin: bool = False, step_scale: float = 1.0) -> tuple[Chains, dict | None]:
    """An ensemble placed at `states`, its time steps tuned as a run tunes them; returns
    (chains, the pilot's record or None), the tuned parameters being the chains' step_params,
    their build the one the device runs (device_build).  The one pipeline of the package: a
    run (RunSession.new), validation and the bench take their chains from it.

    `params`: the step parameters before tuning, or a function of the build the device runs
    that gives them (default: its StepParams.defaults).  The pilot tunes the build itself, or
    with `pilot_twin` its correct twin (a broken control run keeps the time step of the
    correct kernel: a run's choice; validation pilots the build under test, as a bug is tuned).
    `step_scale` multiplies the tuned time step (scale_time_step).  A layout whose ``split``
    is None takes the layout chooser's choice (chosen_schedule, the walk's too where
    ``walk_steps`` is None); ``expected``: whether the chains count the expected-value
    histogram (Chains)."""
    build = device_build(queue.device, build)
    params = build.default_params(scene) if params is None else params(build) if callable(params) else params
    pilot_build = dataclasses.replace(build, broken_term=None) if pilot_twin else build
    params, pilot = resolve_time_steps(pilot_build, params, scene, queue, states, seed, dt, dt_max)
    params = scale_time_step(build.variant, params, step_scale)
    layout = Layout() if layout is None else layout
    if layout.split is None and layout.walk_steps is not None:
        layout = dataclasses.replace(layout, split=choose_split(queue.device, build))
    elif layout.split is None:
        chosen = layout_of_schedule(chosen_schedule(queue, scene, build, params, states, seed))
        layout = dataclasses.replace(layout, split=chosen.split, walk_steps=chosen.walk_steps)
    ens = Chains(queue, scene, build, len(states), seed, params, groups=groups, layout=layout, expected=expected)
    ens.set_states(states)
    return ens, pilot


def device_build(device, build: StepBuild) -> StepBuild:
    """The step build `device` runs: a float32 step evaluates its divergence term in a float64
    program between proposal and decision (StepBuild.div_in_f64), which needs float64 and the
    split step.  Without them the all-float32 step (StepBuild.all_float32), with a warning: its
    drift is not the float64 one, though a Hastings variant's target stays exact; an unadjusted
    variant, whose bias is its drift's, is refused."""
    if not build.div_in_f64:
        return build
    if not device.double_fp_config:
        why = f"{device.name.strip()} has no float64"
    elif not choose_split(device, build):
        why = f"the split step of {build.variant.name} does not run on {device.name.strip()}"
    else:
        return build
    if not build.variant.hastings:
        raise DeviceChoiceError(f"{build.variant.name} in float32 takes its divergence term in float64, and {why}: "
                                f"in float32 alone its drift, and so its bias, would not be the float64 one; "
                                f"use precision f64 or a Hastings variant")
    warnings.warn(f"{why}: {f32_divergence_warning(build.all_float32())}", RuntimeWarning, stacklevel=2)
    return build.all_float32()
