"""Bias of the unadjusted variants (8 nomala-T1, 9 nomala) against dt_max and h2 (issue 20).

For every grid cell and both variants, runs of --steps chain-steps from the exact start
(16384 chains, seed 5) against the quadrature reference:
  dt_max: nomala at 0.3 (the default), 0.01, 0.03, 0.1; nomala-T1 at the dt_max its vardt-T1
          pilot tunes (the default) and 0.1, 0.3 and 3 times that;
  h2:     2e-5 and 2e-3 besides the default 2e-4, at the default dt_max.
The bias is the part of eps that the MCSE does not explain, sqrt(max(eps^2 - MCSE^2, 0))
(the MCSE is calibrated for exact chains started exactly, docs/results.md 5), next to
metropolis and nodiv at the same budget, whose error is statistical only.

    python experiments/unadjusted_bias.py [--steps 2e7] [--out results/unadjusted]

Resumable: a run whose file exists is read, not rerun.  Writes summary.json and prints
a markdown table.
"""
import argparse
import json
import math
import os

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.step_params import DT_MAX
from lrt_cl.mcmc.run import load_run, run, save_run
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference

NOMALA_DT_MAX = (0.01, 0.03, 0.1, DT_MAX)
T1_SCALES = (0.1, 0.3, 3.0)           # times the pilot's dt_max (1x: the default run)
H2 = (2e-5, 2e-3)


def settings(variant, pilot_dt=None):
    """(tag, keywords) of the runs of a variant after its default run; pilot_dt: the
    dt_max that nomala-T1's default run took from its vardt-T1 pilot."""
    if variant == "nomala":
        out = [(f"dtmax{d:g}", dict(dt_max=d)) for d in NOMALA_DT_MAX if d != DT_MAX]
    elif variant == "nomala-T1":
        out = [(f"dtmax{k:g}x", dict(dt_max=k * pilot_dt)) for k in T1_SCALES]
    else:
        return []
    return out + [(f"h2_{h2:g}", dict(h2=h2)) for h2 in H2]


def bias(eps, mcse):
    return math.sqrt(max(eps ** 2 - mcse ** 2, 0.0))


def one_run(q, sc, ref, variant, tag, kw, a) -> dict:
    path = os.path.join(a.out, f"g{sc.g1:g}_ra{sc.ra:g}_{variant}_{tag}.npz")
    if not os.path.exists(path):
        save_run(path, run(variant, scene=sc, steps=a.steps, seed=5, reference=ref, queue=q, progress=None, **kw))
    rec = load_run(path)
    c = rec["config"]
    row = dict(g=sc.g1, ra=sc.ra, variant=variant, setting=tag, dt_max=c["dt_max"], dt_fixed=c["dt_fixed"],
               h2=c["h2"], mean_dt=float(rec["mean_dt"]), eps=float(rec["eps"]), mcse=float(rec["eps_mcse"]),
               steps=int(rec["steps"]), steps_per_s=float(rec["steps_per_s"]))
    row["bias"] = bias(row["eps"], row["mcse"])
    dt = f"{row['dt_max']:.3g}" if variant != "metropolis" else f"dt {row['dt_fixed']:.3g}"
    print(f"| {sc.label()} | {variant} | {tag} | {dt} | {row['h2']:g} | {row['mean_dt']:.3g} | {row['eps']:.4f} | "
          f"{row['mcse']:.4f} | {row['bias']:.4f} | {row['steps_per_s']:.3g} |", flush=True)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, default=2e7)
    ap.add_argument("--cells", default=None, help="g:ra,g:ra,... (default: the 2x2 grid)")
    ap.add_argument("--out", default="results/unadjusted")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    cells = ([tuple(float(x) for x in c.split(":")) for c in a.cells.split(",")] if a.cells
             else [(g, ra) for g in GRID_G for ra in GRID_RA])
    q = get_queue()
    print(f"device: {queue_info(q).label}; {a.steps:.3g} steps per run, 16384 chains, seed 5, f64")
    print("| cell | variant | setting | dt_max | h2 | mean dt | eps | MCSE | bias | steps/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for g, ra in cells:
        sc = Scene.cell(g, ra)
        ref = reference(scene=sc, queue=q)
        for variant in ("nomala", "nomala-T1", "metropolis", "nodiv"):
            row = one_run(q, sc, ref, variant, "default", {}, a)
            rows.append(row)
            rows += [one_run(q, sc, ref, variant, tag, kw, a) for tag, kw in settings(variant, row["dt_max"])]
    with open(os.path.join(a.out, "summary.json"), "w") as fh:
        json.dump(dict(steps=a.steps, rows=rows), fh, indent=1)


if __name__ == "__main__":
    main()
