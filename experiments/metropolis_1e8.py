"""Issue check: 1e8 steps of `metropolis` per grid cell against a reference
with eps_est <= 1e-3; the measured eps next to the reference-free MCSE estimate.

    python experiments/metropolis_1e8.py [--steps 1e8] [--target 1e-3] [--out results/metropolis_1e8]
"""
import argparse
import os

from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.mcmc.run import run, save_run
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.monte_carlo import reference_to_eps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=float, default=1e8)
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--target", type=float, default=1e-3)
    ap.add_argument("--out", default="results/metropolis_1e8")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    q = get_queue()
    print(f"device: {queue_info(q).label}")
    print("| cell | reference samples | ref eps_est | ref s | steps | eps | eps_Omega | MCSE estimate | "
          "MCSE/eps | acceptance | steps/s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for g in GRID_G:
        for ra in GRID_RA:
            sc = Scene.cell(g, ra)
            ref = reference_to_eps(a.target, scene=sc, queue=q, progress=True)
            rec = run("metropolis", scene=sc, steps=a.steps, chains=a.chains, seed=11, reference=ref, queue=q)
            save_run(os.path.join(a.out, f"g{g:g}_ra{ra:g}.npz"), rec)
            print(f"| {sc.label()} | {ref['samples']:.3g} | {ref['eps_est']:.3g} | {ref['seconds']:.0f} | "
                  f"{int(rec['steps']):.3g} | {float(rec['eps']):.4g} | {float(rec['eps_omega']):.4g} | "
                  f"{float(rec['eps_mcse']):.4g} | {float(rec['eps_mcse']) / float(rec['eps']):.2f} | "
                  f"{float(rec['acceptance']):.3f} | {float(rec['steps_per_s']):.3g} |", flush=True)


if __name__ == "__main__":
    main()
