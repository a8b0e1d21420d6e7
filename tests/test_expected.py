"""The expected-value histogram (lrt_cl.estimators; kernels/state.h) estimates the target
density: each Hastings variant's, from the exact start (the chains are stationary from the
first step), against the quadrature reference on the four grid cells and two extremes.

The weights are not counts, so the test takes the errors from the 64 independent groups of
chains: per bin z = (rho - rho_ref) / sqrt(MCSE^2 + rho_ref_err^2), and the mean of z^2 over
the bins that expect >= 10 counts per group (stats.region_deviation over 0-180 degrees).  Each
run holds the current-state histogram too, which is held to the same band: a band that only
one of two estimators of the same chains passes would say the weights are wrong.

False alarms: mean z^2 has mean ~63/61 for an honest error bar; measured over these 42 runs
(seed 7) and the 42 of seeds 8-9 (python tests/test_expected.py prints them) its spread is
Z2_SD, so the band 63/61 +- Z2_BAND lies >= 5 of those sd from the mean: a false alarm
below 1e-6 per value if it were normal, and the test is seeded.
"""
import numpy as np
import pytest

import lrt_cl
from lrt_cl.reference import reference
from lrt_cl.scene import Scene
from lrt_cl.stats import region_deviation
from lrt_cl.variants import VARIANTS


HASTINGS = [v.name for v in VARIANTS if v.hastings]
#: the grid and two extremes of docs/stability.md: the widest lobe and the narrowest
CELLS = [(100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025), (1.0, 0.25), (1e6, 0.25)]
CHAINS = 16384
STEPS = CHAINS * 64
Z2_MEAN = 63 / 61
Z2_BAND = dict(current=1.0, expected=1.0, paired=1.0)


def density_z2(by_group, scene, ref) -> float:
    """mean z^2 of a run's histograms by group against the reference."""
    return region_deviation(by_group, ref, scene.bin_solid_angles, scene.edges_deg, 0.0)["chi2_per_bin"]


def paired_z2(rec, min_per_group: float = 10.0) -> float:
    """mean z^2 of expected - current, group by group (the same chains): per bin the mean over
    the groups of the difference of the two histograms' fractions, over its standard error from
    the groups.  Each step's difference a (delta(X') - delta(X)) - (delta(X_next) - delta(X)) has
    mean 0 given X and X', whatever the start: so the mean z^2 is ~63/61 for right weights,
    from any start, with only the accept coin's noise; wrong weights move it off, and the
    current histogram in their place gives 0 / 0 (NaN)."""
    c = np.asarray(rec["counts_by_group"], np.float64)
    e = np.asarray(rec["expected_by_group"], np.float64)
    d = e / e.sum(axis=1, keepdims=True) - c / c.sum(axis=1, keepdims=True)
    keep = c.mean(axis=0) >= min_per_group
    with np.errstate(invalid="ignore", divide="ignore"):
        z = d[:, keep].mean(axis=0) / (d[:, keep].std(axis=0, ddof=1) / np.sqrt(len(d)))
    return float(np.mean(z ** 2))


def cell_z2(queue, g, ra, seed: int = 7) -> dict:
    """Per Hastings variant in the cell: mean z^2 of the current and the expected histogram
    against the reference, and of their paired difference."""
    scene = Scene.cell(g, ra)
    ref = reference(g, ra, queue=queue)
    out = {}
    for name in HASTINGS:
        rec = lrt_cl.run(name, g, ra, steps=STEPS, chains=CHAINS, seed=seed, reference=ref, queue=queue,
                         progress=False)
        out[name] = dict(current=density_z2(rec["counts_by_group"], scene, ref),
                         expected=density_z2(rec["expected_by_group"], scene, ref), paired=paired_z2(rec))
        print(f"{name:14s} g={g:g} ra={ra:g}: mean z^2 " + ", ".join(f"{k} {v:.3f}" for k, v in out[name].items())
              + f"; eps_mcse {float(rec['eps_mcse']):.4f} / {float(rec['eps_mcse_expected']):.4f}", flush=True)
    return out


@pytest.mark.parametrize("g, ra", CELLS)
def test_expected_value_density_matches_the_reference(queue, g, ra):
    z2 = cell_z2(queue, g, ra)
    bad = {name: v for name, v in z2.items() if not all(abs(v[k] - Z2_MEAN) <= Z2_BAND[k] for k in Z2_BAND)}
    assert not bad, f"mean z^2 outside {Z2_MEAN:.3f} +- {Z2_BAND}: {bad}"


if __name__ == "__main__":
    from lrt_cl.device import get_queue
    q = get_queue()
    values: dict = {"current": [], "expected": [], "paired": []}
    for seed in (7, 8, 9):
        for cell in CELLS:
            for v in cell_z2(q, *cell, seed=seed).values():
                for k, x in v.items():
                    values[k].append(x)
    for k, x in values.items():
        print(f"{k}: mean z^2 over {len(x)} runs: mean {np.mean(x):.3f}, sd {np.std(x, ddof=1):.3f}, "
              f"range {min(x):.3f}-{max(x):.3f}")
