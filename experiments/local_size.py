"""Steps/s of the default layout against the work-group size of its launches over the
chains (layout.Layout.local_size; the host's default is devices.local_size_for).  The
driver's own choice is not offered: left to choose, PoCL 3.0 overflows its worker stack
with the f64 divergence stencil (docs/stability.md).  Alternating rounds in one process;
medians per setting.

    python experiments/local_size.py [--rounds 3] [--variants metropolis,nodiv,...] [--chains 16384]
"""
import argparse
import statistics

from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import Layout
from lrt_cl.study.bench import bench_variant

SETTINGS = (16, 64, 256)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", default="metropolis,nodiv,nograd,metropolis-T1,full")
    ap.add_argument("--precisions", default="f64,f32")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--device", default=None)
    ap.add_argument("--chains", type=int, default=16384)
    a = ap.parse_args()
    q = get_queue(a.device)
    print("device:", queue_info(q).label, queue_info(q).platform_version)
    scene = Scene.cell(100, 0.25)
    for prec in a.precisions.split(","):
        states, _ = exact_start(q, scene, a.chains, seed=2, precision=prec)
        for name in a.variants.split(","):
            rates = {s: [] for s in SETTINGS}
            for _ in range(a.rounds):
                for s in SETTINGS:
                    build = StepBuild(get_variant(name), prec)
                    rates[s].append(bench_variant(q, scene, build, states, steps=10, repeats=3,
                                                  layout=Layout(local_size=s))["steps_per_s"])
            line = "  ".join(f"{s}: {statistics.median(r):.3e}" if r else f"{s}: -" for s, r in rates.items())
            print(f"{name:14s} {prec}  {line}", flush=True)


if __name__ == "__main__":
    main()
