"""Finite-difference steps: where do the derivatives lose accuracy?

For 2000 states from the exact start of each grid cell, the kernel's constraint
Jacobian G and gradient of ln I (central differences, step h, in float32 and
float64) are compared with a high-precision reference of the same derivatives:
the numpy twin evaluated in 80-bit long double, central differences with
Richardson extrapolation (steps 1e-4 and 5e-5, truncation O(h^4) ~ 1e-16).
The divergence term (variant nograd: b = 1/2 div D) is compared, for each h2,
with its float64 value at the float64 defaults (h = 1e-5, h2 = 2e-4).

Errors are medians over states of |d - d_ref|_inf / max(|d_ref|_inf, tiny).

    python experiments/fd_steps.py [--states 2000]
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from twin import twin_eval  # noqa: E402

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.step_params import StepParams
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import Layout

LD = np.longdouble


def frame(s):
    k = 1 / (1 + s[:, 0])
    p = np.stack([-s[:, 1], 1 - s[:, 1] ** 2 * k, -s[:, 1] * s[:, 2] * k], 1)
    q = np.stack([-s[:, 2], -s[:, 1] * s[:, 2] * k, 1 - s[:, 2] ** 2 * k], 1)
    return p, q


def unit(x):
    return x / np.sqrt(np.sum(x * x, axis=1, keepdims=True))


def reference_derivatives(states, scene):
    st = states.astype(LD)
    v1, w = st[:, :3], st[:, 3:]
    p1, q1 = frame(-v1)
    e1, e2 = frame(w)
    basis = [(p1, 0), (q1, 0), (e1, 1), (e2, 1)]

    def f(j, h):
        b, part = basis[j]
        v = unit(v1 + h * b) if part == 0 else v1
        ww = unit(w + h * b) if part == 1 else w
        t = twin_eval(np.concatenate([v, ww], 1), LD(scene.g1), LD(scene.g2), LD(scene.ra),
                      a=LD(scene.a), f=LD(scene.f))
        return t["constraints"], t["log_i"]

    G = np.zeros((len(st), 7, 4), LD)
    g = np.zeros((len(st), 4), LD)
    for j in range(4):
        est = []
        for h in (LD(1e-4), LD(5e-5)):
            cp, lp = f(j, h)
            cm, lm = f(j, -h)
            est.append(((cp - cm) / (2 * h), (lp - lm) / (2 * h)))
        G[:, :, j] = (4 * est[1][0] - est[0][0]) / 3
        g[:, j] = (4 * est[1][1] - est[0][1]) / 3
    return G.astype(np.float64), g.astype(np.float64)


def probe(queue, scene, states, precision, h, h2, variant="nograd"):
    """G, grad ln I and the drift b at the states, as the kernels' stencil gives them
    (ens.probes: ChainProbes.chart_derivatives, .preconditioners)."""
    # the steps of the points evaluated in `precision`: its divergence term in that precision too
    build = StepBuild(get_variant(variant), precision, div_precision=precision)
    params = StepParams.defaults(scene, precision, 0.5, div_precision=precision, h=h, h_div=h, h2=h2)
    ens = Chains(queue, scene, build, len(states), 0, params, groups=1, layout=Layout(split=False))
    d = ens.probes.chart_derivatives(states)
    return d["G"], d["grad"], ens.probes.preconditioners(states)["b"]


def rel_err(d, ref):
    num = np.max(np.abs(d - ref).reshape(len(d), -1), axis=1)
    den = np.maximum(np.max(np.abs(ref).reshape(len(d), -1), axis=1), 1e-300)
    return float(np.median(num / den))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=2000)
    a = ap.parse_args()
    q = get_queue()
    print(f"device: {queue_info(q).label}")
    hs = [1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2]
    h2s = [1e-5, 1e-4, 2e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1]
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            states, _ = exact_start(q, sc, a.states, seed=17, pool_per_chain=20)
            Gr, gr = reference_derivatives(states, sc)
            print(f"\n## {sc.label()}: median relative error of G and of grad ln I against the long-double reference")
            print("| h | G f64 | grad f64 | G f32 | grad f32 |")
            print("|---|---|---|---|---|")
            for h in hs:
                row = [f"{h:g}"]
                for prec in ("f64", "f32"):
                    G, gg, _ = probe(q, sc, states, prec, h, 2e-4)
                    row += [f"{rel_err(G, Gr):.2g}", f"{rel_err(gg, gr):.2g}"]
                print("| " + " | ".join([row[0], row[1], row[2], row[3], row[4]]) + " |", flush=True)
            _, _, b_ref = probe(q, sc, states, "f64", 1e-5, 2e-4)
            print("\n| h2 | div f64 (h=1e-5) | div f32 (h=1e-3) | div f32 (h=3e-3) |")
            print("|---|---|---|---|")
            for h2 in h2s:
                r64 = rel_err(probe(q, sc, states, "f64", 1e-5, h2)[2], b_ref)
                r32a = rel_err(probe(q, sc, states, "f32", 1e-3, h2)[2], b_ref)
                r32b = rel_err(probe(q, sc, states, "f32", 3e-3, h2)[2], b_ref)
                print(f"| {h2:g} | {r64:.2g} | {r32a:.2g} | {r32b:.2g} |", flush=True)


if __name__ == "__main__":
    main()
