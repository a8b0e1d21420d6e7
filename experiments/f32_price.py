"""The price of float32's float64 divergence term (issue "float32 that is right at the
extremes", item 4): float32 steps/s of each variant with the divergence term, its term in
float64 (the default) against the all-float32 step, side by side on the four grid cells
(16384 chains, the time steps tuned as a run tunes them, the split layout at the width the
probe chose).  Per case and round bench.bench_variant's median of --repeats batches, the two
builds alternating round by round; then the median over --rounds.

    python experiments/f32_price.py [--steps 32] [--repeats 5] [--rounds 2] [--variants full,full-fixdt,nograd,nomala]"""
from __future__ import annotations

import argparse
import statistics

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.study.bench import bench_variant


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=32)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--variants", default="full,full-fixdt,nograd,nomala")
    a = ap.parse_args()
    q = get_queue()
    print(f"device: {queue_info(q).label}; {a.chains} chains; per round bench.bench_variant's median of "
          f"{a.repeats} batches, then the median over {a.rounds} alternating rounds")
    print("| g | r_a | variant | steps/s, term in float64 | steps/s, all-float32 | ratio | widths |")
    print("|---|---|---|---|---|---|---|")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            states, _ = exact_start(q, sc, a.chains, seed=2, precision="f32")
            for name in a.variants.split(","):
                builds = (StepBuild(get_variant(name), "f32"), StepBuild(get_variant(name), "f32").all_float32())
                rows: list[list[dict]] = [[], []]
                for _ in range(a.rounds):
                    for k, b in enumerate(builds):
                        rows[k].append(bench_variant(q, sc, b, states, steps=a.steps, repeats=a.repeats, seed=2))
                mixed, pure = (statistics.median(r["steps_per_s"] for r in rs) for rs in rows)
                print(f"| {g:g} | {ra:g} | {name} | {mixed:.3g} | {pure:.3g} | {mixed / pure:.2f} | "
                      f"{rows[0][0]['width']}, {rows[1][0]['width']} |", flush=True)


if __name__ == "__main__":
    main()
