"""The early reject's speed-up (issue "Performance II"): `lrt-cl bench`'s rows of every
variant with a stencil, on the four grid cells, in both precisions, of this tree and of a
baseline tree (a checkout of the code before the change), the two interleaved cell by cell
so that both see the same machine.

    git worktree add /tmp/baseline <rev>
    python experiments/early_reject.py --baseline /tmp/baseline [--rounds 2] [--out results/early_reject]

Per row: the invalid rate (the same in both trees: the chains are the same bits), steps/s
of each tree (per round the median of --repeats batches, then the median over --rounds
alternating rounds, baseline first), the speed-up, and the ideal speed-up if only valid
proposals paid for the whole step, 1 / (1 - invalid rate).  Writes rows.jsonl
and table.md into --out."""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

import perf_tables  # noqa: E402  (experiments/, the script's own directory)

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CELLS = ((100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025))
STENCIL_VARIANTS = ("full", "full-fixdt", "nodiv", "nograd", "metropolis", "vardt-T1", "nomala")


def worker(g, ra, precision, variants, steps, repeats) -> None:
    """One tree's rows for one cell and precision, as JSON lines on stdout."""
    from lrt_cl.core.errors import ChainsError
    from lrt_cl.core.scene import Scene
    from lrt_cl.core.variants import StepBuild, get_variant
    from lrt_cl.mcmc.start import exact_start
    from lrt_cl.programs.device_choice import get_queue
    from lrt_cl.study.bench import bench_variant
    q = get_queue(None)
    sc = Scene.cell(g, ra)
    states, _ = exact_start(q, sc, 16384, seed=2, precision=precision)
    for name in variants:
        try:
            r = bench_variant(q, sc, StepBuild(get_variant(name), precision), states, steps=steps, repeats=repeats)
        except ChainsError as e:     # a start refused at this precision (docs/stability.md): no row
            print(json.dumps(dict(variant=name, refused=str(e))), flush=True)
            continue
        print(json.dumps(dict(variant=name, g=g, ra=ra, precision=precision, steps_per_s=r["steps_per_s"],
                              min=r["min"], max=r["max"], invalid_rate=r["invalid_rate"],
                              acceptance=r["acceptance"])), flush=True)


def tree_rows(tree, g, ra, precision, variants, steps, repeats) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=tree)
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", str(g), str(ra), precision, ",".join(variants),
           "--steps", str(steps), "--repeats", str(repeats)]
    out = subprocess.run(cmd, env=env, cwd="/", capture_output=True, text=True, check=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="source tree of the code before the change")
    ap.add_argument("--out", default="results/early_reject")
    ap.add_argument("--variants", default=",".join(STENCIL_VARIANTS))
    ap.add_argument("--precisions", default="f64,f32")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2, help="alternating baseline/new rounds per cell and precision")
    ap.add_argument("--cells", default=None, help="g:ra,g:ra,... (default: the 2x2 grid)")
    ap.add_argument("--worker", nargs=4, metavar=("G", "RA", "PRECISION", "VARIANTS"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        g, ra, prec, names = a.worker
        worker(float(g), float(ra), prec, names.split(","), a.steps, a.repeats)
        return
    if not a.baseline:
        ap.error("--baseline is required")
    os.makedirs(a.out, exist_ok=True)
    variants = a.variants.split(",")
    rows = []
    with open(os.path.join(a.out, "rows.jsonl"), "w") as log:
        cells = CELLS if a.cells is None else [tuple(float(x) for x in c.split(":")) for c in a.cells.split(",")]
        for g, ra in cells:
            for prec in a.precisions.split(","):
                rounds = [(tree_rows(os.path.abspath(a.baseline), g, ra, prec, variants, a.steps, a.repeats),
                           tree_rows(HERE, g, ra, prec, variants, a.steps, a.repeats)) for _ in range(a.rounds)]
                for k, n in enumerate(rounds[0][1]):
                    if "refused" in n or "refused" in rounds[0][0][k]:
                        print(f"g={g:g} ra={ra:g} {prec} {n['variant']:<11} refused: {n.get('refused', '')}", flush=True)
                        continue
                    base_rates = [rd[0][k]["steps_per_s"] for rd in rounds]
                    new_rates = [rd[1][k]["steps_per_s"] for rd in rounds]
                    b = dict(rounds[0][0][k], steps_per_s=statistics.median(base_rates))
                    n = dict(n, steps_per_s=statistics.median(new_rates), rounds_new=new_rates,
                             rounds_baseline=base_rates)
                    r = dict(n, baseline_steps_per_s=b["steps_per_s"], baseline_invalid_rate=b["invalid_rate"],
                             speedup=n["steps_per_s"] / b["steps_per_s"], ideal=1.0 / (1.0 - n["invalid_rate"]))
                    r["of_ideal"] = r["speedup"] / r["ideal"]
                    rows.append(r)
                    log.write(json.dumps(r) + "\n")
                    log.flush()
                    print(f"g={g:g} ra={ra:g} {prec} {r['variant']:<11} invalid {r['invalid_rate']:.3f}  "
                          f"{b['steps_per_s']:.3g} -> {n['steps_per_s']:.3g} steps/s  x{r['speedup']:.2f} "
                          f"(ideal x{r['ideal']:.2f}, {100 * r['of_ideal']:.0f} %)", flush=True)
    table = perf_tables.reject(rows)
    with open(os.path.join(a.out, "table.md"), "w") as f:
        f.write(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
