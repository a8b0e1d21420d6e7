"""float32 at the extremes (issue "float32 that is right at the extremes"): for every cell of
tests/test_oracle.py CELLS (the grid, the extremes of docs/stability.md, g = 1 with
r_a = 1e-3) and every variant, a float32 run of at least --steps chain-steps from the
exact start, the time steps tuned as a run tunes them: whether the start is refused, the
NaN proposals (each refused and counted), the invalid rate, the acceptance, whether every
state stayed finite, and the steps/s.  Resumable: the rows already in --out are skipped.

    python experiments/f32_extremes.py [--steps 1e7] [--chains 16384] [--out results/f32_extremes.jsonl]
                                       [--build default|all-f32]

--build all-f32 runs the all-float32 step (variants.StepBuild.all_float32) for comparison."""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

from lrt_cl.core.errors import ChainsError
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue

SECTION = Scene().section_radius
CELLS = [(100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025), (1.0, 0.25), (1.0, 1e-3), (1e6, 0.25),
         (1e6, 1e-3), (100.0, 1e-3), (1e4, 0.95 * SECTION)]
def one(queue, cell, name, build_kind, chains, steps, seed=3) -> dict:
    sc = Scene.cell(*cell)
    v = get_variant(name)
    build = StepBuild(v, "f32")
    if build_kind == "all-f32":
        build = build.all_float32()
    row = dict(g=cell[0], ra=cell[1], variant=name, build=build_kind, div_precision=build.div_precision,
               chains=chains)
    states, _ = exact_start(queue, sc, chains, seed=seed, precision="f32")
    try:
        ens, _ = tuned_chains(queue, sc, build, states, seed)
    except ChainsError as e:
        return dict(row, refused=str(e))
    iterations = math.ceil(steps / chains)
    ens.advance(2)
    ens.finish()
    t = time.perf_counter()
    ens.advance(iterations)
    ens.finish()
    seconds = time.perf_counter() - t
    st = ens.statistics()
    return dict(row, refused=None, steps=int((iterations + 2) * chains), nan=st["nan_count"],
                invalid=st["invalid_rate"], acceptance=st["acceptance"],
                finite=bool(np.all(np.isfinite(ens.states()))), steps_per_s=iterations * chains / seconds,
                dt_max=ens.step_params.dt_max, dt_fixed=ens.step_params.dt_fixed)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=float, default=1e7)
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--variants", default=",".join(VARIANT_NAMES))
    ap.add_argument("--build", default="default", choices=("default", "all-f32"))
    ap.add_argument("--out", default="results/f32_extremes.jsonl")
    a = ap.parse_args()
    q = get_queue()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    done = set()
    if os.path.exists(a.out):
        with open(a.out) as f:
            done = {(r["g"], r["ra"], r["variant"], r["build"]) for r in map(json.loads, f)}
    print(f"device: {queue_info(q).label}; {a.chains} chains, >= {a.steps:g} steps per case", flush=True)
    for cell in CELLS:
        for name in a.variants.split(","):
            if (cell[0], cell[1], name, a.build) in done:
                continue
            r = one(q, cell, name, a.build, a.chains, a.steps)
            with open(a.out, "a") as f:
                f.write(json.dumps(r) + "\n")
            print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main()
