"""States at the edges of path space (issue 6): near the E1 cut (grazing,
x1_x -> 0), near normal incidence (the axial path, alpha -> 180 deg) and at the
hole rim, at distances 1e-2 .. 1e-10, in both precisions.

The path kernel must agree with the float64 twin there (stable quadratic,
log-domain lobes), and chains started there must never take a NaN, inf or
invalid state.  Deterministic (seeded); no statistical tolerance involved."""
import numpy as np
import pytest
from twin import EDGE_DELTAS, EDGE_KINDS, all_edge_states, edge_states, twin_eval

from lrt_cl.core.buffers import prepare_states
from lrt_cl.core.errors import ChainsError
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.programs.paths import evaluate_paths

CELLS = [(100.0, 0.25), (1e6, 1e-3)]


@pytest.mark.parametrize("g, ra", CELLS)
@pytest.mark.parametrize("kind", EDGE_KINDS)
def test_path_kernel_matches_twin_at_edges(queue, g, ra, kind):
    rng = np.random.default_rng(hash((kind, g)) % 2 ** 32)
    states, _ = edge_states(kind, EDGE_DELTAS, 400, ra, rng)
    sc = Scene.cell(g, ra)
    t = twin_eval(states, g, g, ra)
    assert t["valid"].all()            # the construction: every state valid, within delta of its edge
    k = evaluate_paths(queue, sc, states, "f64")
    assert k["valid"].astype(bool).all()
    rel = np.abs(k["log_i"] - t["log_i"]) / np.maximum(1, np.abs(t["log_i"]))
    assert rel.max() < 1e-9, rel.max()
    np.testing.assert_allclose(k["cos_alpha"], t["cos_alpha"], rtol=0, atol=1e-12)
    # float32: the states as a chain holds them; those that rounding moves across
    # the edge must come out invalid (never NaN), the others close to the twin
    held = prepare_states(states, np.float32).astype(np.float64)
    t32 = twin_eval(held, g, g, ra)
    k32 = evaluate_paths(queue, sc, held, "f32")
    v32 = k32["valid"].astype(bool)
    assert np.all(np.isfinite(k32["log_i"][v32]))
    both = v32 & t32["valid"]
    assert both.mean() > 0.5, both.mean()
    rel32 = np.abs(k32["log_i"][both] - t32["log_i"][both]) / np.maximum(1, np.abs(t32["log_i"][both]))
    assert rel32.max() < (1e-2 if g >= 1e6 else 1e-3), rel32.max()


@pytest.mark.parametrize("g, ra", CELLS)
@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_chains_started_at_edges_stay_valid_and_finite(queue, g, ra, precision):
    sc = Scene.cell(g, ra)
    rng = np.random.default_rng(7)
    states = all_edge_states(200, ra, rng)
    dtype = np.float32 if precision == "f32" else np.float64
    held = prepare_states(states, dtype).astype(np.float64)
    # valid as the chains will hold them: set_states prepares held once more (normalised again in
    # float64 and rounded, which can move a float32 component by an ulp, across an edge 1e-10 away)
    keep = evaluate_paths(queue, sc, prepare_states(held, dtype), precision)["valid"].astype(bool)
    # float64 holds all of them; float32 loses the ones rounding moves off the path space
    assert keep.all() if precision == "f64" else keep.mean() > 0.5
    held = held[keep]
    for name in ("full", "nodiv", "metropolis", "metropolis-T1", "nomala"):
        try:
            ens, _ = tuned_chains(queue, sc, StepBuild(get_variant(name), precision), held, seed=5)
        except ChainsError as e:
            assert "preconditioner is not finite" in str(e) and len(e.chains), e
            if precision == "f32":
                # the documented float32 refusal of divergence variants at tiny holes (docs/stability.md)
                assert get_variant(name).div and "use --precision f64" in str(e), e
                continue
            # float64 refuses up front, naming the chains, the few states within ~h2 of the E1 cut whose
            # divergence stencil tilts omega2 across the diaphragm plane (measured 3 of 3000 at g = 1e6)
            assert "start them elsewhere" in str(e) and len(e.chains) < 0.01 * len(held), e
            ens, _ = tuned_chains(queue, sc, StepBuild(get_variant(name), precision), np.delete(held, e.chains, axis=0),
                                  seed=5)
        for _ in range(4):
            ens.advance(5)
            s = ens.states()
            assert np.all(np.isfinite(s)), name
            now = evaluate_paths(queue, sc, s, precision)
            assert now["valid"].all(), (name, int((~now["valid"].astype(bool)).sum()))
            assert np.all(np.isfinite(now["log_i"]))
        st = ens.statistics()
        assert 0 < st["acceptance"] <= 1, (name, st)
        # NaN proposals (stencils across the cut) are rejected and counted, never taken;
        # measured at most 21 of 6e4 proposals (f64, g = 1e6, 'full')
        assert st["nan_count"] <= 0.01 * 20 * len(held), (name, st)
