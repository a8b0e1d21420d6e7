"""Are the reference-free error bars honest?  Independent runs of one variant on one
cell (exact start): each run's error against the reference, its own reference error
removed in quadrature, next to its between-group MCSE.  Prints per-seed values and
R = sqrt(mean(eps^2 - eps_ref^2) / mean(MCSE^2)) and the per-bin mean z^2 over
consecutive sets of --per-set seeds, the statistics of
tests/test_convergence.py::test_mcse_is_calibrated.

    python experiments/mcse_calibration.py [--variant metropolis] [--g 100] [--ra 0.25]
        [--steps 2e7] [--seeds 12] [--per-set 6]
"""
import argparse

import numpy as np

import lrt_cl
from lrt_cl.core.scene import Scene
from lrt_cl.mcmc.validation import bin_calibration, mcse_calibration
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--variant", default="metropolis")
    ap.add_argument("--g", type=float, default=100.0)
    ap.add_argument("--ra", type=float, default=0.25)
    ap.add_argument("--steps", type=float, default=2e7)
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--per-set", type=int, default=6)
    ap.add_argument("--reference-samples", type=float, default=1e8)
    a = ap.parse_args()
    q = get_queue()
    ref = reference(a.g, a.ra, queue=q, progress=False)
    print(f"{a.variant} g={a.g:g} r_a={a.ra:g}, {a.steps:.3g} steps x {a.chains} chains; "
          f"reference eps_est {ref['eps_est']:.4g}")
    recs = []
    for s in range(a.seeds):
        r = lrt_cl.run(a.variant, a.g, a.ra, steps=a.steps, chains=a.chains, seed=s, reference=ref, queue=q,
                       progress=False)
        recs.append(r)
        run_eps = np.sqrt(max(float(r["eps"]) ** 2 - ref["eps_est"] ** 2, 0.0))
        print(f"seed {s:2d}: eps {float(r['eps']):.5f}  run eps {run_eps:.5f}  MCSE {float(r['eps_mcse']):.5f}  "
              f"ratio {run_eps / float(r['eps_mcse']):.3f}", flush=True)
    sets = [recs[i:i + a.per_set] for i in range(0, len(recs) - a.per_set + 1, a.per_set)]
    print("R per set of", a.per_set, "seeds:", " ".join(f"{mcse_calibration(s, ref):.3f}" for s in sets))
    print(f"R over all {len(recs)}: {mcse_calibration(recs, ref):.3f}")
    dom = Scene.cell(a.g, a.ra).bin_solid_angles
    print("per-bin mean z^2 per set:", " ".join(f"{bin_calibration(s, ref, dom):.3f}" for s in sets),
          f"over all: {bin_calibration(recs, ref, dom):.3f}")


if __name__ == "__main__":
    main()
