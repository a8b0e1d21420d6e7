"""Figures (matplotlib, Agg backend: no display needed)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _centres(edges):
    edges = np.asarray(edges)
    return 0.5 * (edges[1:] + edges[:-1])


def plot_references(refs: dict, path: str) -> None:
    """One figure, one log-y panel per grid cell: rho_ref(alpha) with its 1-sigma band."""
    keys = sorted(refs, key=lambda k: (k[0], -k[1]))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for ax, key in zip(axes.ravel(), keys):
        ref = refs[key]
        a = _centres(ref["edges_deg"])
        rho, err = np.asarray(ref["rho"]), np.asarray(ref["rho_err"])
        m = rho > 0
        ax.semilogy(a[m], rho[m], lw=1.2, label=r"$\rho_{ref}$")
        ax.fill_between(a[m], np.maximum(rho[m] - err[m], rho[m] * 1e-3), rho[m] + err[m], alpha=0.3,
                        label=r"$\pm 1\sigma$")
        ax.set_title(f"g = {key[0]:g}, $r_a$ = {key[1]:g}   ($\\epsilon_{{est}}$ = {ref['eps_est']:.2g})")
        ax.set_ylabel(r"density per sr")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel(r"arrival angle $\alpha$ (deg)")
    fig.suptitle("Reference densities of the arrival angle (independent importance sampling)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
