"""lrt-cl bench: chain-steps per second of every variant, with the device's peak."""
from __future__ import annotations

import json

from lrt_cl.cli.arguments import precision_list
from lrt_cl.core.errors import UsageError
from lrt_cl.study.bench import run_bench


def main(a) -> None:
    variants = a.variants
    precisions = precision_list(a.precisions)
    devices = "all" if a.device and "all" in a.device else a.device

    def emit(r):
        if a.json:
            print(json.dumps(r), flush=True)
        elif r.get("peer") == "jax":
            if "skipped" in r:
                print(f"jax peer: not timed ({r['skipped']})", flush=True)
            else:
                ratio = "" if r["ratio"] is None else f"  lrt_cl {r['ratio']:.2f}x"
                print(f"jax peer ({r['variant']}, {r['precision']}): {r['steps_per_s']:.3g} steps/s "
                      f"[{r['min']:.3g}, {r['max']:.3g}]{ratio}", flush=True)
        elif r.get("peer"):
            print(f"numpy peer (metropolis, f64): {r['steps_per_s']:.3g} steps/s "
                  f"[{r['min']:.3g}, {r['max']:.3g}]", flush=True)
        elif r.get("reference") == "mc":
            print(f"{r['device'][-40:]:<40} {r['precision']} reference mc, binned on the {r['binning']:<6} "
                  f"{r['samples_per_s']:10.3g} samples/s [{r['min']:.3g}, {r['max']:.3g}]", flush=True)
        elif r.get("reference") == "quadrature":
            print(f"{r['device'][-40:]:<40} f64 reference quadrature: {r['seconds']:.2f} s to eps_est "
                  f"{r['eps_est']:.2g} ({r['nodes']:.3g} nodes, {r['nodes_per_s']:.3g}/s)", flush=True)
        elif "time_to_eps" in r:
            print(f"{r['device'][-40:]:<40} {r['precision']} {r['variant']:<14} time to eps {r['eps']:g}: "
                  f"{r['predicted_seconds']:10.3g} s ({r['predicted_steps']:.3g} steps; eps^2 s "
                  f"{r['eps2_seconds']:.3g} from a {r['pilot_seconds']:.1f} s pilot"
                  f"{'' if r['settled'] else ', not settled'})", flush=True)
        else:
            layout = r['layout'] + (f"/{r['width']}" if r['layout'] != "fused" else "")
            print(f"{r['device'][-40:]:<40} {r['precision']} {r['variant']:<14} {layout:<8} "
                  f"{r['steps_per_s']:10.3g} steps/s "
                  f"[{r['min']:.3g}, {r['max']:.3g}]  {r['gflops']:6.2f} GFLOP/s of {r['peak_gflops']:.1f} peak"
                  f"  acc {r['acceptance']:.3f}  invalid {r['invalid_rate']:.3f}"
                  + (f"  steal {100 * r['steal']:.0f}%" if r.get("steal") is not None else ""), flush=True)
    if a.pilot_seconds is not None and a.time_to_eps is None:
        raise UsageError("--pilot-seconds applies to --time-to-eps only")
    run_bench(variants, precisions, devices, chains=a.chains, steps=a.steps, repeats=a.repeats, g=a.g, ra=a.ra,
              numpy_peer=not a.no_numpy, layouts=[x.strip() for x in a.layouts.split(",") if x.strip()], emit=emit,
              references=a.reference, time_to_eps=a.time_to_eps, pilot_seconds=a.pilot_seconds,
              jax_peer=not a.no_jax)
