"""lrt_cl: Langevin Monte Carlo ray tracing on OpenCL.

Python API (mirrors the CLI):
    lrt_cl.reference(g, ra, method=..., ...)  -> reference density record (quadrature or mc)
    lrt_cl.run(variant, g, ra, steps, ...)  -> run record
    lrt_cl.sweep(out, g=..., ra=..., variants=..., steps=...)  -> manifest of a results directory
    lrt_cl.resume(out), lrt_cl.load_results(out), lrt_cl.plot_results(out)
    lrt_cl.Scene, lrt_cl.VARIANTS, lrt_cl.list_devices()
"""
__version__ = "0.1.0"

from .device import list_devices  # noqa: E402
from .reference import load_reference, reference  # noqa: E402
from .run import load_run, run  # noqa: E402
from .scene import Scene  # noqa: E402
from .sweeper import load_results, resume, sweep  # noqa: E402
from .plotting import plot_results  # noqa: E402
from .variants import VARIANTS, get_variant  # noqa: E402

__all__ = ["Scene", "VARIANTS", "get_variant", "list_devices", "load_reference", "load_results", "load_run",
           "plot_results", "reference", "resume", "run", "sweep"]
