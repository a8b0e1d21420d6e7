"""Device time of each kernel of a step (OpenCL profiling events), the numbers
behind docs/performance.md: where a step's time goes, and the stencil kernel's
path throughput that bounds the step rate of the stencil variants.

    python experiments/kernel_times.py [--precision f64] [--variants full,metropolis]
                                       [--layout split|fused] [--width 16] [--rounds 3]
                                       [--g 100] [--ra 0.25] [--serve]

Per kernel: the median over the launches of 10 steps, the best of --rounds
such batches (the machine is shared: the minimum is the least disturbed).
With --serve the ensembles are built once and each line "VARIANT" on stdin
times one batch of that variant, answered by one JSON line on stdout: two
such servers of two source trees, asked in turn, see the same minutes of the
machine (experiments/stencil_work.py).
"""
from __future__ import annotations

import argparse
import collections
import json
import statistics
import sys
import time

from lrt_cl.core.errors import ChainsError
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.programs import schedules
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import Layout


def kernel_times(ens, steps: int = 10, rounds: int = 3) -> tuple[dict, float]:
    """(best per-kernel median in ms per step, best wall ms per step) of `rounds` batches of
    `steps` steps (of two launches of the walk kernel, which runs many steps per launch)."""
    if ens.walk_steps > 1:
        steps = 2 * ens.walk_steps
    events = collections.defaultdict(list)
    ens.profile_launches(lambda name, event: events[name].append(event))
    ens.warm_up()
    ens.advance(2)
    ens.finish()
    best, walls = {}, []
    for _ in range(rounds):
        events.clear()
        t = time.perf_counter()
        ens.advance(steps)
        ens.finish()
        walls.append((time.perf_counter() - t) / steps * 1e3)
        for name, evs in events.items():
            ms = statistics.median((e.profile.end - e.profile.start) * 1e-6 for e in evs) * len(evs) / steps
            best[name] = min(best.get(name, float("inf")), ms)
    return best, min(walls)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--precision", default="f64", choices=("f64", "f32"))
    ap.add_argument("--variants", default=",".join(VARIANT_NAMES))
    ap.add_argument("--layout", default="split", choices=("split", "fused"))
    ap.add_argument("--width", type=int, default=None, help="lanes per work-item of the split step (default: auto)")
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--groups", type=int, default=64, help="histogram groups (as lrt-cl bench)")
    ap.add_argument("--local-size", type=int, default=None, help="work-group size (default: the driver's)")
    ap.add_argument("--walk-steps", type=int, default=None,
                    help="steps per launch of the walk kernel (variants without a stencil; 1: propose + accept)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--g", type=float, default=100.0)
    ap.add_argument("--ra", type=float, default=0.25)
    ap.add_argument("--serve", action="store_true", help="time one batch per variant named on stdin (JSON out)")
    a = ap.parse_args(argv)
    q = get_queue()
    scene = Scene.cell(a.g, a.ra)
    states, _ = exact_start(q, scene, a.chains, seed=2, precision=a.precision)

    def ensemble(name):
        try:
            layout = Layout(split=a.layout == "split", local_size=a.local_size, walk_steps=a.walk_steps, width=a.width)
            return tuned_chains(q, scene, StepBuild(get_variant(name), a.precision), states, 1, groups=a.groups,
                                layout=layout)[0]
        except ChainsError as e:     # a start refused at this precision (docs/stability.md)
            print(f"# {name}: refused: {e}", file=sys.stderr if a.serve else sys.stdout, flush=True)
            return None

    if a.serve:
        ensembles = {name: ensemble(name) for name in a.variants.split(",")}
        print(json.dumps({"ready": [k for k, e in ensembles.items() if e is not None]}), flush=True)
        for line in sys.stdin:
            name = line.strip()
            best, wall = kernel_times(ensembles[name], rounds=1)
            print(json.dumps({"variant": name, "wall": wall, "kernels": {k: v for k, v in best.items()}}),
                  flush=True)
        return
    print(f"# {q.device.name}, {a.precision}, {a.chains} chains, {scene.label()}, layout {a.layout}")
    for name in a.variants.split(","):
        ens = ensemble(name)
        if ens is None:
            continue
        best, wall = kernel_times(ens, rounds=a.rounds)
        parts = ", ".join(f"{k} {v:.2f}" for k, v in best.items())
        line = (f"{name:14s} width {ens.width:2d}  wall {wall:6.2f} ms/step ({a.chains / wall * 1e3:.3g} steps/s)"
                f"  kernels [ms]: {parts}")
        if "stencil" in best:
            paths = schedules.split_stencil_points(get_variant(name)) * a.chains
            line += f"  stencil {paths / best['stencil'] * 1e3:.3g} paths/s"
        print(line, flush=True)


if __name__ == "__main__":
    main()
