"""The quadrature reference (lrt_cl/quadrature.py, kernels/quadrature.cl) and its
Monte Carlo cross-check.

- the integrand F of the (omega3, y) parametrisation against the forward path of
  the numpy twin times the Jacobian of (omega3, y) -> (v1, omega2), computed here
  by central differences (nothing shared with the kernel but the scene);
- which validity conditions can bind inside the domain of a valid scene;
- node doubling: the stated error <= 1e-10 on the grid and at the extremes;
- the device-binned Monte Carlo reference against the quadrature: chi^2 per
  degree of freedom within 1 +- 5 sqrt(2/dof) (a false-alarm rate of about 6e-7
  per cell for a chi^2 variable; seeded), and its device binning against the host's.
"""
import math

import numpy as np
import pytest

from lrt_cl import quadrature as Q
from lrt_cl.reference import ReferenceSampler, mc_reference, reference
from lrt_cl.scene import GRID_G, GRID_RA, Scene
from twin import exit_distance, normal_in, rodrigues_frame, twin_eval

SECTION = Scene().section_radius
EXTREMES = [(1.0, 1e-3), (1.0, 0.95 * SECTION), (1e6, 1e-3), (1e6, 0.95 * SECTION)]


def arrival_to_state(alpha, phi, yy, yz, a=1.5, f=1.0):
    """The state (v1, w) of the path that arrives at D from direction
    omega3 = (cos alpha, sin alpha cos phi, sin alpha sin phi) through the hole point
    (0, yy, yz), by the twin's geometry: x2 on the ray from D along -omega3, x1 on the
    ray from y along -omega2."""
    b = math.sqrt(a * a - f * f)
    n = len(alpha)
    om3 = np.stack([np.cos(alpha), np.sin(alpha) * np.cos(phi), np.sin(alpha) * np.sin(phi)], axis=1)
    D = np.tile([2 * f, 0.0, 0.0], (n, 1))
    x2 = D - exit_distance(D, -om3, f, a, b)[:, None] * om3
    y = np.stack([np.zeros(n), yy, yz], axis=1)
    om2 = x2 - y
    om2 /= np.linalg.norm(om2, axis=1, keepdims=True)
    x1 = y - exit_distance(y, -om2, -f, a, b)[:, None] * om2
    v1 = x1 - np.array([-2 * f, 0.0, 0.0])
    v1 /= np.linalg.norm(v1, axis=1, keepdims=True)
    n1 = normal_in(x1, -f, a, b)
    s1 = v1 - 2 * np.sum(v1 * n1, axis=1, keepdims=True) * n1
    p, q = rodrigues_frame(s1)
    w = np.stack([np.sum(om2 * s1, axis=1), np.sum(om2 * p, axis=1), np.sum(om2 * q, axis=1)], axis=1)
    return v1, om2, np.concatenate([v1, w], axis=1)


def jacobian(alpha, phi, yy, yz, h=1e-6):
    """|d(omega(v1), omega(omega2)) / d(alpha, phi, yy, yz)| by central differences, each unit
    vector in gnomonic coordinates about its value at the point (unit solid angle per area there)."""
    v1, om2, _ = arrival_to_state(alpha, phi, yy, yz)
    t1, t2 = rodrigues_frame(v1)
    u1, u2 = rodrigues_frame(om2)
    cols = []
    for k in range(4):
        args = [alpha, phi, yy, yz]
        plus, minus = list(args), list(args)
        plus[k], minus[k] = args[k] + h, args[k] - h
        coords = []
        for pt in (plus, minus):
            v, o, _ = arrival_to_state(*pt)
            cv, co = np.sum(v * v1, axis=1), np.sum(o * om2, axis=1)
            coords.append(np.stack([np.sum(v * t1, 1) / cv, np.sum(v * t2, 1) / cv,
                                    np.sum(o * u1, 1) / co, np.sum(o * u2, 1) / co], axis=1))
        cols.append((coords[0] - coords[1]) / (2 * h))
    return np.abs(np.linalg.det(np.stack(cols, axis=2)))


def test_integrand_is_the_path_contribution_times_the_jacobian(queue):
    """F dOmega(omega3) dA(y) = I dmu: F from the kernel against ln I of the twin's forward
    path plus ln |Jacobian| - ln sin(alpha) (dOmega(omega3) = sin alpha dalpha dphi)."""
    rng = np.random.default_rng(18)
    for g, ra in ((100.0, 0.25), (1e4, 0.025), (30.0, 0.95 * SECTION)):
        sc = Scene.cell(g, ra)
        n = 400
        alpha = Q.cutoff_angle(sc) + (np.pi - Q.cutoff_angle(sc)) * rng.uniform(0.001, 0.999, n)
        r, t = ra * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
        # small lobe angles, so that ln I stays far from underflow at every g
        r *= np.minimum(1.0, 3.0 / math.sqrt(g) / ra) if g > 1e3 else 1.0
        yy, yz = r * np.cos(t), r * np.sin(t)
        _, _, states = arrival_to_state(alpha, np.zeros(n), yy, yz)
        tw = twin_eval(states, g, g, ra)
        assert tw["valid"].all()
        np.testing.assert_allclose(tw["cos_alpha"], np.cos(alpha), rtol=0, atol=1e-12)
        expected = tw["log_i"] + np.log(jacobian(alpha, np.zeros(n), yy, yz)) - np.log(np.sin(alpha))
        integrand = Q.ArrivalIntegrand(queue, sc)
        got = np.array([integrand.log_f(Q.arrival_geometry(sc, alpha[i:i + 1]), yy[i:i + 1, None],
                                        yz[i:i + 1, None])[0, 0] for i in range(n)])
        # the central differences (h = 1e-6) carry ~1e-9 relative error
        print(f"g={g:g} ra={ra:g}: max abs ln F error {np.max(np.abs(got - expected)):.2e}")
        np.testing.assert_allclose(got, expected, rtol=0, atol=2e-7)


def test_no_validity_condition_binds_inside_the_domain():
    """Above the cut-off every condition of V but the lobes holds by the geometry (rays from
    interior points), and the lobe cosines stay positive for every hole up to 0.999 of the
    section (dense random points of the largest domain, a = 1.5): the integrand is analytic
    on the whole domain of a valid scene, which is what the quadrature's error estimate needs."""
    rng = np.random.default_rng(7)
    n = 400_000
    sc = Scene.cell(100.0, 0.999 * SECTION)
    ac = Q.cutoff_angle(sc)
    alpha = ac + (np.pi - ac) * rng.uniform(0, 1, n) ** 3          # dense near the cut-off
    r, t = sc.ra * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    _, om2, states = arrival_to_state(alpha, rng.uniform(0, 2 * np.pi, n), r * np.cos(t), r * np.sin(t))
    tw = twin_eval(states, 100.0, 100.0, sc.ra)
    assert tw["valid"].all()
    assert (tw["x1"][:, 0] <= 0).all() and (om2[:, 0] > 0).all() and (tw["x2"][:, 0] > 0).all()
    assert states[:, 3].min() > 0.05 and tw["ct2"].min() > 0.05       # the lobe cosines
    # below the cut-off the ray from D meets E2 at x < 0: no path
    below = Q.arrival_geometry(sc, np.array([ac - 1e-6, ac + 1e-6]))
    assert below[0, 2] < 0 < below[1, 2]


@pytest.mark.parametrize("g, ra", [(g, ra) for g in GRID_G for ra in GRID_RA] + EXTREMES)
def test_node_doubling_states_1e10(queue, g, ra):
    res = Q.quadrature_reference(Scene.cell(g, ra), queue, progress=False)
    assert res["converged"] and res["smooth"] and res["outside_nodes"] == 0
    assert res["eps_est"] <= 1e-10
    assert np.all(np.isfinite(res["rho"])) and res["rho"].min() >= 0
    dom = Scene.cell(g, ra).bin_solid_angles
    assert abs(np.sum(res["rho"] * dom) - 1) < 1e-13
    # no density below the cut-off bin
    cut = int(math.degrees(Q.cutoff_angle(Scene.cell(g, ra))))
    assert np.all(res["rho"][:cut] == 0) and res["rho"][cut] > 0


def _chi2_per_dof(mc, quad):
    var = mc["rho_err"] ** 2 + quad["rho_err"] ** 2
    m = var > 0
    return float(np.sum((mc["rho"][m] - quad["rho"][m]) ** 2 / var[m]) / m.sum()), int(m.sum())


@pytest.mark.parametrize("g, ra", [(g, ra) for g in GRID_G for ra in GRID_RA] + EXTREMES)
def test_monte_carlo_agrees_with_the_quadrature(queue, g, ra):
    sc = Scene.cell(g, ra)
    quad = reference(scene=sc, queue=queue, progress=False)
    mc = mc_reference(scene=sc, samples=4e6, seed=9, queue=queue, progress=False)
    chi2, dof = _chi2_per_dof(mc, quad)
    assert abs(chi2 - 1) < 5 * math.sqrt(2 / dof), (chi2, dof)


def test_monte_carlo_detects_a_wrong_reference(queue):
    """The chi^2 above has power: the quadrature of another glossiness (g = 120 for g = 100)
    is refused by the same band."""
    mc = mc_reference(100.0, 0.25, samples=4e6, seed=9, queue=queue, progress=False)
    wrong = reference(120.0, 0.25, queue=queue, progress=False)
    chi2, dof = _chi2_per_dof(mc, wrong)
    assert chi2 - 1 > 5 * math.sqrt(2 / dof)


def test_device_binning_equals_host_binning(queue):
    """The same samples summed by bin on the device and with np.bincount on the host; the
    vector sampler's weights against the scalar kernel's log-weights of the same samples."""
    for precision, rtol in (("f64", 1e-12), ("f32", 1e-5)):
        s = ReferenceSampler(queue, Scene.cell(100.0, 0.025), precision)
        n = 1 << 16
        sums, valid = s.bin_sums(5, 4096, n)
        w, bins = s.weights(5, 4096, n)
        np.testing.assert_allclose(sums, np.bincount(bins, weights=w, minlength=180), rtol=rtol, atol=0)
        assert valid == np.count_nonzero(w) and 0 < valid < n
        _, log_w = s.states_at(5, np.arange(4096, 4096 + n, dtype=np.uint64))
        np.testing.assert_allclose(w, np.exp(log_w), rtol=4 * rtol, atol=0)


def test_reference_api_and_its_refusals(queue):
    q = reference(100.0, 0.25, queue=queue)
    assert q["method"] == "quadrature" and q["eps_est"] <= 1e-10 and q["converged"]
    again = reference(100.0, 0.25, queue=queue)                 # from the cache
    np.testing.assert_array_equal(again["rho"], q["rho"])
    with pytest.raises(ValueError, match="method"):
        reference(100.0, 0.25, method="exact")
    with pytest.raises(ValueError, match="mc"):
        reference(100.0, 0.25, samples=1e6)
    with pytest.raises(ValueError, match="eps"):
        reference(100.0, 0.25, eps=2.0)
    with pytest.raises(ValueError, match="not both"):
        reference(100.0, 0.25, method="mc", samples=1e6, eps=1e-2)
    mc = reference(100.0, 0.25, method="mc", samples=1e5, seed=2, queue=queue)
    assert mc["method"] == "mc" and mc["samples"] >= 1e5
