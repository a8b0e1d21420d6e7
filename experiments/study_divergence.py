"""Issue 7.4: the divergence-term question.  (a) The distribution, over states
drawn from the target, of the whitened drift parts |L^T b_div| and |L^T b_grad|
with the vector constraint form (method.md 6) and the preprint's scalar-angle
form; (b) "full, fix dt" at r_a = 0.025 in both forms: does the scalar form
bring back the preprint's systematic error above 170 deg?

    python experiments/study_divergence.py [--states 20000] [--steps 2e7] [--out results/study/divergence]
    python experiments/study_divergence.py --fixdt-only --g 100 --steps 1e8     # part (b) alone, longer
"""
import argparse
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.stats import region_deviation
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.run import run, save_run
from lrt_cl.mcmc.start import exact_start
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import Layout
from lrt_cl.references.monte_carlo import reference_to_eps

PCTS = (50, 90, 99, 99.9, 100)


def drift_parts(queue, scene, states, scalar, precision="f64"):
    """(grad_w, div_w, dt, ok) per state for the 'full' variant's preconditioner."""
    build = StepBuild(get_variant("full"), precision, scalar)
    ens = Chains(queue, scene, build, len(states), 0, build.default_params(scene), groups=1,
                 layout=Layout(split=build.div_in_f64))      # the fused step where it has one
    p = ens.probes.preconditioners(states)
    return p["grad_w"], p["div_w"], p["dt"], p["ok"].astype(np.float64)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=20000)
    ap.add_argument("--steps", type=float, default=2e7)
    ap.add_argument("--reference-eps", type=float, default=1e-3)
    ap.add_argument("--out", default="results/study/divergence")
    ap.add_argument("--fixdt-only", action="store_true", help="only part (b), the full-fixdt runs")
    ap.add_argument("--seed", type=int, default=31, help="seed of the part (b) runs")
    ap.add_argument("--g", default=",".join(f"{g:g}" for g in GRID_G), help="glossiness values of part (b)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    q = get_queue()
    print(f"device: {queue_info(q).label}")
    summary = dict(device=queue_info(q).label, distributions={}, fixdt={})
    if not a.fixdt_only:
        distributions(q, a, summary)
    fixdt_runs(q, a, summary)
    name = "summary_fixdt.json" if a.fixdt_only else "summary.json"
    with open(os.path.join(a.out, name), "w") as fh:
        json.dump(summary, fh, indent=1)


def distributions(q, a, summary):
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    print("\n| cell | form | |L^T b_div| p50 | p90 | p99 | p99.9 | max | same, alpha > 170 deg: p99 | max "
          "| |L^T b_grad| p50 | p99 | dt p1 (adaptive) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for ax, (g, ra) in zip(axes.ravel(), [(g, ra) for g in GRID_G for ra in GRID_RA]):
        sc = Scene.cell(g, ra)
        states, _ = exact_start(q, sc, a.states, seed=21)
        cos_a = None
        for scalar, colour in ((False, "C0"), (True, "C3")):
            gw, dw, dts, ok = drift_parts(q, sc, states, scalar)
            if cos_a is None:
                from lrt_cl.programs.paths import evaluate_paths
                cos_a = evaluate_paths(q, sc, states, "f64")["cos_alpha"]
            hi = cos_a < np.cos(np.radians(170.0))
            fin = ok > 0
            form = "scalar" if scalar else "vector"
            p = np.percentile(dw[fin], PCTS)
            ph = np.percentile(dw[fin & hi], (99, 100)) if np.any(fin & hi) else (np.nan, np.nan)
            pg = np.percentile(gw[fin], (50, 99))
            summary["distributions"][f"{sc.label()} {form}"] = dict(
                div_w_pct=dict(zip(map(str, PCTS), map(float, p))), div_w_high_alpha=list(map(float, ph)),
                grad_w_pct=list(map(float, pg)), not_finite=int((~fin).sum()), high_alpha_states=int(hi.sum()))
            print(f"| {sc.label()} | {form} | " + " | ".join(f"{x:.3g}" for x in p) +
                  f" | {ph[0]:.3g} | {ph[1]:.3g} | {pg[0]:.3g} | {pg[1]:.3g} | {np.percentile(dts[fin], 1):.3g} |",
                  flush=True)
            bins = np.logspace(-4, 6, 81)
            ax.hist(np.clip(dw[fin], 1e-4, 1e6), bins=bins, histtype="step", color=colour, label=f"{form}: all")
            ax.hist(np.clip(dw[fin & hi], 1e-4, 1e6), bins=bins, histtype="step", ls="--", color=colour,
                    label=f"{form}: alpha > 170 deg")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(sc.label())
        ax.set_xlabel("|L^T b_div| (whitened divergence drift)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"divergence term over {a.states} target states: vector vs scalar-angle constraints")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "divergence_hist.png"), dpi=110)


def fixdt_runs(q, a, summary):
    print("\n| cell | form | steps | eps | eps_Omega | MCSE | bins >= 170 deg: mean z | mean z^2 | rel. dev. | "
          "acceptance | max |L^T b_div| seen | NaN |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for g in (float(x) for x in a.g.split(",")):
        sc = Scene.cell(g, 0.025)
        ref = reference_to_eps(a.reference_eps, scene=sc, queue=q)
        for scalar in (False, True):
            form = "scalar" if scalar else "vector"
            rec = run("full-fixdt", scene=sc, steps=a.steps, seed=a.seed, reference=ref, queue=q,
                      scalar_constraints=scalar, progress=False)
            save_run(os.path.join(a.out, f"fixdt_{sc.label().replace(' ', '_').replace(',', '')}_{form}"
                                         f"_{rec['steps']:.0e}.npz"), rec)
            z = region_deviation(rec["counts_by_group"], ref, sc.bin_solid_angles, sc.edges_deg, 170.0)
            summary["fixdt"][f"{sc.label()} {form}"] = dict(eps=float(rec["eps"]), eps_mcse=float(rec["eps_mcse"]),
                                                            **z, acceptance=float(rec["acceptance"]),
                                                            max_drift_div=float(rec["max_drift_div"]))
            print(f"| {sc.label()} | {form} | {int(rec['steps']):.3g} | {float(rec['eps']):.4f} | "
                  f"{float(rec['eps_omega']):.4f} | {float(rec['eps_mcse']):.4f} | {z['mean_z']:+.2f} | "
                  f"{z['chi2_per_bin']:.2f} | {z['rel_dev']:+.4f} | {float(rec['acceptance']):.3f} | "
                  f"{float(rec['max_drift_div']):.3g} | {int(rec['nan_count'])} |", flush=True)


if __name__ == "__main__":
    main()
