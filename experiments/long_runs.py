"""The long runs of a sweep directory (issue 20): per run, eps against the quadrature
reference and the reference-free MCSE at each decade of steps (a start bias shrinks
relative to the MCSE as the run goes on; a defect of the variant grows relative to it,
since the MCSE falls like steps^-1/2 and a bias does not), and the per-region mean z and
z^2 of the final histogram (stats.region_deviation, the regions of docs/results.md 4).

    python experiments/long_runs.py results/long1e9 [--json results/long1e9/long_runs.json]
"""
import argparse
import json

import numpy as np
from start_hypothesis import REGIONS  # experiments/, the script's own directory

from lrt_cl.core.scene import Scene
from lrt_cl.core.stats import region_deviation
from lrt_cl.study.results_dir import cell_name
from lrt_cl.study.sweeper import load_results


def at_decades(rec) -> list[dict]:
    """eps and MCSE at the recorded points nearest each decade of steps from 1e6 on."""
    steps, eps, mcse = (np.asarray(rec[k], np.float64) for k in ("err_steps", "err_eps", "err_mcse"))
    out = []
    for d in range(6, int(np.floor(np.log10(steps[-1]))) + 1):
        i = int(np.argmin(np.abs(np.log(steps / 10.0 ** d))))
        out.append(dict(steps=float(steps[i]), eps=float(eps[i]), mcse=float(mcse[i])))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("--json", default=None, help="also write the rows here")
    a = ap.parse_args()
    res = load_results(a.sweep_dir)
    rows = []
    heads = " | ".join(f"{lo}-{hi}°" for lo, hi in REGIONS)
    print(f"| run | steps | eps | MCSE | eps/MCSE at 1e7, 1e8, 1e9 | mean z (z²): {heads} | above 160°: relative "
          f"deviation ± s.e. (z) | acceptance |")
    print("|---" * (7 + len(REGIONS)) + "|")
    for entry in res["manifest"]["runs"]:
        rec = res["runs"].get(entry["id"])
        if rec is None:
            continue
        scene = Scene.cell(entry["g"], entry["ra"])
        ref = res["references"][cell_name(entry["g"], entry["ra"])]
        z = [region_deviation(rec["counts_by_group"], ref, scene.bin_solid_angles, scene.edges_deg, lo, hi)
             for lo, hi in REGIONS]
        above = region_deviation(rec["counts_by_group"], ref, scene.bin_solid_angles, scene.edges_deg, 160, 180)
        dec = at_decades(rec)
        ratios = ", ".join(f"{d['eps'] / d['mcse']:.2f}" for d in dec if d["steps"] >= 0.5e7)
        row = dict(id=entry["id"], steps=int(rec["steps"]), eps=float(rec["eps"]), mcse=float(rec["eps_mcse"]),
                   acceptance=float(rec["acceptance"]), decades=dec,
                   regions={f"{lo}-{hi}": d for (lo, hi), d in zip(REGIONS, z)}, above_160=above)
        rows.append(row)
        cells = " | ".join(f"{d['mean_z']:+.2f} ({d['chi2_per_bin']:.2f})" for d in z)
        print(f"| {entry['id']} | {row['steps']:.3g} | {row['eps']:.2e} | {row['mcse']:.2e} | {ratios} | {cells} | "
              f"{above['rel_dev']:+.4f} ± {above['rel_dev_err']:.4f} ({above['rel_dev'] / above['rel_dev_err']:+.1f}) | "
              f"{row['acceptance']:.3f} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
