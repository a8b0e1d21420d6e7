"""The walk kernel with the stencil against the split step, side by side in one process,
on the four grid cells: the table of docs/performance.md "The walk with the stencil", and
the crossover behind tuning.WALK_MAX_INVALID.

    python experiments/walk_split.py [--variants metropolis,nodiv,vardt-T1,nomala-T1]
                                     [--precisions f32,f64] [--rounds 5] [--scales 1,0.25]

Per (cell, variant, precision, time-step scale): the invalid rate, the wall time per step of
16384 chains in each layout (the two ensembles' batches of 64 steps in turn; the least of
--rounds each), their ratio, and the layout the chooser (tuning.walk_pays) takes.  The split
step's kernels are the code before the walk ran these variants (git diff 7784edc -- kernels/
changes walk.cl alone), so its column is that code's time."""
from __future__ import annotations

import argparse
import time

from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import WALK_MAX_INVALID, resolve_time_steps, scale_time_step, walk_pays
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import WALK_STEPS, Layout

CELLS = ((100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default="metropolis,nodiv,vardt-T1,nomala-T1")
    ap.add_argument("--precisions", default="f32,f64")
    ap.add_argument("--scales", default="1")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--chains", type=int, default=16384)
    a = ap.parse_args(argv)
    q = get_queue()
    print(f"# {q.device.name}; {a.chains} chains; WALK_MAX_INVALID = {WALK_MAX_INVALID}")
    print("| cell | variant | precision | step scale | invalid rate | split ms/step | walk ms/step | "
          "split / walk | chooser |")
    print("|---|---|---|---|---|---|---|---|---|")
    for g, ra in CELLS:
        scene = Scene.cell(g, ra)
        for prec in a.precisions.split(","):
            states, _ = exact_start(q, scene, a.chains, seed=2, precision=prec)
            for name in a.variants.split(","):
                build = StepBuild(get_variant(name), prec)
                base, _ = resolve_time_steps(build, build.default_params(scene), scene, q, states, 1)
                for scale in (float(x) for x in a.scales.split(",")):
                    params = scale_time_step(build.variant, base, scale)
                    ens = {}
                    for lay, steps in (("split", 1), ("walk", WALK_STEPS)):
                        e = Chains(q, scene, build, a.chains, 1, params, groups=64,
                                   layout=Layout(split=True, walk_steps=steps))
                        e.set_states(states)
                        e.advance(2 * WALK_STEPS)
                        e.finish()
                        ens[lay] = (e, [])
                    for _ in range(a.rounds):
                        for e, ts in ens.values():
                            t = time.perf_counter()
                            e.advance(4 * WALK_STEPS)
                            e.finish()
                            ts.append((time.perf_counter() - t) / (4 * WALK_STEPS) * 1e3)
                    invalid = ens["split"][0].statistics()["invalid_rate"]
                    s, w = min(ens["split"][1]), min(ens["walk"][1])
                    chosen = "walk" if walk_pays(q, scene, build, params, states, 1) else "split"
                    print(f"| g={g:g}, ra={ra:g} | {name} | {prec} | {scale:g} | {invalid:.3f} | {s:.3f} | {w:.3f} | "
                          f"{s / w:.2f} | {chosen} |", flush=True)


if __name__ == "__main__":
    main()
