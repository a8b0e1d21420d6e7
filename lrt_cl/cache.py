"""What lrt_cl keeps between processes, in one place: the cache directory, the digests
that key every cached result (the kernel sources, the host modules that decide a result,
the device), a JSON store updated atomically under a lock, and a lock per key.

Nothing computed from a device fault is stored (lrt_cl.device.DeviceFault); an edited
kernel or rule changes the digests, so it is never answered from an old entry."""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
from pathlib import Path

from .results_io import write_text_atomic

#: the cache directory, where it is not ~/.cache/lrt_cl
ENV_CACHE = "LRT_CL_CACHE"


def cache_dir() -> str:
    return os.environ.get(ENV_CACHE) or os.path.join(os.path.expanduser("~"), ".cache", "lrt_cl")


def sources_hash() -> str:
    """A digest of every kernel source file and of the modules that generate their header
    (the buffer layouts, the scene's defines, the step parameters)."""
    from .kernel_build import kernel_dir
    h = hashlib.sha256()
    root = Path(kernel_dir())
    here = Path(__file__).resolve().parent
    files = [f for f in sorted(root.iterdir()) if f.suffix in (".cl", ".h")]
    for f in files + [here / "buffers.py", here / "kernel_build.py", here / "step_params.py"]:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def rule_hash(*modules) -> str:
    """A digest of the host modules whose code decides a cached value (a reference's rule
    or sampler, a probe's workload), besides the kernels."""
    h = hashlib.sha256()
    for m in modules:
        with open(m.__file__, "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]


def device_key(device) -> dict:
    """The device as a cached result names it: platform, its version, device, driver."""
    return dict(platform=device.platform.name.strip(), platform_version=device.platform.version.strip(),
                device=device.name.strip(), driver=device.driver_version.strip())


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
    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        data = read_json(path)
        data[key] = value
        write_text_atomic(path, json.dumps(data, indent=1, sort_keys=True))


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
