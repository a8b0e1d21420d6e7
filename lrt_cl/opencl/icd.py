"""The OpenCL implementations that pip installs beside lrt_cl, made visible to the ICD loader.

pyopencl's wheel bundles an ICD loader (ocl-icd) and the pip PoCL, which it always adds.
Intel's OpenCL CPU runtime (the `intel` extra: intel-opencl-rt and intel-cmplr-lib-rt)
installs its library into the environment's lib/, but the .icd file it ships names an
unrelocated placeholder path, so no loader finds it by itself.  `register()` adds the
library's real path to OCL_ICD_FILENAMES, which ocl-icd loads in addition to the platforms
of its vendors folder (/etc/OpenCL/vendors, or OCL_ICD_VENDORS), and which every child
process inherits, so that a device spec "P:D" names the same device in a child.  It writes
no file anywhere.

The loader reads these variables once, at its first call (cl.get_platforms), so `register()`
runs when lrt_cl is imported.  It leaves the environment alone where

* LRT_CL_BUNDLED_ICDS=0 (the user's or a one-platform child's wish),
* OCL_ICD_VENDORS names one .icd file or library, not a folder (the user chose exactly one
  implementation), or
* OCL_ICD_FILENAMES already names the library.

An OCL_ICD_VENDORS folder (an empty one hides the system's drivers) keeps the registration:
the bundled runtimes are the ones a user without root has.  docs/usage.md, "Devices",
says the same for users.
"""
from __future__ import annotations

import dataclasses
import importlib.metadata
import os
from pathlib import Path

#: LRT_CL_BUNDLED_ICDS=0: register nothing
ENV_SWITCH = "LRT_CL_BUNDLED_ICDS"


@dataclasses.dataclass(frozen=True)
class BundledRuntime:
    """An OpenCL implementation from PyPI: its distribution, its ICD library's file name,
    the platform name it reports, and the extra that installs it."""
    distribution: str
    library: str
    platform: str
    extra: str


BUNDLED = (BundledRuntime("intel-opencl-rt", "libintelocl.so", "Intel(R) OpenCL", "intel"),)


def library_path(runtime: BundledRuntime) -> str | None:
    """The installed ICD library of `runtime`, or None where it is not installed."""
    try:
        files = importlib.metadata.files(runtime.distribution) or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        if Path(str(f)).name == runtime.library:
            path = Path(str(f.locate())).resolve()
            if path.is_file():
                return str(path)
    return None


def _switched_off(env) -> str | None:
    """Why `env` asks for no registration, or None."""
    if env.get(ENV_SWITCH, "").strip() in ("0", "no", "false", "off"):
        return f"{ENV_SWITCH}={env[ENV_SWITCH]}"
    vendors = env.get("OCL_ICD_VENDORS", "")
    if vendors and not os.path.isdir(vendors):
        # an .icd file, or a library (ocl-icd loads either alone)
        return f"OCL_ICD_VENDORS names one implementation ({vendors})"
    return None


def register(env=None) -> dict:
    """Add each installed bundled runtime to OCL_ICD_FILENAMES of `env` (os.environ by
    default), unless `env` asks otherwise (module docstring).  Returns, per runtime, what
    was done, in one line (`status` lines for `lrt-cl devices`)."""
    env = os.environ if env is None else env
    done = {}
    off = _switched_off(env)
    for runtime in BUNDLED:
        path = library_path(runtime)
        if path is None:
            done[runtime.platform] = f"not installed (pip install 'lrt_cl[{runtime.extra}]')"
        elif off:
            done[runtime.platform] = f"installed, not registered: {off}"
        else:
            names = [p for p in env.get("OCL_ICD_FILENAMES", "").split(":") if p]
            if path not in {os.path.realpath(p) for p in names}:
                env["OCL_ICD_FILENAMES"] = ":".join(names + [path])
            done[runtime.platform] = f"registered ({path})"
    return done


def single_platform_env(icd_file: str, env=None) -> dict:
    """The environment of a child process that is to see one implementation: the one that
    `icd_file` names (and, pyopencl's loader being what it is, the pip PoCL, which it always
    adds), none of the bundled runtimes."""
    out = dict(os.environ if env is None else env, OCL_ICD_VENDORS=icd_file, **{ENV_SWITCH: "0"})
    out.pop("OCL_ICD_FILENAMES", None)
    return out


#: what register() did when lrt_cl was imported (lrt-cl devices prints it)
STATUS: dict = {}
