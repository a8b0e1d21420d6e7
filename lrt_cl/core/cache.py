"""What lrt_cl keeps between processes, in one place: the cache directory, the digests
that key every cached result (the host code that decides a result, the device; the kernel
sources' digest is lrt_cl.opencl.kernel_sources.sources_hash), a JSON store updated atomically
under a lock, and a lock per key.

Nothing computed from a device fault is stored (lrt_cl.core.errors.DeviceFault); an edited
kernel or rule changes the digests, so it is never answered from an old entry."""
from __future__ import annotations

import ast
import contextlib
import fcntl
import functools
import hashlib
import importlib.util
import json
import os

from lrt_cl.core.results_io import write_text_atomic

#: the cache directory, where it is not ~/.cache/lrt_cl
ENV_CACHE = "LRT_CL_CACHE"


def cache_dir() -> str:
    return os.environ.get(ENV_CACHE) or os.path.join(os.path.expanduser("~"), ".cache", "lrt_cl")


def _defines(node) -> set:
    """The names a top-level statement defines (a function, a class, an assignment's targets)."""
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return {node.name}
    targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
    return {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}


@functools.cache
def code_digest(*code: str) -> str:
    """A digest of the host code that decides a cached value (a reference's rule or sampler, a
    probe's workload and the classes that launch its kernels), besides the kernels: each entry
    "module" (the whole module) or "module:name" (one top-level function, class or constant), read from
    its source file without importing it (the code may sit in a layer above the caller's).
    The digest is of the syntax tree: comments and layout change nothing, a string or a
    docstring does.  Once per process: the probe asks it at every program's width, and parsing
    the sources takes a tenth of a second."""
    h = hashlib.sha256()
    for entry in code:
        module, _, name = entry.partition(":")
        spec = importlib.util.find_spec(module)
        if spec is None or spec.origin is None:
            raise LookupError(f"no source for {module}")
        with open(spec.origin, encoding="utf-8") as f:
            tree = ast.parse(f.read())
        node: ast.AST = tree
        if name:
            hits = [n for n in tree.body if name in _defines(n)]
            if not hits:
                raise LookupError(f"{module} defines no {name} at its top level")
            node = hits[0]
        h.update(entry.encode() + b"\0" + ast.dump(node).encode() + b"\0")
    return h.hexdigest()[:16]


#: the environment variables that change what a driver builds, or whether it builds at all:
#: part of every key that names a device, so that a result (a width verdict, say) obtained
#: under one of them is never answered to a process without it.  Taken from the variables
#: each driver's library reads (`strings`), keeping those that change code generation:
BUILD_ENV = (
    # PoCL (3.0 and 3.1): options added to every build (-march=nonexistent fails them all)
    "POCL_EXTRA_BUILD_FLAGS",
    # PoCL: the target CPU of its LLVM, where the build honours it (Debian's 3.1)
    "POCL_LLVM_CPU_NAME",
    # PoCL: its kernel library variant (Debian's 3.1)
    "POCL_KERNELLIB_NAME",
    # PoCL: how work-items become loops, and when those loops are specialised or unrolled
    "POCL_WORK_GROUP_METHOD", "POCL_WORK_GROUP_SPECIALIZATION", "POCL_BINARY_SPECIALIZE_WG",
    "POCL_FORCE_PARALLEL_OUTER_LOOP", "POCL_FULL_REPLICATION_THRESHOLD", "POCL_WILOOPS_MAX_UNROLL_COUNT",
    # PoCL: the work-group limit a launch is checked against
    "POCL_MAX_WORK_GROUP_SIZE",
    # Intel's CPU runtime: its target, vectoriser, LLVM options and math
    "CL_CONFIG_CPU_TARGET_ARCH", "CL_CONFIG_USE_VECTORIZER", "CL_CONFIG_CPU_VECTORIZER_MODE",
    "CL_CONFIG_CPU_O0_VECTORIZATION", "CL_CONFIG_LLVM_OPTIONS", "CL_CONFIG_USE_FAST_RELAXED_MATH",
    "CL_CONFIG_CPU_RT_LOOP_UNROLL_FACTOR", "CL_CONFIG_CPU_FORCE_WORK_GROUP_SIZE",
    "CL_CONFIG_CPU_FORCE_MAX_WORK_GROUP_SIZE", "CL_CONFIG_CPU_REQD_SUB_GROUP_SIZE",
    # Oclgrind: options added to every build, and the checks that turn a run into an error
    "OCLGRIND_BUILD_OPTIONS", "OCLGRIND_DATA_RACES", "OCLGRIND_UNINITIALIZED", "OCLGRIND_UNIFORM_WRITES",
)


def build_env() -> dict:
    """Those of BUILD_ENV that are set, with their values."""
    return {k: os.environ[k] for k in BUILD_ENV if k in os.environ}


def device_key(device) -> dict:
    """The device as a cached result names it: platform, its version, device, driver, and
    the environment that changes its builds (BUILD_ENV; absent where none is set)."""
    key = dict(platform=device.platform.name.strip(), platform_version=device.platform.version.strip(),
               device=device.name.strip(), driver=device.driver_version.strip())
    env = build_env()
    return dict(key, build_env=env) if env else key


def read_json(path: str) -> dict:
    """The store at `path` ({} where there is none or it is not a JSON object)."""
    try:
        with open(path) as f:
            data = json.load(f)
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def update_json(path: str, key: str, value) -> None:
    """Set one entry of the store at `path`: read, changed and replaced atomically under a
    lock, since several processes (test workers, a second run) write the same store."""
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    _change_json(path, lambda data: {**data, key: value})


def remove_json(path: str, drop) -> int:
    """Remove the entries of the store at `path` whose key `drop(key)` is true, atomically under
    the store's lock; returns how many were removed."""
    if not os.path.exists(path):
        return 0
    before, after = _change_json(path, lambda data: {k: v for k, v in data.items() if not drop(k)})
    return before - after


def _change_json(path: str, change) -> tuple[int, int]:
    """Replace the store at `path` by change(store) under its lock, where that differs;
    returns the entry counts before and after."""
    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        data = read_json(path)
        changed = change(data)
        if changed != data:
            write_text_atomic(path, json.dumps(changed, indent=1, sort_keys=True))
        return len(data), len(changed)


@contextlib.contextmanager
def key_lock(folder: str, key: str):
    """Held while one process computes what `key` names: the others wait for it.  Where the
    folder cannot be written there is no lock (the work is done unguarded)."""
    path = os.path.join(folder, hashlib.sha256(key.encode()).hexdigest()[:16])
    try:
        os.makedirs(folder, exist_ok=True)
        lock = open(path, "w")
    except OSError:
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield
