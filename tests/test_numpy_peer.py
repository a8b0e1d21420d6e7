"""The numpy benchmark peer (lrt_cl/study/numpy_peer.py) is a correct program: `lrt-cl bench`
races it, so its paths must be the twin's and its chain must keep the target.

Two numpy path evaluations exist on purpose: tests/twin.py is the tests' oracle and
must share no code with the package (it lives outside it, and takes other algebra:
the mirror reflection for s1, Rodrigues' frame), while numpy_peer is what a
researcher would write instead of the kernels, installed with the package for
`lrt-cl bench`.  Here each checks the other."""
import numpy as np
from twin import random_states, twin_eval

from lrt_cl.core.scene import Scene
from lrt_cl.core.stats import chi_square_vs_reference
from lrt_cl.mcmc.start import exact_start
from lrt_cl.references.methods import reference
from lrt_cl.study.numpy_peer import NumpyPath, metropolis_steps


def test_numpy_peer_paths_are_the_twins(rng):
    g, ra = 100.0, 0.25
    states = random_states(rng, 50_000, spread=min(6 / np.sqrt(g), 2 * ra))
    valid, log_i, c = NumpyPath(Scene.cell(g, ra)).eval(states[:, :3], states[:, 3:])
    t = twin_eval(states, g, g, ra)
    assert 0.05 < t["valid"].mean() < 0.95
    np.testing.assert_array_equal(valid, t["valid"])
    v = t["valid"]
    assert np.max(np.abs(log_i[v] - t["log_i"][v]) / np.maximum(1, np.abs(t["log_i"][v]))) < 1e-9
    assert np.max(np.abs(c[v] - t["constraints"][v])) < 1e-9


def test_numpy_peer_chain_keeps_the_target(queue):
    """Exact start, 50 steps (metropolis decorrelates in 50 on every cell:
    lrt_cl.mcmc.validation.DECORRELATION_STEPS), chi-square of the final states as the path
    kernel bins them, band 1 +- 5 sqrt(2/dof) (false-alarm rate 8e-6, seeded).  With ln det M
    left out of the peer's ratio, chi2/dof is 2.65 (band 1 +- 0.60): the test can fail."""
    from lrt_cl.programs.paths import evaluate_paths
    sc = Scene.cell(100.0, 0.25)
    ref = reference(scene=sc, queue=queue)
    states, _ = exact_start(queue, sc, 10_000, seed=3)
    v1, w, accepted = metropolis_steps(sc, states[:, :3], states[:, 3:], 50, dt=1.0, rng=np.random.default_rng(8))
    assert 0.1 < accepted / (50 * len(states)) < 0.6
    final = np.concatenate([v1, w], 1)
    assert np.mean(np.any(final != states, axis=1)) > 0.8
    paths = evaluate_paths(queue, sc, final)
    assert paths["valid"].all()
    r = chi_square_vs_reference(np.bincount(paths["bin"], minlength=sc.bins), ref["rho"], ref["rho_err"],
                                sc.bin_solid_angles)
    assert r["passed"], r
