"""The GPU path's workload: every kernel of both precisions at one chain per work-item
(Layout.named("gpu"): width 1, a work-group scan, one work-item per compact block, atomic
counts), the fused and walk layouts, init, the probe kernels, the reference sampler and
the quadrature, at two work-group sizes, at chain counts where the scan's work-items take
one chain and several.

tests/test_oclgrind.py runs it in child processes (`python tests/gpu_path.py OUT DEVICE PLATFORM`,
which refuses a device of another platform) on
Oclgrind, with the simulator's checks on, and on PoCL, and compares the two.
Sizes are small: Oclgrind interprets every instruction.
"""
import os
import sys

import numpy as np

#: (name, variant, precision, chains, groups, layout keywords, steps): each variant's program at
#: least once, every kernel at least once per precision.  groups=1: every chain's increment of
#: count_bins goes to the same row, so that a non-atomic count races.  600 chains: the scan's 256
#: work-items take 3 chains each (64 chains: one each, and some none).
CHAIN_CASES = (
    ("full-split", "full", "f64", 64, 1, dict(local_size=16), 2),
    ("full-fused", "full", "f64", 64, 1, dict(split=False, local_size=64), 1),
    ("full-fixdt", "full-fixdt", "f64", 64, 1, {}, 1),
    ("nodiv", "nodiv", "f64", 64, 2, {}, 1),
    ("nograd", "nograd", "f64", 64, 1, {}, 1),
    ("nomala", "nomala", "f64", 64, 1, {}, 1),
    ("vardt-T1", "vardt-T1", "f64", 64, 1, {}, 1),
    ("nomala-T1", "nomala-T1", "f64", 64, 1, {}, 1),
    ("metropolis-600", "metropolis", "f64", 600, 1, dict(local_size=8), 3),
    ("metropolis-T1-walk", "metropolis-T1", "f64", 64, 1, dict(walk_steps=4), 4),
    ("metropolis-T1-split", "metropolis-T1", "f64", 64, 1, dict(walk_steps=1), 2),
    ("metropolis-groups", "metropolis", "f64", 64, 4, dict(atomic_count=False), 1),
    ("nodiv-walk", "nodiv", "f64", 64, 1, dict(walk_steps=4), 4),
    ("full-split-f32", "full", "f32", 64, 1, dict(local_size=16), 2),
    ("nodiv-fused-f32", "nodiv", "f32", 64, 1, dict(split=False), 1),
    ("metropolis-T1-walk-f32", "metropolis-T1", "f32", 64, 1, dict(walk_steps=4, atomic_count=False), 4),
    ("metropolis-T1-split-f32", "metropolis-T1", "f32", 64, 1, dict(walk_steps=1), 2),
    ("metropolis-600-f32", "metropolis", "f32", 600, 1, {}, 2),
    ("metropolis-walk-f32", "metropolis", "f32", 64, 1, dict(walk_steps=3, atomic_count=False), 3),
)
SCENE_CELL = (100.0, 0.025)       # a small hole: about 60 % of the proposals invalid
SEED = 11


def _chains(queue, scene, name, precision, n, groups, layout):
    import dataclasses

    from lrt_cl.core.step_params import StepParams
    from lrt_cl.core.variants import StepBuild, get_variant
    from lrt_cl.programs.chains import Chains
    from lrt_cl.programs.layout import Layout
    v = get_variant(name)
    params = StepParams.defaults(scene, precision, 0.5, dt_fixed=0.05 if v.precond else 1e-3, dt_max=0.3, kappa=0.5)
    return Chains(queue, scene, StepBuild(v, precision), n, SEED, params, groups=groups,
                  layout=dataclasses.replace(Layout.named("gpu"), **layout))


def run_cases(queue) -> dict:
    """Every case's outputs on `queue`, name -> array."""
    import pyopencl as cl
    import pyopencl.array as cla

    from lrt_cl.core.precision import real_dtype
    from lrt_cl.core.scene import Scene
    from lrt_cl.opencl.kernel_build import build_program
    from lrt_cl.programs.integrand import ArrivalIntegrand
    from lrt_cl.programs.lobe_sampler import ReferenceSampler
    from lrt_cl.programs.paths import evaluate_paths
    from lrt_cl.references.quadrature import level_integrals
    scene = Scene.cell(*SCENE_CELL)
    out = {}
    starts = {}
    for precision in ("f64", "f32"):
        sampler = ReferenceSampler(queue, scene, precision, lanes=1, local_size=16)
        w, b = sampler.weights(SEED, 0, 256)
        out[f"ref-{precision}-weights"], out[f"ref-{precision}-bins"] = w, b
        sums, valid = sampler.bin_sums(SEED, 0, 300)
        out[f"ref-{precision}-sums"], out[f"ref-{precision}-valid"] = sums, np.asarray(valid)
        # the chains' starts: valid samples of the sampler (its states_at kernel)
        index = np.flatnonzero(w > 0)[:64].astype(np.uint64)
        states, log_w = sampler.states_at(SEED, index)
        out[f"ref-{precision}-states"], out[f"ref-{precision}-logw"] = states, log_w
        starts[precision] = np.asarray(states, np.float64)
        paths = evaluate_paths(queue, scene, starts[precision], precision, local_size=8)
        for k, x in paths.items():
            out[f"paths-{precision}-{k}"] = x
        # the chart round trip of entry/paths.cl
        dt = real_dtype(precision)
        prg = build_program(queue.context, scene, precision, "entry/paths.cl")
        m = len(starts[precision])
        u = np.random.default_rng(SEED).normal(scale=1e-2, size=(m, 4))
        d_s, d_u = cla.to_device(queue, starts[precision].astype(dt)), cla.to_device(queue, u.astype(dt))
        back, mapped = cla.empty(queue, 4 * m, dt), cla.empty(queue, 6 * m, dt)
        cl.Kernel(prg, "chart_roundtrip")(queue, (m,), (16,), d_s.data, d_u.data, back.data, mapped.data)
        out[f"chart-{precision}-back"], out[f"chart-{precision}-mapped"] = back.get(), mapped.get()
    quad = level_integrals(ArrivalIntegrand(queue, scene, lanes=1, local_size=4), 2, 2)
    for k in ("z", "nodes", "outside"):
        out[f"quadrature-{k}"] = np.asarray(quad[k])
    for case, name, precision, n, groups, layout, steps in CHAIN_CASES:
        ens = _chains(queue, scene, name, precision, n, groups, layout)
        s = starts[precision]
        ens.set_states(np.resize(s, (n, 6)))
        ens.advance(steps)
        ens.flush()
        out[f"{case}-states"] = ens.states()
        out[f"{case}-state"] = ens.state.get()
        out[f"{case}-bins"] = ens.bins.get()
        out[f"{case}-counters"] = ens.counters.get()
        out[f"{case}-stats"] = ens.stats.get()
        out[f"{case}-counts"] = ens.counts_by_group
        if case in ("full-split", "full-split-f32"):
            out[f"{case}-log-ratio"] = ens.probes.proposal_log_ratio(s[:16], s[16:32])
            out[f"{case}-log-q"] = ens.probes.proposal_log_q(s[:16], s[16:32])
    return out


def _keep_every_array() -> None:
    """No device array is released while the workload runs.  Oclgrind 21.10 takes a buffer
    allocated where a released one was as unwritten after kernels wrote it (measured: a
    bin_sums after another draw of weights reports "uninitialized address" at each bin it
    reads, none where the first draw's arrays are still held)."""
    import pyopencl.array as cla
    kept, init = [], cla.Array.__init__

    def keeping(self, *args, **kwargs):
        init(self, *args, **kwargs)
        kept.append(self)
    cla.Array.__init__ = keeping


def main(path: str, spec: str, platform: str) -> None:
    from lrt_cl.programs.device_choice import get_queue
    queue = get_queue(spec)
    if platform not in queue.device.platform.name:
        raise SystemExit(f"device {spec} is {queue.device.platform.name} / {queue.device.name}, not {platform}")
    _keep_every_array()
    np.savez(path, **run_cases(queue))


if __name__ == "__main__":
    # the checkout's lrt_cl, as the tests import it
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    main(sys.argv[1], sys.argv[2], sys.argv[3])
