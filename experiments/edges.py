"""Issue 6: chains and the path kernel at the edges of path space -- states within
delta = 1e-2 .. 1e-10 of the E1 cut, of normal incidence and of the hole rim.

    python experiments/edges.py [--per-delta 200]

Prints two markdown tables (docs/stability.md): the path kernel against the
float64 twin per edge kind, and chains started there (20 steps) per variant.
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from twin import EDGE_DELTAS, EDGE_KINDS, edge_states, twin_eval  # noqa: E402

from lrt_cl.core.buffers import prepare_states
from lrt_cl.core.errors import ChainsError
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.paths import evaluate_paths

CELLS = [(1.0, 0.25), (100.0, 0.25), (1e4, 0.025), (1e6, 1e-3)]
VARIANTS = ("full", "nodiv", "metropolis", "metropolis-T1", "nomala")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--per-delta", type=int, default=200)
    ap.add_argument("--steps", type=int, default=20)
    a = ap.parse_args()
    q = get_queue()
    print(f"device: {queue_info(q).label}; {a.per_delta} states per (kind, delta), deltas {EDGE_DELTAS}\n")
    print("| g | r_a | edge | f64 ln I max rel. err | f32: held valid | f32 ln I max rel. err |")
    print("|---|---|---|---|---|---|")
    pools = {}
    for g, ra in CELLS:
        sc = Scene.cell(g, ra)
        rng = np.random.default_rng(7)
        pool = []
        for kind in EDGE_KINDS:
            s, _ = edge_states(kind, EDGE_DELTAS, a.per_delta, ra, rng)
            pool.append(s)
            t = twin_eval(s, g, g, ra)
            k = evaluate_paths(q, sc, s, "f64")
            e64 = np.max(np.abs(k["log_i"] - t["log_i"]) / np.maximum(1, np.abs(t["log_i"])))
            held = prepare_states(s, np.float32).astype(np.float64)
            k32, t32 = evaluate_paths(q, sc, held, "f32"), twin_eval(held, g, g, ra)
            both = k32["valid"].astype(bool) & t32["valid"]
            e32 = np.max(np.abs(k32["log_i"][both] - t32["log_i"][both]) / np.maximum(1, np.abs(t32["log_i"][both])))
            print(f"| {g:g} | {ra:g} | {kind} | {e64:.1e} | {both.mean():.3f} | {e32:.1e} |", flush=True)
        pools[(g, ra)] = np.concatenate(pool)
    print(f"\n| precision | g | r_a | variant | refused at start | NaN proposals (rejected) | "
          f"states finite and valid after {a.steps} steps | acceptance |")
    print("|---|---|---|---|---|---|---|---|")
    for (g, ra), pool in pools.items():
        sc = Scene.cell(g, ra)
        for prec in ("f64", "f32"):
            held = prepare_states(pool, np.float32 if prec == "f32" else np.float64).astype(np.float64)
            held = held[evaluate_paths(q, sc, held, prec)["valid"].astype(bool)]
            for name in VARIANTS:
                refused = 0
                try:
                    build = StepBuild(get_variant(name), prec)
                    ens, _ = tuned_chains(q, sc, build, held, seed=5)
                except ChainsError as e:
                    refused = len(e.chains)
                    if refused > 0.01 * len(held):
                        print(f"| {prec} | {g:g} | {ra:g} | {name} | {refused} of {len(held)} | - | - | - |")
                        continue
                    ens, _ = tuned_chains(q, sc, build, np.delete(held, e.chains, axis=0), seed=5)
                ens.advance(a.steps)
                s = ens.states()
                ok = bool(np.all(np.isfinite(s))) and bool(evaluate_paths(q, sc, s, prec)["valid"].all())
                st = ens.statistics()
                print(f"| {prec} | {g:g} | {ra:g} | {name} | {refused} of {len(held)} | {st['nan_count']} of "
                      f"{a.steps * ens.n} | {'yes' if ok else 'NO'} | {st['acceptance']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
