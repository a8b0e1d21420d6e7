"""The JAX peer (lrt_cl.study.jax_peer, optional extra ``peers``) is a correct program: the
stationarity test of the kernels (method.md 13.1, lrt_cl.mcmc.validation: exact start, K
steps, chi-square of the final states against the reference, false-alarm rate 8e-6 per
test, seeded), and the same test catches it with a term of its Hastings ratio dropped."""
import numpy as np
import pytest

jax = pytest.importorskip("jax")

from lrt_cl.core.scene import Scene
from lrt_cl.core.stats import chi_square_vs_reference
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.mcmc.validation import decorrelation_steps
from lrt_cl.programs.paths import evaluate_paths
from lrt_cl.references.methods import reference
from lrt_cl.study.jax_peer import PEER_VARIANTS, JaxChains, run_in_child

#: chains of the peer's stationarity test (the kernels' default suite runs 4e4)
CHAINS = 20_000


def _peer_stationarity(queue, g, ra, name, drop_det_m=False):
    sc = Scene.cell(g, ra)
    ref = reference(scene=sc, queue=queue)
    states, _ = exact_start(queue, sc, CHAINS, seed=3)
    v = get_variant(name)
    tuned = tuned_chains(queue, sc, StepBuild(v), states[:1024], 1)[0].step_params     # the kernels' time steps
    steps = decorrelation_steps(v, sc)
    out = run_in_child(sc, name, states, dt_fixed=tuned.dt_fixed, dt_max=tuned.dt_max, steps=steps, seed=101,
                       drop_det_m=drop_det_m)
    final = out["states"]
    paths = evaluate_paths(queue, sc, final, "f64")
    counts = np.bincount(paths["bin"], minlength=sc.bins)
    res = chi_square_vs_reference(counts, ref["rho"], ref["rho_err"], sc.bin_solid_angles)
    res.update(valid=bool(paths["valid"].all()), moved=float(np.mean(np.any(final != states, axis=1))),
               acceptance=float(out["accepted"].sum()) / (CHAINS * steps))
    print(f"jax {name} g={g:g} ra={ra:g}: chi2/dof {res['chi2_per_dof']:.3f} (band {res['band']:.3f}), "
          f"acceptance {res['acceptance']:.3f}, moved {res['moved']:.3f}")
    return res


#: the full variant's stationarity and its broken control take 2 minutes each here: make test-full
SLOW_PEER_VARIANTS = ("full",)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_PEER_VARIANTS else n
                                  for n in PEER_VARIANTS])
def test_jax_peer_is_stationary(queue, name):
    res = _peer_stationarity(queue, 100.0, 0.025, name)
    assert res["passed"] and res["valid"] and res["moved"] > 0.8 and res["acceptance"] > 0.1


@pytest.mark.slow
def test_jax_peer_without_the_metric_determinant_fails(queue):
    """The control: ln q without 1/2 ln det M (the kernels' broken term det_m)."""
    res = _peer_stationarity(queue, 100.0, 0.25, "full", drop_det_m=True)
    assert not res["passed"]


def test_jax_bench_rows(queue):
    from lrt_cl.study.bench import run_bench
    rows = run_bench(variants=["metropolis"], precisions=("f64",), chains=256, steps=2, repeats=2,
                     numpy_peer=False, emit=lambda r: None, min_batch_s=0)
    ours, peer = rows
    assert peer["peer"] == "jax" and peer["variant"] == "metropolis" and peer["chains"] == 256
    assert peer["steps_per_s"] > 0 and 0 < peer["acceptance"] < 1
    assert peer["ratio"] == ours["steps_per_s"] / peer["steps_per_s"]
    with pytest.raises(ValueError, match="implements"):
        JaxChains(Scene.cell(100.0, 0.25), "vardt-T1", dt_fixed=0.1, dt_max=0.1)
