"""The reference estimator: MIS against plain lobe sampling, its own error
estimate against the spread of independent seeds, caching and the file format."""
import math

import numpy as np
import pytest

from lrt_cl.core.errors import ResultFileError
from lrt_cl.core.stats import relative_rms_error
from lrt_cl.references.monte_carlo import mc_reference as reference
from lrt_cl.references.store import load_reference, save_reference


def _chi2_threshold(dof: int) -> float:
    # dof + 5 sd: false-alarm rate < 1e-5 (Wilson-Hilferty: ~5 sigma of a chi-square)
    return dof + 5 * math.sqrt(2 * dof)


@pytest.mark.parametrize("g, ra", [(100.0, 0.25), (1e4, 0.025)])
def test_mis_agrees_with_plain_lobe_sampling(g, ra):
    mis = reference(g, ra, 4e6, seed=11)
    plain = reference(g, ra, 4e6, seed=12, hole_fraction=0.0, theta_fraction=0.0)
    ok = (mis["rho"] > 0) & (plain["rho"] > 0)
    ok &= (plain["rho_err"] < 0.1 * plain["rho"]) & (mis["rho_err"] < 0.1 * mis["rho"])
    d = (mis["rho"] - plain["rho"])[ok]
    var = (mis["rho_err"] ** 2 + plain["rho_err"] ** 2)[ok]
    chi2 = float(np.sum(d * d / var))
    dof = int(ok.sum())
    assert dof > 100
    assert chi2 < _chi2_threshold(dof), (chi2, dof)
    # and the detector does see a wrong estimator: a 3 % tilt across alpha fails
    tilt = 1 + 0.03 * np.linspace(-1, 1, len(mis["rho"]))
    d_bad = (mis["rho"] * tilt - plain["rho"])[ok]
    assert np.sum(d_bad ** 2 / var) > _chi2_threshold(dof)


def test_error_estimate_matches_independent_seeds():
    a = reference(1e4, 0.25, 4e6, seed=21)
    b = reference(1e4, 0.25, 4e6, seed=22)
    eps = relative_rms_error(a["rho"], b["rho"])
    predicted = math.sqrt(a["eps_est"] ** 2 + b["eps_est"] ** 2)
    assert 0.7 < eps / predicted < 1.4, (eps, predicted)


def test_fields_cache_and_roundtrip(tmp_path):
    r1 = reference(100, 0.25, 1e5, seed=3)
    for k in ("rho", "rho_err", "edges_deg", "samples", "seconds", "eps_est"):
        assert k in r1
    assert r1["rho"].shape == (180,) and r1["edges_deg"].shape == (181,)
    dom = 2 * np.pi * (np.cos(np.deg2rad(r1["edges_deg"][:-1])) - np.cos(np.deg2rad(r1["edges_deg"][1:])))
    assert np.sum(r1["rho"] * dom) == pytest.approx(1.0, rel=1e-9)
    assert np.all(r1["rho"][:22] == 0)          # no path arrives below ~22.6 deg
    r2 = reference(100, 0.25, 1e5, seed=3)       # from the cache: identical
    np.testing.assert_array_equal(r1["rho"], r2["rho"])
    assert r2["seconds"] == r1["seconds"]
    r3 = reference(100, 0.25, 1e5, seed=3, cache=False)    # recomputed: deterministic
    np.testing.assert_array_equal(r1["rho"], r3["rho"])
    p = str(tmp_path / "ref.npz")
    save_reference(p, r1)
    np.testing.assert_array_equal(load_reference(p)["rho"], r1["rho"])


def test_damaged_files_are_rejected(tmp_path):
    p = tmp_path / "bad.npz"
    p.write_bytes(b"not a zip at all")
    with pytest.raises(ResultFileError, match="not a readable"):
        load_reference(str(p))
    q = tmp_path / "foreign.npz"
    np.savez(q, something=np.arange(3))
    with pytest.raises(ResultFileError, match="missing"):
        load_reference(str(q))


def test_bad_arguments():
    with pytest.raises(ValueError, match="samples"):
        reference(100, 0.25, -5)
    with pytest.raises(ValueError, match="precision"):
        reference(100, 0.25, 1e4, precision="f16")
    with pytest.raises(ValueError, match="hole_fraction"):
        reference(100, 0.25, 1e4, hole_fraction=1.5, cache=False)
