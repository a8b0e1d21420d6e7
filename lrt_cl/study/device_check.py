"""Every variant x precision x step layout on one device, each case in a child process,
so that a driver crash is a failed case that names device, variant and precision.

`lrt-cl devices --check` and tests/test_devices.py run it.  A child places the
default number of chains at exact start states, advances each layout the chooser
may pick (the split step, or the walk kernel for variants without a stencil, at the
width the width probe chose on the device: lrt_cl/opencl/probe.py; the fused step, its
fallback) a few steps, checks that they stay finite, valid and
identical between layouts, and prints one JSON line per layout with its steps/s.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from lrt_cl.core.child_process import exit_reason, module_command
from lrt_cl.core.precision import Precision
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import resolve_time_steps
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import Layout, walks

#: steps of each layout in a child (after two warm-up steps that compile the kernels)
CHECK_STEPS = 4
CHECK_TIMEOUT_S = 900


def check_case(spec: str, variant: str, precision: str, chains: int, timeout: float = CHECK_TIMEOUT_S) -> dict:
    """Run one case in a child process; returns dict(ok, reason, rows) where rows are the
    child's per-layout results (layout, steps_per_s, ...)."""
    cmd = module_command("lrt_cl.study.device_check", spec, variant, precision, int(chains))
    t = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return dict(ok=False, reason=f"no result in {timeout:g} s", rows=[])
    rows = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
    last = "" if proc.returncode < 0 else " | ".join(proc.stderr.strip().splitlines()[-3:])
    reason = exit_reason(proc.returncode, last) if proc.returncode else ""
    return dict(ok=proc.returncode == 0, reason=reason, rows=rows, seconds=time.perf_counter() - t)


def _child(spec: str, variant: str, precision: str, chains: int) -> None:

    queue = get_queue(spec)
    scene = Scene.cell(100.0, 0.25)
    v = get_variant(variant)                  # a child's argument: resolved here
    build = StepBuild(v, precision)
    states, _ = exact_start(queue, scene, chains, seed=5, precision=precision)
    params, _ = resolve_time_steps(build, build.default_params(scene), scene, queue, states[:1024], 5)
    # the split step, the walk where the variant has no divergence term, and the fused layout; a float32
    # step with its divergence term in float64 has only the split one (chains.Chains), checked against its
    # scalar width
    other = ("split-w1", Layout(split=True, width=1)) if build.div_in_f64 else ("fused", Layout(split=False))
    layouts = {"split": Layout.named("split")}
    if walks(v):
        layouts["walk"] = Layout.named("walk")
    layouts[other[0]] = other[1]
    finals = {}
    for name, layout in layouts.items():
        ens = Chains(queue, scene, build, chains, 5, params, layout=layout)
        ens.set_states(states)
        ens.advance(2)
        ens.finish()
        t = time.perf_counter()
        ens.advance(CHECK_STEPS)
        ens.finish()
        rate = CHECK_STEPS * chains / (time.perf_counter() - t)
        st = ens.statistics()
        s = ens.states()
        if not np.all(np.isfinite(s)) or st["nan_count"]:
            raise SystemExit(f"{name}: non-finite states or {st['nan_count']} NaN events")
        finals[name] = s
        print(json.dumps(dict(layout=name, width=ens.width, steps_per_s=rate, acceptance=st["acceptance"],
                              invalid_rate=st["invalid_rate"])), flush=True)
    # the layouts follow the same chains (tests/test_chains.py holds them to the last bit on
    # smaller ensembles); here, after the driver's own choices, to rounding
    tol = 1e-9 if precision == Precision.F64 else 1e-3
    first, *others = finals
    for name in others:
        diff = float(np.max(np.abs(finals[name] - finals[first])))
        if diff > tol:
            raise SystemExit(f"the layouts' chains differ by {diff:.3g} after {CHECK_STEPS + 2} steps "
                             f"({name} against {first})")


if __name__ == "__main__":
    _child(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
