"""Stability at the extremes of the scene (bounded subset of experiments/extremes.py):
g from 1 to 1e6, r_a from 1e-3 to 0.95 of the section radius, both precisions."""

import numpy as np
import pytest
from conftest import FULL
from extremes import EXTREME_CELLS, check  # experiments/, on the tests' path (pyproject.toml)
from twin import random_states, twin_eval

from lrt_cl.core.scene import Scene
from lrt_cl.mcmc.start import exact_start
from lrt_cl.programs.paths import evaluate_paths
from lrt_cl.references.methods import reference


@pytest.mark.parametrize("g, ra", EXTREME_CELLS)
def test_path_kernel_matches_twin_at_extremes(queue, g, ra):
    rng = np.random.default_rng(int(g) % 1000 + 17)
    spread = min(6 / np.sqrt(g), 2 * ra, 0.3)
    states = random_states(rng, 50_000, spread=spread)
    sc = Scene.cell(g, ra)
    t = twin_eval(states, g, g, ra)
    k = evaluate_paths(queue, sc, states, "f64")
    np.testing.assert_array_equal(k["valid"], t["valid"])
    v = t["valid"]
    assert v.sum() > 100
    rel = np.abs(k["log_i"][v] - t["log_i"][v]) / np.maximum(1, np.abs(t["log_i"][v]))
    assert rel.max() < 1e-9
    k32 = evaluate_paths(queue, sc, states.astype(np.float32), "f32")
    t32 = twin_eval(states.astype(np.float32).astype(np.float64), g, g, ra)
    both = k32["valid"] & t32["valid"]
    assert np.all(np.isfinite(k32["log_i"][both]))
    # float32 ln I: rounding of 1 - cos theta scales with g (measured max 2.5e-3 relative at g = 1e6)
    rel32 = np.abs(k32["log_i"][both] - t32["log_i"][both]) / np.maximum(1, np.abs(t32["log_i"][both]))
    assert rel32.max() < (1e-2 if g >= 1e6 else 1e-3)


CASES = [(1e6, 1e-3), (1.0, 0.25)] if not FULL else EXTREME_CELLS


@pytest.mark.parametrize("g, ra", CASES)
@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_chains_stay_finite_and_stationary_at_extremes(queue, g, ra, precision):
    sc = Scene.cell(g, ra)
    ref = reference(scene=sc, queue=queue)
    states, _ = exact_start(queue, sc, 10_000, seed=3, precision=precision)
    for name in ("full", "metropolis", "metropolis-T1", "nomala"):
        r = check(queue, sc, ref, states, name, precision, steps=20)
        assert r["finite"], (name, r)                 # no NaN or inf ever enters a chain state
        if r["hastings"]:
            assert r["passed"], (name, precision, r)


#: the cells of the unadjusted float32 bias test: g = 1e6, r_a = 1e-3 (where the all-float32 step's
#: drift gave chi2/dof 78 at 2e7 steps) and a grid cell; the issue's other cells in make test-full
#: (nomala in float32 is refused at g >= 1e4 with r_a >= 0.25: variants.f32_unadjusted_refusal)
BIAS_CELLS = [(1e6, 1e-3, None), (100.0, 0.25, None)] + [
    pytest.param(*c, None, marks=pytest.mark.slow)
    for c in [(100.0, 0.025), (1e4, 0.025), (1.0, 0.25), (1.0, 1e-3), (100.0, 1e-3)]]
#: chain-steps of each run: 1e7 in make test (the all-float32 control gives chi2/dof 78 at 2e7 steps, so
#: ~39 at 1e7, against a band of 1.56), 2e7 in make test-full
BIAS_STEPS = 2e7 if FULL else 1e7


def _nomala_counts(queue, sc, build, steps, seed=5, chains=16384):
    from lrt_cl.mcmc.tuning import tuned_chains
    states, _ = exact_start(queue, sc, chains, seed=seed, precision=build.precision)
    ens, _ = tuned_chains(queue, sc, build, states, seed, groups=64)
    ens.advance(int(np.ceil(steps / chains)))
    return ens.flush().copy()


@pytest.mark.parametrize("g, ra, control", BIAS_CELLS + [pytest.param(1e6, 1e-3, "all-f32", id="all-f32-control")])
def test_float32_nomala_has_the_bias_of_float64(queue, g, ra, control):
    """The unadjusted nomala's histogram in float32 against float64's, BIAS_STEPS each (16384
    chains, 64 groups, seeds 5 and 6): the two-sample chi^2 with group errors (stats.two_sample_chi_square)
    must lie in the band 1 + 5 sqrt(2/dof) (~5 sigma; the group errors' own noise adds ~3 % to
    the mean: false alarm below 1e-4).  The control, the all-float32 step at g = 1e6, r_a = 1e-3,
    must fall outside it: its drift is not float64's."""
    from lrt_cl.core.stats import two_sample_chi_square
    from lrt_cl.core.variants import StepBuild, get_variant
    sc = Scene.cell(g, ra)
    v = get_variant("nomala")
    f32 = StepBuild(v, "f32") if control is None else StepBuild(v, "f32").all_float32()
    # other seeds in the two precisions: runs of one seed follow nearly the same chains (chi2/dof 0.15)
    r = two_sample_chi_square(_nomala_counts(queue, sc, StepBuild(v, "f64"), BIAS_STEPS, seed=5),
                              _nomala_counts(queue, sc, f32, BIAS_STEPS, seed=6))
    band = 1 + 5 * np.sqrt(2 / r["dof"])
    print(f"nomala f32 ({f32.div_precision} divergence term) vs f64 at g = {g:g}, r_a = {ra:g}: "
          f"chi2/dof {r['chi2_per_dof']:.2f} over {r['dof']} bins (band {band:.2f})")
    assert (r["chi2_per_dof"] <= band) == (control is None), r
