"""Histogram statistics: densities, the preprint's error, reference-free
error bars from independent chain groups, and the chi-square comparison of a
histogram with a reference (method.md 3, 13)."""
from __future__ import annotations

import math

import numpy as np


def relative_rms_error(rho, rho_ref, weights=None) -> float:
    """The preprint's relative mean-square deviation (method.md 3):
    sqrt(sum (rho - rho_ref)^2 / sum rho_ref^2), optionally weighted per bin."""
    rho, rho_ref = np.asarray(rho, float), np.asarray(rho_ref, float)
    w = np.ones_like(rho_ref) if weights is None else np.asarray(weights, float)
    return float(np.sqrt(np.sum(w * (rho - rho_ref) ** 2) / np.sum(w * rho_ref ** 2)))


def density_from_sums(sums, solid_angles):
    """Normalised density per steradian from per-bin sums: sum rho dOmega = 1."""
    sums = np.asarray(sums, dtype=np.float64)
    total = sums.sum(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, sums / (total * solid_angles), 0.0)


def density(counts, solid_angles) -> np.ndarray:
    """rho_i = count_i / (N dOmega_i)."""
    return density_from_sums(np.asarray(counts, np.float64), solid_angles)


def errors_against(counts, solid_angles, rho_ref) -> tuple[float, float]:
    """(eps, eps_Omega) of a histogram against a reference density."""
    rho = density(counts, solid_angles)
    return relative_rms_error(rho, rho_ref), relative_rms_error(rho, rho_ref, solid_angles)


def group_error(counts_by_group, solid_angles) -> dict:
    """Reference-free error of the pooled density from G independent groups of chains:
    rho_err_i = std_g(rho_g,i) / sqrt(G); eps_mcse = sqrt(sum rho_err^2 / sum rho^2);
    ess = sum p(1-p) / sum var(p_hat) (a pooled effective sample size of the histogram)."""
    cbg = np.asarray(counts_by_group, np.float64)
    G = cbg.shape[0]
    total = cbg.sum(axis=0)
    rho = density(total, solid_angles)
    rho_g = density(cbg, solid_angles)
    rho_err = rho_g.std(axis=0, ddof=1) / math.sqrt(G)
    denom = np.sum(rho ** 2)
    eps = float(np.sqrt(np.sum(rho_err ** 2) / denom)) if denom > 0 else float("inf")
    p = total / total.sum() if total.sum() else total
    var_p = (rho_err * solid_angles) ** 2
    ess = float(np.sum(p * (1 - p)) / np.sum(var_p)) if np.sum(var_p) > 0 else float("inf")
    return dict(rho=rho, rho_err=rho_err, eps_mcse=eps, ess=ess)


def two_sample_chi_square(counts_by_group_a, counts_by_group_b, min_count: float = 20.0) -> dict:
    """chi^2 of the difference of two runs' histograms, with group errors: each run's bin is
    the mean over its groups of the group's fraction of its counts, its error the standard
    error over the groups (the chains of a run are correlated in time, not across groups).
    Bins with fewer than min_count counts in either run are left out.  For two runs of the
    same chain, chi2/dof is ~1 (with G groups each, E[chi2/dof] ~ (G - 1) / (G - 3))."""
    out = {}
    for name, cbg in (("a", counts_by_group_a), ("b", counts_by_group_b)):
        c = np.asarray(cbg, np.float64)
        f = c / c.sum(axis=1, keepdims=True)
        out[name] = (c.sum(axis=0), f.mean(axis=0), f.var(axis=0, ddof=1) / c.shape[0])
    (ca, ma, va), (cb, mb, vb) = out["a"], out["b"]
    keep = (ca >= min_count) & (cb >= min_count) & (va + vb > 0)
    chi2 = float(np.sum((ma[keep] - mb[keep]) ** 2 / (va[keep] + vb[keep])))
    dof = int(keep.sum())
    return dict(chi2=chi2, dof=dof, chi2_per_dof=chi2 / dof if dof else float("nan"))


def chi_square_vs_reference(counts, rho_ref, rho_ref_err, solid_angles, min_expected: float = 20.0) -> dict:
    """Chi-square of a histogram of N independent draws against a reference.

    Variance per bin: multinomial N p (1 - p) plus the reference's own
    N^2 var(p).  Adjacent bins are pooled until each expects >= min_expected
    counts; the statistic has (pooled bins - 1) degrees of freedom."""
    counts = np.asarray(counts, np.float64)
    N = counts.sum()
    p = np.asarray(rho_ref) * solid_angles
    p_var = (np.asarray(rho_ref_err) * solid_angles) ** 2
    psum = p.sum()
    p, p_var = p / psum, p_var / psum ** 2
    # pool adjacent bins (zero-reference bins join their neighbours)
    groups, cur = [], []
    for i in range(len(p)):
        cur.append(i)
        if N * p[cur].sum() >= min_expected:
            groups.append(cur)
            cur = []
    if cur:
        if groups:
            groups[-1].extend(cur)
        else:
            groups.append(cur)
    o = np.array([counts[g].sum() for g in groups])
    e = np.array([N * p[g].sum() for g in groups])
    pv = np.array([p[g].sum() for g in groups])
    v = N * pv * (1 - pv) + N ** 2 * np.array([p_var[g].sum() for g in groups])
    chi2 = float(np.sum((o - e) ** 2 / v))
    dof = len(groups) - 1
    return dict(chi2=chi2, dof=dof, chi2_per_dof=chi2 / dof, band=5 * math.sqrt(2 / dof),
                passed=abs(chi2 / dof - 1) <= 5 * math.sqrt(2 / dof))


def region_deviation(counts_by_group, ref, solid_angles, edges_deg, lo: float, hi: float = 180.0,
                     min_per_group: float = 10.0) -> dict:
    """How far a run's density lies from a reference in the bins within [lo, hi] degrees:
    per-bin z = (rho - rho_ref) / sqrt(MCSE^2 + rho_ref_err^2) (run MCSE from its groups);
    returns mean z, mean z^2, the number of bins, the relative deviation of the summed
    density there and its standard error from the groups' own sums (rel_dev_err: it
    carries the correlation of neighbouring bins, which mean z does not, so
    rel_dev / rel_dev_err is the region's z).  A systematic error shows as
    |rel_dev| >> rel_dev_err; noise as mean z^2 ~ 1.  Bins expecting fewer than
    min_per_group counts per group (next to the cut-off angle) are left out: their
    MCSE is meaningless."""
    cbg = np.asarray(counts_by_group, np.float64)
    ge = group_error(cbg, solid_angles)
    edges = np.asarray(edges_deg)
    p_ref = np.asarray(ref["rho"]) * solid_angles
    expected = p_ref / p_ref.sum() * cbg.sum() / cbg.shape[0]
    sel = (edges[:-1] >= lo) & (edges[1:] <= hi) & (expected >= min_per_group)
    rho_ref, err_ref = np.asarray(ref["rho"])[sel], np.asarray(ref["rho_err"])[sel]
    z = (ge["rho"][sel] - rho_ref) / np.sqrt(ge["rho_err"][sel] ** 2 + err_ref ** 2)
    region_sums = density(cbg, solid_angles)[:, sel].sum(axis=1)
    sum_err = math.sqrt(region_sums.var(ddof=1) / cbg.shape[0] + np.sum(err_ref ** 2))
    return dict(mean_z=float(z.mean()), chi2_per_bin=float(np.mean(z ** 2)), bins=int(sel.sum()),
                rel_dev=float(np.sum(ge["rho"][sel] - rho_ref) / np.sum(rho_ref)),
                rel_dev_err=float(sum_err / np.sum(rho_ref)))
