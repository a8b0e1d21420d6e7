"""In-process A/B of a kernel build option: one ensemble per value of the option, the same
chains and start, timed batch by batch in turn in one process (so that the shared
machine's slow minutes fall on every value alike), per kernel the least over --rounds
batches (experiments/kernel_times.py).  The numbers behind docs/performance.md's
LRT_LANE_RUNS comparison:

    python experiments/option_ab.py LRT_LANE_RUNS 0,1 --g 1e4 --ra 0.25 \
        --variants metropolis,nodiv,full-fixdt,full --precisions f64,f32 --rounds 10
"""
from __future__ import annotations

import argparse

import kernel_times  # experiments/, the script's own directory

from lrt_cl.core.build_switches import NewSwitch
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.programs.device_choice import get_queue


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("option", help="build option, e.g. LRT_LANE_RUNS")
    ap.add_argument("values", help="comma-separated integer values, e.g. 0,1")
    ap.add_argument("--new-switch", action="store_true",
                    help="the option is a switch that lrt_cl.core.build_switches does not hold yet")
    ap.add_argument("--g", type=float, default=100.0)
    ap.add_argument("--ra", type=float, default=0.25)
    ap.add_argument("--variants", default="metropolis,nodiv")
    ap.add_argument("--precisions", default="f64")
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--rounds", type=int, default=10)
    a = ap.parse_args(argv)
    values = [int(v) for v in a.values.split(",")]
    q = get_queue()
    scene = Scene.cell(a.g, a.ra)
    print(f"# {q.device.name}, {a.chains} chains, {scene.label()}, {a.option} in {values}")
    for precision in a.precisions.split(","):
        states, _ = exact_start(q, scene, a.chains, seed=2, precision=precision)
        for name in a.variants.split(","):
            ensembles = {}
            for v in values:
                option = NewSwitch(a.option) if a.new_switch else a.option
                build = StepBuild(get_variant(name), precision, extra_options=((option, v),))
                ensembles[v] = tuned_chains(q, scene, build, states, 1)[0]
            best = {v: {} for v in values}
            for _ in range(a.rounds):
                for v in values:
                    kernels, wall = kernel_times.kernel_times(ensembles[v], rounds=1)
                    for k, ms in {**kernels, "wall": wall}.items():
                        best[v][k] = min(best[v].get(k, float("inf")), ms)
            for v in values:
                parts = ", ".join(f"{k} {ms:.3f}" for k, ms in best[v].items())
                print(f"{precision} {name:12s} {a.option}={v}: [ms/step] {parts}", flush=True)


if __name__ == "__main__":
    main()
