"""The one place that loads kernel sources, sets build options and caches programs.

A program is the kernel sources of ``kernels/`` behind a generated header that
holds the scene's geometry (``-D``-style defines and the cos-edge table of the
alpha histogram), the layout of its cell (``cell_t``) and the compile-time options
of a build (precision, variant switches).  Built programs are cached per (context,
header, entry file).

The cell -- glossiness and hole radius, the values a study varies -- is not compiled
in: the kernels that evaluate paths take it as a ``__constant cell_t *`` argument
(``cell_buffer``), so that one program serves every cell of the grid and the
drivers compile each kernel once, not once per cell.
"""
from __future__ import annotations

import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any, Protocol, cast

import numpy as np
import pyopencl as cl

from lrt_cl.core.buffers import header_defines
from lrt_cl.core.build_switches import check_switches
from lrt_cl.core.errors import DeviceChoiceError, KernelBuildError
from lrt_cl.core.precision import Precision, real_dtype
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import STEP_PARAM_FIELDS
from lrt_cl.opencl import program_cache
from lrt_cl.opencl.kernel_sources import kernel_dir


def _literal(x: float) -> str:
    return repr(float(x))


#: the fields of the cell (kernels/model/scene.h's cell_t, in the build's real type, in this
#: order): the scene values that change between the cells of a study
CELL_FIELDS = ("g1", "g2", "ra", "inv_ra", "lobe_tol1", "lobe_tol2", "inv_lobe_tol1", "inv_lobe_tol2",
               "log_lobe_norm1")


def cell_values(scene: Scene, precision: str) -> np.ndarray:
    """The cell of `scene` as the kernels read it (CELL_FIELDS, in the build's real type).
    Reciprocals are formed from the values already rounded to that type, in that type:
    what the compiler made of the same expressions of literals (float32 builds take
    -cl-single-precision-constant), so that a cell passed at run time has the bits a
    compiled-in one had."""
    r = real_dtype(precision)
    d1, d2 = scene.lobe_tolerances
    g1, g2, ra, d1, d2 = (r(x) for x in (scene.g1, scene.g2, scene.ra, d1, d2))
    one = r(1.0)
    values = (g1, g2, ra, one / ra, d1, d2, one / d1, one / d2,
              r(math.log((scene.g1 + 1.0) / (2.0 * math.pi))))
    return np.array(values, dtype=r)


_CELLS: dict = {}


def cell_buffer(queue: cl.CommandQueue, scene: Scene, precision: str) -> cl.Buffer:
    """The cell of `scene` in a device buffer, the first argument of every kernel that
    evaluates a path (cached per context)."""
    context = queue.context
    key = (context.int_ptr, scene, precision)
    buf = _CELLS.get(key)
    if buf is None:
        host = cell_values(scene, precision)
        buf = cl.Buffer(context, cl.mem_flags.READ_ONLY, host.nbytes)
        # written by clEnqueueWriteBuffer, not COPY_HOST_PTR: Oclgrind's check of uninitialised
        # values takes only the former's bytes as written
        cl.enqueue_copy(queue, buf, host, is_blocking=True)
        _CELLS[key] = buf
    return buf


def scene_header(scene: Scene, precision: str, options: dict | None = None) -> str:
    """The generated header: every constant a kernel may read, and the cell's layout.
    Of the scene only the geometry (f, a, the bins) and whether both mirrors have the
    same glossiness are compiled in; the cell itself is a kernel argument (cell_buffer)."""
    precision = Precision.of(precision)
    defines = {
        "LRT_DOUBLE": 1 if precision == Precision.F64 else 0,
        "LRT_F": _literal(scene.f),
        "LRT_A": _literal(scene.a),
        "LRT_B2": _literal(scene.a ** 2 - scene.f ** 2),
        "LRT_SAME_GLOSS": int(scene.g1 == scene.g2),
        "LRT_NBINS": scene.bins,
        "LRT_BIN_SEARCH_TOP": 1 << max(0, (scene.bins - 1).bit_length() - 1) if scene.bins > 1 else 0,
        "LRT_SCALAR_CONSTRAINTS": 0,
        "LRT_EXPECTED": 1,          # the steps store their expected-value pairs (kernels/chain/state.h)
    }
    defines.update(options or {})
    check_switches(defines)
    defines.update(header_defines(defines))
    lines = [f"#define {k} {v}" for k, v in defines.items()]
    lines.append("#include \"lib/real.h\"")
    lines.append("typedef struct { " + " ".join(f"scalar_t {f};" for f in CELL_FIELDS) + " } cell_t;")
    # the step parameters: the struct, the kernels' arguments and the struct's value from them
    lines.append("typedef struct { " + " ".join(f"scalar_t {f};" for f in STEP_PARAM_FIELDS) + " } step_params_t;")
    lines.append("#define STEP_PARAM_ARGS " + ", ".join(f"scalar_t {f}" for f in STEP_PARAM_FIELDS))
    lines.append("#define STEP_PARAMS {" + ", ".join(STEP_PARAM_FIELDS) + "}")
    edges = ", ".join(_literal(c) for c in scene.cos_edges)
    lines.append(f"__constant scalar_t COS_EDGES[{scene.bins + 1}] = {{{edges}}};")
    return "\n".join(lines) + "\n"


_PROGRAMS: dict = {}


def build_program(context: cl.Context, scene: Scene, precision: str, entry: str,
                  options: dict | None = None) -> cl.Program:
    """Build kernels/<entry> for the scene and options (cached per context)."""
    if precision == Precision.F64 and not all(d.double_fp_config for d in context.devices):
        names = ", ".join(d.name for d in context.devices)
        raise DeviceChoiceError(f"float64 requested but device {names} has no fp64 support; use --precision f32")
    header = scene_header(scene, precision, options)
    key = (context.int_ptr, header, entry)
    prg = _PROGRAMS.get(key)
    if prg is None:
        src = header + f"#include \"{entry}\"\n"
        # the argument info for typed_kernel
        build_opts = ["-I", kernel_dir(), "-I", cl._find_pyopencl_include_path().strip('"'), "-cl-kernel-arg-info"]
        if precision == Precision.F32:
            build_opts.append("-cl-single-precision-constant")
        # from the binary kept on disk where this device built it before (program_cache)
        try:
            with warnings.catch_warnings(record=True) as said:
                warnings.simplefilter("always", cl.CompilerWarning)
                prg = program_cache.build(context, src, build_opts)
            _pass_on_warnings(said)
        except cl.Error as e:
            # a refused program comes as RuntimeError (BUILD_PROGRAM_FAILURE, INVALID_BUILD_OPTIONS
            # from PoCL) or LogicError (an invalid option, from other drivers); out of memory is not
            # the compiler's verdict
            if isinstance(e, cl.MemoryError):
                raise
            raise _build_error(entry, build_opts, src, e) from None
        _PROGRAMS[key] = prg
    return prg


def _pass_on_warnings(said: list) -> None:
    """Warn again of what a successful build said, unless it is only a driver's report of its
    stages (Intel's runtime logs "Compilation started ... Done." and its vectoriser's remarks
    for every build): a log with a compiler's warning or error line is shown."""
    for w in said:
        text = str(w.message)
        if not issubclass(w.category, cl.CompilerWarning) or "warning:" in text or "error" in text.lower():
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _build_error(entry: str, build_opts: list, src: str, error: Exception) -> KernelBuildError:
    """The compiler's refusal of kernels/<entry>, its own error line first, with the generated
    source saved (it includes the entry from the -I folder, so the saved file and the options
    rebuild it)."""
    fd, path = tempfile.mkstemp(prefix=f"lrt-cl-build-{Path(entry).stem}-", suffix=".cl")
    with os.fdopen(fd, "w") as f:
        f.write(src)
    line = compiler_line(str(error))
    return KernelBuildError(f"kernels/{entry} does not build: {line} (options {' '.join(build_opts)}; generated "
                            f"source saved in {path})", entry, tuple(build_opts), path, line)


#: the words of a build log's line that says what is wrong (clang's "error:", PoCL's "Invalid
#: build option", LLVM's "LLVM ERROR")
_ERROR_WORDS = ("error", "invalid", "unknown", "fatal")


def compiler_line(text: str) -> str:
    """The compiler's own line in pyopencl's text of a failed build: the first line of the
    build log that names an error, else the log's first line, else pyopencl's first line.
    pyopencl's text is its summary ("clBuildProgram failed: ..."), "Build on <device>:", the
    log, "(options: ...)"; the include paths of the options hide nothing this way."""
    lines = [x.strip() for x in text.strip().splitlines() if x.strip()]
    log = [x for x in lines if not x.startswith(("clBuildProgram failed", "Build on <", "(options:"))]
    hit = next((x for x in log if any(w in x.lower() for w in _ERROR_WORDS)), None)
    return hit or (log[0] if log else lines[0] if lines else "no build log")


#: the canary: a kernel that every OpenCL C compiler builds, none of the project's sources in it
CANARY_SOURCE = "__kernel void canary(__global int *out) { out[get_global_id(0)] = (int)get_global_id(0) + 1; }"

_CANARIES: dict = {}
_CANARY_OBJECTS: list = []


def canary_error(device: cl.Device) -> str | None:
    """None where `device` builds and runs the canary kernel, else the compiler's (or the
    driver's) one line: the test of a device that builds nothing, independent of our kernels,
    so that a broken kernel of ours never passes for a broken device.  Tried once a process
    (a fresh build: the environment, POCL_EXTRA_BUILD_FLAGS say, decides it)."""
    key = device.int_ptr
    if key not in _CANARIES:
        try:
            context = cl.Context([device])
            queue = cl.CommandQueue(context)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", cl.CompilerWarning)     # Intel's build log of a success
                prg = cl.Program(context, CANARY_SOURCE).build(cache_dir=False)  # type: ignore[arg-type]
            out = np.zeros(4, np.int32)
            buf = cl.Buffer(context, cl.mem_flags.WRITE_ONLY, out.nbytes)
            prg.canary(queue, (4,), None, buf)
            cl.enqueue_copy(queue, out, buf, is_blocking=True)
            ok = out.tolist() == [1, 2, 3, 4]
            _CANARIES[key] = None if ok else f"the canary kernel ran wrong: {out.tolist()}"
            # held for the process: Intel's runtime frees a dropped context, and the frame's objects
            # would be released in no set order
            _CANARY_OBJECTS.append((context, queue, prg, buf))
        except cl.MemoryError:
            raise                          # the machine's memory, not the compiler
        except cl.Error as e:
            _CANARIES[key] = compiler_line(str(e))
    return _CANARIES[key]


#: the dtypes of the scalar kernel arguments, by the type name the program reports (typedefs
#: as written: real_t and scalar_t are the build's real; real_t is a scalar in every kernel
#: argument list, the width-generic kernels taking scalar_t)
_ARG_TYPES = {"uint": np.uint32, "ulong": np.uint64, "int": np.int32, "float": np.float32,
              "double": np.float64}


def kernel_arg_dtypes(kernel: cl.Kernel, precision: str) -> list:
    """The host dtype of each argument of a kernel, from the types its own argument list
    gives (the programs are built with -cl-kernel-arg-info): None for a buffer."""
    types = {**_ARG_TYPES, "real_t": real_dtype(precision), "scalar_t": real_dtype(precision)}
    dtypes: list = []
    n_args: Any = kernel.get_info(cl.kernel_info.NUM_ARGS)
    kept = program_cache.arg_type_names(kernel)
    for a in range(n_args):
        type_name = kept[a] if kept is not None else str(kernel.get_arg_info(a, cl.kernel_arg_info.TYPE_NAME)).strip()
        if type_name.endswith("*"):
            dtypes.append(None)
        elif type_name in types:
            dtypes.append(types[type_name])
        else:
            name = kernel.get_info(cl.kernel_info.FUNCTION_NAME)
            raise TypeError(f"kernel {name} argument {a}: type {type_name!r} has no host dtype")
    return dtypes


class Launch(Protocol):
    """A kernel as the host launches it: (queue, global size, local size or None, arguments:
    device buffers (an array's .data) and numpy scalars)."""

    def __call__(self, queue: cl.CommandQueue, global_size: tuple, local_size: tuple | None,
                 *args: Any) -> cl.Event: ...


def kernel(program: cl.Program, name: str) -> Launch:
    """Kernel `name` of a program; its scalar arguments are passed as numpy scalars of the
    kernel's types."""
    return cast(Launch, cl.Kernel(program, name))


def typed_kernel(program: cl.Program, name: str, precision: str) -> Launch:
    """Kernel `name` of a program, its scalar arguments declared for pyopencl to pack
    (kernel_arg_dtypes).  Declared, pyopencl packs the arguments without inspecting
    them: a launch's host time is ~15x shorter, and on a 2-core machine that time is
    taken from the kernels."""
    k = cl.Kernel(program, name)
    k.set_scalar_arg_dtypes(kernel_arg_dtypes(k, precision))
    return cast(Launch, k)
