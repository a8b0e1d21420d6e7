"""Bias of the unadjusted variants (8 nomala-T1, 9 nomala) at default settings.

For every grid cell: (a) chi^2/dof of 1e5 chains after K steps from the exact
start (0 bias gives ~1), (b) the error eps of a run of --steps chain-steps
against the reference, next to metropolis at the same budget (whose error is
statistical only).  The bias is the part of eps that does not shrink.

    python experiments/unadjusted_bias.py [--steps 4e6] [--chains 100000]
"""
import argparse

from lrt_cl.device import get_queue, queue_info
from lrt_cl.reference import reference
from lrt_cl.run import run
from lrt_cl.scene import GRID_G, GRID_RA, Scene
from lrt_cl.start import exact_start
from lrt_cl.validation import stationarity_test


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=float, default=4e6)
    ap.add_argument("--chains", type=int, default=100_000)
    ap.add_argument("--reference-samples", type=float, default=2e7)
    a = ap.parse_args()
    q = get_queue()
    print(f"device: {queue_info(q).label}")
    print(f"{'cell':<18} {'variant':<14} {'chi2/dof K=20':>13} {'eps(run)':>9} {'mcse':>8} {'eps_ref':>8}")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            ref = reference(scene=sc, queue=q)
            states, _ = exact_start(q, sc, a.chains, seed=3)
            for name in ("nomala-T1", "nomala", "metropolis"):
                st = stationarity_test(q, sc, name, ref, states, steps=20, seed=101)
                rec = run(name, scene=sc, steps=a.steps, chains=16384, seed=5, reference=ref, queue=q)
                print(f"{sc.label():<18} {name:<14} {st['chi2_per_dof']:13.2f} {float(rec['eps']):9.4f} "
                      f"{float(rec['eps_mcse']):8.4f} {ref['eps_est']:8.4f}", flush=True)


if __name__ == "__main__":
    main()
