"""`lrt-cl plan` of two code trees on the four grid cells, cell by cell in turn (so that
both see the same hours of this shared machine), and the table of docs/performance.md
"Time to eps = 3e-4":

    git worktree add /tmp/baseline 7784edc
    python experiments/plan_ab.py --baseline /tmp/baseline --out results/perf/plan_3e-4
    python experiments/plan_ab.py --table results/perf/plan_3e-4

Each tree runs its own `lrt-cl plan --json` (the baseline at its one time step and delta_max;
this tree at each of --step-scales and --delta-maxes).  Resumable: a cell whose two JSON files exist is not piloted again."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CELLS = ((100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025))


def cell_file(out: str, tree: str, g: float, ra: float) -> str:
    return os.path.join(out, f"{tree}_g{g:g}_ra{ra:g}.jsonl")


def run_plan(root: str, path: str, g: float, ra: float, a, new: bool) -> None:
    cmd = [sys.executable, "-c", "import sys; from lrt_cl.cli.main import main; sys.exit(main())", "plan", "--g", str(g),
           "--ra", str(ra), "--eps", str(a.eps), "--variants", a.variants, "--precisions", a.precisions,
           "--pilot-seconds", str(a.pilot_seconds), "--json", "--quiet"]
    if new:
        cmd += ["--step-scales", a.step_scales, "--delta-maxes", a.delta_maxes]
    t = time.perf_counter()
    out = subprocess.run(cmd, cwd=root, env=dict(os.environ, PYTHONPATH=root), capture_output=True, text=True,
                         check=True).stdout
    lines = [line for line in out.splitlines() if line.startswith("{")]
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(lines) + "\n")
        f.write(json.dumps(dict(wall_seconds=time.perf_counter() - t)) + "\n")
    os.replace(path + ".tmp", path)


def rows_of(path: str) -> tuple[list[dict], float]:
    with open(path) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    return [r for r in rows if "variant" in r], next(r["wall_seconds"] for r in rows if "wall_seconds" in r)


def table(out: str) -> str:
    lines = ["| cell | before: best settled | s to 3e-4 | after: best settled (layout, time step, delta_max) | s to 3e-4 | "
             "after / before | pilots' wall s before / after |", "|---|---|---|---|---|---|---|"]
    detail = ["| cell | variant | before s | after s by step scale x, delta_max | eps^2 steps before / best after |",
              "|---|---|---|---|---|"]
    for g, ra in CELLS:
        paths = [cell_file(out, t, g, ra) for t in ("base", "new")]
        if not all(os.path.isfile(p) for p in paths):
            continue
        (base, wb), (new, wn) = (rows_of(p) for p in paths)
        pick = lambda rows: next((r for r in rows if r["settled"]), None)  # noqa: E731 (rows come ranked)
        b, n = pick(base), pick(new)
        name = lambda r: f"{r['variant']} {r['precision']}"  # noqa: E731
        lines.append(f"| g={g:g}, ra={ra:g} | {name(b) if b else '--'} | {b['predicted_seconds']:.0f} | "
                     f"{name(n)} ({n['layout']}, x{n['step_scale']:g} = {n['time_step']:.3g}, {n['delta_max']:g}) | "
                     f"{n['predicted_seconds']:.0f} | {n['predicted_seconds'] / b['predicted_seconds']:.2f} | "
                     f"{wb:.0f} / {wn:.0f} |")
        for v in dict.fromkeys((r["variant"], r["precision"]) for r in base + new):
            before = [r for r in base if (r["variant"], r["precision"]) == v]
            after = sorted((r for r in new if (r["variant"], r["precision"]) == v),
                           key=lambda r: (-r["step_scale"], r["delta_max"]))
            fmt = lambda r: f"{r['predicted_seconds']:.0f}{'' if r['settled'] else '*'}"  # noqa: E731
            top = min(after, key=lambda r: r["eps2_steps"]) if after else None
            ratio = f"{before[0]['eps2_steps']:.3g} / {top['eps2_steps']:.3g}" if before and top else "--"
            detail.append(f"| g={g:g}, ra={ra:g} | {v[0]} {v[1]} | {', '.join(fmt(r) for r in before) or '--'} | "
                          + ", ".join(f"x{r['step_scale']:g} {r['delta_max']:g}: {fmt(r)}" for r in after)
                          + f" | {ratio} |")
    return "\n".join(lines) + "\n\n" + "\n".join(detail) + "\n\n(* not settled)"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline", help="the other tree (a git worktree)")
    ap.add_argument("--out", help="folder of the JSON files")
    ap.add_argument("--table", metavar="OUT", help="print the table of the files in OUT and stop")
    ap.add_argument("--eps", type=float, default=3e-4)
    ap.add_argument("--variants", default="nodiv,metropolis")
    ap.add_argument("--precisions", default="f32")
    ap.add_argument("--step-scales", default="1,0.5,0.25,0.15")
    ap.add_argument("--delta-maxes", default="0.5,2,4")
    ap.add_argument("--pilot-seconds", type=float, default=5.0)
    a = ap.parse_args(argv)
    if a.table:
        print(table(a.table))
        return
    if not (a.baseline and a.out):
        ap.error("give --baseline and --out (or --table)")
    os.makedirs(a.out, exist_ok=True)
    for g, ra in CELLS:
        for tree, root in (("base", a.baseline), ("new", HERE)):
            path = cell_file(a.out, tree, g, ra)
            if not os.path.isfile(path):
                print(f"{tree} g={g:g} ra={ra:g} ...", flush=True)
                run_plan(root, path, g, ra, a, tree == "new")
    print(table(a.out))


if __name__ == "__main__":
    main()
