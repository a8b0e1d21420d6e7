"""The roofline of docs/performance.md: per kernel of a step, floating-point operations and
bytes per chain against this machine's measured peaks.

    python experiments/roofline.py [--g 1e4 --ra 0.25] [--variants metropolis,nodiv] [--precision f32]

- Peak FLOP/s: experiments/fma_peak.c (gcc, AVX2 fused multiply-adds in registers, one
  thread per core), the best of 3 runs.  lrt_cl.study.bench.measure_peak (an OpenCL kernel of
  multiply-add chains) is printed beside it: on the AVX2 EPYC it reports 1.3x this in f32
  and 2.7x in f64, more than the cores' two 256-bit FMA ports can do (its compiled code has 768 FMAs per
  work-item where 1024 are counted), so it is not the roofline's peak.
- Bandwidth: a triad a = b + s c over float32 arrays, two sizes: 64 MiB per array (memory)
  and 4 MiB per array (12 MiB in all: within the last-level cache, as a step's buffers at
  16384 chains, 1-6 MiB, are), the median of 5 batches of 10 launches, 12 bytes per element
  (the write-allocate read not counted).
- FLOPs per chain of each kernel: the cost model of lrt_cl.study.bench (FLOPS_*: counted in the
  compiled kernels), per valid proposal; the step overhead (random numbers, Box-Muller, the
  chart maps, the decision) is split between propose and accept as the source divides it
  (PROPOSE_OVERHEAD below), which the whole-step row does not depend on.
- Bytes per chain: the fields each kernel loads and stores (lrt_cl/core/buffers.py layouts), each
  once; the walk kernel's state, loaded and stored once per launch of WALK_STEPS steps.
- Times: experiments/kernel_times.py's per-kernel device times (profiling events), the best
  of --rounds batches.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time

import numpy as np
import pyopencl as cl
import pyopencl.array as cla
from kernel_times import kernel_times

from lrt_cl.core.buffers import N_PROPOSAL_FIELDS, constraint_count
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import WALK_STEPS, Layout
from lrt_cl.study import bench

TRIAD = """
kernel void triad(global float16 *a, global const float16 *b, global const float16 *c, float s)
{
    const size_t i = get_global_id(0);
    a[i] = b[i] + s * c[i];
}
"""
#: of bench.FLOPS_STEP_OVERHEAD, the propose kernel's (the random numbers' conversion, Box-Muller's
#: logarithm, square root and sine/cosine, the solve, the chart map: about 200 of the source's
#: operations); the rest (the reverse chart offset, ln u, exp) is the decision's, in accept
PROPOSE_OVERHEAD = 200


def fma_peak(threads: int, precision: str) -> float:
    """GFLOP/s of experiments/fma_peak.c on `threads` threads, the best of 3 runs."""
    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fma_peak.c")
    with tempfile.TemporaryDirectory() as tmp:
        exe = os.path.join(tmp, "fma_peak")
        subprocess.run(["gcc", "-O2", "-mavx2", "-mfma", "-pthread", "-o", exe, src], check=True)
        runs = [subprocess.run([exe, str(threads)], check=True, capture_output=True, text=True).stdout.split()
                for _ in range(3)]
    return max(float(r[0 if precision == "f64" else 1]) for r in runs)


def bandwidth(queue, mib: float, repeats: int = 5) -> float:
    """GB/s of the triad over three arrays of `mib` MiB each."""
    n = int(mib * 2 ** 20 // 64)
    bufs = [cla.zeros(queue, n * 16, np.float32) for _ in range(3)]
    k = cl.Program(queue.context, TRIAD).build().triad
    args = (bufs[0].data, bufs[1].data, bufs[2].data, np.float32(0.5))
    k(queue, (n,), None, *args)
    queue.finish()
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(10):
            k(queue, (n,), None, *args)
        queue.finish()
        rates.append(10 * 3 * n * 64 / (time.perf_counter() - t) / 1e9)
    return statistics.median(rates)


def per_chain(variant, real_bytes: int) -> dict:
    """(FLOPs, bytes) per chain of each kernel of the split step and of the walk."""
    v = variant
    nc = constraint_count(False)
    L = 0 if not v.precond else 10
    b = 4 if (v.grad or v.div) else 0
    state = 6 + 1 + L + b + 1 + (1 if v.grad else 0)            # v1, w, ln I, L, b, dt, |L^T b_grad|
    stencil_reals = 4 * (nc + 1)                                 # 4 pairs' differences (ln I's where grad)
    path_g = bench.FLOPS_PER_PATH if v.grad else bench.FLOPS_PER_PATH - bench.FLOPS_PER_PATH_LOG_I
    dens = bench.FLOPS_PROPOSAL_DENSITIES if v.hastings and not v.symmetric_proposal else 0
    accept_flops = bench.FLOPS_STEP_OVERHEAD - PROPOSE_OVERHEAD + dens + (bench.FLOPS_PER_METRIC if v.precond else 0)
    rb = real_bytes
    k = {
        "propose": (PROPOSE_OVERHEAD + bench.FLOPS_PER_PATH, rb * (state - 1) + rb * N_PROPOSAL_FIELDS),
        "tally": (0, rb * 1 + 4 * 3 * 2 + rb * 4 * 2 + rb + 4),             # dt, counters, statistics, valid, ev
        "compact": (0, rb + 4),                                               # valid, order
        "stencil": (8 * path_g, rb * 6 + rb * stencil_reals),
        "accept": (accept_flops, rb * (stencil_reals - (0 if v.grad else 4)) + rb * (2 * state + 10) + 4 * (2 * 2 + 3)),
        "count": (0, 8),                                                       # bin and expected-value pair
    }
    walk_flops = sum(f for f, _ in k.values())
    walk_bytes = (rb * 2 * state + 4 * 3 * 2 + rb * 8) / WALK_STEPS + 8 + 8     # state per launch; rows, count
    k["walk"] = (walk_flops, walk_bytes)
    return k


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--g", type=float, default=1e4)
    ap.add_argument("--ra", type=float, default=0.25)
    ap.add_argument("--variants", default="metropolis,nodiv")
    ap.add_argument("--precision", default="f32", choices=("f32", "f64"))
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args(argv)
    q = get_queue()
    kernel_peak, width = bench.measure_peak(q, a.precision)
    peak = fma_peak(q.device.max_compute_units, a.precision)
    bw_mem, bw_cache = bandwidth(q, 64), bandwidth(q, 4)
    print(f"# {q.device.name}; {a.precision} multiply-add peak {peak:.1f} GFLOP/s (fma_peak.c, "
          f"{q.device.max_compute_units} threads; bench.measure_peak: {kernel_peak:.1f}, width {width}); triad "
          f"{bw_mem:.1f} GB/s at 64 MiB per array, {bw_cache:.1f} GB/s at 4 MiB")
    scene = Scene.cell(a.g, a.ra)
    states, _ = exact_start(q, scene, a.chains, seed=2, precision=a.precision)
    rb = 4 if a.precision == "f32" else 8
    print("| variant, layout | kernel | FLOPs / chain | bytes / chain | ms / step | GFLOP/s | % of peak | GB/s | "
          "% of cache triad |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in a.variants.split(","):
        v = get_variant(name)
        model = per_chain(v, rb)
        for layout in ("split", "walk"):
            lay = Layout(split=True, walk_steps=WALK_STEPS if layout == "walk" else 1)
            ens = tuned_chains(q, scene, StepBuild(v, a.precision), states, 1, groups=64, layout=lay)[0]
            times, wall = kernel_times(ens, rounds=a.rounds)
            invalid = ens.statistics()["invalid_rate"]
            rows = [("walk", "walk")] if layout == "walk" else [(k, k) for k in
                                                                 ("propose", "tally", "compact", "stencil", "accept")]
            rows.append(("count", "count"))
            total_f = total_b = 0.0
            for kernel, key in rows:
                if kernel not in times:
                    continue
                f, b = model[key]
                share = (1 - invalid) if key in ("stencil", "accept") else 1.0    # only valid proposals
                f, b = f * share, b * share
                total_f += f
                total_b += b
                ms = times[kernel]
                gf = f * a.chains / (ms * 1e-3) / 1e9
                gb = b * a.chains / (ms * 1e-3) / 1e9
                print(f"| {name} {layout} | {kernel} | {f:.0f} | {b:.0f} | {ms:.3f} | {gf:.1f} | {100 * gf / peak:.1f} | "
                      f"{gb:.1f} | {100 * gb / bw_cache:.0f} |")
            gf = total_f * a.chains / (wall * 1e-3) / 1e9
            gb = total_b * a.chains / (wall * 1e-3) / 1e9
            print(f"| {name} {layout} | **step** (wall, invalid {invalid:.3f}) | {total_f:.0f} | {total_b:.0f} | "
                  f"{wall:.3f} | {gf:.1f} | {100 * gf / peak:.1f} | {gb:.1f} | {100 * gb / bw_cache:.0f} |", flush=True)


if __name__ == "__main__":
    main()
