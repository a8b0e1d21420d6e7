"""The broken-Hastings controls on every cell: chi2/dof of the stationarity test
(4e4 exact-start chains, K = 20, seed 101) with each term of the ratio left out in
turn, for the variants that have it (docs/results-chains.md, "Broken controls").

    python experiments/broken_controls.py [--chains 40000]     # about 10 minutes here
"""
import argparse
import os

from lrt_cl.device import get_queue
from lrt_cl.reference import reference
from lrt_cl.scene import GRID_G, GRID_RA, Scene
from lrt_cl.start import exact_start
from lrt_cl.validation import stationarity_test
from lrt_cl.variants import BROKEN_TERMS

VARIANTS = ("full", "full-fixdt", "nodiv", "nograd", "metropolis", "vardt-T1")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=40000)
    a = ap.parse_args()
    os.environ.setdefault("LRT_CL_PROBE", "0")
    q = get_queue()
    print("| cell | variant | none | " + " | ".join(BROKEN_TERMS) + " |")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            ref = reference(scene=sc, samples=2e7, seed=0, queue=q, progress=False)
            states, _ = exact_start(q, sc, a.chains, seed=3)
            for v in VARIANTS:
                cells = []
                for term in (None, *BROKEN_TERMS):
                    r = stationarity_test(q, sc, v, ref, states, steps=20, seed=101, broken_term=term)
                    cells.append(f"{r['chi2_per_dof']:.2f}{'' if r['passed'] else '*'}")
                print(f"| g={g:g}, r_a={ra:g} | {v} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
