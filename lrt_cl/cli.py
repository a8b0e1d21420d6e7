"""The command line: lrt-cl devices | reference | run | demo.

Every user error prints one line `lrt-cl: error: ...` and exits with code 2; an
internal error (a bug, a driver failure) prints a short message naming a file that
holds its traceback and exits with code 3.  Outputs are checked for writability
before any computation starts."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any

from .errors import UsageError
from .kernel_build import PRECISIONS
from .step_params import DELTA_MAX


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return v


def _count(text: str) -> int:
    v = _number(text)
    if v != int(v) or v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer: {text!r}")
    return int(v)


def _positive_number(text: str) -> float:
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive: {text!r}")
    return v


def _positive_numbers(text: str) -> list[float]:
    """A comma-separated list of positive numbers."""
    values = [_positive_number(t.strip()) for t in text.split(",") if t.strip()]
    if not values:
        raise argparse.ArgumentTypeError(f"give at least one number: {text!r}")
    return values


def _seed(text: str) -> int:
    from .checks import check_seed
    try:
        return check_seed(_number(text))
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _add_common(p, defaults: bool = True):
    """--device, --precision, --seed, --quiet; defaults=False leaves --precision and --seed
    None when not given (a resumed sweep checks what was given against its manifest)."""
    p.add_argument("--device", default=None, help="OpenCL device: P:D or a name substring (see `lrt-cl devices`)")
    p.add_argument("--precision", choices=PRECISIONS, default="f64" if defaults else None,
                   help="default: f64")
    p.add_argument("--seed", type=_seed, default=0 if defaults else None, help="default: 0")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_estimator(p):
    from .estimators import ESTIMATORS
    p.add_argument("--estimator", choices=ESTIMATORS, default=None,
                   help="the histogram the stop rule, plots and plans use: current (the preprint's: the chains' "
                        "states) or expected (Veach's expected values: each proposal weighted by its acceptance "
                        "probability); default: the variant's (lrt_cl.estimators); the record holds both")


#: the demo's budget: about ten minutes on the project's 2-core machine (README)
DEMO_SECONDS = 8.0


def build_parser() -> argparse.ArgumentParser:
    from .run_config import DEFAULT_CHAINS
    from .variants import VARIANT_NAMES
    ap = argparse.ArgumentParser(prog="lrt-cl", description="Langevin Monte Carlo ray tracing on OpenCL")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("devices", help="list OpenCL devices and what they support")
    p.add_argument("--check", action="store_true",
                   help="run every variant x precision x step layout on each device, each case in a child "
                        "process (a driver crash fails its case only), and print steps/s")
    p.add_argument("--recheck", action="store_true",
                   help="drop the cached width verdicts of every device (of --device only, where given) "
                        "before listing, so that each is probed again")
    p.add_argument("--device", default=None, help="check (or recheck) only this device (P:D or a name substring)")
    p.add_argument("--chains", type=_count, default=None, help="chains per case (default: a run's default)")

    p = sub.add_parser("reference", help="reference density: deterministic quadrature (default) or Monte Carlo")
    p.add_argument("--g", type=_number, required=True, help="glossiness of both mirrors")
    p.add_argument("--ra", type=_number, required=True, help="hole radius")
    p.add_argument("--method", choices=("quadrature", "mc"), default="quadrature",
                   help="quadrature (error by node doubling, default) or mc (independent importance sampling)")
    p.add_argument("--eps", type=_number, default=None,
                   help="error target: the quadrature's (default 1e-10), or mc grown until its eps_est is at most this")
    p.add_argument("--samples", type=_count, default=None, help="mc: samples (default 1e8)")
    p.add_argument("--batches", type=_count, default=None, help="mc: independent batches for its error (default 32)")
    p.add_argument("--out", required=True)
    p.add_argument("--no-cache", action="store_true")
    _add_common(p)

    p = sub.add_parser("run", help="run the chains of one variant in one scene")
    p.add_argument("--variant", required=True, type=_variant, metavar="NAME",
                   help="one of: " + ", ".join(VARIANT_NAMES))
    p.add_argument("--g", type=_number, required=True)
    p.add_argument("--ra", type=_number, required=True)
    p.add_argument("--steps", type=_count, default=None,
                   help="total chain-steps (rounded up to a multiple of --chains)")
    p.add_argument("--seconds", type=_positive_number, default=None,
                   help="device seconds of stepping (instead of, or as well as, --steps: whichever ends first)")
    p.add_argument("--target-mcse", type=_positive_number, default=None, metavar="E",
                   help="stop when the reference-free error estimate (MCSE) reaches E, checked at the "
                        "record points (with --steps/--seconds: whichever ends first)")
    p.add_argument("--chains", type=_count, default=None)
    p.add_argument("--reference", default=None, help="reference npz (default: computed and cached)")
    p.add_argument("--start", default="exact", metavar="exact|preprint|FILE.npz",
                   help="exact (SIR draws of the target, default), preprint (ray-traced allowed paths, needs "
                        "burn-in) or a states file of --save-states (its chain count is the run's)")
    p.add_argument("--save-states", default=None, metavar="FILE.npz",
                   help="write the chains' final states there, to start another run from them")
    p.add_argument("--dt", type=_number, default=None, help="fixed dt of fixed-dt variants (overrides the pilot)")
    p.add_argument("--dt-max", type=_number, default=None, help="dt_max of adaptive-dt variants")
    _add_estimator(p)
    p.add_argument("--kappa", type=_number, default=None,
                   help="drift bound of adaptive-dt variants (default 1: method.md 8)")
    p.add_argument("--out", required=True)
    _add_common(p)

    p = sub.add_parser("sweep", help="grid cells x variants into a resumable results directory")
    p.add_argument("--g", default=None, help="comma-separated glossiness values (default: 100,1e4)")
    p.add_argument("--ra", default=None, help="comma-separated hole radii (default: 0.25,0.025)")
    p.add_argument("--variants", type=_variants, default=None, help="comma-separated (default: all nine)")
    p.add_argument("--steps", type=_count, default=None, help="chain-steps per run")
    p.add_argument("--seconds", type=_positive_number, default=None,
                   help="device seconds per run (instead of, or as well as, --steps: whichever ends first)")
    p.add_argument("--target-mcse", type=_positive_number, default=None, metavar="E",
                   help="end each run when its MCSE estimate reaches E (with --steps/--seconds: whichever "
                        "ends first)")
    p.add_argument("--chains", type=_count, default=None, help=f"default: {DEFAULT_CHAINS}")
    _add_reference_choice(p, "--reference-samples")
    _add_estimator(p)
    p.add_argument("--checkpoint-interval", type=_number, default=30.0, help="seconds between checkpoints")
    p.add_argument("--out", default=None)
    p.add_argument("--resume", default=None, metavar="DIR", help="continue the sweep in DIR")
    p.add_argument("--dask", default=None, metavar="SCHEDULER", help="run on a Dask cluster (optional extra)")
    _add_common(p, defaults=False)

    p = sub.add_parser("plot", help="figures 2-6 and summary.md of a results directory")
    p.add_argument("dir")

    p = sub.add_parser("bench", help="chain-steps per second of every variant, with the device's peak")
    p.add_argument("--variants", type=_variants, default=",".join(VARIANT_NAMES))
    p.add_argument("--precisions", default="f64,f32")
    p.add_argument("--device", action="append", default=None,
                   help="device spec (repeatable), or 'all' for every device; default: the default device")
    p.add_argument("--chains", type=_count, default=DEFAULT_CHAINS)
    p.add_argument("--steps", type=_count, default=10,
                   help="steps per timed repeat (at least; more where a repeat would last under 50 ms)")
    p.add_argument("--repeats", type=_count, default=5)
    p.add_argument("--g", type=_number, default=100.0)
    p.add_argument("--ra", type=_number, default=0.25)
    p.add_argument("--no-numpy", action="store_true", help="skip the numpy peer")
    p.add_argument("--no-jax", action="store_true",
                   help="skip the JAX peer (timed where jax is installed: pip install 'lrt_cl[peers]')")
    p.add_argument("--reference", action="store_true",
                   help="also time the references: Monte Carlo samples/s binned on the device and on the host, "
                        "and the quadrature's seconds (with --variants '' alone)")
    p.add_argument("--layouts", default="auto",
                   help="step layouts to time: auto (the default layout), fused (one kernel), "
                        "split (propose/tally/compact/stencil/accept), walk (many steps per launch; variants "
                        "without the divergence term), gpu (the default layout at one chain per work-item), "
                        "comma-separated")
    p.add_argument("--time-to-eps", type=_positive_number, default=None, metavar="E",
                   help="also predict each Hastings variant's device seconds to eps = E from a pilot run "
                        "(MCSE-based eps^2 * seconds, lrt_cl.planner; e.g. 1e-3)")
    p.add_argument("--pilot-seconds", type=_positive_number, default=None,
                   help="device seconds of each --time-to-eps pilot (default 5)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")

    p = sub.add_parser("plan", help="pilot every variant and predict the time to an error eps; --run the best")
    p.add_argument("--g", type=_number, required=True)
    p.add_argument("--ra", type=_number, required=True)
    p.add_argument("--eps", type=_positive_number, required=True, help="the error to reach (the MCSE estimate)")
    p.add_argument("--budget", type=_positive_number, default=None, metavar="SECONDS",
                   help="device seconds available: rows that do not fit are marked, --run stops there")
    p.add_argument("--variants", type=_variants, default=None,
                   help="comma-separated (default: the seven Hastings variants)")
    p.add_argument("--precisions", default="f64,f32",
                   help="f32 is piloted only where its divergence term is known to be right")
    p.add_argument("--pilot-seconds", type=_positive_number, default=None, help="device seconds per pilot (default 5)")
    p.add_argument("--chains", type=_count, default=None, help=f"default: {DEFAULT_CHAINS}")
    p.add_argument("--step-scales", type=_positive_numbers, default=[1.0], metavar="X,Y,...",
                   help="pilot each variant at these multiples of its time step (dt, or dt_max where dt adapts; "
                        "default 1: the variant's tuned or default step); --run takes the best")
    p.add_argument("--delta-maxes", type=_positive_numbers, default=[DELTA_MAX], metavar="X,Y,...",
                   help="pilot the variants with a preconditioner at each of these delta_max (M = G^T G + "
                        "I / delta_max^2; default: method.md's 0.5); --run takes the best")
    _add_estimator(p)
    p.add_argument("--run", action="store_true", help="run the best settled choice until its MCSE reaches --eps")
    p.add_argument("--out", default=None, help="with --run: the run record (npz)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--device", default=None, help="OpenCL device: P:D or a name substring (see `lrt-cl devices`)")
    p.add_argument("--seed", type=_seed, default=0, help="default: 0")
    p.add_argument("--quiet", action="store_true", help="no progress bar")

    p = sub.add_parser("demo", help="the demo: a ten-minute sweep of the 2x2 grid x nine variants, then its figures")
    p.add_argument("--out", default="results/demo")
    _add_reference_choice(p, "--samples")
    p.add_argument("--seconds", type=_positive_number, default=DEMO_SECONDS, help="device seconds per run")
    p.add_argument("--steps", type=_count, default=None, help="chain-steps per run (instead of --seconds)")
    p.add_argument("--chains", type=_count, default=DEFAULT_CHAINS)
    _add_common(p)
    return ap


def _add_reference_choice(p, samples_flag: str) -> None:
    """The reference options of sweep and demo: the method, and its error target or samples."""
    p.add_argument("--reference-method", choices=("quadrature", "mc"), default=None,
                   help="the references: quadrature (the default) or mc (independent importance sampling; "
                        f"the default when {samples_flag} is given)")
    p.add_argument(samples_flag, type=_count, default=None, dest=samples_flag.lstrip("-").replace("-", "_"),
                   help="mc: reference samples per cell (default 2e7)")
    p.add_argument("--reference-eps", type=_number, default=None,
                   help="the quadrature's error target (default 1e-10), or mc grown until its eps_est is at most this")


def cmd_reference(a) -> None:
    from .reference import describe_reference, reference, save_reference
    from .results_io import check_writable
    from .scene import Scene
    check_writable(a.out)
    scene = Scene.cell(a.g, a.ra)
    mc = {}
    if a.method == "quadrature":
        given = [flag for flag, v in (("--samples", a.samples), ("--batches", a.batches)) if v is not None]
        if a.precision != "f64":
            given.append("--precision")
        if given:
            raise UsageError(f"{', '.join(given)} apply to --method mc only (the quadrature is float64)")
    else:
        mc = dict(precision=a.precision, seed=a.seed)
        if a.batches is not None:
            mc["batches"] = a.batches
    ref = reference(scene=scene, method=a.method, eps=a.eps, samples=a.samples, device=a.device,
                    cache=not a.no_cache, progress=None if not a.quiet else False, **mc)
    save_reference(a.out, ref)
    print(f"{scene.label()}: reference: {describe_reference(ref)} -> {a.out}")


def cmd_run(a) -> None:
    from .device import get_queue
    from .reference import describe_reference, load_reference, reference
    from .results_io import check_writable
    from .run import RunSession, save_run
    from .run_config import DEFAULT_CHAINS, RunSpec, check_time_step_options
    from .scene import Scene
    from .start import resolve_start, save_states
    from .step_params import KAPPA
    check_time_step_options(a.variant, dt=a.dt, dt_max=a.dt_max, kappa=a.kappa)
    if a.steps is None and a.seconds is None and a.target_mcse is None:
        raise UsageError("give --steps N, --seconds S or --target-mcse E (any of them: whichever ends first)")
    check_writable(a.out)
    if a.save_states:
        check_writable(a.save_states)
    _, given, _ = resolve_start(a.start)     # a bad start file is refused before any work
    scene = Scene.cell(a.g, a.ra)
    queue = get_queue(a.device)             # an unknown device is refused before any note or work
    chains = a.chains or (DEFAULT_CHAINS if given is None else len(given))
    if a.steps is not None and a.steps % chains:
        print(f"lrt-cl: note: --steps {a.steps} is not a multiple of {chains} chains; running "
              f"{-(-a.steps // chains) * chains} steps ({-(-a.steps // chains)} per chain)", file=sys.stderr)
    if a.reference:
        ref = load_reference(a.reference)
        print(f"lrt-cl: reference {a.reference}: {describe_reference(ref)}", file=sys.stderr)
    else:
        ref = reference(scene=scene, queue=queue, progress=None if not a.quiet else False)
        print(f"lrt-cl: no --reference given: using the quadrature reference of {scene.label()} "
              f"({describe_reference(ref)}; computed once, cached)", file=sys.stderr)
    spec = RunSpec(a.variant, scene, a.steps, seconds=a.seconds, target_mcse=a.target_mcse, chains=chains,
                   seed=a.seed, precision=a.precision, start=a.start, dt=a.dt, dt_max=a.dt_max,
                   kappa=KAPPA if a.kappa is None else a.kappa, estimator=a.estimator)
    session = RunSession.new(spec, reference=ref, queue=queue)
    session.advance(progress=None if not a.quiet else False)
    rec = session.record()
    save_run(a.out, rec)
    if a.save_states:
        save_states(a.save_states, session.ens.states(), session.state_source())
    print(f"{a.variant.name} g={a.g:g} ra={a.ra:g}: {int(rec['steps']):.3g} steps in {float(rec['seconds']):.1f} s "
          f"({float(rec['steps_per_s']):.3g} steps/s), acceptance {float(rec['acceptance']):.3f}, "
          f"eps {float(rec['eps']):.3g}, mcse estimate {float(rec['eps_mcse']):.3g} (expected values: eps "
          f"{float(rec['eps_expected']):.3g}, mcse {float(rec['eps_mcse_expected']):.3g}; the run's estimator: "
          f"{rec['estimator']}), stopped by "
          f"{rec['stopped']} -> {a.out}" + (f", states -> {a.save_states}" if a.save_states else ""))


def _variant(text: str):
    """--variant: a variant's name or number, resolved here once."""
    from .variants import get_variant
    try:
        return get_variant(text.strip())
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _variants(text: str) -> list:
    """--variants: comma-separated names or numbers ('' is none)."""
    return [_variant(v) for v in text.split(",") if v.strip()]


def _log(message: str) -> None:
    print(message, flush=True)


def _floats(name, text):
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--{name} must be comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"--{name} must be comma-separated finite numbers, got {text!r}")
    return vals


def cmd_sweep(a) -> None:
    from .sweeper import resume, sweep
    quiet = a.quiet
    log = _log
    variants = None if a.variants is None else [v.name for v in a.variants]     # the manifest's names
    g = None if a.g is None else _floats("g", a.g)
    ra = None if a.ra is None else _floats("ra", a.ra)
    # what was given on the command line, under the manifest's names (None: not given)
    given = dict(g=g, ra=ra, variants=variants, steps=a.steps, seconds=a.seconds, target_mcse=a.target_mcse,
                 chains=a.chains,
                 reference_method=a.reference_method, reference_samples=a.reference_samples,
                 reference_eps=a.reference_eps, precision=a.precision, seed=a.seed, estimator=a.estimator)
    if a.resume:
        if a.out:
            raise UsageError("--resume DIR writes into DIR; do not combine it with --out")
        resume(a.resume, device=a.device, dask=a.dask, quiet=quiet, checkpoint_interval=a.checkpoint_interval,
               log=log, expect=given)
        out = a.resume
    else:
        if not a.out or not (a.steps or a.seconds or a.target_mcse):
            raise UsageError("a new sweep needs --steps N, --seconds S or --target-mcse E, and --out DIR "
                             "(or --resume DIR)")
        # what was not given takes sweep()'s defaults; steps stays None with --seconds alone
        chosen = {k: v for k, v in given.items() if v is not None and k != "steps"}
        sweep(a.out, steps=a.steps, **chosen, checkpoint_interval=a.checkpoint_interval, device=a.device,
              dask=a.dask, quiet=quiet, log=log)
        out = a.out
    print(f"results: {out} (plot them with: lrt-cl plot {out})")


def cmd_plot(a) -> None:
    from .plotting import plot_results
    for p in plot_results(a.dir):
        print(p)


def cmd_bench(a) -> None:
    from .bench import run_bench
    variants = a.variants
    precisions = [p.strip() for p in a.precisions.split(",") if p.strip()]
    for p in precisions:
        if p not in PRECISIONS:
            raise UsageError(f"unknown precision {p!r}; use f64 and/or f32")
    devices = "all" if a.device and "all" in a.device else a.device

    def emit(r):
        if a.json:
            print(json.dumps(r), flush=True)
        elif r.get("peer") == "jax":
            if "skipped" in r:
                print(f"jax peer: not timed ({r['skipped']})", flush=True)
            else:
                ratio = "" if r["ratio"] is None else f"  lrt_cl {r['ratio']:.2f}x"
                print(f"jax peer ({r['variant']}, {r['precision']}): {r['steps_per_s']:.3g} steps/s "
                      f"[{r['min']:.3g}, {r['max']:.3g}]{ratio}", flush=True)
        elif r.get("peer"):
            print(f"numpy peer (metropolis, f64): {r['steps_per_s']:.3g} steps/s "
                  f"[{r['min']:.3g}, {r['max']:.3g}]", flush=True)
        elif r.get("reference") == "mc":
            print(f"{r['device'][-40:]:<40} {r['precision']} reference mc, binned on the {r['binning']:<6} "
                  f"{r['samples_per_s']:10.3g} samples/s [{r['min']:.3g}, {r['max']:.3g}]", flush=True)
        elif r.get("reference") == "quadrature":
            print(f"{r['device'][-40:]:<40} f64 reference quadrature: {r['seconds']:.2f} s to eps_est "
                  f"{r['eps_est']:.2g} ({r['nodes']:.3g} nodes, {r['nodes_per_s']:.3g}/s)", flush=True)
        elif "time_to_eps" in r:
            print(f"{r['device'][-40:]:<40} {r['precision']} {r['variant']:<14} time to eps {r['eps']:g}: "
                  f"{r['predicted_seconds']:10.3g} s ({r['predicted_steps']:.3g} steps; eps^2 s "
                  f"{r['eps2_seconds']:.3g} from a {r['pilot_seconds']:.1f} s pilot"
                  f"{'' if r['settled'] else ', not settled'})", flush=True)
        else:
            layout = r['layout'] + (f"/{r['width']}" if r['layout'] != "fused" else "")
            print(f"{r['device'][-40:]:<40} {r['precision']} {r['variant']:<14} {layout:<8} "
                  f"{r['steps_per_s']:10.3g} steps/s "
                  f"[{r['min']:.3g}, {r['max']:.3g}]  {r['gflops']:6.2f} GFLOP/s of {r['peak_gflops']:.1f} peak"
                  f"  acc {r['acceptance']:.3f}  invalid {r['invalid_rate']:.3f}"
                  + (f"  steal {100 * r['steal']:.0f}%" if r.get("steal") is not None else ""), flush=True)
    if a.pilot_seconds is not None and a.time_to_eps is None:
        raise UsageError("--pilot-seconds applies to --time-to-eps only")
    run_bench(variants, precisions, devices, chains=a.chains, steps=a.steps, repeats=a.repeats, g=a.g, ra=a.ra,
              numpy_peer=not a.no_numpy, layouts=[x.strip() for x in a.layouts.split(",") if x.strip()], emit=emit,
              references=a.reference, time_to_eps=a.time_to_eps, pilot_seconds=a.pilot_seconds,
              jax_peer=not a.no_jax)


def _plan_line(r) -> str:
    fits = "" if r["fits"] is None else ("  fits" if r["fits"] else "  over budget")
    scale = ("" if r.get("step_scale", 1.0) == 1 else f" x{r['step_scale']:g}") + (
        "" if r.get("delta_max", DELTA_MAX) == DELTA_MAX else f" dmax {r['delta_max']:g}")
    return (f"{r['variant'] + scale:<28} {r['precision']} {r['estimator']:<8}  {r['predicted_seconds']:10.3g} s  "
            f"{r['predicted_steps']:10.3g} steps"
            f"  {r['steps_per_s']:9.3g} steps/s  eps^2 s {r['eps2_seconds']:9.3g}  acc {r['acceptance']:.2f}"
            f"{'' if r['settled'] else '  not settled (drift x' + format(r['drift'], '.2f') + ')'}{fits}")


def cmd_plan(a) -> None:
    from .device import get_queue
    from .estimators import RECORD_KEYS
    from .planner import DEFAULT_PILOT_SECONDS, best, plan
    from .reference import reference
    from .results_io import check_writable
    from .run import run, save_run
    from .run_config import DEFAULT_CHAINS
    from .scene import Scene
    from .variants import HASTINGS_VARIANTS, get_variant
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
    precisions = [p.strip() for p in a.precisions.split(",") if p.strip()]
    for p in precisions:
        if p not in PRECISIONS:
            raise UsageError(f"unknown precision {p!r}; use f64 and/or f32")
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
    chosen = {v.name: v for v in variants}[choice["variant"]]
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


def cmd_demo(a) -> None:
    """A sweep of the 2x2 grid and all nine variants at a budget that takes
    about ten minutes on a 2-core CPU, then the figures."""
    from .plotting import plot_references, plot_results
    from .sweeper import cell_name, load_results, resume, sweep
    log = _log
    budget: dict[str, Any] = dict(steps=None, seconds=a.seconds) if a.steps is None else dict(steps=a.steps,
                                                                                             seconds=None)
    if os.path.isfile(os.path.join(a.out, "manifest.json")):
        log(f"{a.out} holds a demo sweep: resuming it (finished runs are kept)")
        resume(a.out, device=a.device, quiet=a.quiet, log=log,
               expect=dict(budget, reference_method=a.reference_method, reference_samples=a.samples,
                           reference_eps=a.reference_eps, chains=a.chains, seed=a.seed, precision=a.precision))
    else:
        # the preprint's reproduction: its estimator, the current states' histogram, named (the runs hold both)
        sweep(a.out, **budget, chains=a.chains, seed=a.seed, precision=a.precision,
              reference_method=a.reference_method, reference_samples=a.samples, reference_eps=a.reference_eps,
              estimator="current", device=a.device, quiet=a.quiet, log=log)
    paths = plot_results(a.out)
    res = load_results(a.out)
    refs = {}
    for g in res["manifest"]["params"]["g"]:
        for ra in res["manifest"]["params"]["ra"]:
            refs[(g, ra)] = res["references"][cell_name(g, ra)]
    ref_fig = os.path.join(a.out, "references.png")
    plot_references(refs, ref_fig)
    print("figures and summary:")
    for p in [ref_fig] + paths:
        print("  " + p)


def cmd_devices(a) -> int:
    from .device import device_table, find_device, list_devices
    if a.recheck:
        from .widths import cache_file, forget
        named = None if a.device is None else find_device(a.device)
        for info, dev in list_devices():
            if named is None or dev.int_ptr == named.int_ptr:
                print(f"{info.spec} ({info.label}): {forget(dev)} cached width verdicts dropped from {cache_file()}")
    print(device_table())
    if not a.check:
        if (a.device and not a.recheck) or a.chains:
            raise UsageError("--device goes with --check or --recheck, --chains with --check")
        return 0
    from .device_check import check_case
    from .run_config import DEFAULT_CHAINS
    from .variants import VARIANT_NAMES
    chains = a.chains or DEFAULT_CHAINS
    named = None if a.device is None else find_device(a.device)
    devices = [i for i, d in list_devices() if named is None or d.int_ptr == named.int_ptr]
    print(f"\n{'device':6s} {'variant':14s} {'prec':4s} {'result':8s} {'case':>7s}  steps/s by layout "
          f"({chains} chains; case: the child's wall time, kernel builds included)")
    failed = 0
    for info in devices:
        for prec in PRECISIONS if info.fp64 else ("f32",):
            for name in VARIANT_NAMES:
                r = check_case(info.spec, name, prec, chains)
                rates = "  ".join(f"{row['layout']}" + (f" (width {row['width']})" if row.get("width", 1) > 1 else "")
                                  + f" {row['steps_per_s']:.3g}" for row in r["rows"])
                print(f"{info.spec:6s} {name:14s} {prec:4s} {'runs' if r['ok'] else 'FAILS':8s} "
                      f"{r.get('seconds', float('nan')):5.1f} s  {rates}"
                      + (f"  ({r['reason']})" if r["reason"] else ""), flush=True)
                failed += not r["ok"]
    if failed:
        print(f"lrt-cl: {failed} cases failed", file=sys.stderr)
        return 1
    return 0


COMMANDS = {"devices": cmd_devices, "reference": cmd_reference, "run": cmd_run, "sweep": cmd_sweep,
            "plot": cmd_plot, "bench": cmd_bench, "plan": cmd_plan, "demo": cmd_demo}


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from .errors import DeviceError, UsageError
    try:
        rc = COMMANDS[a.command](a)
    except UsageError as e:      # the user's input (a device choice included)
        print(f"lrt-cl: error: {e}", file=sys.stderr)
        return 2
    except DeviceError as e:     # no device, a driver or compiler failure: not the user's input
        print(f"lrt-cl: device failure: {e}", file=sys.stderr)
        return 3
    except OSError as e:         # a path of the user's that cannot be read or written
        print(f"lrt-cl: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lrt-cl: interrupted", file=sys.stderr)
        return 130
    except Exception as e:       # a bug, or a driver failure: not the user's input
        path = _write_traceback(argv)
        print(f"lrt-cl: internal error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}\n"
              f"lrt-cl: the traceback is in {path}; please report it", file=sys.stderr)
        return 3
    return rc or 0


def _write_traceback(argv) -> str:
    import tempfile
    import traceback
    fd, path = tempfile.mkstemp(prefix=time.strftime("lrt-cl-error-%Y%m%d-%H%M%S-"), suffix=".txt")
    with os.fdopen(fd, "w") as f:
        f.write("lrt-cl " + " ".join(sys.argv[1:] if argv is None else argv) + "\n\n")
        traceback.print_exc(file=f)
    return path


if __name__ == "__main__":
    sys.exit(main())
