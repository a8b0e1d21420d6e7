"""The expected-value histogram (lrt_cl.core.estimators; kernels/chain/state.h) estimates the target
density: each Hastings variant's, from the exact start (the chains are stationary from the
first step), against the quadrature reference on the four grid cells and two extremes.

The weights are not counts, so the test takes the errors from the 64 independent groups of
chains: per bin z = (rho - rho_ref) / sqrt(MCSE^2 + rho_ref_err^2), and the mean of z^2 over
the bins that expect >= 10 counts per group (stats.region_deviation over 0-180 degrees).  Each
run holds the current-state histogram too, which is held to the same band: a band that only
one of two estimators of the same chains passes would say the weights are wrong.

False alarms: mean z^2 is ~63/61 for an honest error bar.  Measured over the 42 runs of each of
seeds 7, 8 and 9, both estimators (python tests/test_expected.py): mean 1.045, sd 0.19, range
0.59-2.04, the largest at g = 1e6, r_a = 0.25 for both estimators alike (its SIR starts, which
repeat more in the narrowest lobe, stay close in 64 steps).  The band Z2_BAND = [0.3, 2.6] lies
3.9 sd below the mean and 8 sd above it, 0.56 above the largest of the 252 values; the test is
seeded (seed 7).  A weight of a put on X instead of X' (the mutation of
tests/test_oracle.py) gives mean z^2 far above the band (the closing note of the issue).
"""
import numpy as np
import pytest

import lrt_cl
from lrt_cl.core.scene import Scene
from lrt_cl.core.stats import region_deviation
from lrt_cl.core.variants import VARIANTS
from lrt_cl.references.methods import reference

HASTINGS = [v.name for v in VARIANTS if v.hastings]
#: the grid and two extremes of docs/stability.md: the widest lobe and the narrowest
CELLS = [(100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025), (1.0, 0.25), (1e6, 0.25)]
CHAINS = 16384
STEPS = CHAINS * 64
Z2_BAND = (0.3, 2.6)


def density_z2(by_group, scene, ref) -> float:
    """mean z^2 of a run's histograms by group against the reference."""
    return region_deviation(by_group, ref, scene.bin_solid_angles, scene.edges_deg, 0.0)["chi2_per_bin"]


def cell_z2(queue, g, ra, seed: int = 7) -> dict:
    """Per Hastings variant in the cell: mean z^2 of the current and the expected histogram
    against the reference."""
    scene = Scene.cell(g, ra)
    ref = reference(g, ra, queue=queue)
    out = {}
    for name in HASTINGS:
        rec = lrt_cl.run(name, g, ra, steps=STEPS, chains=CHAINS, seed=seed, reference=ref, queue=queue,
                         progress=False)
        out[name] = dict(current=density_z2(rec["counts_by_group"], scene, ref),
                         expected=density_z2(rec["expected_by_group"], scene, ref))
        print(f"{name:14s} g={g:g} ra={ra:g}: mean z^2 " + ", ".join(f"{k} {v:.3g}" for k, v in out[name].items())
              + f"; eps_mcse {float(rec['eps_mcse']):.4f} / {float(rec['eps_mcse_expected']):.4f}", flush=True)
    return out


@pytest.mark.parametrize("g, ra", CELLS)
def test_expected_value_density_matches_the_reference(queue, g, ra):
    z2 = cell_z2(queue, g, ra)
    bad = {name: v for name, v in z2.items() if not all(Z2_BAND[0] <= x <= Z2_BAND[1] for x in v.values())}
    assert not bad, f"mean z^2 outside {Z2_BAND}: {bad}"


if __name__ == "__main__":
    from lrt_cl.programs.device_choice import get_queue
    q = get_queue()
    values: dict = {"current": [], "expected": []}
    for seed in (7, 8, 9):
        for cell in CELLS:
            for v in cell_z2(q, *cell, seed=seed).values():
                for k, x in v.items():
                    values[k].append(x)
    for k, x in values.items():
        print(f"{k}: mean z^2 over {len(x)} runs: mean {np.mean(x):.3f}, sd {np.std(x, ddof=1):.3f}, "
              f"range {min(x):.3f}-{max(x):.3f}")
