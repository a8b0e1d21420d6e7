"""lrt-cl plan: pilot every variant, predict the time to an error, and run the best."""
from __future__ import annotations

import json
import time

from lrt_cl.cli.arguments import precision_list
from lrt_cl.core.errors import UsageError
from lrt_cl.core.estimators import RECORD_KEYS
from lrt_cl.core.results_io import check_writable
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import DELTA_MAX
from lrt_cl.core.variants import HASTINGS_VARIANTS, get_variant
from lrt_cl.mcmc.run import run, save_run
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference
from lrt_cl.study.planner import DEFAULT_PILOT_SECONDS, best, plan


def _plan_line(r) -> str:
    fits = "" if r["fits"] is None else ("  fits" if r["fits"] else "  over budget")
    scale = ("" if r.get("step_scale", 1.0) == 1 else f" x{r['step_scale']:g}") + (
        "" if r.get("delta_max", DELTA_MAX) == DELTA_MAX else f" dmax {r['delta_max']:g}")
    return (f"{r['variant'] + scale:<28} {r['precision']} {r['estimator']:<8}  {r['predicted_seconds']:10.3g} s  "
            f"{r['predicted_steps']:10.3g} steps"
            f"  {r['steps_per_s']:9.3g} steps/s  eps^2 s {r['eps2_seconds']:9.3g}  acc {r['acceptance']:.2f}"
            f"{'' if r['settled'] else '  not settled (drift x' + format(r['drift'], '.2f') + ')'}{fits}")


def main(a) -> None:
    started = time.perf_counter()
    if not a.eps < 1:
        raise UsageError(f"--eps must be below 1, got {a.eps:g}")
    if a.run and not a.out:
        raise UsageError("--run needs --out FILE for the run record")
    if a.out and not a.run:
        raise UsageError("--out applies to --run only")
    if a.out:
        check_writable(a.out)
    variants = [get_variant(v) for v in HASTINGS_VARIANTS] if a.variants is None else a.variants
    precisions = precision_list(a.precisions)
    scene = Scene.cell(a.g, a.ra)
    queue = get_queue(a.device)
    chains = a.chains or DEFAULT_CHAINS
    ref = reference(scene=scene, queue=queue, progress=False)
    pilot_s = DEFAULT_PILOT_SECONDS if a.pilot_seconds is None else a.pilot_seconds
    if not a.json:
        print(f"{scene.label()}: pilots of {pilot_s:g} device s, {chains} chains; predicted time to MCSE {a.eps:g}"
              + (f" within {a.budget:g} s" if a.budget else ""), flush=True)
    rows = plan(scene, a.eps, budget=a.budget, variants=variants, precisions=precisions, pilot_seconds=pilot_s,
                chains=chains, seed=a.seed, reference=ref, queue=queue, progress=None if not a.quiet else False,
                on_pilot=None if a.json else (lambda r: print("  pilot: " + _plan_line(r), flush=True)),
                estimator=a.estimator, step_scales=a.step_scales, delta_maxes=a.delta_maxes)
    if a.json:
        for r in rows:
            print(json.dumps(dict(r, rank=rows.index(r) + 1)), flush=True)
    else:
        print("ranked (settled pilots first, then by predicted seconds):")
        for k, r in enumerate(rows, 1):
            print(f"{k:2d}. " + _plan_line(r))
    choice = best(rows)
    if not a.run:
        return
    if choice is None:
        raise UsageError("no settled pilot fits the budget: nothing to run (try longer --pilot-seconds "
                         "or a larger --budget)")
    _run_best(a, choice, {v.name: v for v in variants}[choice["variant"]], scene, chains, ref, queue, started)


def _run_best(a, choice: dict, chosen, scene, chains: int, ref: dict, queue, started: float) -> None:
    """--run: the plan's best choice until its MCSE reaches --eps, and one line (or JSON) on it."""
    rec = run(chosen, steps=None, seconds=a.budget, target_mcse=a.eps, scene=scene, chains=chains, seed=a.seed + 1,
              precision=choice["precision"], reference=ref, queue=queue, progress=None if not a.quiet else False,
              estimator=choice["estimator"], step_scale=choice["step_scale"], delta_max=choice["delta_max"])
    save_run(a.out, rec)
    measured = float(rec["seconds"])
    keys = RECORD_KEYS[choice["estimator"]]
    line = dict(variant=choice["variant"], precision=choice["precision"], estimator=choice["estimator"], eps=a.eps,
                step_scale=choice["step_scale"], time_step=choice["time_step"], delta_max=choice["delta_max"],
                predicted_seconds=choice["predicted_seconds"], measured_seconds=measured,
                wall_seconds=time.perf_counter() - started,
                ratio=measured / choice["predicted_seconds"], stopped=str(rec["stopped"]),
                eps_mcse=float(rec[keys["eps_mcse"]]), eps_reference=float(rec[keys["eps"]]), steps=int(rec["steps"]),
                out=a.out)
    if a.json:
        print(json.dumps(dict(line, run=True)), flush=True)
    else:
        print(f"ran {choice['variant']} {choice['precision']} ({choice['estimator']} estimator, time step "
              f"{choice['time_step']:.3g} = x{choice['step_scale']:g}, delta_max {choice['delta_max']:g}): stopped by "
              f"{line['stopped']} "
              f"after {measured:.1f} s "
              f"(predicted {choice['predicted_seconds']:.3g} s, measured/predicted {line['ratio']:.2f}), "
              f"{line['steps']:.3g} steps, MCSE {line['eps_mcse']:.3g}, eps against the reference "
              f"{line['eps_reference']:.3g}; {line['wall_seconds']:.0f} s from the command's start -> {a.out}")
