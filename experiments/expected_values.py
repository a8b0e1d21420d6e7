"""What the expected-value histogram buys (issue "Every proposal counts"), per Hastings
variant and grid cell, from runs that hold both histograms of the same chains:

  accuracy  per seed one f64 run from the exact start: the paired ratios expected / current
            of MCSE^2 (the 64 groups' error) and of eps^2 against the quadrature reference
            (its own error removed); over the seeds the ratio of the sums
  cost      steps/s with and without the second histogram (Chains(expected=False): the steps
            store no weights, no count of them): two ensembles of the same chains, batches of
            >= 0.3 s of each in turn (--rounds x 5 of each), the median of each

Resumable: rows already in --out are skipped.  --recost measures the cost of every row in
--out again (the accuracy does not depend on how the histogram is counted: the chains are
bit-identical) and rewrites the file.

    python experiments/expected_values.py [--steps 1.6e7] [--seeds 4] [--rounds 2]
                                          [--variants ...] [--out results/expected_values.jsonl] [--recost]
    python experiments/expected_values.py --table [--out ...]      # the markdown tables
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time

import numpy as np

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.variants import HASTINGS_VARIANTS, StepBuild, get_variant
from lrt_cl.mcmc.run import run
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference

CELLS = [(g, ra) for g in GRID_G for ra in GRID_RA]
CHAINS = 16384


def accuracy(queue, cell, name, seeds, steps) -> dict:
    ref = reference(*cell, queue=queue)
    eps_ref2 = float(ref["eps_est"]) ** 2
    rows = []
    for seed in range(seeds):
        rec = run(name, *cell, steps=steps, chains=CHAINS, seed=100 + seed, reference=ref, queue=queue, progress=False)
        rows.append({k: float(rec[k]) for k in ("eps", "eps_expected", "eps_mcse", "eps_mcse_expected",
                                                "acceptance", "steps_per_s")})
    sums = {k: sum(r[k] ** 2 for r in rows) for k in ("eps", "eps_expected", "eps_mcse", "eps_mcse_expected")}
    return dict(mcse2_ratio=sums["eps_mcse_expected"] / sums["eps_mcse"],
                eps2_ratio=(sums["eps_expected"] - seeds * eps_ref2) / (sums["eps"] - seeds * eps_ref2),
                mcse2_ratio_per_seed=[r["eps_mcse_expected"] ** 2 / r["eps_mcse"] ** 2 for r in rows],
                acceptance=statistics.mean(r["acceptance"] for r in rows), runs=rows, steps=steps, seeds=seeds)


def cost(queue, cell, name, rounds, batch_s: float = 0.3) -> dict:
    scene = Scene.cell(*cell)
    states, _ = exact_start(queue, scene, CHAINS, seed=5)
    build = StepBuild(get_variant(name), "f64")
    ens = {expected: tuned_chains(queue, scene, build, states, 5, groups=64, expected=expected)[0]
           for expected in (True, False)}
    for e in ens.values():                     # warm-up, and the batch that sizes the others
        e.advance(2)
        e.finish()
    t = time.perf_counter()
    ens[True].advance(8)
    ens[True].finish()
    steps = max(8, math.ceil(8 * batch_s / max(time.perf_counter() - t, 1e-9)))
    rates: dict = {True: [], False: []}
    for _ in range(5 * rounds):
        for expected, e in ens.items():
            t = time.perf_counter()
            e.advance(steps)
            e.finish()
            rates[expected].append(steps * CHAINS / (time.perf_counter() - t))
    with_, without = statistics.median(rates[True]), statistics.median(rates[False])
    return dict(steps_per_s_expected=with_, steps_per_s_current_only=without, cost_ratio=with_ / without)


def table(rows) -> str:
    by = {(r["g"], r["ra"], r["variant"]): r for r in rows}
    out = ["| variant | " + " | ".join(f"g = {g:g}, r_a = {ra:g}" for g, ra in CELLS) + " |",
           "|---|" + "---|" * len(CELLS)]
    for name in HASTINGS_VARIANTS:
        cells = []
        for g, ra in CELLS:
            r = by.get((g, ra, name))
            cells.append("" if r is None else f"{r['mcse2_ratio']:.3f} / {r['eps2_ratio']:.2f} / {r['cost_ratio']:.3f}")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=float, default=1.6e7)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--variants", default=",".join(HASTINGS_VARIANTS))
    ap.add_argument("--out", default="results/expected_values.jsonl")
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--recost", action="store_true")
    a = ap.parse_args()
    rows = []
    if os.path.exists(a.out):
        with open(a.out) as f:
            rows = [json.loads(line) for line in f]
    if a.table:
        print("MCSE^2 ratio (expected / current) / eps^2 ratio / steps/s ratio (with / without the second "
              "histogram)\n")
        print(table(rows))
        return
    q = get_queue()
    if a.recost:
        for r in rows:
            r.update(cost(q, (r["g"], r["ra"]), r["variant"], a.rounds), device=queue_info(q).label)
            print(f"{r['variant']:14s} g={r['g']:g} ra={r['ra']:g}: steps/s ratio {r['cost_ratio']:.3f}", flush=True)
        with open(a.out + ".tmp", "w") as f:
            f.writelines(json.dumps(r) + "\n" for r in rows)
        os.replace(a.out + ".tmp", a.out)
        return
    done = {(r["g"], r["ra"], r["variant"]) for r in rows}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    print(f"device: {queue_info(q).label}; {a.seeds} seeds x {a.steps:g} steps per case", flush=True)
    for cell in CELLS:
        for name in a.variants.split(","):
            if (cell[0], cell[1], name) in done:
                continue
            row = dict(g=cell[0], ra=cell[1], variant=name, device=queue_info(q).label,
                       **accuracy(q, cell, name, a.seeds, a.steps), **cost(q, cell, name, a.rounds))
            print(f"{name:14s} g={cell[0]:g} ra={cell[1]:g}: MCSE^2 ratio {row['mcse2_ratio']:.3f} "
                  f"(per seed {np.round(row['mcse2_ratio_per_seed'], 3).tolist()}), eps^2 ratio "
                  f"{row['eps2_ratio']:.3f}, steps/s ratio {row['cost_ratio']:.3f}", flush=True)
            with open(a.out, "a") as f:
                f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
