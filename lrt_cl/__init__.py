"""lrt_cl: Langevin Monte Carlo ray tracing on OpenCL.

Python API (mirrors the CLI):
    lrt_cl.reference(g, ra, method=..., ...)  -> reference density record (quadrature or mc)
    lrt_cl.run(variant, g, ra, steps, ...)  -> run record
    lrt_cl.RunSession.new(lrt_cl.RunSpec(variant, scene, steps, ...)).advance(); .record(), .ens.states()
                                            -> a run in pieces, its chains; .config: its RunConfig
    lrt_cl.save_states(path, states, source), lrt_cl.load_states(path)  -> a start for another run
    lrt_cl.sweep(out, g=..., ra=..., variants=..., steps=...)  -> manifest of a results directory
    lrt_cl.resume(out), lrt_cl.load_results(out), lrt_cl.plot_results(out)
    lrt_cl.Scene, lrt_cl.VARIANTS, lrt_cl.list_devices()

The subpackages are layers, each importing only those before it (docs/architecture.md):
core, opencl, programs, references, mcmc, study, report, cli.
"""
# before anything asks the ICD loader for its platforms (it reads its variables once)
from lrt_cl.opencl import icd

icd.STATUS.update(icd.register())

from lrt_cl.core.scene import Scene  # noqa: E402
from lrt_cl.core.variants import VARIANTS, get_variant  # noqa: E402
from lrt_cl.core.version import __version__  # noqa: E402
from lrt_cl.mcmc.run import RunSession, load_run, run  # noqa: E402
from lrt_cl.mcmc.run_config import RunConfig, RunSpec  # noqa: E402
from lrt_cl.mcmc.start import load_states, save_states  # noqa: E402
from lrt_cl.opencl.devices import list_devices  # noqa: E402
from lrt_cl.references.methods import reference  # noqa: E402
from lrt_cl.references.store import load_reference  # noqa: E402
from lrt_cl.study.sweeper import load_results, resume, sweep  # noqa: E402


def __getattr__(name: str):
    # plot_results loads matplotlib on first use: importing lrt_cl leaves it (and a notebook's backend) alone
    if name == "plot_results":
        from lrt_cl.report.plotting import plot_results
        return plot_results
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["RunConfig", "RunSession", "RunSpec", "Scene", "VARIANTS", "__version__", "get_variant", "list_devices",
           "load_reference", "load_results", "load_run", "load_states", "plot_results", "reference", "resume", "run",
           "save_states", "sweep"]
