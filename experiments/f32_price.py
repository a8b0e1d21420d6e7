"""The price of float32's float64 divergence term (issue "float32 that is right at the
extremes", item 4): float32 steps/s of each variant with the divergence term, its term in
float64 (the default) against the all-float32 step, side by side on the four grid cells
(16384 chains, the time steps tuned as a run tunes them, the split layout at the width the
probe chose).  Per case the median of --repeats timed batches of --steps steps, the two
builds alternating.

    python experiments/f32_price.py [--steps 32] [--repeats 5] [--variants full,full-fixdt,nograd,nomala]"""
from __future__ import annotations

import argparse
import statistics
import time

from lrt_cl.device import get_queue, queue_info
from lrt_cl.scene import GRID_G, GRID_RA, Scene
from lrt_cl.start import exact_start
from lrt_cl.tuning import tuned_chains
from lrt_cl.variants import StepBuild, get_variant


def rate(ens, steps: int) -> float:
    ens.finish()
    t = time.perf_counter()
    ens.advance(steps)
    ens.finish()
    return steps * ens.n / (time.perf_counter() - t)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=32)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--variants", default="full,full-fixdt,nograd,nomala")
    a = ap.parse_args()
    q = get_queue()
    print(f"device: {queue_info(q).label}; {a.chains} chains; median of {a.repeats} x {a.steps} steps")
    print("| g | r_a | variant | steps/s, term in float64 | steps/s, all-float32 | ratio | widths |")
    print("|---|---|---|---|---|---|---|")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            states, _ = exact_start(q, sc, a.chains, seed=2, precision="f32")
            for name in a.variants.split(","):
                builds = (StepBuild(get_variant(name), "f32"), StepBuild(get_variant(name), "f32").all_float32())
                ens = [tuned_chains(q, sc, b, states, 2)[0] for b in builds]
                for e in ens:
                    e.advance(2)
                times: list[list[float]] = [[], []]
                for _ in range(a.repeats):
                    for k, e in enumerate(ens):
                        times[k].append(rate(e, a.steps))
                mixed, pure = (statistics.median(t) for t in times)
                print(f"| {g:g} | {ra:g} | {name} | {mixed:.3g} | {pure:.3g} | {mixed / pure:.2f} | "
                      f"{ens[0].width}, {ens[1].width} |", flush=True)


if __name__ == "__main__":
    main()
