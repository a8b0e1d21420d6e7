"""method.md 13.5: a Hastings variant's error falls like steps^-1/2 towards the
reference floor; a biased chain's does not; and the reference-free error bars
(the MCSE from 64 independent groups of chains) are honest.

The error series of one run is cumulative (its points share their steps), so one
run's slope is noisy: over the last 1.6 decades of 4e7 steps, metropolis-T1 at
g = 100, r_a = 0.25 gave -0.43 .. -0.55 over seeds 0-5 (sd 0.045, mean -0.47).
The test takes the mean slope of four seeds (sd ~0.023, estimated from six
seeds): the band's nearer edge, -0.4, lies 3.1 sd above the mean of those six,
a false-alarm rate of ~0.1 % (the test is seeded, so that rate is over seeds,
not runs).  The reference's own error is removed in
quadrature (eps_run^2 = eps^2 - eps_ref^2) before the fit.
"""
import numpy as np
import pytest

import lrt_cl
from lrt_cl.core.scene import Scene
from lrt_cl.mcmc.validation import bin_calibration, mcse_calibration
from lrt_cl.references.methods import reference

DECADES = 1.6


@pytest.fixture(scope="module")
def ref(queue):
    return reference(100, 0.25, queue=queue)


def _slope(rec, ref):
    steps, eps = np.asarray(rec["err_steps"], float), np.asarray(rec["err_eps"], float)
    corrected = np.sqrt(np.maximum(eps ** 2 - ref["eps_est"] ** 2, 1e-300))
    window = steps >= steps[-1] / 10 ** DECADES
    assert window.sum() >= 10
    return float(np.polyfit(np.log10(steps[window]), np.log10(corrected[window]), 1)[0])


def test_error_falls_like_steps_to_the_minus_half(queue, ref):
    slopes = [_slope(lrt_cl.run("metropolis-T1", 100, 0.25, steps=4e7, chains=16384, seed=s, reference=ref,
                                queue=queue, progress=False), ref) for s in range(4)]
    assert abs(np.mean(slopes) + 0.5) < 0.1, slopes


def test_a_biased_chain_saturates(queue, ref):
    # nomala-T1 (unadjusted, T = 1) stays ~0.09 from the reference here (docs/figures/summary.md):
    # its error stops falling, and the same fit sees it
    rec = lrt_cl.run("nomala-T1", 100, 0.25, steps=4e7, chains=16384, seed=0, reference=ref, queue=queue,
                     progress=False)
    assert _slope(rec, ref) > -0.2


#: the MCSE check: 24 exact-start runs of metropolis, 5e6 steps each, at g = 100, r_a = 0.25.
#: Measured (python experiments/mcse_calibration.py --seeds 36 --steps 5e6 --per-set 12): one
#: run's eps / MCSE spreads with sd 0.19 (0.68-1.27 over seeds); R over 36 runs 0.978, over sets
#: of 12 0.87-1.03; per-bin mean z^2 1.028 (sets of 12: 1.016-1.047; 63/61 = 1.033 expected for 64
#: groups).  Over 24 runs R has sd ~0.04, so its band [1/1.3, 1.3] (docs/results.md, section 5) lies
#: >= 5 sd from 0.98, and mean z^2 sd ~0.011, its band 1.033 +- 0.1 ~9 sd: false alarms < 1e-6.
MCSE_RUNS, MCSE_STEPS = 24, 5e6


def test_mcse_is_calibrated(queue, ref):
    """The run's reference-free error eps_mcse against its error eps with the reference's own
    removed in quadrature (validation.mcse_calibration), and per bin (validation.bin_calibration:
    z^2 of each bin's deviation in units of its MCSE, bins with >= 10 expected counts per group),
    of both estimators (the same runs: lrt_cl.core.estimators).  Groups that share chains, or an error
    bar off by a factor, fail one or both."""
    recs = [lrt_cl.run("metropolis", 100, 0.25, steps=MCSE_STEPS, chains=16384, seed=s, reference=ref,
                       queue=queue, progress=False) for s in range(MCSE_RUNS)]
    dom = Scene.cell(100, 0.25).bin_solid_angles
    for estimator in ("current", "expected"):
        r = mcse_calibration(recs, ref, estimator)
        z2 = bin_calibration(recs, ref, dom, estimator=estimator)
        print(f"{estimator}: R {r:.3f}, mean z^2 {z2:.3f}")
        assert 1 / 1.3 < r < 1.3, (estimator, r)
        assert abs(z2 - 63 / 61) < 0.1, (estimator, z2)
