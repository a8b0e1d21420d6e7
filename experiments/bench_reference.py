"""Monte Carlo reference benchmark: samples per second and the time to reach eps_est <= 1e-3
(and the projected time for 1e-4) for each grid cell.

eps_est falls like samples^(-1/2), so the time to a target is projected from a
measured run as t * (eps_est / target)^2; --confirm runs each cell to 1e-3 for real.

    python experiments/bench_reference.py [--samples 2e7] [--confirm] [--device P:D]
"""
import argparse
import math

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.monte_carlo import mc_reference


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=float, default=2e7)
    ap.add_argument("--precision", default="f64")
    ap.add_argument("--device", default=None)
    ap.add_argument("--confirm", action="store_true", help="run each cell to eps_est <= 1e-3")
    a = ap.parse_args()
    q = get_queue(a.device)
    print(f"device: {queue_info(q).label}, precision {a.precision}")
    print(f"{'cell':<18} {'samples':>9} {'seconds':>8} {'samples/s':>10} {'valid':>6} {'eps_est':>9} "
          f"{'t(1e-3) s':>10} {'t(1e-4) s':>10}")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            r = mc_reference(scene=sc, samples=a.samples, precision=a.precision, seed=1, queue=q, cache=False)
            t3 = r["seconds"] * (r["eps_est"] / 1e-3) ** 2
            t4 = r["seconds"] * (r["eps_est"] / 1e-4) ** 2
            print(f"{sc.label():<18} {r['samples']:9.3g} {r['seconds']:8.1f} {r['samples'] / r['seconds']:10.3g} "
                  f"{r['valid_fraction']:6.3f} {r['eps_est']:9.3g} {t3:10.0f} {t4:10.0f}", flush=True)
            if a.confirm:
                n = math.ceil(r["samples"] * (r["eps_est"] / 1e-3) ** 2 * 1.1)
                c = mc_reference(scene=sc, samples=n, precision=a.precision, seed=2, queue=q, cache=False)
                print(f"  confirmed: {c['samples']:.3g} samples in {c['seconds']:.0f} s -> eps_est {c['eps_est']:.3g}")


if __name__ == "__main__":
    main()
