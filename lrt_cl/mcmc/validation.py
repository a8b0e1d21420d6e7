"""The stationarity test of method.md 13.1, shared by tests/ and experiments/.

N independent chains start from the target (exact start), take K steps, and
the histogram of their final states is compared with the reference by
chi-square.  Under the null chi^2/dof has mean ~1 and sd sqrt(2/dof); the
acceptance band 1 +- 5 sqrt(2/dof) is a ~5-sigma band: false-alarm rate 8e-6
per test (the exact chi-square tail at 154-155 dof; the test is seeded).

K is chosen per variant and grid cell (DECORRELATION_STEPS) so that the chains
measurably decorrelate: a chain that barely moves keeps the target whatever its
Hastings ratio, and the test would see nothing."""
from __future__ import annotations

import numpy as np

from lrt_cl.core.estimators import RECORD_KEYS
from lrt_cl.core.stats import chi_square_vs_reference, group_error
from lrt_cl.core.variants import StepBuild, Variant
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.programs.paths import evaluate_paths

#: K of the stationarity test per Hastings variant and grid cell (g, r_a), from the ladder
#: 10, 20, 50, 100, ..., 32000: a K at which the lag-K autocorrelation of ln I is at most
#: 0.42 on that cell (experiments/decorrelation.py, 1e4 exact-start chains, seed 101;
#: docs/results-chains.md "Decorrelation") -- the first such K where the chains are slow,
#: at least 20, and 50 for the four fast variants (<= 0.17 everywhere: more power, little
#: cost).  The T = 1 variants on the small holes step ~1e-4 and need 16000-32000 steps.
DECORRELATION_STEPS = {
    "full": {(100.0, 0.25): 50, (100.0, 0.025): 50, (1e4, 0.25): 50, (1e4, 0.025): 50},
    "nodiv": {(100.0, 0.25): 50, (100.0, 0.025): 50, (1e4, 0.25): 50, (1e4, 0.025): 50},
    "nograd": {(100.0, 0.25): 50, (100.0, 0.025): 50, (1e4, 0.25): 50, (1e4, 0.025): 50},
    "metropolis": {(100.0, 0.25): 50, (100.0, 0.025): 50, (1e4, 0.25): 50, (1e4, 0.025): 50},
    "full-fixdt": {(100.0, 0.25): 200, (100.0, 0.025): 500, (1e4, 0.25): 100, (1e4, 0.025): 200},
    "vardt-T1": {(100.0, 0.25): 200, (100.0, 0.025): 32000, (1e4, 0.25): 20, (1e4, 0.025): 16000},
    "metropolis-T1": {(100.0, 0.25): 200, (100.0, 0.025): 16000, (1e4, 0.25): 20, (1e4, 0.025): 16000},
}
#: the autocorrelation the stationarity test asserts at its K (the table's worst is 0.42)
MAX_LAG_AUTOCORRELATION = 0.5
#: chains x K of one stationarity test at most, down to MIN_CHAINS: the long T = 1 cases run
#: fewer chains (1e4-2e4 instead of 4e4; each ~20 s here)
CHAIN_STEP_BUDGET = 3.2e8
MIN_CHAINS = 10_000


def decorrelation_steps(variant: Variant, scene) -> int:
    """K of the stationarity test for a Hastings variant on a grid cell (KeyError elsewhere)."""
    if scene.g1 != scene.g2:
        raise KeyError("decorrelation steps are measured for the grid cells (g1 = g2) only")
    return DECORRELATION_STEPS[variant.name][(float(scene.g1), float(scene.ra))]


def stationarity_size(variant: Variant, scene, max_chains: int) -> tuple[int, int]:
    """(chains, K) of the stationarity test of a Hastings variant on a grid cell."""
    steps = decorrelation_steps(variant, scene)
    return min(max_chains, max(MIN_CHAINS, int(CHAIN_STEP_BUDGET // steps))), steps


def stationarity_test(queue, scene, build: StepBuild, ref, states, *, steps: int = 20, seed: int = 1,
                      dt: float | None = None, dt_max: float | None = None) -> dict:
    """A build with a ``broken_term`` leaves that term out of the Hastings ratio (a broken
    control); the pilot tunes the time steps with the broken kernel, as it would a buggy one.
    The histogram is that of the final states as the path kernel bins them (not the
    chains' cached bins, which ``bins_consistent`` compares).  Besides the chi-square
    result: ``moved_fraction`` (chains whose state changed), ``lag_autocorrelation`` (of
    ln I between the start and step K, across chains) and ``states_finite``."""
    v, precision = build.variant, build.precision
    ens, _ = tuned_chains(queue, scene, build, states, seed, dt=dt, dt_max=dt_max)
    start, start_log_i = ens.states(), ens.log_intensity()
    ens.advance(steps)
    final = ens.states()
    # a NaN state cannot be binned: it is counted as not finite below, and in no bin
    finite = np.all(np.isfinite(final), axis=1)
    paths = evaluate_paths(queue, scene, np.where(finite[:, None], final, start), precision)
    counts = np.bincount(paths["bin"][finite], minlength=scene.bins)
    bins_consistent = bool(np.array_equal(paths["bin"][finite], ens.bins.get()[finite]) and paths["valid"].all())
    # a kernel that refuses every proposal keeps the target too: the test needs chains that move
    moved = float(np.mean(np.any(final != start, axis=1)))
    with np.errstate(invalid="ignore"):
        rho = float(np.corrcoef(start_log_i, ens.log_intensity())[0, 1])
    res = chi_square_vs_reference(counts, ref["rho"], ref["rho_err"], scene.bin_solid_angles)
    # no NaN or inf may ever enter a chain state (v1, w)
    tuned = ens.step_params
    res.update(variant=v.name, steps=steps, chains=len(states), dt_fixed=tuned.dt_fixed, dt_max=tuned.dt_max,
               hastings=v.hastings, states_finite=bool(finite.all()), bins_consistent=bins_consistent,
               moved_fraction=moved, lag_autocorrelation=rho,
               **{k: val for k, val in ens.statistics().items()})
    return res


def mcse_calibration(records, ref, estimator: str = "current") -> float:
    """R = sqrt(mean(eps^2 - eps_ref^2) / mean(eps_mcse^2)) over independent runs against one
    reference, of `estimator`'s histograms (lrt_cl.core.estimators): 1 where the reference-free
    error bars are honest (docs/results.md §5); eps_ref is the reference's own estimated
    error, removed in quadrature."""
    keys = RECORD_KEYS[estimator]
    eps2 = np.array([float(r[keys["eps"]]) ** 2 for r in records]) - float(ref["eps_est"]) ** 2
    mcse2 = np.array([float(r[keys["eps_mcse"]]) ** 2 for r in records])
    return float(np.sqrt(max(eps2.mean(), 0.0) / mcse2.mean()))


def bin_calibration(records, ref, solid_angles, min_per_group: float = 10.0, estimator: str = "current") -> float:
    """Mean over runs and bins of z^2, z = (rho - rho_ref) / sqrt(MCSE_i^2 + rho_ref_err_i^2) with
    each run's per-bin MCSE from its G groups: ~1 (63/61 for 64 groups) where the per-bin error
    bars are honest.  Only bins where the reference expects >= min_per_group counts per group:
    with ~1 count per group or fewer (the first bins after the cut-off angle) the spread of the
    groups says nothing, and one empty bin against the reference gives z ~ -170."""
    z2 = []
    p = np.asarray(ref["rho"]) * solid_angles
    p = p / p.sum()
    for r in records:
        cbg = np.asarray(r[RECORD_KEYS[estimator]["by_group"]])
        sel = p * cbg.sum() >= min_per_group * cbg.shape[0]
        ge = group_error(cbg, solid_angles)
        z = (ge["rho"][sel] - ref["rho"][sel]) / np.sqrt(ge["rho_err"][sel] ** 2 + ref["rho_err"][sel] ** 2)
        z2.append(z ** 2)
    return float(np.mean(np.concatenate(z2)))
