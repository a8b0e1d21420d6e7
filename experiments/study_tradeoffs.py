"""Issue 7.3: the trade-offs users ask for, each at a fixed budget of chain-steps
in one grid cell (default g = 100, r_a = 0.025, the cell of the preprint's
fixed-dt failure), against the quadrature reference (error ~1e-16, docs/method.md 3a):

    python experiments/study_tradeoffs.py STUDY [--steps 4e6] [--out results/study/tradeoffs]

STUDY is one of
  precision  float32 vs float64 for four variants (eps, steps/s, ratio)
  dt         kappa and dt_max of the adaptive step (variant nodiv)
  fd         finite-difference steps h, h2 (variant full; nomala for the bias)
  chains     number of chains vs chain length at a fixed total (metropolis)
  start      exact start vs the preprint's start: the burn-in cost (metropolis, nodiv)
  all        every one of them
Each writes <out>/<study>.json, <study>.md (the table) and <study>.png.
"""
import argparse
import json
import os
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import DT_MAX, FD_STEPS, KAPPA
from lrt_cl.mcmc.run import run
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference

COLUMNS = ("eps", "eps_mcse", "acceptance", "steps_per_s", "ess_per_s", "nan_count", "mean_dt")


def one(label, variant, ctx, **kw):
    t = time.perf_counter()
    rec = run(variant, scene=ctx["scene"], steps=kw.pop("steps", ctx["steps"]), seed=kw.pop("seed", 41),
              reference=ctx["ref"], queue=ctx["queue"], progress=False, **kw)
    row = dict(label=label, variant=variant, **{k: float(rec[k]) for k in COLUMNS},
               wall_s=time.perf_counter() - t, series=dict(steps=rec["err_steps"].tolist(),
                                                           eps=rec["err_eps"].tolist(),
                                                           seconds=rec["err_seconds"].tolist()))
    print(f"  {label:40s} eps {row['eps']:.4f} (MCSE {row['eps_mcse']:.4f})  acc {row['acceptance']:.3f}  "
          f"{row['steps_per_s']:.3g} steps/s  ESS/s {row['ess_per_s']:.3g}", flush=True)
    return row


def study_precision(ctx):
    rows = []
    for v in ("metropolis", "metropolis-T1", "nodiv", "full"):
        for p in ("f64", "f32"):
            rows.append(one(f"{v} {p}", v, ctx, precision=p))
    return rows


def study_dt(ctx):
    rows = [one(f"nodiv kappa={k:g}", "nodiv", ctx, kappa=k) for k in (0.25, 0.5, 1.0, 2.0, 4.0)]
    rows += [one(f"nodiv dt_max={d:g}", "nodiv", ctx, dt_max=d) for d in (0.03, 0.1, 1.0, 3.0)]
    rows += [one(f"full kappa={k:g}", "full", ctx, kappa=k) for k in (0.5, 2.0)]
    return rows


def study_fd(ctx):
    h0, h20 = FD_STEPS["f64"]["h"], FD_STEPS["f64"]["h2"]
    rows = [one(f"full h={h:g}", "full", ctx, h=h) for h in (1e-7, h0, 1e-3)]
    rows += [one(f"full h2={x:g}", "full", ctx, h2=x) for x in (2e-5, 2e-3, 2e-2)]
    rows += [one(f"nomala h2={x:g}", "nomala", ctx, h2=x) for x in (2e-5, h20, 2e-3, 2e-2)]
    return rows


def study_chains(ctx):
    return [one(f"metropolis chains={n}", "metropolis", ctx, chains=n) for n in (1024, 4096, 16384, 65536)]


def study_start(ctx):
    rows = []
    for v in ("metropolis", "nodiv"):
        for s in ("exact", "preprint"):
            rows.append(one(f"{v} start={s}", v, ctx, start=s))
    return rows


STUDIES = dict(precision=study_precision, dt=study_dt, fd=study_fd, chains=study_chains, start=study_start)


def table(rows) -> str:
    out = ["| setting | eps | MCSE | acceptance | steps/s | ESS/s | mean dt | NaN |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['label']} | {r['eps']:.4f} | {r['eps_mcse']:.4f} | {r['acceptance']:.3f} | "
                   f"{r['steps_per_s']:.3g} | {r['ess_per_s']:.3g} | {r['mean_dt']:.3g} | {int(r['nan_count'])} |")
    return "\n".join(out) + "\n"


def figure(name, rows, path):
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for r in rows:
        s = r["series"]
        a1.loglog(s["steps"], s["eps"], label=r["label"])
        a2.loglog(s["seconds"], s["eps"], label=r["label"])
    a1.set_xlabel("chain-steps")
    a2.set_xlabel("device seconds")
    for a in (a1, a2):
        a.set_ylabel("eps")
        a.grid(True, which="both", alpha=0.3)
    a2.legend(fontsize=7, ncol=2)
    fig.suptitle(f"trade-off study '{name}'")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", choices=tuple(STUDIES) + ("all",))
    ap.add_argument("--steps", type=float, default=4e6)
    ap.add_argument("--g", type=float, default=100.0)
    ap.add_argument("--ra", type=float, default=0.025)
    ap.add_argument("--out", default="results/study/tradeoffs")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    q = get_queue()
    sc = Scene.cell(a.g, a.ra)
    ctx = dict(queue=q, scene=sc, steps=a.steps, ref=reference(scene=sc, queue=q))
    print(f"device: {queue_info(q).label}; {sc.label()}; {a.steps:.3g} chain-steps per run; "
          f"defaults kappa={KAPPA}, dt_max={DT_MAX}, h, h2 = {FD_STEPS['f64']['h']}, {FD_STEPS['f64']['h2']}")
    for name in (STUDIES if a.study == "all" else [a.study]):
        print(f"{name}:", flush=True)
        t = time.perf_counter()
        rows = STUDIES[name](ctx)
        with open(os.path.join(a.out, f"{name}.json"), "w") as fh:
            json.dump(dict(study=name, cell=sc.label(), steps=a.steps, device=queue_info(q).label,
                           seconds=time.perf_counter() - t, rows=rows), fh, indent=1)
        with open(os.path.join(a.out, f"{name}.md"), "w") as fh:
            fh.write(table(rows))
        figure(name, rows, os.path.join(a.out, f"{name}.png"))
        print(f"  ({time.perf_counter() - t:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
