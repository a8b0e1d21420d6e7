"""`lrt-cl bench`: chain-steps per second of every variant, float32 and
float64, on every requested device, next to the device's measured
multiply-add peak and a plain-numpy peer of the Metropolis-with-T chain.

Timings exclude compilation and a warm-up; each figure is the median of
`repeats` timed batches (min and max reported too)."""
from __future__ import annotations

import importlib.util
import math
import statistics
import time
import warnings

import numpy as np
import pyopencl as cl
import pyopencl.array as cla

from lrt_cl.core.build_switches import WIDTHS
from lrt_cl.core.errors import DeviceFault
from lrt_cl.core.precision import PRECISIONS, Precision
from lrt_cl.core.progress import Progress
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, Variant, get_variant
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.opencl.devices import list_devices, local_size_for, queue_info
from lrt_cl.opencl.kernel_build import kernel
from lrt_cl.opencl.probe import Program, probe
from lrt_cl.programs.device_choice import get_queue, unusable
from lrt_cl.programs.layout import Layout, walks
from lrt_cl.programs.lobe_sampler import LAUNCH_SIZE, ReferenceSampler
from lrt_cl.references.methods import reference
from lrt_cl.references.monte_carlo import BINNINGS
from lrt_cl.references.quadrature import quadrature_reference
from lrt_cl.study.jax_peer import PEER_VARIANTS, run_in_child
from lrt_cl.study.numpy_peer import bench_numpy_metropolis
from lrt_cl.study.planner import DEFAULT_PILOT_SECONDS, pilot, planned_cases, predict

#: Floating-point operations per chain, counted in the kernels as PoCL compiles
#: them (float64, width 16: the 512-bit vector arithmetic instructions of each
#: kernel's loop-free body or loop, objdump of the cached binaries; a fused
#: multiply-add counts 2, a division or square root 1; docs/performance.md).
#: One path evaluation with its chart map:
FLOPS_PER_PATH = 320
#: of which only ln I needs these (the lobe and geometric factors, their three
#: logarithms, the validity tests): a stencil point that is differentiated only
#: for the constraints -- the divergence term's 64, and G's 8 without the
#: gradient term -- does not compute them (kernels/chain/stencil_kernels.h): 170 remain
FLOPS_PER_PATH_LOG_I = 150
#: per step beyond the paths: the random numbers, Box-Muller, the chart map, the
#: decision and the move (the walk kernel's step: 616, less its path)
FLOPS_STEP_OVERHEAD = 290
#: the two proposal densities of the Hastings ratio, where they do not cancel
#: (every Hastings variant but metropolis-T1: Variant.symmetric_proposal)
FLOPS_PROPOSAL_DENSITIES = 120
#: with a preconditioner: M from the stencil's differences, its Cholesky factor, the drift and dt
FLOPS_PER_METRIC = 270
#: per metric, Cholesky factor and solve of the divergence term (8 per step)
FLOPS_PER_CHOLESKY = 270

#: Monte Carlo reference samples per timed repeat of its bench row.
REFERENCE_BENCH_SAMPLES = 1 << 24

PEAK_SRC = """
#if LRT_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double scalar_t;
#else
typedef float scalar_t;
#endif
#if PEAK_WIDTH == 1
typedef scalar_t real_t;
#else
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#if LRT_DOUBLE
typedef CAT(double, PEAK_WIDTH) real_t;
#else
typedef CAT(float, PEAK_WIDTH) real_t;
#endif
#endif
kernel void peak(global real_t *out, scalar_t a_, scalar_t b_)
{
    /* 16 independent multiply-add chains of 16 steps each: 512 flops per lane, no
     * loop (16 chains: enough in flight to hide the multiply-add latency on every
     * port, and 32 registers of 512 bits hold them at double16) */
    real_t a = (real_t)(a_), b = (real_t)(b_);
    real_t x0 = (real_t)((scalar_t)get_global_id(0)), x1 = x0 + 1, x2 = x0 + 2, x3 = x0 + 3,
           x4 = x0 + 4, x5 = x0 + 5, x6 = x0 + 6, x7 = x0 + 7, y0 = x0 + 8, y1 = x0 + 9, y2 = x0 + 10,
           y3 = x0 + 11, y4 = x0 + 12, y5 = x0 + 13, y6 = x0 + 14, y7 = x0 + 15;
#define MA x0 = x0 * a + b; x1 = x1 * a + b; x2 = x2 * a + b; x3 = x3 * a + b; \\
           x4 = x4 * a + b; x5 = x5 * a + b; x6 = x6 * a + b; x7 = x7 * a + b; \\
           y0 = y0 * a + b; y1 = y1 * a + b; y2 = y2 * a + b; y3 = y3 * a + b; \\
           y4 = y4 * a + b; y5 = y5 * a + b; y6 = y6 * a + b; y7 = y7 * a + b;
#define MA4 MA MA MA MA
    MA4 MA4 MA4 MA4
    out[get_global_id(0)] = (x0 + x1 + x2 + x3) + (x4 + x5 + x6 + x7) + (y0 + y1 + y2 + y3) + (y4 + y5 + y6 + y7);
}
"""
PEAK_FLOPS_PER_LANE = 16 * 16 * 2
#: lanes per work-item of the peak kernel: 1 (scalar code, which PoCL vectorises
#: across work-items with 256-bit registers on this project's CPU) and explicit
#: vectors (8, 16: 512-bit registers, ~3.5x faster there); the peak is the fastest


def flops_per_step(v: Variant) -> float:
    """Operations of one step when the proposal is valid (the cost model)."""
    with_log_i = 1 + (8 if v.grad else 0)           # X' itself, and G's 8 points for grad ln I
    f = (FLOPS_STEP_OVERHEAD + FLOPS_PER_PATH * with_log_i
         + (FLOPS_PER_PATH - FLOPS_PER_PATH_LOG_I) * (v.paths_per_step - with_log_i))
    if v.hastings and not v.symmetric_proposal:
        f += FLOPS_PROPOSAL_DENSITIES
    if v.precond:
        f += FLOPS_PER_METRIC
    if v.div:
        f += 8 * FLOPS_PER_CHOLESKY
    return float(f)


def measure_peak(queue, precision: str, n: int = 1 << 24, repeats: int = 5,
                 widths=WIDTHS) -> tuple[float, int]:
    """(GFLOP/s, lanes per work-item) of the fastest multiply-add kernel: loop-free,
    scalar or explicit vectors, the median of `repeats` launches of n lanes each."""
    dt = np.float64 if precision == Precision.F64 else np.float32
    out = cla.empty(queue, n, dt)
    args = (out.data, dt(0.999999), dt(1e-7))
    best = (0.0, 1)
    # only the widths the device builds right (its reference sampler's verdict, lrt_cl/opencl/probe.py):
    # a failing 16-lane build may take the process down
    kept = probe(queue.device, Program("reference", precision)).tried
    for w in [w for w in widths if kept.get(str(w), {}).get("ok")]:
        src = f"#define LRT_DOUBLE {int(precision == 'f64')}\n#define PEAK_WIDTH {w}\n" + PEAK_SRC
        k = kernel(cl.Program(queue.context, src).build(), "peak")
        ls = local_size_for(queue.device, (n // w,))
        k(queue, (n // w,), ls, *args)
        queue.finish()
        rates = []
        for _ in range(repeats):
            t = time.perf_counter()
            k(queue, (n // w,), ls, *args)
            queue.finish()
            rates.append(n * PEAK_FLOPS_PER_LANE / (time.perf_counter() - t) / 1e9)
        best = max(best, (statistics.median(rates), w))
    return best


def cpu_times() -> tuple[int, int] | None:
    """(steal, total) jiffies of all CPUs so far (Linux /proc/stat; None elsewhere)."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    # user nice system idle iowait irq softirq steal [guest guest_nice: counted in user]
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def steal_fraction(before, after) -> float | None:
    """Share of the CPUs' time the hypervisor gave to other machines between two
    `cpu_times` readings: timings taken while it is large are not this machine's."""
    if before is None or after is None or after[1] <= before[1]:
        return None
    return (after[0] - before[0]) / (after[1] - before[1])


#: step layouts (layout.Layout.named): the default ("auto": the layout chooser's, tuning.chosen_schedule:
#: the walk kernel where the variant has no stencil or few invalid proposals), one fused kernel
#: (step.cl), the split step's propose/stencil/accept kernels (step_split.cl), or the walk kernel
#: (walk.cl: the variants without the divergence term; the others are skipped)
LAYOUTS = Layout.NAMES
#: a timed batch lasts at least this long: a batch of the shortest steps (metropolis-T1 f32: 0.4 ms
#: per step for 16384 chains, 4 ms for 10 steps) is otherwise within the machine's scheduling jitter
MIN_BATCH_S = 0.05


def bench_variant(queue, scene, build: StepBuild, states, *, steps: int, repeats: int, seed: int = 1,
                  layout: Layout | None = None, min_batch_s: float = MIN_BATCH_S) -> dict:
    """One row: `repeats` timed batches of at least `steps` steps (more where a batch would
    last less than min_batch_s), after a warm-up batch."""
    ens, _ = tuned_chains(queue, scene, build, states, seed, groups=64, layout=layout)
    ens.advance(2)          # warm-up (and the first launch compiles the work-group function)
    ens.finish()
    t = time.perf_counter()
    ens.advance(steps)      # how long a batch lasts
    ens.finish()
    steps = max(steps, math.ceil(steps * min_batch_s / max(time.perf_counter() - t, 1e-9)))
    rates = []
    cpu0 = cpu_times()
    for _ in range(repeats):
        t = time.perf_counter()
        ens.advance(steps)
        ens.finish()
        rates.append(steps * len(states) / (time.perf_counter() - t))
    steal = steal_fraction(cpu0, cpu_times())
    st = ens.statistics()
    med = statistics.median(rates)
    # valid proposals cost the full step, invalid ones one path and the overhead (every layout
    # rejects them before the stencil: kernels/chain/compact.h, step.cl)
    valid = 1.0 - st["invalid_rate"]
    fl = valid * flops_per_step(build.variant) + (1 - valid) * (FLOPS_STEP_OVERHEAD + FLOPS_PER_PATH)
    return dict(variant=build.variant.name, precision=build.precision, width=ens.width, steps_per_batch=steps,
                layout=ens.layout_name,
                steps_per_s=med, min=min(rates), max=max(rates),
                flops_per_step=fl, gflops=med * fl / 1e9,
                acceptance=st["acceptance"], invalid_rate=st["invalid_rate"], nan_count=st["nan_count"],
                chains=len(states), steal=steal)


def bench_mc_reference(queue, scene, precision: str, binning: str, repeats: int,
                       samples: int = REFERENCE_BENCH_SAMPLES) -> dict:
    """Samples per second of the Monte Carlo reference, its weights summed by bin on the
    device (the default) or on the host (np.bincount of every weight transferred)."""
    sampler = ReferenceSampler(queue, scene, precision)
    launch = min(LAUNCH_SIZE, samples)

    def batch(offset):
        if binning == "device":
            return sampler.bin_sums(7, offset, launch)[0]
        w, b = sampler.weights(7, offset, launch)
        return np.bincount(b, weights=w, minlength=scene.bins)

    batch(0)                                   # compilation and first-touch excluded
    rates = []
    for r in range(repeats):
        t0 = time.perf_counter()
        for k in range(samples // launch):
            batch((r * samples + k * launch) % (1 << 40))
        rates.append(samples // launch * launch / (time.perf_counter() - t0))
    return dict(reference="mc", binning=binning, precision=precision, samples_per_s=statistics.median(rates),
                min=min(rates), max=max(rates), samples=samples)


def bench_quadrature(queue, scene) -> dict:
    """Seconds of the quadrature reference to its stated error (the build excluded)."""
    quadrature_reference(scene, queue, progress=False)
    res = quadrature_reference(scene, queue, progress=False)
    return dict(reference="quadrature", precision="f64", seconds=float(res["seconds"]),
                eps_est=float(res["eps_est"]), nodes=int(res["nodes"]),
                nodes_per_s=float(res["nodes"] / res["seconds"]))


def bench_jax_rows(queue, scene, variants, precisions, chains, steps, repeats, rows, emit) -> list[dict]:
    """The JAX peer's rows (or one row saying why there are none)."""
    if importlib.util.find_spec("jax") is None:
        r = dict(peer="jax", skipped="jax is not installed: pip install 'lrt_cl[peers]'")
        emit(r)
        return [r]
    out = []
    info = queue_info(queue)
    for prec in precisions:
        if prec == Precision.F64 and not info.fp64:
            continue
        states, _ = exact_start(queue, scene, chains, seed=2, precision=prec)
        for v in variants:
            if v.name not in PEER_VARIANTS:
                continue
            name = v.name
            tuned = tuned_chains(queue, scene, StepBuild(v, prec), states, 1)[0].step_params
            cpu0 = cpu_times()
            r = run_in_child(scene, name, states, dt_fixed=tuned.dt_fixed, dt_max=tuned.dt_max, precision=prec,
                             steps=steps, repeats=repeats)["row"]
            ours = next((x for x in rows if x.get("variant") == name and x.get("precision") == prec
                         and x.get("device") == info.label and "steps_per_s" in x and not x.get("peer")
                         and "time_to_eps" not in x), None)
            r.update(peer="jax", variant=name, precision=prec, device="jax (host CPU)", cell=scene.label(),
                     steal=steal_fraction(cpu0, cpu_times()),
                     ratio=None if ours is None else ours["steps_per_s"] / r["steps_per_s"])
            out.append(r)
            emit(r)
    return out


def run_bench(variants=VARIANT_NAMES, precisions=PRECISIONS, devices=None, chains: int = DEFAULT_CHAINS,
              steps: int = 10, repeats: int = 5, g: float = 100.0, ra: float = 0.25, numpy_peer: bool = True,
              layouts=("auto",), emit=print, min_batch_s: float = MIN_BATCH_S,
              progress: bool | None = None, references: bool = False, time_to_eps: float | None = None,
              pilot_seconds: float | None = None, jax_peer: bool = True) -> list[dict]:
    """Benchmark and emit one dict per (device, precision, variant, layout), plus the numpy
    peer; with ``references``, rows of the Monte Carlo reference (each precision, binned on
    the device and on the host) and of the quadrature reference per device; with
    ``time_to_eps``, a row per Hastings variant and precision of the seconds to that error
    predicted from a pilot run (lrt_cl.study.planner: MCSE-based eps^2 * seconds).  ``jax_peer``:
    rows of the JAX peer (lrt_cl.study.jax_peer, where jax is installed) for its variants, on the
    host CPU with the same chains, start and time steps, with ``ratio``: lrt_cl's default
    layout on the first device over the peer."""
    scene = Scene.cell(g, ra)
    variants = [get_variant(v) for v in variants]          # names resolved here, and refused before any device work
    queues = _bench_queues(devices)
    rows: list[dict] = []

    def add(r: dict) -> None:
        rows.append(r)
        emit(r)
    _bench_kernels(queues, scene, variants, precisions, layouts, chains, steps, repeats, min_batch_s, progress, add)
    if references:
        _bench_references(queues, scene, precisions, repeats, add)
    if time_to_eps is not None:
        _bench_time_to_eps(queues, scene, variants, precisions, chains, time_to_eps, pilot_seconds, add)
    if jax_peer:
        rows += bench_jax_rows(queues[0], scene, variants, precisions, chains, steps, repeats, rows, emit)
    if numpy_peer:
        cpu0 = cpu_times()
        r = bench_numpy_metropolis(scene, chains=min(chains, DEFAULT_CHAINS), steps=max(2, steps // 2), repeats=repeats)
        r.update(steal=steal_fraction(cpu0, cpu_times()), peer="numpy", variant="metropolis", precision="f64",
                 device="numpy (host CPU)")
        add(r)
    return rows


def _bench_queues(devices) -> list:
    """The queues of `devices` (None: the default device's; "all": every device that runs the
    kernels, a simulator or a device that builds nothing skipped with its reason; named, as
    --device P:D, such a device is benched or refused)."""
    if devices in (None, []):
        return [get_queue(None)]
    if devices != "all":
        return [get_queue(d) for d in devices]
    queues = []
    for info, dev in list_devices():
        why = unusable(info, dev)
        if why is None:
            queues.append(get_queue(info.spec))
        else:
            warnings.warn(f"bench: {info.spec} ({info.label}) skipped: {why}", RuntimeWarning, stacklevel=3)
    if not queues:
        raise DeviceFault("bench: no OpenCL device runs the kernels (lrt-cl devices says why)")
    return queues


def _precisions_of(queue, precisions) -> list:
    """The precisions of `precisions` that the queue's device has."""
    return [p for p in precisions if p == Precision.F32 or queue_info(queue).fp64]


def _bench_kernels(queues, scene, variants, precisions, layouts, chains, steps, repeats, min_batch_s, progress,
                   add) -> None:
    """A row per device, precision, variant and layout (bench_variant), with the device's peak."""
    named = {lay: Layout.named(lay) for lay in layouts}
    cases = [(q, prec, v, lay) for q in queues for prec in _precisions_of(q, precisions)
             for v in variants for lay in layouts if lay != "walk" or walks(v)]
    # plain lines (no bar redrawn in place) between the rows printed on stdout
    bar = Progress(len(cases), "bench", "cases", enabled=progress, lines=True)
    done = 0
    for q in queues:
        info = queue_info(q)
        for prec in _precisions_of(q, precisions):
            peak, peak_width = measure_peak(q, prec)
            states, _ = exact_start(q, scene, chains, seed=2, precision=prec)
            for v in variants:
                for lay in layouts:
                    if lay == "walk" and not walks(v):
                        continue
                    bar.update(done, f"next: {v.name} {prec} {lay}")
                    r = bench_variant(q, scene, StepBuild(v, prec), states, steps=steps, repeats=repeats,
                                      layout=named[lay], min_batch_s=min_batch_s)
                    r.update(device=info.label, peak_gflops=peak, peak_width=peak_width, cell=scene.label())
                    add(r)
                    done += 1
    bar.update(done)
    bar.close()


def _bench_references(queues, scene, precisions, repeats, add) -> None:
    """Rows of the Monte Carlo reference (each precision, binned on the device and on the host)
    and of the quadrature, per device."""
    for q in queues:
        info = queue_info(q)
        for prec in _precisions_of(q, precisions):
            for binning in BINNINGS:
                r = bench_mc_reference(q, scene, prec, binning, repeats)
                r.update(device=info.label, cell=scene.label())
                add(r)
        if info.fp64:
            r = bench_quadrature(q, scene)
            r.update(device=info.label, cell=scene.label())
            add(r)


def _bench_time_to_eps(queues, scene, variants, precisions, chains, eps, pilot_seconds, add) -> None:
    """A row per Hastings variant and precision of the device seconds to `eps` predicted from a
    pilot (lrt_cl.study.planner)."""
    for q in queues:
        info = queue_info(q)
        ref = reference(scene=scene, queue=q, progress=False)
        hastings = [v for v in variants if v.hastings]
        for name, prec in planned_cases(scene, hastings, _precisions_of(q, precisions)):
            r = pilot(name, scene, prec, seconds=pilot_seconds or DEFAULT_PILOT_SECONDS, chains=chains,
                      reference=ref, queue=q)
            p = predict(r, eps)
            r.update(time_to_eps=True, eps=float(eps), predicted_seconds=p["seconds"], predicted_steps=p["steps"],
                     device=info.label)
            add(r)
