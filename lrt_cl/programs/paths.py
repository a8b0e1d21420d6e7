"""Batch evaluation of light paths on the device (kernels/model/path.h)."""
from __future__ import annotations

import numpy as np
import pyopencl.array as cla

from lrt_cl.core.buffers import constraint_count
from lrt_cl.core.errors import UsageError
from lrt_cl.core.precision import real_dtype
from lrt_cl.core.scene import Scene
from lrt_cl.opencl.devices import local_size_for
from lrt_cl.opencl.kernel_build import build_program, cell_buffer, kernel


def evaluate_paths(queue, scene: Scene, states, precision: str = "f64",
                   scalar_constraints: bool = False, local_size: int | None = None) -> dict:
    """Evaluate states (n x 6 array of v1, w) with the OpenCL path kernel.

    Returns numpy arrays: ``valid`` (bool), ``log_i``, ``cos_alpha``, ``bin``,
    ``constraints`` (n x 7, or n x 4 for the scalar form)."""
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != 6:
        raise UsageError(f"states must have shape (n, 6), got {states.shape}")
    n = states.shape[0]
    dt = real_dtype(precision)
    nc = constraint_count(scalar_constraints)
    prg = build_program(queue.context, scene, precision, "entry/paths.cl",
                        {"LRT_SCALAR_CONSTRAINTS": int(scalar_constraints)})
    d_states = cla.to_device(queue, np.ascontiguousarray(states, dtype=dt))
    out = {
        "valid": cla.empty(queue, n, np.int32),
        "log_i": cla.empty(queue, n, dt),
        "cos_alpha": cla.empty(queue, n, dt),
        "bin": cla.empty(queue, n, np.int32),
        "constraints": cla.empty(queue, n * nc, dt),
    }
    if n:
        kernel(prg, "eval_paths")(queue, (n,), local_size_for(queue.device, (n,), local_size),
                                     cell_buffer(queue, scene, precision), d_states.data, out["valid"].data,
                                     out["log_i"].data, out["cos_alpha"].data, out["bin"].data, out["constraints"].data)
    res = {k: v.get() for k, v in out.items()}
    res["valid"] = res["valid"].astype(bool)
    res["constraints"] = res["constraints"].reshape(n, nc)
    return res
