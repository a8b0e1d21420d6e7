"""lrt-cl sweep: grid cells x variants into a resumable results directory."""
from __future__ import annotations

from lrt_cl.cli.arguments import floats, print_flushed
from lrt_cl.core.errors import UsageError
from lrt_cl.study.sweeper import resume, sweep


def main(a) -> None:
    quiet = a.quiet
    log = print_flushed
    variants = None if a.variants is None else [v.name for v in a.variants]     # the manifest's names
    g = None if a.g is None else floats("g", a.g)
    ra = None if a.ra is None else floats("ra", a.ra)
    # what was given on the command line, under the manifest's names (None: not given)
    given = dict(g=g, ra=ra, variants=variants, steps=a.steps, seconds=a.seconds, target_mcse=a.target_mcse,
                 chains=a.chains,
                 reference_method=a.reference_method, reference_samples=a.reference_samples,
                 reference_eps=a.reference_eps, precision=a.precision, seed=a.seed, estimator=a.estimator)
    if a.resume:
        if a.out:
            raise UsageError("--resume DIR writes into DIR; do not combine it with --out")
        resume(a.resume, device=a.device, dask=a.dask, quiet=quiet, checkpoint_interval=a.checkpoint_interval,
               log=log, expect=given)
        out = a.resume
    else:
        if not a.out or not (a.steps or a.seconds or a.target_mcse):
            raise UsageError("a new sweep needs --steps N, --seconds S or --target-mcse E, and --out DIR "
                             "(or --resume DIR)")
        # what was not given takes sweep()'s defaults; steps stays None with --seconds alone
        chosen = {k: v for k, v in given.items() if v is not None and k != "steps"}
        sweep(a.out, steps=a.steps, **chosen, checkpoint_interval=a.checkpoint_interval, device=a.device,
              dask=a.dask, quiet=quiet, log=log)
        out = a.out
    print(f"results: {out} (plot them with: lrt-cl plot {out})")
