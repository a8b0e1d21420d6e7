"""Built programs kept on disk, so that a process builds a program only where no process
built it on the same device before.

PoCL keeps its own cache of compiled kernels; Intel's CPU runtime keeps none, and builds
the fused step from source in 8-9 s on a 2-core EPYC, in every process (a run, a probe's
child, a test worker), against about 0.01 s from its binary.  So every device's binaries
are kept in $LRT_CL_CACHE/programs, keyed by the device (cache.device_key: platform,
driver, the build-changing environment), every kernel source file, the generated source
and the build options.

A program created from a binary has no argument information on Intel's runtime
(clGetKernelArgInfo: KERNEL_ARG_INFO_NOT_AVAILABLE), which kernel_build.typed_kernel
needs; so each kernel's argument type names are kept beside the binary, as the program
built from source reported them.  A binary the driver refuses is built from source again.
LRT_CL_PROGRAM_CACHE=0 builds everything from source.
"""
from __future__ import annotations

import hashlib
import json
import os
import warnings
import weakref
from typing import Any

import pyopencl as cl

from lrt_cl.core.cache import cache_dir, device_key
from lrt_cl.core.results_io import write_bytes_atomic
from lrt_cl.opencl.kernel_sources import sources_hash

ENV_SWITCH = "LRT_CL_PROGRAM_CACHE"

#: per (program handle, kernel name), the argument type names of programs made from binaries
_ARG_TYPES: dict[tuple[int, str], list[str]] = {}


def _key(device, source: str, options: list) -> str:
    # pyopencl's version: lib/rng.h includes its random123 headers from pyopencl's include folder
    text = json.dumps(dict(device=device_key(device), kernels=sources_hash(), source=source, options=options,
                           pyopencl=cl.VERSION_TEXT), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _paths(key: str) -> tuple[str, str]:
    base = os.path.join(cache_dir(), "programs", key)
    return base + ".bin", base + ".json"


def build(context: cl.Context, source: str, options: list) -> cl.Program:
    """The program of `source` built with `options` for the context's one device: from the
    kept binary where there is one, else from source (and kept).  Raises what the driver
    raises for a source it refuses (kernel_build turns it into KernelBuildError)."""
    (device,) = context.devices
    if os.environ.get(ENV_SWITCH, "1") == "0":
        return _from_source(context, source, options)
    bin_path, info_path = _paths(_key(device, source, options))
    try:
        with open(bin_path, "rb") as f:
            binary = f.read()
        with open(info_path) as f:
            arg_types = json.load(f)
        prg = cl.Program(context, [device], [binary]).build(options=options)
    except (OSError, ValueError, cl.Error):
        prg = None                        # none kept, a torn pair, or a binary the driver refuses
    if prg is not None:
        for name, types in arg_types.items():
            _ARG_TYPES[(prg.int_ptr, name)] = types
        # forgotten with the program: a later program may get the same handle
        weakref.finalize(prg, _forget, prg.int_ptr)
        return prg
    prg = _from_source(context, source, options)
    _keep(prg, bin_path, info_path)
    return prg


def _forget(handle: int) -> None:
    for key in [k for k in _ARG_TYPES if k[0] == handle]:
        del _ARG_TYPES[key]


def _from_source(context: cl.Context, source: str, options: list) -> cl.Program:
    # cache_dir=False: pyopencl's own binary cache would give programs without argument info
    return cl.Program(context, source).build(options=options, cache_dir=False)  # type: ignore[arg-type]


def _keep(prg: cl.Program, bin_path: str, info_path: str) -> None:
    """Write the binary and its kernels' argument type names, each whole before its name
    appears (several processes build the same program at once); a cache that cannot be
    written is no error."""
    try:
        binaries: Any = prg.get_info(cl.program_info.BINARIES)
        (binary,) = binaries
        arg_types = {k.function_name: [str(k.get_arg_info(a, cl.kernel_arg_info.TYPE_NAME)).strip()
                                       for a in range(k.num_args)] for k in prg.all_kernels()}
        os.makedirs(os.path.dirname(bin_path), exist_ok=True)
        write_bytes_atomic(info_path, json.dumps(arg_types).encode())
        write_bytes_atomic(bin_path, bytes(binary))
    except (OSError, cl.Error) as e:
        warnings.warn(f"a built program was not kept in {os.path.dirname(bin_path)}: {e}", RuntimeWarning,
                      stacklevel=3)


def arg_type_names(kernel: cl.Kernel) -> list[str] | None:
    """The argument type names of a kernel of a program made from a kept binary (None for a
    program built from source, which reports them itself)."""
    program: Any = kernel.get_info(cl.kernel_info.PROGRAM)
    name: Any = kernel.get_info(cl.kernel_info.FUNCTION_NAME)
    return _ARG_TYPES.get((program.int_ptr, name))
