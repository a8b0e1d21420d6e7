"""The broken-Hastings controls on every cell: the stationarity test (exact start,
validation.stationarity_size: K per variant and cell from the decorrelation table,
4e4 chains or fewer for the long T = 1 cases, seed 101) with each term of the ratio
left out in turn, for the variants that have it (docs/results-chains.md, "Broken
controls"); the pilot tunes the broken kernel, as it would a buggy one.  Prints
chi2/dof (* outside the band) and the acceptance.

    python experiments/broken_controls.py [--chains 40000]     # about 20 minutes here
"""
import argparse

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.variants import BROKEN_TERMS, StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.validation import stationarity_size, stationarity_test
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference

VARIANTS = ("full", "full-fixdt", "nodiv", "nograd", "metropolis", "vardt-T1")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=40000)
    ap.add_argument("--variants", nargs="*", default=VARIANTS)
    a = ap.parse_args()
    q = get_queue()
    print("| cell | variant | chains x K | none | " + " | ".join(BROKEN_TERMS) + " |")
    print("|---" * (4 + len(BROKEN_TERMS)) + "|")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            ref = reference(scene=sc, queue=q, progress=False)
            states, _ = exact_start(q, sc, a.chains, seed=3)
            for name in a.variants:
                v = get_variant(name)
                chains, steps = stationarity_size(v, sc, a.chains)
                cells = []
                for term in (None, *BROKEN_TERMS):
                    if term is not None and not v.has_ratio_term(term):
                        cells.append("-")
                        continue
                    r = stationarity_test(q, sc, StepBuild(v, broken_term=term), ref, states[:chains], steps=steps,
                                          seed=101)
                    cells.append(f"{r['chi2_per_dof']:.2f}{'' if r['passed'] else '*'} ({r['acceptance']:.3f})")
                print(f"| g={g:g}, r_a={ra:g} | {name} | {chains} x {steps} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
