"""Issues 7.3 and 7.5 from one sweep directory (default: the preprint study):

  * the frontier -- error reached per second of compute for each variant:
    the work-normalised error eps^2 * seconds (constant for an unbiased chain
    once eps ~ t^-1/2; smaller is better) and the time to reach eps thresholds;
  * calibration -- how well the between-group MCSE predicts the measured eps,
    at every recorded point of every run (reference error subtracted in quadrature).

    python experiments/study_frontier.py [DIR]     (default results/study/preprint)

  * the deviation above 170 deg of every run (the preprint's fixed-dt failure).

Writes DIR/study/frontier.png, calibration.png and frontier.md, calibration.md,
high_angles.md.
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lrt_cl.core.scene import Scene
from lrt_cl.core.stats import region_deviation
from lrt_cl.report.plotting import HASTINGS_ORDER, UNADJUSTED_ORDER, _cells, _ref, _run, time_to_reach
from lrt_cl.study.sweeper import load_results

VARIANTS = HASTINGS_ORDER + UNADJUSTED_ORDER
#: the late part of each run, where eps ~ t^-1/2 (the first decade carries the start)
LATE_FRACTION = 0.1


def _late(rec):
    s = np.asarray(rec["err_steps"], float)
    return s >= LATE_FRACTION * s[-1]


def frontier(results, out):
    cells = _cells(results)
    rows = ["| cell | variant | steps/s | eps at end | eps^2 x steps (last decade) | relative | "
            "eps^2 x seconds | relative | s to eps 0.03 | s to eps 0.01 |", "|---|---|---|---|---|---|---|---|---|---|"]
    fig, axes = plt.subplots(1, len(cells), figsize=(4.6 * len(cells), 4.4), squeeze=False)
    for ax, (g, ra) in zip(axes[0], cells):
        work = {}
        for v in VARIANTS:
            rec = _run(results, g, ra, v)
            if rec is None:
                continue
            late = _late(rec)
            e, t = np.asarray(rec["err_eps"])[late], np.asarray(rec["err_seconds"])[late]
            n = np.asarray(rec["err_steps"], float)[late]
            work[v] = (float(np.median(e ** 2 * t)), rec, float(np.median(e ** 2 * n)))
        base = work.get("metropolis", (np.nan, None, np.nan))
        for v, (w, rec, ws) in work.items():
            t3, t1 = time_to_reach(rec, 0.03), time_to_reach(rec, 0.01)
            rows.append(f"| g={g:g}, r_a={ra:g} | {v} | {float(rec['steps_per_s']):.3g} | {float(rec['eps']):.4f} | "
                        f"{ws:.3g} | {ws / base[2]:.2f} | "
                        f"{w:.3g} | {w / base[0]:.2f} | {'-' if t3 is None else f'{t3:.1f}'} | "
                        f"{'-' if t1 is None else f'{t1:.1f}'} |")
        names = list(work)
        ax.barh(range(len(names)), [work[n][0] for n in names],
                color=["C0" if n in HASTINGS_ORDER else "C3" for n in names])
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.set_xscale("log")
        ax.invert_yaxis()
        ax.set_xlabel(r"$\epsilon^2 \times$ seconds (lower is better)")
        ax.set_title(f"g = {g:g}, $r_a$ = {ra:g}")
        ax.grid(True, axis="x", which="both", alpha=0.3)
    fig.suptitle("cost of accuracy per variant (red: unadjusted, biased: their cost grows with time)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "frontier.png"), dpi=110)
    plt.close(fig)
    return "\n".join(rows) + "\n"


def calibration(results, out):
    fig, ax = plt.subplots(figsize=(6.2, 5.6))
    rows = ["| variant | points | median eps/MCSE | fraction within [0.5, 2] | median eps/MCSE, late points |",
            "|---|---|---|---|---|"]
    lo, hi = np.inf, 0
    for i, v in enumerate(VARIANTS):
        xs, ys, late = [], [], []
        for (g, ra) in _cells(results):
            rec = _run(results, g, ra, v)
            if rec is None:
                continue
            ref_eps = _ref(results, g, ra)["eps_est"]
            m = np.asarray(rec["err_mcse"], float)
            e = np.sqrt(np.maximum(np.asarray(rec["err_eps"], float) ** 2 - ref_eps ** 2, 0))
            ok = np.isfinite(m) & (m > 0) & (np.asarray(rec["err_steps"]) >= 64 * 16384)
            xs.append(m[ok]), ys.append(e[ok]), late.append(_late(rec)[ok])
        if not xs:
            continue
        x, y, lt = np.concatenate(xs), np.concatenate(ys), np.concatenate(late)
        r = y / x
        rows.append(f"| {v} | {len(r)} | {np.median(r):.2f} | {np.mean((r >= 0.5) & (r <= 2)):.2f} | "
                    f"{np.median(r[lt]):.2f} |")
        ax.loglog(x, y, ".", ms=3, color=f"C{i}", label=v, alpha=0.7)
        lo, hi = min(lo, x.min(), y[y > 0].min()), max(hi, x.max(), y.max())
    ax.plot([lo, hi], [lo, hi], "k-", lw=1, label="eps = MCSE")
    ax.plot([lo, hi], [2 * lo, 2 * hi], "k:", lw=1)
    ax.plot([lo, hi], [lo / 2, hi / 2], "k:", lw=1)
    ax.set_xlabel("between-group MCSE estimate (no reference)")
    ax.set_ylabel(r"measured $\epsilon$ (reference error removed)")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title("calibration of the reference-free error bar")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "calibration.png"), dpi=110)
    plt.close(fig)
    return "\n".join(rows) + "\n"


def high_angles(results, out):
    """Per variant and cell: the deviation from the reference above 170 deg
    (the preprint's failure region for "full, fix dt" at r_a = 0.025)."""
    rows = ["| cell | variant | bins | mean z | mean z^2 | relative deviation |", "|---|---|---|---|---|---|"]
    for (g, ra) in _cells(results):
        ref = _ref(results, g, ra)
        sc = Scene.cell(g, ra)
        for v in VARIANTS:
            rec = _run(results, g, ra, v)
            if rec is None:
                continue
            d = region_deviation(rec["counts_by_group"], ref, sc.bin_solid_angles, sc.edges_deg, 170.0)
            rows.append(f"| g={g:g}, r_a={ra:g} | {v} | {d['bins']} | {d['mean_z']:+.2f} | {d['chi2_per_bin']:.2f} | "
                        f"{d['rel_dev']:+.4f} |")
    return "\n".join(rows) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", default="results/study/preprint")
    a = ap.parse_args(argv)
    results = load_results(a.dir)
    out = os.path.join(a.dir, "study")
    os.makedirs(out, exist_ok=True)
    for name, fn in (("frontier", frontier), ("calibration", calibration), ("high_angles", high_angles)):
        text = fn(results, out)
        with open(os.path.join(out, f"{name}.md"), "w") as fh:
            fh.write(text)
        print(text)


if __name__ == "__main__":
    main()
