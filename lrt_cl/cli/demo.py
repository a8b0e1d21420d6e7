"""lrt-cl demo: a ten-minute sweep of the 2x2 grid x nine variants, then its figures."""
from __future__ import annotations

import os
from typing import Any

from lrt_cl.cli.arguments import print_flushed
from lrt_cl.report.plotting import plot_references, plot_results
from lrt_cl.study.results_dir import cell_name
from lrt_cl.study.sweeper import load_results, resume, sweep


def main(a) -> None:
    """A sweep of the 2x2 grid and all nine variants at a budget that takes
    about ten minutes on a 2-core CPU, then the figures."""
    log = print_flushed
    budget: dict[str, Any] = dict(steps=None, seconds=a.seconds) if a.steps is None else dict(steps=a.steps,
                                                                                             seconds=None)
    if os.path.isfile(os.path.join(a.out, "manifest.json")):
        log(f"{a.out} holds a demo sweep: resuming it (finished runs are kept)")
        resume(a.out, device=a.device, quiet=a.quiet, log=log,
               expect=dict(budget, reference_method=a.reference_method, reference_samples=a.samples,
                           reference_eps=a.reference_eps, chains=a.chains, seed=a.seed, precision=a.precision))
    else:
        # the preprint's reproduction: its estimator, the current states' histogram, named (the runs hold both)
        sweep(a.out, **budget, chains=a.chains, seed=a.seed, precision=a.precision,
              reference_method=a.reference_method, reference_samples=a.samples, reference_eps=a.reference_eps,
              estimator="current", device=a.device, quiet=a.quiet, log=log)
    paths = plot_results(a.out)
    res = load_results(a.out)
    refs = {}
    for g in res["manifest"]["params"]["g"]:
        for ra in res["manifest"]["params"]["ra"]:
            refs[(g, ra)] = res["references"][cell_name(g, ra)]
    ref_fig = os.path.join(a.out, "references.png")
    plot_references(refs, ref_fig)
    print("figures and summary:")
    for p in [ref_fig] + paths:
        print("  " + p)
