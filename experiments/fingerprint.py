"""A fingerprint of the chains, their caches and the probes, for a refactor that must
not change a bit: every variant x precision x layout (fused, split at widths 16 and 8,
walk) on two cells, 128 chains from exact_start, 12 steps; and on each cell the
quadrature reference, a Monte Carlo reference of a few blocks in each precision, a
pilot's tuned time step (tune_time_step) of a MALA and a random-walk variant, and one
plan row at a tiny size (its fields that no clock decides: the pilot's steps and the
costs follow the seconds it ran).  Run it on the code before and after (a git worktree
of the old commit, with PYTHONPATH pointing into it) on one pinned device
(PYOPENCL_CTX=P:D) and compare the two files.

    PYOPENCL_CTX=0:0 PYTHONPATH=$PWD python experiments/fingerprint.py OUT.npz [--precisions f64]
    python experiments/fingerprint.py --compare BEFORE.npz AFTER.npz

A float32 step that takes its divergence term in float64 has no fused layout: skipped there.
"""
import argparse

import numpy as np

CELLS = ((100.0, 0.25), (1e4, 0.025))
CHAINS, STEPS = 128, 12


def fingerprint(path, precisions=("f64", "f32")):
    import dataclasses

    import pyopencl as cl

    from lrt_cl.core.scene import Scene
    from lrt_cl.core.step_params import StepParams
    from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
    from lrt_cl.mcmc.start import exact_start
    from lrt_cl.programs.chains import Chains
    from lrt_cl.programs.layout import Layout
    # the context held beside its queue: Intel's runtime frees a context the host drops
    context = cl.create_some_context(interactive=False)
    queue = cl.CommandQueue(context)
    out = {}
    for cell in CELLS:
        sc = Scene.cell(*cell)
        states, _ = exact_start(queue, sc, CHAINS, seed=9)
        for name in VARIANT_NAMES:
            v = get_variant(name)
            for prec in precisions:
                params = StepParams.defaults(sc, prec, 0.5, dt_fixed=0.01 if v.precond else 1e-4,
                                             dt_max=0.3 if v.precond else 1e-4, kappa=1.0)
                key = f"{cell}-{name}-{prec}"
                for lay, width in (("fused", None), ("split", 16), ("split", 8), ("walk", None)):
                    layout = Layout.named(lay)
                    if width:
                        layout = dataclasses.replace(layout, width=width)
                    build = StepBuild(v, prec)
                    if lay == "fused" and getattr(build, "div_in_f64", False):
                        continue
                    ens = Chains(queue, sc, build, CHAINS, 5, params, layout=layout)
                    ens.set_states(states)
                    k = f"{key}-{lay}{width or ''}"
                    out[k + "-init"] = ens.state.get()
                    ens.advance(STEPS)
                    for field in ("state", "counters", "stats", "bins"):
                        out[f"{k}-{field}"] = getattr(ens, field).get()
                    out[k + "-hist"] = ens.flush().copy()
                after = ens.states()
                out[key + "-logq"] = ens.probes.proposal_log_q(states, after)
                out[key + "-ratio"] = ens.probes.proposal_log_ratio(states, after)
                out.update({f"{key}-{f}": x for f, x in ens.probes.preconditioners(states).items()})
                if v.needs_stencil:
                    out.update({f"{key}-{f}": x for f, x in ens.probes.chart_derivatives(states).items()})
                print(key, flush=True)
        out.update(references_and_tuning(queue, sc, cell, states))
        print(cell, "references, pilot, plan", flush=True)
    np.savez(path, **out)


#: a plan row's fields that no clock decides
PLAN_FIELDS = ("variant", "precision", "estimator", "cell", "step_scale", "delta_max", "time_step", "chains")


def references_and_tuning(queue, sc, cell, states) -> dict:
    from lrt_cl.core.step_params import StepParams
    from lrt_cl.core.variants import StepBuild, get_variant
    from lrt_cl.mcmc.tuning import tune_time_step
    from lrt_cl.references.monte_carlo import mc_reference
    from lrt_cl.references.quadrature import quadrature_reference
    from lrt_cl.study.planner import plan
    out = {}
    quad = quadrature_reference(sc, queue, progress=False)
    for f in ("rho", "rho_err", "eps_est"):
        out[f"{cell}-quadrature-{f}"] = np.asarray(quad[f])
    for prec in ("f64", "f32"):
        mc = mc_reference(scene=sc, samples=1 << 18, precision=prec, seed=3, batches=4, queue=queue, cache=False,
                          progress=False)
        for f in ("rho", "rho_err", "sums_by_batch", "valid_fraction"):
            out[f"{cell}-mc-{prec}-{f}"] = np.asarray(mc[f])
    for name in ("nodiv", "metropolis"):
        build = StepBuild(get_variant(name), "f64")
        pilot = tune_time_step(queue, sc, build, StepParams.defaults(sc, "f64", 0.5), states[:64], seed=4)
        trace = [x for t in pilot["trace"] for x in t]
        out[f"{cell}-pilot-{name}"] = np.array([pilot["dt"], pilot["acceptance"], *trace])
    rows = plan(sc, 1e-2, variants=[get_variant("metropolis")], precisions=("f64",), pilot_seconds=0.2, chains=256,
                queue=queue)
    out[f"{cell}-plan"] = np.array(repr([{k: r.get(k) for k in PLAN_FIELDS} for r in rows]))
    return out


def compare(before, after) -> int:
    a, b = np.load(before), np.load(after)
    # bit for bit: the bytes, the type and the shape (a NaN equals itself, a text array compares too)
    differ = [k for k in a.files if k not in b.files or a[k].shape != b[k].shape or a[k].dtype != b[k].dtype
              or a[k].tobytes() != b[k].tobytes()]
    for k in differ:
        if k in b.files and a[k].shape == b[k].shape and a[k].dtype.kind in "fiub":
            d = np.abs(a[k].astype(float) - b[k].astype(float))
            print(f"{k}: max |diff| {np.nanmax(d):.3g} (scale {np.nanmax(np.abs(a[k].astype(float))):.3g})")
        else:
            print(f"{k}: missing or another shape")
    print(f"{len(a.files) - len(differ)} of {len(a.files)} arrays bit-identical")
    return 1 if differ else 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--precisions", default="f64,f32")
    a = ap.parse_args()
    if a.compare:
        raise SystemExit(compare(*a.compare))
    if not a.out:
        ap.error("give OUT.npz or --compare BEFORE AFTER")
    fingerprint(a.out, tuple(a.precisions.split(",")))


if __name__ == "__main__":
    main()
