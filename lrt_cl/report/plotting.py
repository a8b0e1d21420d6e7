"""Figures (matplotlib), drawn on their own Agg canvases: no display needed, and
pyplot's backend and figure list (a notebook's) are left alone."""
from __future__ import annotations

import os

import matplotlib.ticker
import numpy as np
from matplotlib.figure import Figure

from lrt_cl.core.estimators import RECORD_KEYS, estimator_series, record_estimator
from lrt_cl.core.results_io import write_text_atomic
from lrt_cl.references.store import describe_reference
from lrt_cl.study.results_dir import _run_id, cell_name
from lrt_cl.study.sweeper import load_results


def _subplots(rows: int, cols: int, **kw):
    """pyplot.subplots without pyplot: a Figure that savefig writes through the Agg canvas."""
    fig = Figure(figsize=kw.pop("figsize"))
    return fig, fig.subplots(rows, cols, **kw)


def _centres(edges):
    edges = np.asarray(edges)
    return 0.5 * (edges[1:] + edges[:-1])


def plot_references(refs: dict, path: str) -> None:
    """One figure, one log-y panel per grid cell: rho_ref(alpha) with its 1-sigma band."""
    keys = sorted(refs, key=lambda k: (k[0], -k[1]))
    fig, axes = _subplots(2, 2, figsize=(10, 7), sharex=True)
    for ax, key in zip(axes.ravel(), keys, strict=False):       # four axes, up to four cells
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


# -- the preprint's figures 2-6 from a results directory -----------------------
HASTINGS_ORDER = ("full", "full-fixdt", "nodiv", "nograd", "metropolis", "vardt-T1", "metropolis-T1")
UNADJUSTED_ORDER = ("nomala-T1", "nomala")
THRESHOLDS = (3e-2, 1e-2, 3e-3)


def _cells(results):
    p = results["manifest"]["params"]
    return [(g, ra) for g in p["g"] for ra in p["ra"]]


def _grid(n):
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    fig, axes = _subplots(rows, cols, figsize=(6 * cols, 4.2 * rows), squeeze=False)
    return fig, axes.ravel()


def _run(results, g, ra, variant):
    return results["runs"].get(_run_id(g, ra, variant))


def _ref(results, g, ra):
    return results["references"][cell_name(g, ra)]


def _density_figure(results, variants, path, title, magnify=None):
    cells = _cells(results)
    fig, axes = _grid(len(cells))
    for ax, (g, ra) in zip(axes, cells, strict=False):        # the grid may have a spare axis
        ref = _ref(results, g, ra)
        a = _centres(ref["edges_deg"])
        rho_ref = np.asarray(ref["rho"])
        m = rho_ref > 0
        if magnify:
            ax.plot(a[m], rho_ref[m], "k-", lw=2, label="reference")
        else:
            ax.semilogy(a[m], rho_ref[m], "k-", lw=2, label="reference")
        for v in variants:
            rec = _run(results, g, ra, v)
            if rec is None:
                continue
            rho = np.asarray(rec["rho"])
            y = rho_ref + magnify * (rho - rho_ref) if magnify else rho
            ax.plot(a[m], y[m], lw=0.9, label=v)
        ax.set_title(f"g = {g:g}, $r_a$ = {ra:g}")
        ax.set_xlabel(r"$\alpha$ (deg)")
        ax.set_ylabel("density per sr" + (f" (deviation x{magnify})" if magnify else ""))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


#: the band drawn around each run's MCSE in the convergence figures: an exact chain's eps lay
#: within it at 97-100 % of the recorded points of the study (docs/results.md 5)
MCSE_BAND = 2.0
#: more curves than this in a panel: each run's MCSE as a dashed line, not a band
MAX_BANDS = 3


def _convergence_figure(results, variants, path, title, seconds=True):
    """eps against steps (and device seconds) per cell; each run's MCSE band (MCSE / 2 to
    2 MCSE: where an unbiased run's eps lies) shaded in its colour (with many curves, the
    MCSE dashed), and the point where eps meets the reference's own error marked (the
    error named in the title where it is off the axis)."""
    cells = _cells(results)
    rows = 2 if seconds else 1
    fig, axes = _subplots(rows, len(cells), figsize=(4.5 * len(cells), 4 * rows), squeeze=False)
    for j, (g, ra) in enumerate(cells):
        floor = _ref(results, g, ra)["eps_est"]
        present = [v for v in variants if _run(results, g, ra, v) is not None]
        bands = len(present) <= MAX_BANDS
        for i, xkey in enumerate(("err_steps", "err_seconds")[:rows]):
            ax = axes[i, j]
            for v in present:
                rec = _run(results, g, ra, v)
                series = estimator_series(rec)          # the run's estimator's errors
                x = np.asarray(rec[xkey], float)
                eps = np.asarray(series["err_eps"], float)
                ok = x > 0
                line, = ax.loglog(x[ok], eps[ok], lw=1, label=v)
                if series["err_mcse"] is not None:
                    mcse = np.asarray(series["err_mcse"], float)[ok]
                    if bands:
                        ax.fill_between(x[ok], mcse / MCSE_BAND, mcse * MCSE_BAND, color=line.get_color(),
                                        alpha=0.15, lw=0)
                    else:
                        ax.loglog(x[ok], mcse, color=line.get_color(), lw=0.8, ls="--", alpha=0.7)
                met = np.flatnonzero(ok & (eps <= floor))
                if len(met):
                    ax.plot(x[met[0]], eps[met[0]], "o", color=line.get_color(), ms=5, mfc="none")
            panel = f"g = {g:g}, $r_a$ = {ra:g}"
            if floor >= ax.get_ylim()[0]:
                ax.axhline(floor, color="k", ls=":", lw=1, label="reference error (o: eps meets it)")
            else:
                panel += f" (reference error {floor:.1g})"
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_xlabel("chain-steps" if xkey == "err_steps" else "device seconds")
            ax.set_ylabel(r"$\epsilon$, " + (rf"band: MCSE $\div$/$\times$ {MCSE_BAND:g}"
                                              if bands else "dashed: MCSE"))
            ax.set_title(panel, fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
        axes[0, j].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def time_to_reach(rec, threshold):
    """Device seconds at which eps (of the run's estimator) first fell to the threshold, or None."""
    series = estimator_series(rec)
    e, t = np.asarray(series["err_eps"]), np.asarray(series["err_seconds"])
    hit = np.flatnonzero(e <= threshold)
    return float(t[hit[0]]) if len(hit) else None


def summary_markdown(results) -> str:
    m = results["manifest"]
    p = m["params"]
    budget = " or ".join(([f"{p['steps']:.3g} chain-steps"] if p.get("steps") else [])
                         + ([f"{p['seconds']:g} device seconds"] if p.get("seconds") else []))
    lines = ["# Sweep summary", "",
             f"{budget} per run, {p['chains']} chains, seed {p['seed']}, precision "
             f"{p['precision']}, device {m['device']}, lrt_cl {m['version']}.", ""]
    for g, ra in _cells(results):
        ref = _ref(results, g, ra)
        lines += [f"## g = {g:g}, r_a = {ra:g}", "",
                  f"Reference: {describe_reference(ref)}.", "",
                  "| variant | estimator | steps | eps | eps_Omega | MCSE estimate | acceptance | steps/s | "
                  + " | ".join(f"t(eps={x:g}) s" for x in THRESHOLDS) + " |",
                  "|---|---|---|---|---|---|---|---|" + "---|" * len(THRESHOLDS)]
        for v in HASTINGS_ORDER + UNADJUSTED_ORDER:
            rec = _run(results, g, ra, v)
            if rec is None:
                continue
            times = []
            for x in THRESHOLDS:
                t = time_to_reach(rec, x)
                times.append("not reached" if t is None else f"{t:.3g}")
            # eps, MCSE and t(eps) of the run's estimator; eps_Omega is the current histogram's
            estimator = record_estimator(rec)
            keys = RECORD_KEYS[estimator]
            lines.append(f"| {v} | {estimator} | {int(rec['steps']):.3g} | {float(rec[keys['eps']]):.3g} | "
                         f"{float(rec['eps_omega']):.3g} | "
                         f"{float(rec[keys['eps_mcse']]):.3g} | {float(rec['acceptance']):.3f} | "
                         f"{float(rec['steps_per_s']):.3g} | " + " | ".join(times) + " |")
        lines.append("")
    return "\n".join(lines)


FIGURES = ("fig2_density.png", "fig3_deviation_x10.png", "fig4_unadjusted_density.png",
           "fig5_convergence.png", "fig6_unadjusted_convergence.png")


def plot_results(out: str) -> list[str]:
    """Write the preprint's Figs. 2-6 and summary.md into the results directory."""
    results = load_results(out)
    paths = [os.path.join(out, f) for f in FIGURES]
    _density_figure(results, HASTINGS_ORDER, paths[0], "Fig. 2: densities of variants 1-7 and the reference")
    _density_figure(results, HASTINGS_ORDER, paths[1], "Fig. 3: deviation from the reference magnified x10",
                    magnify=10)
    _density_figure(results, UNADJUSTED_ORDER, paths[2], "Fig. 4: unadjusted variants 8-9 and the reference")
    _convergence_figure(results, HASTINGS_ORDER, paths[3],
                        "Fig. 5: error against steps and device seconds, variants 1-7")
    _convergence_figure(results, UNADJUSTED_ORDER + ("metropolis",), paths[4],
                        "Fig. 6: error against steps, unadjusted variants (metropolis for comparison)", seconds=False)
    summary = os.path.join(out, "summary.md")
    write_text_atomic(summary, summary_markdown(results))
    return paths + [summary]
