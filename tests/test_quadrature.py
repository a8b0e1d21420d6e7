"""The quadrature reference (lrt_cl/references/quadrature.py, kernels/entry/quadrature.cl) and its
Monte Carlo cross-check.

- the integrand F of the (omega3, y) parametrisation against the forward path of
  the numpy twin times the Jacobian of (omega3, y) -> (v1, omega2), computed here
  by central differences (nothing shared with the kernel but the scene);
- which validity conditions can bind inside the domain of a valid scene;
- node doubling: the stated error <= 1e-10 on the grid and at the extremes;
- H(alpha), the disc integral, against an independent rule (polar coordinates,
  trapezoid in the angle, no probes), and the bins' integrals against an
  independent alpha rule: what the levels of node doubling share;
- the rule's settings (panel ratio, reach, first cut-off panel) changed: rho moves
  by less than the stated error;
- the device-binned Monte Carlo reference against the quadrature (seeded), and its
  device binning against the host's.
"""
import math

import numpy as np
import pytest
from twin import exit_distance, normal_in, rodrigues_frame, twin_eval

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.programs.integrand import ArrivalIntegrand, gauss_legendre_unit
from lrt_cl.programs.lobe_sampler import ReferenceSampler
from lrt_cl.references import quadrature
from lrt_cl.references.methods import reference
from lrt_cl.references.monte_carlo import mc_reference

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
    for sc in (Scene.cell(100.0, 0.25), Scene.cell(1e4, 0.025), Scene.cell(30.0, 0.95 * SECTION),
               Scene(g1=100.0, g2=1e3, ra=0.25)):
        g, ra = max(sc.g1, sc.g2), sc.ra
        n = 400
        alpha = quadrature.cutoff_angle(sc) + (np.pi - quadrature.cutoff_angle(sc)) * rng.uniform(0.001, 0.999, n)
        r, t = ra * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
        # small lobe angles, so that ln I stays far from underflow at every g
        r *= np.minimum(1.0, 3.0 / math.sqrt(g) / ra) if g > 1e3 else 1.0
        yy, yz = r * np.cos(t), r * np.sin(t)
        _, _, states = arrival_to_state(alpha, np.zeros(n), yy, yz)
        tw = twin_eval(states, sc.g1, sc.g2, ra)
        assert tw["valid"].all()
        np.testing.assert_allclose(tw["cos_alpha"], np.cos(alpha), rtol=0, atol=1e-12)
        expected = tw["log_i"] + np.log(jacobian(alpha, np.zeros(n), yy, yz)) - np.log(np.sin(alpha))
        integrand = ArrivalIntegrand(queue, sc)
        got = np.array([integrand.log_f(quadrature.arrival_geometry(sc, alpha[i:i + 1]), yy[i:i + 1, None],
                                        yz[i:i + 1, None])[0, 0] for i in range(n)])
        # the central differences (h = 1e-6) carry ~1e-9 relative error
        print(f"{sc.label()}: max abs ln F error {np.max(np.abs(got - expected)):.2e}")
        np.testing.assert_allclose(got, expected, rtol=0, atol=2e-7)


def test_no_validity_condition_binds_inside_the_domain():
    """Above the cut-off every condition of V but the lobes holds by the geometry (rays from
    interior points), and the lobe cosines stay positive for every hole up to 0.999 of the
    section (dense random points of the largest domain, a = 1.5): the integrand is analytic
    on the whole domain of a valid scene, which is what the quadrature's error estimate needs."""
    rng = np.random.default_rng(7)
    n = 400_000
    sc = Scene.cell(100.0, 0.999 * SECTION)
    ac = quadrature.cutoff_angle(sc)
    alpha = ac + (np.pi - ac) * rng.uniform(0, 1, n) ** 3          # dense near the cut-off
    r, t = sc.ra * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    _, om2, states = arrival_to_state(alpha, rng.uniform(0, 2 * np.pi, n), r * np.cos(t), r * np.sin(t))
    tw = twin_eval(states, 100.0, 100.0, sc.ra)
    assert tw["valid"].all()
    assert (tw["x1"][:, 0] <= 0).all() and (om2[:, 0] > 0).all() and (tw["x2"][:, 0] > 0).all()
    assert states[:, 3].min() > 0.05 and tw["ct2"].min() > 0.05       # the lobe cosines
    # below the cut-off the ray from D meets E2 at x < 0: no path
    below = quadrature.arrival_geometry(sc, np.array([ac - 1e-6, ac + 1e-6]))
    assert below[0, 2] < 0 < below[1, 2]


@pytest.mark.parametrize("g, ra", [(g, ra) for g in GRID_G for ra in GRID_RA] + EXTREMES)
def test_node_doubling_states_1e10(queue, g, ra):
    res = quadrature.quadrature_reference(Scene.cell(g, ra), queue, progress=False)
    assert res["converged"] and res["smooth"] and res["outside_nodes"] == 0
    assert res["eps_est"] <= 1e-10
    assert np.all(np.isfinite(res["rho"])) and res["rho"].min() >= 0
    dom = Scene.cell(g, ra).bin_solid_angles
    assert abs(np.sum(res["rho"] * dom) - 1) < 1e-13
    # no density below the cut-off bin
    cut = int(math.degrees(quadrature.cutoff_angle(Scene.cell(g, ra))))
    assert np.all(res["rho"][:cut] == 0) and res["rho"][cut] > 0


def independent_disc_integral(integrand, alpha: float, angles: int = 32768) -> float:
    """H(alpha) in polar coordinates over the whole disc: the trapezoid rule in the angle
    (periodic: geometric convergence once it resolves the ridge next to the cut-off, whose
    angular width at the rim is w_z / r_a ~ 6e-4 at g = 1e6) and 16-node Gauss-Legendre on
    radial panels geometric from 6e-8 r_a and again towards the rim (a large hole nears the
    section of E1, where the integrand has a singularity just outside the disc), with no
    probes or truncation."""
    ra = integrand.scene.ra
    breaks = np.unique(np.concatenate([[0.0], ra * 2.0 ** -np.arange(24, -1, -1.0),
                                       ra * (1 - 2.0 ** -np.arange(2, 12.0))]))
    r, wr = quadrature.panel_nodes(breaks, 16)
    psi = 2 * np.pi * np.arange(angles) / angles
    geom = quadrature.arrival_geometry(integrand.scene, np.array([alpha]))
    total = 0.0
    for k in range(0, len(r), 16):
        rr, pp = np.meshgrid(r[k:k + 16], psi, indexing="ij")
        f = np.exp(integrand.log_f(geom, (rr * np.cos(pp)).reshape(1, -1), (rr * np.sin(pp)).reshape(1, -1)))
        total += float(np.sum(f.reshape(rr.shape).mean(axis=1) * 2 * np.pi * r[k:k + 16] * wr[k:k + 16]))
    return total


@pytest.mark.parametrize("g, ra, angles", [(1e4, 0.25, 4096), (100.0, 0.025, 2048), (1e6, 0.95 * SECTION, 32768),
                                           (1.0, 0.95 * SECTION, 2048)])
def test_disc_integral_against_an_independent_rule(queue, g, ra, angles):
    """H(alpha) of the graded rule (probes, theta/z mapping, half disc doubled, reach) against
    independent_disc_integral, next to the cut-off, in the middle and next to 180 deg."""
    sc = Scene.cell(g, ra)
    integrand = ArrivalIntegrand(queue, sc)
    alphas = quadrature.cutoff_angle(sc) + np.array([1e-3, 2e-2]), np.deg2rad([60.0, 120.0, 179.9])
    alphas = np.concatenate(alphas)
    graded = quadrature.disc_integrals(integrand, alphas, 2 * quadrature.DEFAULT_DISC_NODES)["h"]
    independent = np.array([independent_disc_integral(integrand, a, angles) for a in alphas])
    np.testing.assert_allclose(graded, independent, rtol=1e-11, atol=0)


def test_bin_integrals_against_an_independent_alpha_rule(queue):
    """Z_i of the cut-off bin, of a middle bin and of the last bin relative to one another:
    the rule's rho against 32-node Gauss-Legendre over each bin (in t^2 from alpha_c in the
    cut-off bin, where H changes fastest), of the same H.  Checks the alpha panels, their bins
    and the sin(alpha) weight."""
    sc = Scene.cell(1e4, 0.25)
    res = quadrature.quadrature_reference(sc, queue, progress=False)
    integrand = ArrivalIntegrand(queue, sc)
    edges = np.deg2rad(sc.edges_deg)
    ac = quadrature.cutoff_angle(sc)
    cut = int(math.degrees(ac))
    x, w = gauss_legendre_unit(32)
    z = {}
    for i in (cut, cut + 1, 90, 179):
        lo, hi = max(edges[i], ac), edges[i + 1]
        if i == cut:
            alpha, wa = ac + (hi - ac) * x ** 2, (hi - ac) * 2 * x * w
        else:
            alpha, wa = lo + (hi - lo) * x, (hi - lo) * w
        h = quadrature.disc_integrals(integrand, alpha, 2 * quadrature.DEFAULT_DISC_NODES)["h"]
        z[i] = np.sum(wa * np.sin(alpha) * h)
    p = res["rho"] * sc.bin_solid_angles
    for i in (cut, cut + 1, 179):
        assert abs((p[i] / p[90]) / (z[i] / z[90]) - 1) < 1e-10, i


def test_the_rule_settings_do_not_change_rho(queue, monkeypatch):
    """Finer panels, a farther reach and a smaller first cut-off panel move rho by less than
    the stated error (1e-10): the choices both levels share are not what the result says."""
    sc = Scene.cell(1e6, 0.95 * SECTION)
    base = quadrature.quadrature_reference(sc, queue, progress=False)
    monkeypatch.setattr(quadrature, "PANEL_RATIO", 2.0)
    monkeypatch.setattr(quadrature, "PROBE_REACH_DROP", 150.0)
    monkeypatch.setattr(quadrature, "CUTOFF_FIRST_PANEL", 1e-9)
    other = quadrature.quadrature_reference(sc, queue, progress=False)
    change = np.sqrt(np.sum((other["rho"] - base["rho"]) ** 2) / np.sum(base["rho"] ** 2))
    assert change <= 1e-10 and base["eps_est"] <= 1e-10


#: Monte Carlo against the quadrature: each bin's (rho_mc - rho_q)^2 / rho_err_mc^2 with rho_err
#: from B = 32 batches is t^2 with B - 1 degrees of freedom, mean (B - 1)/(B - 3); the mean over
#: ~158 bins has sd 0.127.  Band: that mean +- 0.8, and every |t| < 8: no case outside either in
#: 4e5 simulated cells (a false-alarm rate below 1e-5 per cell).
CHI2_CENTRE = 31 / 29
CHI2_HALF_WIDTH = 0.8
MAX_T = 8.0


def _chi2_per_dof(mc, quad):
    var = mc["rho_err"] ** 2 + quad["rho_err"] ** 2
    m = (mc["rho"] > 0) & (mc["rho_err"] > 0)         # bins some batch reached
    t = (mc["rho"][m] - quad["rho"][m]) / np.sqrt(var[m])
    return float(np.mean(t ** 2)), float(np.max(np.abs(t)))


@pytest.mark.parametrize("g, ra", [(g, ra) for g in GRID_G for ra in GRID_RA] + EXTREMES)
def test_monte_carlo_agrees_with_the_quadrature(queue, g, ra):
    sc = Scene.cell(g, ra)
    quad = reference(scene=sc, queue=queue, progress=False)
    mc = mc_reference(scene=sc, samples=4e6, seed=9, queue=queue, progress=False)
    chi2, max_t = _chi2_per_dof(mc, quad)
    assert abs(chi2 - CHI2_CENTRE) < CHI2_HALF_WIDTH and max_t < MAX_T, (chi2, max_t)


def test_monte_carlo_detects_a_wrong_reference(queue):
    """The comparison above has power: the quadrature of another glossiness (g = 120 for
    g = 100) is refused."""
    mc = mc_reference(100.0, 0.25, samples=4e6, seed=9, queue=queue, progress=False)
    wrong = reference(120.0, 0.25, queue=queue, progress=False)
    chi2, max_t = _chi2_per_dof(mc, wrong)
    assert chi2 - CHI2_CENTRE > CHI2_HALF_WIDTH or max_t > MAX_T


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
