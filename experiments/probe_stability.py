"""The width probe's choice, probed afresh several times (a fresh verdict file each):
the width taken and each width's timed seconds per run of the workload, for a few
programs, to see whether the choice is stable (docs/stability.md, "Widths by trial").

    python experiments/probe_stability.py [--repeats 3] [--programs metropolis-T1:f64,full:f64]
"""
import argparse
import os
import tempfile

from lrt_cl.core.variants import StepBuild, get_variant
from lrt_cl.opencl import probe as probe_engine
from lrt_cl.programs import layout
from lrt_cl.programs.device_choice import get_queue


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--programs", default="metropolis-T1:f64,metropolis:f32,full:f64",
                    help="comma-separated variant:precision")
    ap.add_argument("--device", default=None)
    a = ap.parse_args()
    q = get_queue(a.device)
    for spec in a.programs.split(","):
        name, precision = spec.split(":")
        program = layout.chains_program(StepBuild(get_variant(name), precision))
        for _ in range(a.repeats):
            os.environ[probe_engine.ENV_CACHE_FILE] = os.path.join(tempfile.mkdtemp(), "widths.json")
            v = probe_engine.probe(q.device, program)
            ms = {w: round(t.get("seconds", float("nan")) * 1e3, 3) for w, t in v.tried.items()}
            print(f"{program.label()}: width {v.width}; ms per run {ms}", flush=True)


if __name__ == "__main__":
    main()
