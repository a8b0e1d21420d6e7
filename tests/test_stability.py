"""Stability at the extremes of the scene (bounded subset of experiments/extremes.py):
g from 1 to 1e6, r_a from 1e-3 to 0.95 of the section radius, both precisions."""

import numpy as np
import pytest
from conftest import FULL
from extremes import EXTREME_CELLS, check  # experiments/, on the tests' path (pyproject.toml)
from twin import random_states, twin_eval

from lrt_cl.paths import evaluate_paths
from lrt_cl.reference import reference
from lrt_cl.scene import Scene
from lrt_cl.start import exact_start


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
