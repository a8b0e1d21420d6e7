"""How many steps each Hastings variant needs to decorrelate, per cell: the lag-K
autocorrelation of ln I (across chains started from the target, so each chain is
stationary from step 0) and the acceptance rate at the tuned time steps.  The
stationarity test (lrt_cl.mcmc.validation.DECORRELATION_STEPS) takes K per variant
from this table (docs/results-chains.md, "Decorrelation").

    python experiments/decorrelation.py [--chains 10000] [--max-steps 4000]
"""
import argparse

import numpy as np

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.variants import HASTINGS_VARIANTS, StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.programs.device_choice import get_queue

LAGS = (10, 20, 50, 100, 200, 500, 1000, 2000, 4000)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=10000)
    ap.add_argument("--max-steps", type=int, default=4000)
    ap.add_argument("--variants", nargs="*", default=HASTINGS_VARIANTS)
    a = ap.parse_args()
    q = get_queue()
    print("| cell | variant | acceptance | " + " | ".join(f"K={k}" for k in LAGS) + " |")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            states, _ = exact_start(q, sc, a.chains, seed=3)
            for v in a.variants:
                ens, _ = tuned_chains(q, sc, StepBuild(get_variant(v)), states, seed=101)
                start, done, row = ens.log_intensity(), 0, []
                for k in LAGS:
                    if k > a.max_steps:
                        break
                    ens.advance(k - done)
                    done = k
                    rho = float(np.corrcoef(start, ens.log_intensity())[0, 1])
                    row.append(f"{rho:.2f}")
                    if rho < 0.2:
                        break
                row += [""] * (len(LAGS) - len(row))
                print(f"| g={g:g}, r_a={ra:g} | {v} | {ens.statistics()['acceptance']:.3f} | "
                      + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
