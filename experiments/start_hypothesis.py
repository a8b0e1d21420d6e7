"""Is full-fixdt's deficit above 160 deg at r_a = 0.025 a start bias or a defect? (issue 20)

Arms at the same total steps, one variant and cell (default full-fixdt at g = 100,
r_a = 0.025, float64), several seeds each:
  sir        16384 chains from the SIR start (start.exact_start), as every study runs;
  metro      16384 chains from the final states of a metropolis run of --burn steps from
             the SIR start (metropolis decorrelates in ~50 steps: its final states carry
             no memory of the SIR draw);
  few-long   --few chains from the SIR start (the preprint ran one chain long);
  many-short --many chains from the SIR start.
A start bias shrinks like 1/(steps per chain) and differs between the arms; a defect of
the variant is the same in all of them and does not shrink.  Per arm: eps against the
quadrature reference, the MCSE, and the per-region mean z and z^2 (stats.region_deviation).

    python experiments/start_hypothesis.py [--steps 1e8] [--seeds 57,58,59] [--out results/start_hypothesis]

Resumable: an arm whose run file exists is read, not rerun.
"""
import argparse
import json
import os

import numpy as np

from lrt_cl.core.scene import Scene
from lrt_cl.core.stats import region_deviation
from lrt_cl.mcmc.run import RunSession, load_run, save_run
from lrt_cl.mcmc.run_config import RunSpec
from lrt_cl.mcmc.start import save_states
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference

#: the angular regions of docs/results.md 4 (degrees)
REGIONS = ((22, 60), (60, 120), (120, 160), (160, 170), (170, 180))


def arms(a):
    for seed in a.seeds:
        yield "sir", 16384, seed
        yield "metro", 16384, seed
    yield "few-long", a.few, a.seeds[0]
    yield "many-short", a.many, a.seeds[0]


def metropolis_states(q, scene, ref, a, seed):
    """Final states of a metropolis run of a.burn steps (16384 chains, SIR start), cached."""
    path = os.path.join(a.out, f"metropolis_states_seed{seed}.npz")
    if not os.path.exists(path):
        s = RunSession.new(RunSpec("metropolis", scene, a.burn, chains=16384, seed=seed + 1000), reference=ref,
                           queue=q)
        s.advance(progress=None)
        save_states(path, s.ens.states(), s.state_source())
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default="full-fixdt")
    ap.add_argument("--g", type=float, default=100.0)
    ap.add_argument("--ra", type=float, default=0.025)
    ap.add_argument("--steps", type=float, default=1e8)
    ap.add_argument("--burn", type=float, default=1e8, help="metropolis steps before the metro arm")
    ap.add_argument("--seeds", type=lambda t: [int(x) for x in t.split(",")], default=[57, 58, 59])
    ap.add_argument("--few", type=int, default=1024)
    ap.add_argument("--many", type=int, default=65536)
    ap.add_argument("--precision", default="f64")
    ap.add_argument("--out", default="results/start_hypothesis")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    q = get_queue()
    scene = Scene.cell(a.g, a.ra)
    ref = reference(scene=scene, queue=q)
    print(f"device: {queue_info(q).label}; {a.variant} {scene.label()} {a.precision}, {a.steps:.3g} steps per arm")
    heads = " | ".join(f"{lo}-{hi} deg: z / z^2" for lo, hi in REGIONS)
    print(f"| arm | chains | steps/chain | seed | eps | MCSE | eps/MCSE | {heads} | above 160 deg: relative deviation "
          f"± s.e. (z) | acceptance |")
    print("|---" * (9 + len(REGIONS)) + "|")
    rows = []
    for arm, chains, seed in arms(a):
        path = os.path.join(a.out, f"{arm}_c{chains}_seed{seed}_{a.steps:.0e}.npz")
        if not os.path.exists(path):
            start = metropolis_states(q, scene, ref, a, seed) if arm == "metro" else "exact"
            spec = RunSpec(a.variant, scene, a.steps, chains=chains, seed=seed, precision=a.precision, start=start)
            s = RunSession.new(spec, reference=ref, queue=q)
            s.advance(progress=None, label=f"{arm} seed {seed}")
            save_run(path, s.record())
        rec = load_run(path)
        z = [region_deviation(rec["counts_by_group"], ref, scene.bin_solid_angles, scene.edges_deg, lo, hi)
             for lo, hi in REGIONS]
        above = region_deviation(rec["counts_by_group"], ref, scene.bin_solid_angles, scene.edges_deg, 160, 180)
        row = dict(arm=arm, chains=chains, seed=seed, steps=int(rec["steps"]), eps=float(rec["eps"]),
                   mcse=float(rec["eps_mcse"]), acceptance=float(rec["acceptance"]),
                   regions={f"{lo}-{hi}": d for (lo, hi), d in zip(REGIONS, z)}, above_160=above,
                   err_steps=rec["err_steps"].tolist(), err_eps=rec["err_eps"].tolist(),
                   err_mcse=rec["err_mcse"].tolist())
        rows.append(row)
        cells = " | ".join(f"{d['mean_z']:+.2f} / {d['chi2_per_bin']:.2f}" for d in z)
        print(f"| {arm} | {chains} | {int(rec['steps']) // chains} | {seed} | {row['eps']:.4f} | {row['mcse']:.4f} | "
              f"{row['eps'] / row['mcse']:.2f} | {cells} | {above['rel_dev']:+.4f} ± {above['rel_dev_err']:.4f} "
              f"({above['rel_dev'] / above['rel_dev_err']:+.1f}) | {row['acceptance']:.3f} |", flush=True)
    with open(os.path.join(a.out, "summary.json"), "w") as fh:
        json.dump(dict(variant=a.variant, scene=scene.as_dict(), steps=a.steps, burn=a.burn, rows=rows), fh)
    for arm in ("sir", "metro"):
        r = [x for x in rows if x["arm"] == arm]
        ratio = np.sqrt(np.mean([x["eps"] ** 2 for x in r]) / np.mean([x["mcse"] ** 2 for x in r]))
        dev = np.mean([x["above_160"]["rel_dev"] for x in r])
        dev_err = np.sqrt(np.sum([x["above_160"]["rel_dev_err"] ** 2 for x in r])) / len(r)
        print(f"{arm}: rms eps / rms MCSE over {len(r)} seeds {ratio:.2f}; mean relative deviation above 160 deg "
              f"{dev:+.4f} ± {dev_err:.4f}")


if __name__ == "__main__":
    main()
