"""Full-size stationarity test of method.md 13.1: 1e5 chains from the exact
start, K = 20 steps, chi-square of the final states against the reference,
for every Hastings variant on every grid cell, plus the broken-Hastings
control (det M dropped) and the unadjusted variants (expected to fail).

    python experiments/stationarity.py [--chains 100000] [--steps 20]
"""
import argparse
import time

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.validation import stationarity_test
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--reference-samples", type=float, default=2e7)
    ap.add_argument("--variants", default=",".join(VARIANT_NAMES))
    a = ap.parse_args()
    q = get_queue()
    print(f"device: {queue_info(q).label}; chains {a.chains}, K = {a.steps}")
    print(f"{'cell':<18} {'variant':<22} {'chi2/dof':>9} {'band':>6} {'pass':>5} {'accept':>7} {'seconds':>8}")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            ref = reference(scene=sc, queue=q)
            states, info = exact_start(q, sc, a.chains, seed=3)
            runs = [(v, False) for v in a.variants.split(",")] + [("full", True)]
            for name, drop in runs:
                t = time.perf_counter()
                build = StepBuild(get_variant(name), broken_term="det_m" if drop else None)
                r = stationarity_test(q, sc, build, ref, states, steps=a.steps, seed=101)
                label = name + (" (det M dropped)" if drop else "")
                print(f"{sc.label():<18} {label:<22} {r['chi2_per_dof']:9.3f} {r['band']:6.3f} "
                      f"{str(r['passed']):>5} {r['acceptance']:7.3f} {time.perf_counter() - t:8.1f}", flush=True)


if __name__ == "__main__":
    main()
