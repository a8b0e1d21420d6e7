"""Issue 7.1: the preprint's experiment -- all nine variants on the 2x2 grid,
equal chain-steps per run, against the quadrature references (stated error
<= 1e-10; --reference-eps sets another target).

    python experiments/study_preprint.py --steps 2e7 [--out results/study/preprint] [--reference-eps E]

Resumable: run the same command again after an interruption.  Writes the sweep
(manifest, runs, references), figures 2-6 and summary.md (`lrt-cl plot`).
"""
import argparse
import os
import sys
import time

from lrt_cl.report.plotting import plot_results
from lrt_cl.study.results_dir import MANIFEST
from lrt_cl.study.sweeper import resume, sweep


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, default=2e7, help="chain-steps per run")
    ap.add_argument("--chains", type=int, default=16384)
    ap.add_argument("--reference-eps", type=float, default=None, help="the quadrature's error target (default 1e-10)")
    ap.add_argument("--precision", default="f64", choices=("f64", "f32"))
    ap.add_argument("--out", default="results/study/preprint")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    t0 = time.time()
    if os.path.isfile(os.path.join(a.out, MANIFEST)):
        resume(a.out, quiet=a.quiet)
    else:
        sweep(a.out, steps=a.steps, chains=a.chains, reference_eps=a.reference_eps, precision=a.precision,
              quiet=a.quiet)
    plot_results(a.out)
    print(f"done in {time.time() - t0:.0f} s: {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
