"""The deterministic reference (docs/method.md 3a): rho_i by graded Gauss-Legendre
quadrature over the arrival angle alpha and the hole point y, with its error
estimated by node doubling.

By the axial symmetry rho depends on alpha alone, so (kernels/entry/quadrature.cl)

    rho_i = Z_i / (sum_j Z_j * dOmega_i),   Z_i = integral over bin i of sin(alpha) H(alpha) dalpha,
    H(alpha) = integral over the hole of F(alpha, y) dA(y).

Paths exist only above the cut-off angle alpha_c, where x2 reaches the
diaphragm plane (tan alpha_c = section radius / 2f), so that limit is exact.
For every alpha the path through y = A is specular at both mirrors, so for
all but the widest lobes F peaks at the hole's centre; its widths along y_y,
-y_y and y_z (where ln F has fallen by PROBE_WIDTH_DROP from its value at the
centre, wherever its maximum is) are measured per alpha node and the panels
are graded from them:

- y_y = r_a sin(theta), z in [0, r_a cos(theta)] (the upper half disc, doubled):
  the disc's rim is a coordinate line and the integrand is smooth in theta;
- theta: panels geometric from the peak's width out to its reach (where ln F has
  dropped by PROBE_REACH_DROP) and, towards that end, geometric again down to the
  z width: near the cut-off the peak is a ridge along y_y that the rim cuts;
- z: panels geometric from the z width out to the reach, clipped to the rim;
- alpha: the bins, and panels geometric towards alpha_c over the bins next to it.

Levels k = 1, 2, 3 have k n nodes per panel in every dimension (the panels
placed by the same rules, probed at each level's alpha nodes), until two
consecutive ones agree within the target.  The last is the result;
|last - previous| per bin is its stated error (rho_err), an upper estimate,
since Gauss-Legendre converges geometrically on analytic integrands.  What
the levels share -- the reach beyond which F is left out, the cut-off -- is
tested apart (tests/test_quadrature.py).  A node where a lobe cosine is <= 0 (V = 0 inside the domain, where
the integrand is not analytic) is counted: the result then says the estimate is
not to be trusted (``smooth`` False).
"""
from __future__ import annotations

import math
import time

import numpy as np

from lrt_cl.core.errors import UsageError
from lrt_cl.core.progress import Progress
from lrt_cl.core.scene import Scene
from lrt_cl.programs.integrand import ArrivalIntegrand, gauss_legendre_unit

#: Bump whenever the rule changes what it computes (part of the cache key, with this file's hash).
QUADRATURE_VERSION = 1
#: The error the rule aims at (eps_est, the relative RMS error of rho), and its most levels.
DEFAULT_TOL = 1e-10
MAX_LEVELS = 3
#: Gauss-Legendre nodes per panel of the first level (level k has k times as many).
DEFAULT_ALPHA_NODES = 6
DEFAULT_DISC_NODES = 10
#: The largest ratio of consecutive graded breakpoints.
PANEL_RATIO = 3.0
#: The alpha panels next to the cut-off: geometric with ratio 2 from this width (rad) ...
CUTOFF_FIRST_PANEL = 1e-7
#: ... to this distance from alpha_c (rad).
CUTOFF_GRADED_SPAN = 0.35
#: Probe distances: the hole radius times 2^(-k/2), k < PROBES.
PROBES = 60
#: Drop of ln F from the centre that defines a width, and the reach beyond which F is negligible
#: (e^-80 of the peak: below any error this rule states).
PROBE_WIDTH_DROP = 0.5
PROBE_REACH_DROP = 80.0
#: Nodes per launch (16 MB of values).
LAUNCH_NODES = 1 << 21


def cutoff_angle(scene: Scene) -> float:
    """alpha_c: the ray from D at alpha_c meets E2 on the diaphragm plane, at the section radius."""
    return math.atan2(scene.section_radius, 2.0 * scene.f)


def arrival_geometry(scene: Scene, alpha) -> np.ndarray:
    """Per alpha (omega3 = (cos, sin, 0)) the row the kernel reads (its ARRIVAL_FIELDS):
    cos alpha, sin alpha, x2 (x, y), the unit inward normal n2 (x, y), omega3 . n2."""
    alpha = np.asarray(alpha, dtype=np.float64)
    ca, sa = np.cos(alpha), np.sin(alpha)
    a2, b2, f = scene.a ** 2, scene.a ** 2 - scene.f ** 2, scene.f
    # the exit of the ray D - t omega3 from E2 (centre (f, 0, 0)); D is inside, qc < 0
    qa = ca * ca / a2 + sa * sa / b2
    qb = -f * ca / a2
    qc = f * f / a2 - 1.0
    sq = np.sqrt(qb * qb - qa * qc)
    t = np.where(qb > 0, -qc / np.where(qb > 0, qb + sq, 1.0), (sq - qb) / qa)
    x2x, x2y = 2.0 * f - t * ca, -t * sa
    gx, gy = (x2x - f) / a2, x2y / b2
    gn = np.hypot(gx, gy)
    n2x, n2y = -gx / gn, -gy / gn
    return np.stack([ca, sa, x2x, x2y, n2x, n2y, ca * n2x + sa * n2y], axis=-1)


def panel_nodes(breaks: np.ndarray, n: int):
    """Gauss-Legendre nodes and weights on every panel of breaks (..., P + 1) -> (..., P n)."""
    x, w = gauss_legendre_unit(n)
    lo, hi = breaks[..., :-1, None], breaks[..., 1:, None]
    shape = breaks.shape[:-1] + (-1,)
    return (lo + (hi - lo) * x).reshape(shape), ((hi - lo) * w).reshape(shape)


def _panels_for(ratio: np.ndarray) -> int:
    """Geometric panels that span a ratio with consecutive breakpoints at most PANEL_RATIO apart."""
    worst = float(np.max(ratio))
    return max(1, math.ceil(math.log(max(worst, 1.0)) / math.log(PANEL_RATIO) - 1e-9))


def graded_breaks(reach: np.ndarray, width: np.ndarray, panels: int) -> np.ndarray:
    """0, then breakpoints geometric from width to reach (clipped to reach): (..., panels + 1)."""
    start = np.minimum(width, reach)
    k = np.arange(panels) / max(panels - 1, 1)
    geometric = start[..., None] * (reach / start)[..., None] ** k
    return np.concatenate([np.zeros(reach.shape + (1,)), geometric], axis=-1)


def alpha_breaks(scene: Scene) -> np.ndarray:
    """Panel breakpoints in alpha: the bin edges above the cut-off, alpha_c, and points
    geometric with ratio 2 from alpha_c + CUTOFF_FIRST_PANEL to CUTOFF_GRADED_SPAN
    beyond it (near the cut-off H changes on a scale that shrinks with the peak's width)."""
    ac = cutoff_angle(scene)
    edges = np.deg2rad(scene.edges_deg)
    graded = ac + CUTOFF_FIRST_PANEL * 2.0 ** np.arange(
        math.ceil(math.log2(CUTOFF_GRADED_SPAN / CUTOFF_FIRST_PANEL)) + 1)
    return np.unique(np.concatenate([[ac], edges[edges > ac], graded[graded < edges[-1]]]))


def alpha_nodes(scene: Scene, n: int):
    """Gauss-Legendre nodes, weights and bin index on the alpha panels."""
    breaks = alpha_breaks(scene)
    nodes, weights = panel_nodes(breaks, n)
    mid = 0.5 * (breaks[:-1] + breaks[1:])
    panel_bin = np.minimum((np.rad2deg(mid) / 180.0 * scene.bins).astype(int), scene.bins - 1)
    return nodes, weights, np.repeat(panel_bin, n)


def peak_scales(integrand: ArrivalIntegrand, geometry: np.ndarray):
    """Per alpha node and direction (+y, -y, +z): the width where ln F has dropped by
    PROBE_WIDTH_DROP from the centre, and the reach beyond which it stays below -PROBE_REACH_DROP."""
    ra = integrand.scene.ra
    n = len(geometry)
    d = ra * 2.0 ** (-np.arange(PROBES) / 2.0)
    centre = integrand.log_f(geometry, np.zeros((n, 1)), np.zeros((n, 1)))
    out = []
    for sy, sz in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0)):
        drop = centre - integrand.log_f(geometry, np.tile(sy * d, (n, 1)), np.tile(sz * d, (n, 1)))
        within = drop <= PROBE_WIDTH_DROP
        # the outermost probe within the width drop (the smallest probe if none is)
        width = np.where(within.any(axis=1), d[np.argmax(within, axis=1)], d[-1])
        near = ~(drop >= PROBE_REACH_DROP)
        first_near = np.argmax(near, axis=1)      # probes run from the rim inwards
        reach = np.where(first_near == 0, ra, d[np.maximum(first_near - 1, 0)])
        out.append((width, reach))
    return out


def disc_integrals(integrand: ArrivalIntegrand, alpha: np.ndarray, n_disc: int, advance=lambda n: None) -> dict:
    """H(alpha) = the integral of F over the hole at each alpha, by the graded rule with n_disc
    Gauss-Legendre nodes per theta and z panel; with the nodes outside the lobes and the panels."""
    ra = integrand.scene.ra
    geometry = arrival_geometry(integrand.scene, alpha)
    (wyp, ryp), (wym, rym), (wz, rz) = peak_scales(integrand, geometry)

    def centre_ratio(width, reach):
        return reach / np.minimum(width / 2.0, reach)

    # theta: centre panels, then the last one graded again towards its end (the rim), down
    # to the z width
    centre_panels = 1 + _panels_for(np.concatenate([centre_ratio(wyp, ryp), centre_ratio(wym, rym)]))
    centre = [np.arcsin(np.minimum(graded_breaks(reach, width / 2.0, centre_panels) / ra, 1.0))
              for width, reach in ((wyp, ryp), (wym, rym))]
    gap = [th[:, -1:] - th[:, -2:-1] for th in centre]
    small = [np.minimum(gp, 0.5 * wz[:, None] / ra) for gp in gap]
    ratio = [np.where(gp > 0, sm / np.where(gp > 0, gp, 1.0), 1.0) for gp, sm in zip(gap, small, strict=True)]
    rim_panels = _panels_for(1.0 / np.maximum(np.concatenate(ratio), 1e-300))

    def side(th, gp, rt):
        k = np.arange(1, rim_panels + 1) / rim_panels
        return np.concatenate([th[:, :-1], th[:, -1:] - gp * rt ** k, th[:, -1:]], axis=1)

    tp, wp = panel_nodes(side(centre[0], gap[0], ratio[0]), n_disc)
    tm, wm = panel_nodes(side(centre[1], gap[1], ratio[1]), n_disc)
    theta = np.concatenate([-tm[:, ::-1], tp], axis=1)
    w_theta = np.concatenate([wm[:, ::-1], wp], axis=1)
    z_panels = 1 + _panels_for(centre_ratio(wz, rz))
    z_breaks = graded_breaks(rz, wz / 2.0, z_panels)

    h = np.empty(len(alpha))
    outside = 0
    step = max(1, LAUNCH_NODES // (theta.shape[1] * z_panels * n_disc))
    for s in range(0, len(alpha), step):
        part = slice(s, s + step)
        h[part], out = integrand.rows(geometry[part], theta[part], w_theta[part], z_breaks[part], n_disc)
        outside += out
        advance(len(h[part]))
    return dict(h=h, outside=outside, nodes=theta.size * z_panels * n_disc,
                panels=dict(theta=theta.shape[1] // n_disc, z=z_panels))


def level_integrals(integrand: ArrivalIntegrand, n_alpha: int, n_disc: int, advance=lambda n: None) -> dict:
    """One quadrature level: per-bin integrals Z_i with n_alpha and n_disc nodes per panel."""
    scene = integrand.scene
    alpha, w_alpha, index = alpha_nodes(scene, n_alpha)
    disc = disc_integrals(integrand, alpha, n_disc, advance)
    z = np.bincount(index, weights=w_alpha * np.sin(alpha) * disc["h"], minlength=scene.bins)
    return dict(z=z, nodes=disc["nodes"], outside=disc["outside"],
                panels=dict(alpha=len(alpha) // n_alpha, **disc["panels"]))


def quadrature_reference(scene: Scene, queue, tol: float = DEFAULT_TOL, n_alpha: int = DEFAULT_ALPHA_NODES,
                         n_disc: int = DEFAULT_DISC_NODES, progress: bool | None = None) -> dict:
    """The quadrature reference of a scene: levels of n, 2n, 3n, ... nodes per panel
    (n = n_alpha in alpha, n_disc in y and z) until two consecutive ones differ by at
    most tol (eps_est, the relative RMS difference of rho), at most MAX_LEVELS.

    Returns the fields of a reference (lrt_cl.references.methods): rho of the last level,
    rho_err = |last - previous| per bin (an upper estimate of its error), eps_est,
    and ``converged`` (eps_est <= tol), ``smooth`` (False where a node fell outside
    a lobe: the integrand is not analytic there and the estimate is no bound),
    ``nodes`` (integrand evaluations), ``levels`` and ``seconds``."""
    for name, v in (("n_alpha", n_alpha), ("n_disc", n_disc)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= 64:
            raise UsageError(f"{name} must be an integer in [1, 64], got {v!r}")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0 < tol < 1):
        raise UsageError(f"tol must lie in (0, 1), got {tol!r}")
    t0 = time.perf_counter()
    dom = scene.bin_solid_angles
    # the bar counts alpha nodes weighted by the cost of their level (about k^3 at level k)
    per_alpha = len(alpha_breaks(scene)) - 1         # alpha panels
    bar = Progress(per_alpha * n_alpha * (1 + 8), f"quadrature {scene.label()}", "work", enabled=progress)
    done = [0]
    integrand = ArrivalIntegrand(queue, scene)
    levels, rho, rho_err, eps_est = [], None, None, math.inf
    for k in range(1, MAX_LEVELS + 1):
        if k > 2:
            bar.total = bar.total + per_alpha * n_alpha * k ** 3

        def advance(n, weight=k ** 2):
            done[0] += weight * n
            bar.update(done[0])

        level = level_integrals(integrand, k * n_alpha, k * n_disc, advance)
        levels.append(level)
        new = level["z"] / (level["z"].sum() * dom)
        if rho is not None:
            rho_err = np.abs(new - rho)
            eps_est = float(np.sqrt(np.sum(rho_err ** 2) / np.sum(new ** 2)))
        rho = new
        if eps_est <= tol:
            break
    seconds = time.perf_counter() - t0
    bar.close()
    outside = sum(lv["outside"] for lv in levels)
    return dict(rho=rho, rho_err=rho_err, edges_deg=scene.edges_deg, eps_est=np.float64(eps_est),
                seconds=np.float64(seconds), nodes=np.int64(sum(lv["nodes"] for lv in levels)),
                levels=np.int64(len(levels)), converged=np.bool_(eps_est <= tol), tol=np.float64(tol),
                smooth=np.bool_(outside == 0), outside_nodes=np.int64(outside),
                cutoff_deg=np.float64(math.degrees(cutoff_angle(scene))),
                panels=np.array([levels[-1]["panels"][key] for key in ("alpha", "theta", "z")]))
