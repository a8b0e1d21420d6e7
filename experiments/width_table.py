"""The width table of docs/performance.md ("The width of each program"): for each usable device
and each program a run uses (variant x precision x layout: the split step, and the walk where
the variant walks), the width the width probe takes (lrt_cl/opencl/probe.py, from its cache or probed
now) against the steps/s that `lrt-cl bench` measures at a run's size (16384 chains, g = 100,
r_a = 0.25) at each width forced through Layout(width=...).

Rounds alternate the order of the widths (1, 8, 16 then 16, 8, 1, ...), so that a drift of the
machine's speed does not favour one width; each bench row is itself the median of `--repeats`
timed batches.  Rows are appended to `--out` (JSON lines) as they are measured, and a second
start skips the rows already there, so the sweep resumes where it was stopped.

    python experiments/width_table.py [--devices 0:0,2:0] [--rounds 2] [--repeats 5] [--out rows.jsonl]
    python experiments/width_table.py --table rows.jsonl [--probes probes.jsonl]   # the markdown table

``--probe-out probes.jsonl`` probes every program afresh instead (no cached verdict read or
written), each in turn on a quiet machine, and records the width taken, what each width gave and
the probe's wall time; ``--table`` then adds that probe's width and its loss.  With
``--cold``, the drivers' own binary caches are emptied too (a PoCL cache folder of its own,
lrt_cl's program cache off): what a first run on a new machine pays.
"""

import argparse
import json
import os
import statistics
import sys

from lrt_cl.core.build_switches import WIDTHS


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
    from lrt_cl.core.scene import Scene
    from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
    from lrt_cl.mcmc.start import exact_start
    from lrt_cl.opencl.devices import is_simulator, list_devices, queue_info
    from lrt_cl.opencl.probe import probe
    from lrt_cl.programs.device_choice import get_queue, unusable
    from lrt_cl.programs.layout import WALK_STEPS, Layout, chains_program, walks
    from lrt_cl.study.bench import bench_variant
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


def probe_afresh(devices, out, cold=False, programs=None):
    import tempfile
    import time

    from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
    from lrt_cl.opencl.devices import queue_info
    from lrt_cl.opencl.probe import _probe_now
    from lrt_cl.programs.device_choice import get_queue
    from lrt_cl.programs.layout import chains_program, walks
    if cold:
        os.environ["POCL_CACHE_DIR"] = tempfile.mkdtemp(prefix="lrt_cl_pocl_cache.")
        os.environ["LRT_CL_PROGRAM_CACHE"] = "0"
    done = set()
    if os.path.exists(out):
        with open(out) as f:
            done = {tuple(json.loads(x)["key"]) for x in f if x.strip()}
    for spec in devices:
        q = get_queue(spec)
        info = queue_info(q)
        for prec in ("f64", "f32"):
            for name in VARIANT_NAMES:
                for walk in ((False, True) if walks(get_variant(name)) else (False,)):
                    key = (info.label, name, prec, "walk" if walk else "split")
                    if key in done or (programs and ":".join(key[1:]) not in programs):
                        continue
                    t = time.perf_counter()
                    verdict = _probe_now(q.device, chains_program(StepBuild(get_variant(name), prec), walk))
                    row = dict(key=key, width=verdict.width, tried=verdict.tried, wall_s=time.perf_counter() - t,
                               cold=cold)
                    with open(out, "a") as f:
                        f.write(json.dumps(row) + "\n")
                    print(f"{spec} {' '.join(key[1:])}: width {verdict.width} ({row['wall_s']:.1f} s)", flush=True)


def table(path, probes=None):
    """Markdown rows: per program, steps/s per width (median over rounds of the rows' medians,
    and the range of every timed batch), the best width, the probe's, and its cost."""
    rows = {}
    with open(path) as f:
        for line in f:
            if line.strip():
                r = json.loads(line)
                rows.setdefault((r["device"], r["variant"], r["precision"], r["layout"]), []).append(r)
    fresh = {}
    if probes:
        with open(probes) as f:
            fresh = {tuple(r["key"]): r for r in map(json.loads, filter(str.strip, f))}
    print("| device | variant | precision | layout | w=1 | w=8 | w=16 | best | old probe | its loss |"
          + (" probe | its loss |" if fresh else ""))
    print("|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if fresh else ""))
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
        def loss(w, med=med, best=best):
            return f"{1 - med[w] / med[best]:.0%}" if w in med else "-"
        short = dev.split(" / ")[0]
        line = (f"| {short} | {var} | {prec} | {lay} | {cells[1]} | {cells[8]} | {cells[16]} | {best} | {pw} "
                f"| {loss(pw)} |")
        new = fresh.get((dev, var, prec, lay))
        if fresh:
            line += f" {new['width']} | {loss(new['width'])} |" if new else " - | - |"
        print(line)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--devices", default=None, help="comma-separated device specs (default: every usable one)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default="width_table.jsonl")
    p.add_argument("--table", metavar="ROWS", default=None, help="print the markdown table of ROWS and stop")
    p.add_argument("--probes", default=None, help="with --table: the rows of a --probe-out run")
    p.add_argument("--probe-out", default=None, help="probe every program afresh, rows to this file")
    p.add_argument("--cold", action="store_true", help="with --probe-out: the drivers' binary caches emptied")
    p.add_argument("--programs", default=None,
                   help="with --probe-out: only these, comma-separated variant:precision:layout (split or walk)")
    a = p.parse_args(argv)
    if a.table:
        table(a.table, a.probes)
        return 0
    if a.probe_out:
        probe_afresh(a.devices.split(","), a.probe_out, a.cold, a.programs.split(",") if a.programs else None)
        return 0
    measure(a.devices.split(",") if a.devices else None, a.rounds, a.repeats, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
