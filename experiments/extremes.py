"""Numerical stability at the extremes of the scene (issue: stability).

For each extreme cell and precision: a float64 reference, an exact start in
that precision, and for every variant the stationarity test (chains from the
target, K steps, chi^2 of the final states against the reference), the NaN
and invalid-proposal counters, and whether every chain state stayed finite.
Hastings variants must pass the stationarity band; unadjusted ones are biased
by design and are listed for their NaN counters only.

    python experiments/extremes.py [--chains 20000] [--steps 20] [--precisions f64,f32]
"""
import argparse

from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.validation import stationarity_test
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference

SECTION = Scene().section_radius
EXTREME_CELLS = [(1.0, 0.25), (1e6, 0.25), (100.0, 1e-3), (1e4, 0.95 * SECTION), (1e6, 1e-3)]


def check(queue, scene, ref, states, name, precision, steps, seed=101):
    """The stationarity test of lrt_cl.mcmc.validation, read for this table."""
    r = stationarity_test(queue, scene, StepBuild(get_variant(name), precision), ref, states, steps=steps, seed=seed)
    return dict(chi2=r["chi2_per_dof"], band=r["band"], passed=r["passed"] or not r["hastings"],
                nan=r["nan_count"], invalid=r["invalid_rate"], acceptance=r["acceptance"],
                finite=r["states_finite"], hastings=r["hastings"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--precisions", default="f64,f32")
    ap.add_argument("--variants", default=",".join(VARIANT_NAMES))
    ap.add_argument("--reference-samples", type=float, default=1e7)
    a = ap.parse_args()
    q = get_queue()
    print(f"device: {queue_info(q).label}; {a.chains} chains, K = {a.steps}; band 1 +- 5 sqrt(2/dof)")
    print("| precision | g | r_a | variant | chi2/dof | band | ok | NaN | invalid | acceptance | states finite |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for g, ra in EXTREME_CELLS:
        sc = Scene.cell(g, ra)
        ref = reference(scene=sc, queue=q)
        for prec in a.precisions.split(","):
            try:
                states, _ = exact_start(q, sc, a.chains, seed=3, precision=prec)
            except Exception as e:       # report and go on: this is what the table is for
                print(f"| {prec} | {g:g} | {ra:.4g} | (start) | - | - | FAILED: {e} | | | | |", flush=True)
                continue
            for name in a.variants.split(","):
                try:
                    r = check(q, sc, ref, states, name, prec, a.steps)
                except Exception as e:
                    print(f"| {prec} | {g:g} | {ra:.4g} | {name} | - | - | FAILED: {e} | | | | |", flush=True)
                    continue
                ok = r["passed"] and r["nan"] == 0 and r["finite"]
                chi = f"{r['chi2']:.3f}" if r["hastings"] else f"({r['chi2']:.2f})"
                print(f"| {prec} | {g:g} | {ra:.4g} | {name} | {chi} | {r['band']:.3f} | "
                      f"{'yes' if ok else 'NO'} | {r['nan']} | {r['invalid']:.3f} | {r['acceptance']:.3f} | "
                      f"{r['finite']} |", flush=True)


if __name__ == "__main__":
    main()
