"""The argument parser of every command (no command's code is imported to build it)."""
from __future__ import annotations

import argparse

from lrt_cl.cli.arguments import (
    add_common,
    add_estimator,
    add_reference_choice,
    count,
    number,
    positive_number,
    positive_numbers,
    seed,
    variant,
    variants,
)
from lrt_cl.core.step_params import DELTA_MAX
from lrt_cl.core.variants import VARIANT_NAMES
from lrt_cl.mcmc.run import CHECKPOINT_INTERVAL_S
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
from lrt_cl.references.methods import METHODS
from lrt_cl.references.monte_carlo import DEFAULT_SAMPLES

#: the demo's budget: about ten minutes on the project's 2-core machine (README)
DEMO_SECONDS = 8.0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="lrt-cl", description="Langevin Monte Carlo ray tracing on OpenCL")
    sub = ap.add_subparsers(dest="command", required=True)
    for add in (_devices, _reference, _run, _sweep, _plot, _bench, _plan, _demo):
        add(sub)
    return ap


def _devices(sub) -> None:
    p = sub.add_parser("devices", help="list OpenCL devices and what they support")
    p.add_argument("--check", action="store_true",
                   help="run every variant x precision x step layout on each device, each case in a child "
                        "process (a driver crash fails its case only), and print steps/s")
    p.add_argument("--recheck", action="store_true",
                   help="drop the cached width verdicts of every device (of --device only, where given) "
                        "before listing, so that each is probed again")
    p.add_argument("--device", default=None, help="check (or recheck) only this device (P:D or a name substring)")
    p.add_argument("--chains", type=count, default=None, help="chains per case (default: a run's default)")


def _reference(sub) -> None:
    p = sub.add_parser("reference", help="reference density: deterministic quadrature (default) or Monte Carlo")
    p.add_argument("--g", type=number, required=True, help="glossiness of both mirrors")
    p.add_argument("--ra", type=number, required=True, help="hole radius")
    p.add_argument("--method", choices=METHODS, default=METHODS[0],
                   help="quadrature (error by node doubling, default) or mc (independent importance sampling)")
    p.add_argument("--eps", type=number, default=None,
                   help="error target: the quadrature's (default 1e-10), or mc grown until its eps_est is at most this")
    p.add_argument("--samples", type=count, default=None, help=f"mc: samples (default {DEFAULT_SAMPLES:g})")
    p.add_argument("--batches", type=count, default=None, help="mc: independent batches for its error (default 32)")
    p.add_argument("--out", required=True)
    p.add_argument("--no-cache", action="store_true")
    add_common(p)


def _run(sub) -> None:
    p = sub.add_parser("run", help="run the chains of one variant in one scene")
    p.add_argument("--variant", required=True, type=variant, metavar="NAME",
                   help="one of: " + ", ".join(VARIANT_NAMES))
    p.add_argument("--g", type=number, required=True)
    p.add_argument("--ra", type=number, required=True)
    p.add_argument("--steps", type=count, default=None,
                   help="total chain-steps (rounded up to a multiple of --chains)")
    p.add_argument("--seconds", type=positive_number, default=None,
                   help="device seconds of stepping (instead of, or as well as, --steps: whichever ends first)")
    p.add_argument("--target-mcse", type=positive_number, default=None, metavar="E",
                   help="stop when the reference-free error estimate (MCSE) reaches E, checked at the "
                        "record points (with --steps/--seconds: whichever ends first)")
    p.add_argument("--chains", type=count, default=None)
    p.add_argument("--reference", default=None, help="reference npz (default: computed and cached)")
    p.add_argument("--start", default="exact", metavar="exact|preprint|FILE.npz",
                   help="exact (SIR draws of the target, default), preprint (ray-traced allowed paths, needs "
                        "burn-in) or a states file of --save-states (its chain count is the run's)")
    p.add_argument("--save-states", default=None, metavar="FILE.npz",
                   help="write the chains' final states there, to start another run from them")
    p.add_argument("--dt", type=number, default=None, help="fixed dt of fixed-dt variants (overrides the pilot)")
    p.add_argument("--dt-max", type=number, default=None, help="dt_max of adaptive-dt variants")
    add_estimator(p)
    p.add_argument("--kappa", type=number, default=None,
                   help="drift bound of adaptive-dt variants (default 1: method.md 8)")
    p.add_argument("--out", required=True)
    add_common(p)


def _sweep(sub) -> None:
    p = sub.add_parser("sweep", help="grid cells x variants into a resumable results directory")
    p.add_argument("--g", default=None, help="comma-separated glossiness values (default: 100,1e4)")
    p.add_argument("--ra", default=None, help="comma-separated hole radii (default: 0.25,0.025)")
    p.add_argument("--variants", type=variants, default=None, help="comma-separated (default: all nine)")
    p.add_argument("--steps", type=count, default=None, help="chain-steps per run")
    p.add_argument("--seconds", type=positive_number, default=None,
                   help="device seconds per run (instead of, or as well as, --steps: whichever ends first)")
    p.add_argument("--target-mcse", type=positive_number, default=None, metavar="E",
                   help="end each run when its MCSE estimate reaches E (with --steps/--seconds: whichever "
                        "ends first)")
    p.add_argument("--chains", type=count, default=None, help=f"default: {DEFAULT_CHAINS}")
    add_reference_choice(p, "--reference-samples")
    add_estimator(p)
    p.add_argument("--checkpoint-interval", type=number, default=CHECKPOINT_INTERVAL_S,
                   help="seconds between checkpoints")
    p.add_argument("--out", default=None)
    p.add_argument("--resume", default=None, metavar="DIR", help="continue the sweep in DIR")
    p.add_argument("--dask", default=None, metavar="SCHEDULER", help="run on a Dask cluster (optional extra)")
    add_common(p, defaults=False)


def _plot(sub) -> None:
    p = sub.add_parser("plot", help="figures 2-6 and summary.md of a results directory")
    p.add_argument("dir")


def _bench(sub) -> None:
    p = sub.add_parser("bench", help="chain-steps per second of every variant, with the device's peak")
    p.add_argument("--variants", type=variants, default=",".join(VARIANT_NAMES))
    p.add_argument("--precisions", default="f64,f32")
    p.add_argument("--device", action="append", default=None,
                   help="device spec (repeatable), or 'all' for every device; default: the default device")
    p.add_argument("--chains", type=count, default=DEFAULT_CHAINS)
    p.add_argument("--steps", type=count, default=10,
                   help="steps per timed repeat (at least; more where a repeat would last under 50 ms)")
    p.add_argument("--repeats", type=count, default=5)
    p.add_argument("--g", type=number, default=100.0)
    p.add_argument("--ra", type=number, default=0.25)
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
    p.add_argument("--time-to-eps", type=positive_number, default=None, metavar="E",
                   help="also predict each Hastings variant's device seconds to eps = E from a pilot run "
                        "(MCSE-based eps^2 * seconds, lrt_cl.study.planner; e.g. 1e-3)")
    p.add_argument("--pilot-seconds", type=positive_number, default=None,
                   help="device seconds of each --time-to-eps pilot (default 5)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")


def _plan(sub) -> None:
    p = sub.add_parser("plan", help="pilot every variant and predict the time to an error eps; --run the best")
    p.add_argument("--g", type=number, required=True)
    p.add_argument("--ra", type=number, required=True)
    p.add_argument("--eps", type=positive_number, required=True, help="the error to reach (the MCSE estimate)")
    p.add_argument("--budget", type=positive_number, default=None, metavar="SECONDS",
                   help="device seconds available: rows that do not fit are marked, --run stops there")
    p.add_argument("--variants", type=variants, default=None,
                   help="comma-separated (default: the seven Hastings variants)")
    p.add_argument("--precisions", default="f64,f32",
                   help="f32 is piloted only where its divergence term is known to be right")
    p.add_argument("--pilot-seconds", type=positive_number, default=None, help="device seconds per pilot (default 5)")
    p.add_argument("--chains", type=count, default=None, help=f"default: {DEFAULT_CHAINS}")
    p.add_argument("--step-scales", type=positive_numbers, default=[1.0], metavar="X,Y,...",
                   help="pilot each variant at these multiples of its time step (dt, or dt_max where dt adapts; "
                        "default 1: the variant's tuned or default step); --run takes the best")
    p.add_argument("--delta-maxes", type=positive_numbers, default=[DELTA_MAX], metavar="X,Y,...",
                   help="pilot the variants with a preconditioner at each of these delta_max (M = G^T G + "
                        "I / delta_max^2; default: method.md's 0.5); --run takes the best")
    add_estimator(p)
    p.add_argument("--run", action="store_true", help="run the best settled choice until its MCSE reaches --eps")
    p.add_argument("--out", default=None, help="with --run: the run record (npz)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--device", default=None, help="OpenCL device: P:D or a name substring (see `lrt-cl devices`)")
    p.add_argument("--seed", type=seed, default=0, help="default: 0")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _demo(sub) -> None:
    p = sub.add_parser("demo", help="the demo: a ten-minute sweep of the 2x2 grid x nine variants, then its figures")
    p.add_argument("--out", default="results/demo")
    add_reference_choice(p, "--samples")
    p.add_argument("--seconds", type=positive_number, default=DEMO_SECONDS, help="device seconds per run")
    p.add_argument("--steps", type=count, default=None, help="chain-steps per run (instead of --seconds)")
    p.add_argument("--chains", type=count, default=DEFAULT_CHAINS)
    add_common(p)
