"""The early reject's speed-up on the work it targets (issue "Performance II"): the device
time per step of every kernel but the proposal and the histogram count (the compaction,
the stencil, the preconditioner, the decision and the move), of this tree and of a
baseline tree, per variant, cell and precision, against the ideal 1 / (1 - invalid rate)
if only valid proposals paid for that work.  The two trees run side by side per cell
and precision, batch by batch in turn (experiments/kernel_times.py --serve; per
kernel the least of a tree's --rounds batches).

    python experiments/stencil_work.py --baseline <tree of another commit> \
        [--rates results/early_reject/rows.jsonl] [--out results/stencil_work]

The invalid rates come from early_reject.py's rows (the same chains in both trees).
Writes rows.jsonl and table.md into --out."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import perf_tables  # experiments/, the script's own directory

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CELLS = ((100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025))
STENCIL_VARIANTS = ("full", "full-fixdt", "nodiv", "nograd", "metropolis", "vardt-T1", "nomala")
#: kernels that run for every chain whatever its proposal, in both trees
EVERY_CHAIN = ("propose", "count")
HEAD = ("| cell | precision | variant | invalid rate | work before [ms/step] | after | speed-up | ideal | of ideal "
        "| whole step before / after [ms] |")


def lockstep_times(trees, g, ra, precision, variants, rounds) -> list[dict]:
    """Per tree {variant: (wall ms/step, {kernel: ms/step})}, the least over `rounds` batches:
    one kernel_times.py server per tree (its ensembles built once), asked in turn batch by
    batch, the first tree alternating, so that the trees see the same minutes of the shared
    machine (runs in separate processes one after the other differ by up to ~40 % here)."""
    servers = []
    for tree in trees:
        cmd = [sys.executable, os.path.join(HERE, "experiments", "kernel_times.py"), "--g", str(g), "--ra", str(ra),
               "--precision", precision, "--variants", ",".join(variants), "--serve"]
        servers.append(subprocess.Popen(cmd, env=dict(os.environ, PYTHONPATH=tree), cwd="/", text=True,
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE))

    def answer(server) -> dict:
        for line in server.stdout:
            if line.startswith("{"):
                return json.loads(line)
        raise RuntimeError(f"kernel_times.py --serve ended (exit {server.wait()})")

    ready = [set(answer(s)["ready"]) for s in servers]
    common = [v for v in variants if all(v in r for r in ready)]
    best = [{} for _ in trees]
    for r in range(rounds):
        for v in common:
            for k in (range(len(trees)) if r % 2 == 0 else reversed(range(len(trees)))):
                servers[k].stdin.write(v + "\n")
                servers[k].stdin.flush()
                t = answer(servers[k])
                wall, kernels = best[k].get(v, (float("inf"), {}))
                best[k][v] = (min(wall, t["wall"]),
                              {name: min(kernels.get(name, float("inf")), ms) for name, ms in t["kernels"].items()})
    for s in servers:
        s.stdin.close()
        s.wait()
    return best


def of_ideal(row) -> str:
    """The speed-up's share of the ideal, "--" where the rates file has no invalid rate."""
    return "--" if row["ideal"] is None else f"{row['speed_up'] / row['ideal']:.0%}"


def table_line(row) -> str:
    rate, ideal = row["invalid_rate"], row["ideal"]
    rate_s, ideal_s = ("--", "--") if ideal is None else (f"{rate:.3f}", f"{ideal:.2f}")
    of = of_ideal(row)
    return (f"| g={row['g']:g}, r_a={row['ra']:g} | {row['precision']} | {row['variant']} | {rate_s} | "
            f"{row['work_before']:.2f} | {row['work_after']:.2f} | {row['speed_up']:.2f} | {ideal_s} | {of} | "
            f"{row['wall_before']:.2f} / {row['wall_after']:.2f} |")


def side_by_side(rows) -> list[str]:
    """One line per cell and variant, the precisions side by side (perf_tables)."""
    return perf_tables.by_cell_and_variant(
        rows, ("work before -> after [ms/step]", "speed-up (of ideal)"),
        lambda r: (f"{r['work_before']:.2f} -> {r['work_after']:.2f}",
                   f"{r['speed_up']:.2f} ({of_ideal(r)})"),
        missing=("--", "(refused)"))


def combine(dirs) -> list[dict]:
    """The rows of several runs' rows.jsonl pooled: per row the least work and wall time of
    each tree over all runs (runs in separate processes differ by up to ~40 % per kernel
    on this shared machine; the least is the least disturbed)."""
    pooled = {}
    for d in dirs:
        with open(os.path.join(d, "rows.jsonl")) as fh:
            for line in fh:
                r = json.loads(line)
                key = (r["g"], r["ra"], r["precision"], r["variant"])
                if key in pooled:
                    p = pooled[key]
                    for k in ("work_before", "work_after", "wall_before", "wall_after"):
                        p[k] = min(p[k], r[k])
                    p["runs"] += 1
                else:
                    pooled[key] = dict(r, runs=1)
    for r in pooled.values():
        r["speed_up"] = r["work_before"] / r["work_after"]
    return list(pooled.values())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="source tree of the code before the change")
    ap.add_argument("--rates", default="results/early_reject/rows.jsonl")
    ap.add_argument("--out", default="results/stencil_work")
    ap.add_argument("--variants", default=",".join(STENCIL_VARIANTS))
    ap.add_argument("--precisions", default="f64,f32")
    ap.add_argument("--rounds", type=int, default=8, help="batches of each variant per tree, the trees in turn "
                    "(per kernel the least is kept)")
    ap.add_argument("--combine", nargs="+", metavar="DIR", help="only pool the rows of earlier runs' --out dirs")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    if a.combine:
        lines = side_by_side(combine(a.combine))
        print("\n".join(lines))
        with open(os.path.join(a.out, "table.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
        return
    rates = {}
    with open(a.rates) as fh:
        for line in fh:
            r = json.loads(line)
            rates[(r["g"], r["ra"], r["precision"], r["variant"])] = r["invalid_rate"]
    variants = a.variants.split(",")
    lines = [HEAD, "|---" * 10 + "|"]
    print("\n".join(lines), flush=True)
    with open(os.path.join(a.out, "rows.jsonl"), "w") as rows:
        for g, ra in CELLS:
            for precision in a.precisions.split(","):
                before, after = lockstep_times((a.baseline, HERE), g, ra, precision, variants, a.rounds)
                for v in variants:
                    if v not in before or v not in after:    # refused at this precision
                        continue
                    (wb, kb), (wa, ka) = before[v], after[v]
                    work_b = sum(t for k, t in kb.items() if k not in EVERY_CHAIN)
                    work_a = sum(t for k, t in ka.items() if k not in EVERY_CHAIN)
                    rate = rates.get((g, ra, precision, v))
                    ideal = None if rate is None else 1 / (1 - rate)
                    row = dict(g=g, ra=ra, precision=precision, variant=v, invalid_rate=rate, work_before=work_b,
                               work_after=work_a, speed_up=work_b / work_a, ideal=ideal, wall_before=wb,
                               wall_after=wa, kernels_before=kb, kernels_after=ka)
                    rows.write(json.dumps(row) + "\n")
                    rows.flush()
                    lines.append(table_line(row))
                    print(lines[-1], flush=True)
    with open(os.path.join(a.out, "table.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
