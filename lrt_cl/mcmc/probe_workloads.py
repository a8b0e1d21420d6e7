"""The width probe's workloads (lrt_cl.opencl.probe), one per family of wide programs: the
outputs compared between widths, and the work timed at a run's size.  The probe's child looks
this module up by name (probe_child.WORKLOADS_MODULE); the probe's parent never imports it."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lrt_cl.core.errors import ChainsError
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
from lrt_cl.mcmc.start import exact_start
from lrt_cl.opencl.probe import Program
from lrt_cl.programs.chains import DEFAULT_GROUPS, Chains
from lrt_cl.programs.layout import WALK_STEPS, Layout
from lrt_cl.programs.lobe_sampler import BIN_RUN, ReferenceSampler
from lrt_cl.references import quadrature

#: the chains of the chains workload: a multiple of 16, not of 16 x PROBE_GROUPS, and of 64 x 16,
#: so that every width launches groups of 64 work-items, as a run of the default size does (PoCL
#: compiles a kernel anew for each local size)
PROBE_CHAINS = 1024


PROBE_GROUPS = 5


#: steps of the chains workload that is compared between widths
PROBE_STEPS = 6


#: steps of each timed run of a chains program (_run_size_chains)
TIMED_STEPS = 2


# -- the workloads (in the child) ---------------------------------------------------------------
def _chains_workload(queue, program: Program, width: int) -> tuple[dict, Callable[[], Any]]:
    v = get_variant(program.variant)            # a child's argument: resolved here
    scene = Scene.cell(100.0, 0.025)          # many invalid proposals (an invalid rate of about 0.6)
    states, _ = exact_start(queue, scene, PROBE_CHAINS, seed=11, precision=program.precision)
    # steps long enough that most valid proposals are rejected too; kappa 0.1, so that the
    # adaptive rule kappa^2 / b^T M b binds and dt varies from chain to chain
    dt = 0.05 if v.precond else 1e-3
    build = StepBuild(v, program.precision, program.scalar_constraints, div_precision=program.div_precision)
    params = build.default_params(scene, dt_fixed=dt, dt_max=dt, kappa=0.1)
    layout = Layout(split=True, width=width, walk_steps=WALK_STEPS if program.walk else 1)
    ens = Chains(queue, scene, build, PROBE_CHAINS, 5, params, groups=PROBE_GROUPS, layout=layout)
    _place(ens, states, PROBE_CHAINS)
    ens.advance(PROBE_STEPS)
    ens.flush()
    out = dict(state=ens.state.get(), counters=ens.counters.get(), stats=ens.stats.get(), bins=ens.bins.get(),
               counts=ens.counts_by_group.copy(), expected=ens.expected_units_by_group.copy())
    if hasattr(ens, "prop"):
        out["proposals"] = ens.prop.get()         # the last step's proposals, valid or not, of every chain
    return out, lambda: _run_size_chains(queue, build, layout)


def _run_size_chains(queue, build: StepBuild, layout) -> tuple[Callable[[], Any], int]:
    """The timed work of a chains program: TIMED_STEPS steps (a walk program: one launch of
    the walk, WALK_STEPS: fewer are a launch's overhead more than its steps) of a run's default
    chains in the bench's default cell (lrt_cl.study.bench.run_bench), at the default step
    parameters; and the chain-steps it does.  The chains start from PROBE_CHAINS exact states, each taken by
    DEFAULT_CHAINS / PROBE_CHAINS chains of streams of their own (the work of a step is that
    of exact states; drawing all of them costs a second a width in float64)."""
    scene = Scene.cell(100.0, 0.25)
    states, _ = exact_start(queue, scene, PROBE_CHAINS, seed=12, precision=build.precision)
    ens = Chains(queue, scene, build, DEFAULT_CHAINS, 6, build.default_params(scene), groups=DEFAULT_GROUPS,
                 layout=layout, expected=True)
    _place(ens, states, DEFAULT_CHAINS)
    ens.advance(2)            # the first launches compile the work-group functions
    queue.finish()
    steps = WALK_STEPS if layout.walk_steps and layout.walk_steps > 1 else TIMED_STEPS
    return (lambda: ens.advance(steps)), DEFAULT_CHAINS * steps


def _place(ens, states, n: int) -> None:
    """Place the ensemble's `n` chains at `states`, repeated as often as it takes; where this
    precision refuses a start, the others in its place (the same at every width)."""
    try:
        ens.set_states(np.resize(states, (n, states.shape[1])))
    except ChainsError as e:
        kept = np.delete(states, np.unique(e.chains % len(states)), axis=0)
        ens.set_states(np.resize(kept, (n, states.shape[1])))


def _reference_workload(queue, program: Program, width: int) -> tuple[dict, Callable[[], Any]]:
    scene = Scene.cell(100.0, 0.025)
    sampler = ReferenceSampler(queue, scene, program.precision, lanes=width)
    n = 4 * BIN_RUN + 16 * 3                  # a last run of the binning shorter than the others
    w, b = sampler.weights(7, 16 * 3, n)
    sums, valid = sampler.bin_sums(7, 0, n)
    # the preprint's sampler (start.preprint_start): no hole or theta importance fractions
    plain = ReferenceSampler(queue, scene, program.precision, hole_fraction=0.0, theta_fraction=0.0, lanes=width)
    pw, pb = plain.weights(9, 0, 1 << 12)
    out = dict(weights=w, bins=b, sums=sums, valid=np.int64(valid), plain_weights=pw, plain_bins=pb)
    return out, lambda: ((lambda: sampler.bin_sums(7, 0, 1 << 16)), 1 << 16)


def _quadrature_workload(queue, program: Program, width: int) -> tuple[dict, Callable[[], Any]]:
    integrand = quadrature.ArrivalIntegrand(queue, Scene.cell(100.0, 0.025), lanes=width)
    level = quadrature.level_integrals(integrand, 2, 2)
    return (dict(z=level["z"], outside=np.int64(level["outside"])),
            lambda: ((lambda: quadrature.level_integrals(integrand, 2, 3)), 1))


#: per family: (queue, program, width) -> (the outputs compared between widths, a timer: () ->
#: (one run of the timed work, the units of work it does: chain-steps, samples, levels))
WORKLOADS = {"chains": _chains_workload, "reference": _reference_workload, "quadrature": _quadrature_workload}
