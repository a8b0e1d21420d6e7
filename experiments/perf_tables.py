"""The tables of docs/performance.md from the measurement files:

    python experiments/perf_tables.py bench  results/perf/bench_g100_ra0.25.jsonl
    python experiments/perf_tables.py peers  results/perf/bench_g100_ra0.25.jsonl
    python experiments/perf_tables.py plan   results/perf/plan_g*.jsonl
    python experiments/perf_tables.py plan-estimators results/perf/plan_g*.jsonl   # both estimators, one pilot
    python experiments/perf_tables.py reject results/early_reject/rows.jsonl

(`lrt-cl bench --json`, `lrt-cl plan --json`, experiments/early_reject.py)."""
from __future__ import annotations

import json
import sys


def rows_of(paths):
    out = []
    for p in paths:
        with open(p) as f:
            out += [json.loads(line) for line in f if line.startswith("{")]
    return out


def bench(rows):
    main = [r for r in rows if "layout" in r and not r.get("peer")]
    by = {(r["variant"], r["precision"]): r for r in main}
    names = list(dict.fromkeys(r["variant"] for r in main))
    peak = {r["precision"]: r["peak_gflops"] for r in main}
    lines = ["| variant | f64 steps/s [min, max] | f32 steps/s [min, max] | f32/f64 | f64 GFLOP/s (% of peak) | "
             "invalid rate | layout | steal f64 / f32 |", "|---|---|---|---|---|---|---|---|"]
    for n in names:
        a, b = by.get((n, "f64")), by.get((n, "f32"))
        cell = lambda r: f"{r['steps_per_s']:.3g} [{r['min']:.3g}, {r['max']:.3g}]" if r else "--"  # noqa: E731
        steal = " / ".join("--" if r is None or r.get("steal") is None else f"{100 * r['steal']:.0f} %" for r in (a, b))
        lines.append(f"| {n} | {cell(a)} | {cell(b)} | {b['steps_per_s'] / a['steps_per_s']:.2f} | "
                     f"{a['gflops']:.1f} ({100 * a['gflops'] / a['peak_gflops']:.1f} %) | {a['invalid_rate']:.3f} | "
                     f"{a['layout']}/{a['width']} | {steal} |")
    dev = main[0]["device"] if main else "?"
    return "\n".join(lines) + (f"\n\nDevice {dev}, cell {main[0]['cell']}; measured multiply-add peak "
                               f"{peak.get('f64', float('nan')):.1f} GFLOP/s f64, {peak.get('f32', float('nan')):.1f} f32.")


def peers(rows):
    ours = {(r["variant"], r["precision"]): r for r in rows if "layout" in r and not r.get("peer")}
    lines = ["| peer | variant | precision | peer steps/s [min, max] | lrt_cl steps/s | lrt_cl / peer |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("peer") == "jax" and "steps_per_s" in r:
            o = ours[(r["variant"], r["precision"])]
            lines.append(f"| JAX {r.get('jax_version', '')} | {r['variant']} | {r['precision']} | {r['steps_per_s']:.3g} "
                         f"[{r['min']:.3g}, {r['max']:.3g}] | {o['steps_per_s']:.3g} | {o['steps_per_s'] / r['steps_per_s']:.1f}x |")
        elif r.get("peer") == "numpy":
            o = ours[("metropolis", "f64")]
            lines.append(f"| numpy | metropolis | f64 | {r['steps_per_s']:.3g} [{r['min']:.3g}, {r['max']:.3g}] | "
                         f"{o['steps_per_s']:.3g} | {o['steps_per_s'] / r['steps_per_s']:.1f}x |")
    return "\n".join(lines)


def plan(rows):
    from lrt_cl.study.planner import SETTLED_RATIO
    for r in rows:
        r["settled"] = 1 / SETTLED_RATIO <= r["drift"] <= SETTLED_RATIO
    cells = list(dict.fromkeys(r["cell"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    by = {(r["cell"], r["variant"], r["precision"]): r for r in rows}
    lines = ["| variant | " + " | ".join(cells) + " |", "|---|" + "---|" * len(cells)]

    def fmt(r):
        if r is None:
            return "--"
        return f"{r['predicted_seconds']:.3g}{'' if r['settled'] else '*'}"
    for v in variants:
        lines.append(f"| {v} | " + " | ".join(f"{fmt(by.get((c, v, 'f64')))} / {fmt(by.get((c, v, 'f32')))}"
                                            for c in cells) + " |")
    best = []
    for c in cells:
        rs = sorted((r for r in rows if r["cell"] == c and r["settled"]), key=lambda r: r["predicted_seconds"])
        if rs:
            best.append(f"{c}: {rs[0]['variant']} {rs[0]['precision']} ({rs[0]['predicted_seconds']:.3g} s)")
    return ("\n".join(lines) + "\n\nSeconds to eps = 1e-3, f64 / f32 (* not settled; -- float32 not planned). "
            "Fastest settled choice per cell: " + "; ".join(best) + ".")


def by_cell_and_variant(rows, columns, cells_of, missing=("--", "--")) -> list[str]:
    """One line per cell and variant with the precisions side by side: the invalid rate and
    the ideal speed-up ("--" where the row has no rate), then for each precision the two
    `columns` that cells_of(row) gives (`missing` where a precision has no row)."""
    precisions = list(dict.fromkeys(r["precision"] for r in rows))
    by = {(r["g"], r["ra"], r["variant"], r["precision"]): r for r in rows}
    keys = list(dict.fromkeys((r["g"], r["ra"], r["variant"]) for r in rows))
    head = "| cell | variant | invalid rate | ideal | " + " | ".join(
        f"{p}: {columns[0]} | {p} {columns[1]}" for p in precisions) + " |"
    lines = [head, "|---" * (4 + 2 * len(precisions)) + "|"]
    for g, ra, v in keys:
        first = next(by[(g, ra, v, p)] for p in precisions if (g, ra, v, p) in by)
        cells = []
        for p in precisions:
            r = by.get((g, ra, v, p))
            cells += list(missing) if r is None else list(cells_of(r))
        rate = "-- | --" if first["ideal"] is None else f"{first['invalid_rate']:.3f} | {first['ideal']:.2f}"
        lines.append(f"| g={g:g}, r_a={ra:g} | {v} | {rate} | " + " | ".join(cells) + " |")
    return lines


def reject(rows):
    """early_reject.py's rows: before -> after steps/s, the speed-up and its share of the
    ideal 1 / (1 - invalid rate)."""
    return "\n".join(by_cell_and_variant(
        rows, ("before -> after [steps/s]", "speed-up (of ideal)"),
        lambda r: (f"{r['baseline_steps_per_s']:.3g} -> {r['steps_per_s']:.3g}",
                   f"{r['speedup']:.2f} ({100 * r['of_ideal']:.0f} %)")))


def plan_estimators(rows):
    """The plan's rows with each estimator's prediction from the same pilot (row["by_estimator"]):
    per variant and cell the seconds of the better settled estimator (e: expected, c: current),
    f64 / f32, and the fastest settled choice per cell."""
    from lrt_cl.study.planner import SETTLED_RATIO
    rows = [r for r in rows if "by_estimator" in r]
    cells = list(dict.fromkeys(r["cell"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    by = {(r["cell"], r["variant"], r["precision"]): r for r in rows}

    def choices(r):
        """(seconds, estimator, settled) of each estimator of a row, the better settled one first."""
        out = [(c["predicted_seconds"], name, 1 / SETTLED_RATIO <= c["drift"] <= SETTLED_RATIO)
               for name, c in r["by_estimator"].items()]
        return sorted(out, key=lambda x: (not x[2], x[0]))

    def fmt(r):
        if r is None:
            return "--"
        s, name, settled = choices(r)[0]
        cur = r["by_estimator"]["current"]["predicted_seconds"]
        return f"{s:.3g}{name[0]}{'' if settled else '*'} ({s / cur:.2f})"
    lines = ["| variant | " + " | ".join(cells) + " |", "|---|" + "---|" * len(cells)]
    for v in variants:
        lines.append(f"| {v} | " + " | ".join(f"{fmt(by.get((c, v, 'f64')))} / {fmt(by.get((c, v, 'f32')))}"
                                            for c in cells) + " |")
    best = []
    for c in cells:
        cand = [(choices(r)[0], r) for r in rows if r["cell"] == c and choices(r)[0][2]]
        if cand:
            (s, name, _), r = min(cand, key=lambda x: x[0][0])
            best.append(f"{c}: {r['variant']} {r['precision']} {name} ({s:.3g} s)")
    return ("\n".join(lines) + "\n\nSeconds to eps = 1e-3 with the better estimator (c: current, e: expected; "
            "in brackets: against current), f64 / f32 (* not settled; -- float32 not planned). Fastest settled "
            "choice per cell: " + "; ".join(best) + ".")


if __name__ == "__main__":
    kind, paths = sys.argv[1], sys.argv[2:]
    print({"bench": bench, "peers": peers, "plan": plan, "reject": reject,
           "plan-estimators": plan_estimators}[kind](rows_of(paths)))
