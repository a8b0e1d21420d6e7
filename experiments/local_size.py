"""Steps/s of the default layout against the work-group size the host asks of a CPU
device (lrt_cl.device.GROUP_ITEMS; "driver": the driver's own choice, which
overflows PoCL 3.0's worker stack for the f64 divergence stencil, so those variants
are left out of it).  Alternating rounds in one process; medians per setting.

    python experiments/local_size.py [--rounds 3] [--variants metropolis,nodiv,...]
"""
import argparse
import statistics

import lrt_cl.chains as chains_mod
import lrt_cl.device as device_mod
from lrt_cl.bench import bench_variant
from lrt_cl.device import get_queue, queue_info
from lrt_cl.scene import Scene
from lrt_cl.start import exact_start
from lrt_cl.variants import StepBuild, get_variant

SETTINGS = ("driver", 16, 64, 256)
CRASHES_WITH_DRIVER_CHOICE = {"full", "full-fixdt", "nomala"}   # f64, PoCL 3.0


def with_group_items(setting):
    original = device_mod.local_size_for

    def chooser(device, global_size):
        if setting == "driver":
            return None
        device_mod.GROUP_ITEMS = setting
        return original(device, global_size)
    chains_mod.local_size_for = chooser


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", default="metropolis,nodiv,nograd,metropolis-T1,full")
    ap.add_argument("--precisions", default="f64,f32")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--device", default=None)
    a = ap.parse_args()
    q = get_queue(a.device)
    print("device:", queue_info(q).label, queue_info(q).platform_version)
    scene = Scene.cell(100, 0.25)
    for prec in a.precisions.split(","):
        states, _ = exact_start(q, scene, 16384, seed=2, precision=prec)
        for name in a.variants.split(","):
            rates = {s: [] for s in SETTINGS}
            for _ in range(a.rounds):
                for s in SETTINGS:
                    if s == "driver" and prec == "f64" and name in CRASHES_WITH_DRIVER_CHOICE:
                        continue
                    with_group_items(s)
                    build = StepBuild(get_variant(name), prec)
                    rates[s].append(bench_variant(q, scene, build, states, steps=10, repeats=3)["steps_per_s"])
            line = "  ".join(f"{s}: {statistics.median(r):.3e}" if r else f"{s}: -" for s, r in rates.items())
            print(f"{name:14s} {prec}  {line}", flush=True)


if __name__ == "__main__":
    main()
