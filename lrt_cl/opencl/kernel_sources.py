"""Where the kernel sources are, and a digest of them with the host modules that generate
their header (the buffer layouts, the scene's defines, the step parameters)."""
from __future__ import annotations

import hashlib
from pathlib import Path

from lrt_cl.core import buffers, step_params


def kernel_dir() -> str:
    """kernels/ of an installed wheel (lrt_cl/kernels) or of the source tree (kernels/ beside lrt_cl/)."""
    here = Path(__file__).resolve().parent
    for cand in (here.parent / "kernels", here.parent.parent / "kernels"):
        if (cand / "model" / "path.h").is_file():
            return str(cand)
    raise FileNotFoundError(f"kernel sources not found next to {here}")


def sources_hash() -> str:
    """A digest of every kernel source file and of the modules that generate their header
    (the buffer layouts, the scene's defines, the step parameters)."""
    h = hashlib.sha256()
    root = Path(kernel_dir())
    files = [f for f in sorted(root.rglob("*")) if f.suffix in (".cl", ".h")]
    # kernel_build.py by its path: it imports this module
    hosts = [Path(buffers.__file__), Path(__file__).with_name("kernel_build.py"), Path(step_params.__file__)]
    for f in files + hosts:
        name = f.relative_to(root).as_posix() if f.is_relative_to(root) else f.name
        h.update(name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]
