"""Issue 18: the quadrature reference on the grid and at the extremes, and the
Monte Carlo reference against it.

Per cell: the quadrature's seconds (its first call in a fresh process includes
the build of its kernels; --warm times a second call), stated error, nodes and
levels; then a Monte Carlo reference of --samples samples: its samples/s, its
own eps_est, its measured eps against the quadrature, and chi^2/dof of the
difference (per-bin sigma of MC and the quadrature's error added in quadrature).

    python experiments/reference_check.py [--samples 4e7] [--warm] [--json out.json]
"""
import argparse
import json
import math
import time

import numpy as np

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.stats import relative_rms_error
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.monte_carlo import mc_reference
from lrt_cl.references.quadrature import quadrature_reference

SECTION = Scene().section_radius
CELLS = [(g, ra) for g in GRID_G for ra in GRID_RA] + [(1.0, 1e-3), (1.0, 0.95 * SECTION), (1e6, 1e-3),
                                                       (1e6, 0.95 * SECTION)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=float, default=4e7)
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--warm", action="store_true", help="time a second quadrature call (the build excluded)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    q = get_queue(None)
    print(f"device: {queue_info(q).label}")
    print(f"{'cell':<22} {'quad s':>7} {'warm s':>7} {'eps_est':>9} {'nodes':>8} {'lv':>2} | {'mc s':>6} "
          f"{'samples/s':>9} {'mc eps_est':>10} {'mc eps':>9} {'chi2/dof':>8} {'dof':>4}")
    rows = []
    for g, ra in CELLS:
        sc = Scene.cell(g, ra)
        t0 = time.perf_counter()
        quad = quadrature_reference(sc, q, progress=False)
        cold = time.perf_counter() - t0
        warm = float("nan")
        if a.warm:
            warm = quadrature_reference(sc, q, progress=False)["seconds"]
        mc = mc_reference(scene=sc, samples=a.samples, seed=a.seed, queue=q, cache=False, progress=False)
        var = mc["rho_err"] ** 2 + quad["rho_err"] ** 2
        m = var > 0
        chi2 = float(np.sum((mc["rho"][m] - quad["rho"][m]) ** 2 / var[m]) / m.sum())
        eps = relative_rms_error(mc["rho"], quad["rho"])
        row = dict(g=g, ra=ra, quad_seconds=cold, quad_warm_seconds=warm, quad_eps_est=float(quad["eps_est"]),
                   nodes=int(quad["nodes"]), levels=int(quad["levels"]), converged=bool(quad["converged"]),
                   mc_seconds=mc["seconds"], mc_samples_per_s=mc["samples"] / mc["seconds"],
                   mc_eps_est=mc["eps_est"], mc_eps=eps, chi2_per_dof=chi2, dof=int(m.sum()),
                   band=5 * math.sqrt(2 / m.sum()))
        rows.append(row)
        print(f"{sc.label():<22} {cold:7.2f} {warm:7.2f} {row['quad_eps_est']:9.2g} {row['nodes']:8.2g} "
              f"{row['levels']:2d} | {mc['seconds']:6.1f} {row['mc_samples_per_s']:9.3g} {mc['eps_est']:10.3g} "
              f"{eps:9.3g} {chi2:8.3f} {row['dof']:4d}", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(dict(device=queue_info(q).label, samples=a.samples, rows=rows), f, indent=1)


if __name__ == "__main__":
    main()
