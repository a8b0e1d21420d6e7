"""Predicted against measured time to an error: for each case (cell, variant, precision)
a pilot run predicts the device seconds to reach MCSE eps (lrt_cl.study.planner), then a run
with --target-mcse eps measures them; eps is chosen per case so that the prediction is
--seconds (the runs' length).  Also reports each run's error against the quadrature
reference, which the prediction never sees.

    python experiments/plan_check.py [--seconds 60] [--pilot-seconds 5] [--out results/plan_check]

Writes rows.jsonl and table.md into --out (docs/results.md, "Planning a run")."""
from __future__ import annotations

import argparse
import json
import math
import os

from lrt_cl.core.scene import Scene
from lrt_cl.mcmc.run import run
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference
from lrt_cl.study.planner import pilot

#: eight cases over the four cells: fast and slow variants, both precisions
CASES = (((100.0, 0.25), "metropolis-T1", "f64"), ((100.0, 0.25), "nodiv", "f32"),
         ((100.0, 0.025), "metropolis", "f64"), ((100.0, 0.025), "full", "f64"),
         ((1e4, 0.25), "nodiv", "f64"), ((1e4, 0.25), "metropolis-T1", "f32"),
         ((1e4, 0.025), "full-fixdt", "f64"), ((1e4, 0.025), "metropolis", "f32"))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="the predicted length of each run")
    ap.add_argument("--pilot-seconds", type=float, default=5.0)
    ap.add_argument("--out", default="results/plan_check")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    q = get_queue(None)
    rows = []
    with open(os.path.join(a.out, "rows.jsonl"), "w") as log:
        for (g, ra), variant, prec in CASES:
            sc = Scene.cell(g, ra)
            ref = reference(scene=sc, queue=q, progress=False)
            p = pilot(variant, sc, prec, seconds=a.pilot_seconds, reference=ref, queue=q, seed=11)
            eps = math.sqrt(p["eps2_seconds"] / a.seconds)
            # 40 record points per decade: the run stops within 6 % of steps after the crossing
            rec = run(variant, steps=None, seconds=20 * a.seconds, target_mcse=eps, scene=sc, seed=12,
                      precision=prec, reference=ref, queue=q, progress=False, record_per_decade=40)
            r = dict(cell=sc.label(), variant=variant, precision=prec, eps=eps, settled=p["settled"],
                     drift=p["drift"], pilot_steps=p["pilot_steps"], predicted_seconds=a.seconds,
                     predicted_steps=p["eps2_steps"] / eps ** 2, measured_seconds=float(rec["seconds"]),
                     measured_steps=int(rec["steps"]), stopped=str(rec["stopped"]),
                     eps_mcse=float(rec["eps_mcse"]), eps_reference=float(rec["eps"]))
            r["ratio"] = r["measured_seconds"] / r["predicted_seconds"]
            r["steps_ratio"] = r["measured_steps"] / r["predicted_steps"]
            rows.append(r)
            log.write(json.dumps(r) + "\n")
            log.flush()
            print(json.dumps(r), flush=True)
    lines = ["| cell | variant | precision | eps (target MCSE) | pilot settled (drift) | predicted s | measured s | "
             "measured / predicted | steps: measured / predicted | eps against the reference |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['cell']} | {r['variant']} | {r['precision']} | {r['eps']:.2e} | "
                     f"{'yes' if r['settled'] else 'no'} ({r['drift']:.2f}) | {r['predicted_seconds']:.0f} | "
                     f"{r['measured_seconds']:.1f} | {r['ratio']:.2f} | {r['steps_ratio']:.2f} | "
                     f"{r['eps_reference']:.2e} |")
    with open(os.path.join(a.out, "table.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
