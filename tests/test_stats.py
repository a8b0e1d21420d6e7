"""stats.region_deviation against synthetic histograms whose truth is known: independent
multinomial groups drawn from a reference density, with and without a deficit above
160 degrees (numpy only, seeded)."""
import numpy as np

from lrt_cl.core.stats import region_deviation

EDGES = np.linspace(20.0, 180.0, 161)
CENTRES = np.radians(0.5 * (EDGES[:-1] + EDGES[1:]))
SOLID = 2 * np.pi * np.sin(CENTRES) * np.radians(1.0)
RHO = 1.0 + np.cos(CENTRES) ** 2                      # any smooth density


def groups(rng, deficit=0.0, G=64, n=200000):
    p = RHO * SOLID
    p = np.where(EDGES[:-1] >= 160, p * (1 - deficit), p)
    return rng.multinomial(n, p / p.sum(), size=G)


def region_z(cbg):
    ref = dict(rho=RHO / np.sum(RHO * SOLID), rho_err=np.zeros_like(RHO))
    d = region_deviation(cbg, ref, SOLID, EDGES, 160, 180)
    return d["rel_dev"] / d["rel_dev_err"], d


def test_the_region_z_of_exact_draws_is_standard_normal():
    # 300 seeded replicas: the sd of z within 25 % of 1 (measured 1.09: a t statistic of
    # 63 degrees of freedom over skewed group sums, dominated by the bins of small solid
    # angle near 180 deg; its sampling sd is ~4 %), the mean within 4 standard errors of 0.
    # A standard error off by the sqrt(64) of the groups would give sd 8 or 1/8.
    rng = np.random.default_rng(20)
    z = np.array([region_z(groups(rng))[0] for _ in range(300)])
    assert abs(z.std(ddof=1) - 1) < 0.25, z.std(ddof=1)
    assert abs(z.mean()) < 4 / np.sqrt(300), z.mean()


def test_a_two_percent_deficit_above_160_degrees_is_seen():
    # 64 x 2e5 draws: the relative error of the region's summed density is ~0.2 %, so a
    # 2 % deficit is ~ -10 sigma (measured -7.7 to -12 over these seeds); z < -4 in each
    rng = np.random.default_rng(21)
    for _ in range(5):
        z, d = region_z(groups(rng, deficit=0.02))
        assert z < -4, (z, d)
        assert abs(d["rel_dev"] + 0.02) < 0.01, d
