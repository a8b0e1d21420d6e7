"""lrt-cl reference: a reference density of one cell, written to a file."""
from __future__ import annotations

from lrt_cl.core.errors import UsageError
from lrt_cl.core.precision import Precision
from lrt_cl.core.results_io import check_writable
from lrt_cl.core.scene import Scene
from lrt_cl.references.methods import reference
from lrt_cl.references.store import describe_reference, save_reference


def main(a) -> None:
    check_writable(a.out)
    scene = Scene.cell(a.g, a.ra)
    mc = {}
    if a.method == "quadrature":
        given = [flag for flag, v in (("--samples", a.samples), ("--batches", a.batches)) if v is not None]
        if a.precision != Precision.F64:
            given.append("--precision")
        if given:
            raise UsageError(f"{', '.join(given)} apply to --method mc only (the quadrature is float64)")
    else:
        mc = dict(precision=a.precision, seed=a.seed)
        if a.batches is not None:
            mc["batches"] = a.batches
    ref = reference(scene=scene, method=a.method, eps=a.eps, samples=a.samples, device=a.device,
                    cache=not a.no_cache, progress=None if not a.quiet else False, **mc)
    save_reference(a.out, ref)
    print(f"{scene.label()}: reference: {describe_reference(ref)} -> {a.out}")
