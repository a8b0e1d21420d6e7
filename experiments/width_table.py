"""The width table of docs/performance.md ("The width of each program"): for each usable device
and each program a run uses (variant x precision x layout: the split step, and the walk where
the variant walks), the width the width probe takes (lrt_cl/widths.py, from its cache or probed
now) against the steps/s that `lrt-cl bench` measures at a run's size (16384 chains, g = 100,
r_a = 0.25) at each width forced through Layout(width=...).

Rounds alternate the order of the widths (1, 8, 16 then 16, 8, 1, ...), so that a drift of the
machine's speed does not favour one width; each bench row is itself the median of `--repeats`
timed batches.  Rows are appended to `--out` (JSON lines) as they are measured, and a second
start skips the rows already there, so the sweep resumes where it was stopped.

    python experiments/width_table.py [--devices 0:0,2:0] [--rounds 2] [--repeats 5] [--out rows.jsonl]
    python experiments/width_table.py --table rows.jsonl     # the markdown table of the rows
"""
import argparse
import json
import os
import statistics
import sys

WIDTHS = (1, 8, 16)


def _done(path):
    keys = set()
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                if line.strip():
                    r = json.loads(line)
                    keys.add((r["device"], r["variant"], r["precision"], r["layout"], r["round"], r["forced_width"]))
    return keys


def measure(devices, rounds, repeats, out):
    from lrt_cl.bench import bench_variant
    from lrt_cl.chains import WALK_STEPS, Layout, walks
    from lrt_cl.device import get_queue, is_simulator, list_devices, queue_info, unusable
    from lrt_cl.scene import Scene
    from lrt_cl.start import exact_start
    from lrt_cl.variants import VARIANT_NAMES, StepBuild, get_variant
    from lrt_cl.widths import chains_program, probe
    scene = Scene.cell(100.0, 0.25)
    specs = devices or [i.spec for i, d in list_devices() if not is_simulator(i) and unusable(i, d) is None]
    done = _done(out)
    for spec in specs:
        q = get_queue(spec)
        info = queue_info(q)
        for prec in ("f64", "f32"):
            if prec == "f64" and not info.fp64:
                continue
            states, _ = exact_start(q, scene, 16384, seed=2, precision=prec)
            for name in VARIANT_NAMES:
                v = get_variant(name)
                for walk in ((False, True) if walks(v) else (False,)):
                    build = StepBuild(v, prec)
                    verdict = probe(q.device, chains_program(build, walk))
                    lay = "walk" if walk else "split"
                    for rnd in range(rounds):
                        order = WIDTHS if rnd % 2 == 0 else WIDTHS[::-1]
                        for w in order:
                            if (info.label, name, prec, lay, rnd, w) in done:
                                continue
                            if not verdict.tried.get(str(w), {}).get("ok"):
                                continue
                            layout = Layout(split=True, width=w, walk_steps=WALK_STEPS if walk else 1)
                            r = bench_variant(q, scene, build, states, steps=10, repeats=repeats, layout=layout)
                            r.update(device=info.label, layout=lay, round=rnd, forced_width=w,
                                     probe_width=verdict.width, probe_tried=verdict.tried)
                            with open(out, "a") as f:
                                f.write(json.dumps(r) + "\n")
                            print(f"{info.spec} {name} {prec} {lay} round {rnd} width {w}: "
                                  f"{r['steps_per_s']:.3g} steps/s (probe: {verdict.width})", flush=True)


def table(path):
    """Markdown rows: per program, steps/s per width (median over rounds of the rows' medians,
    and the range of every timed batch), the best width, the probe's, and its cost."""
    rows = {}
    with open(path) as f:
        for line in f:
            if line.strip():
                r = json.loads(line)
                rows.setdefault((r["device"], r["variant"], r["precision"], r["layout"]), []).append(r)
    print("| device | variant | precision | layout | w=1 | w=8 | w=16 | best | probe | probe's loss |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (dev, var, prec, lay), rs in rows.items():
        med, cells = {}, {}
        for w in WIDTHS:
            mine = [r for r in rs if r["forced_width"] == w]
            if not mine:
                cells[w] = "-"
                continue
            med[w] = statistics.median(r["steps_per_s"] for r in mine)
            lo, hi = min(r["min"] for r in mine), max(r["max"] for r in mine)
            cells[w] = f"{med[w]:.3g} ({lo:.3g}-{hi:.3g})"
        best = max(med, key=med.get)
        pw = rs[0]["probe_width"]
        loss = f"{1 - med[pw] / med[best]:.0%}" if pw in med else "-"
        short = dev.split(" / ")[0]
        print(f"| {short} | {var} | {prec} | {lay} | {cells[1]} | {cells[8]} | {cells[16]} | {best} | {pw} | {loss} |")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--devices", default=None, help="comma-separated device specs (default: every usable one)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default="width_table.jsonl")
    p.add_argument("--table", metavar="ROWS", default=None, help="print the markdown table of ROWS and stop")
    a = p.parse_args(argv)
    if a.table:
        table(a.table)
        return 0
    measure(a.devices.split(",") if a.devices else None, a.rounds, a.repeats, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
