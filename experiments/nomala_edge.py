"""nomala's refused proposals at g = 1e6, r_a = 1e-3 (docs/stability.md, "NaN and refused
starts"): per precision and divergence-stencil step h2, the proposals refused for a
preconditioner that is not finite (the run statistics' nan_count), summed over seeds, each
seed 16384 chains from its exact start for --steps chain-steps, the time step tuned as a
run tunes it.  Both precisions take the divergence term in float64 at the same h2, so a
count that falls with h2 in both says the stencil reaches past the edge of path space.

    python experiments/nomala_edge.py [--steps 1e7] [--seeds 3-14] [--h2 default,5e-5]"""
from __future__ import annotations

import argparse
import math

from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue

CELL = (1e6, 1e-3)
CHAINS = 16384


def refused(queue, precision: str, h2: float | None, seed: int, steps: float) -> int:
    scene = Scene.cell(*CELL)
    build = StepBuild(get_variant("nomala"), precision)
    states, _ = exact_start(queue, scene, CHAINS, seed=seed, precision=precision)
    params = build.default_params(scene) if h2 is None else build.default_params(scene, h2=h2)
    ens, _ = tuned_chains(queue, scene, build, states, seed, params=params)
    ens.advance(math.ceil(steps / CHAINS))
    ens.finish()
    return int(ens.statistics()["nan_count"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=float, default=1e7)
    ap.add_argument("--seeds", default="3-14", help="first-last")
    ap.add_argument("--h2", default="default,5e-5")
    a = ap.parse_args()
    first, last = map(int, a.seeds.split("-"))
    q = get_queue()
    print(f"device: {queue_info(q).label}; g = {CELL[0]:g}, r_a = {CELL[1]:g}; seeds {first}-{last}, "
          f">= {a.steps:g} chain-steps each", flush=True)
    for h2 in a.h2.split(","):
        for precision in ("f64", "f32"):
            value = None if h2 == "default" else float(h2)
            counts = [refused(q, precision, value, s, a.steps) for s in range(first, last + 1)]
            print(f"{precision} h2 = {h2}: {sum(counts)} refused proposals; per seed {counts}", flush=True)


if __name__ == "__main__":
    main()
