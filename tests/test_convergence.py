"""method.md 13.5: a Hastings variant's error falls like steps^-1/2 towards the
reference floor; a biased chain's does not.

The error series of one run is cumulative (its points share their steps), so one
run's slope is noisy: over the last 1.6 decades of 4e7 steps, metropolis-T1 at
g = 100, r_a = 0.25 gave -0.43 .. -0.55 over seeds 0-5 (sd 0.045, mean -0.47).
The test takes the mean slope of four seeds (sd ~0.023): the band -0.5 +- 0.1
lies 3 sd from that mean, a false-alarm rate of ~0.3 % (the test is seeded, so
that rate is over seeds, not runs).  The reference's own error is removed in
quadrature (eps_run^2 = eps^2 - eps_ref^2) before the fit.
"""
import numpy as np
import pytest

import lrt_cl
from lrt_cl.reference import reference

DECADES = 1.6


@pytest.fixture(scope="module")
def ref(queue):
    return reference(100, 0.25, 1e8, seed=5, queue=queue)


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
