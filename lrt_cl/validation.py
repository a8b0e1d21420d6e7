"""The stationarity test of method.md 13.1, shared by tests/ and experiments/.

N independent chains start from the target (exact start), take K steps, and
the histogram of their final states is compared with the reference by
chi-square.  Under the null chi^2/dof has mean 1 and sd sqrt(2/dof); the
acceptance band 1 +- 5 sqrt(2/dof) is a ~5-sigma band (false-alarm rate
below 1e-6 per test by the normal approximation)."""
from __future__ import annotations

import numpy as np

from .stats import chi_square_vs_reference
from .tuning import tuned_chains
from .variants import get_variant


def stationarity_test(queue, scene, variant, ref, states, *, steps: int = 20, seed: int = 1,
                      precision: str = "f64", drop_det_m: bool = False, dt=None, dt_max=None,
                      scalar_constraints: bool = False, broken_term: str | None = None) -> dict:
    """``broken_term``: leave that term out of the Hastings ratio (a broken control); the
    time steps are tuned with the correct ratio, so that only the decision is broken."""
    v = get_variant(variant)
    ens, ts = tuned_chains(queue, scene, v, states, seed, precision, dt=dt, dt_max=dt_max, drop_det_m=drop_det_m,
                           scalar_constraints=scalar_constraints, broken_term=broken_term)
    start = ens.states()
    ens.advance(steps)
    counts = np.bincount(ens.bins.get(), minlength=scene.bins)
    final = ens.states()
    # a kernel that refuses every proposal keeps the target too: the test needs chains that move
    moved = float(np.mean(np.any(final != start, axis=1)))
    res = chi_square_vs_reference(counts, ref["rho"], ref["rho_err"], scene.bin_solid_angles)
    # no NaN or inf may ever enter a chain state (v1, w)
    states_finite = bool(np.all(np.isfinite(final)))
    res.update(variant=v.name, steps=steps, chains=len(states), dt_fixed=ts["dt_fixed"], dt_max=ts["dt_max"],
               hastings=v.hastings, states_finite=states_finite, moved_fraction=moved,
               **{k: val for k, val in ens.statistics().items()})
    return res
