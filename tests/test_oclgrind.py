"""The GPU path under Oclgrind, the OpenCL simulator that checks data races, out-of-bounds
accesses, uses of uninitialised values and barrier divergence.

tests/gpu_path.py's workload runs in a child process whose only OpenCL device is Oclgrind
(its .icd in a folder of this test's own, named by OCL_ICD_VENDORS: it never becomes anyone's
default device), with every check on.  The test fails on any report, and unless every output
is the same bits as the same workload on PoCL (width 1 there too), in a child of its own:
a kernel bug that crashes PoCL fails that case and leaves the test process standing.

Oclgrind is Debian's package `oclgrind`; make installs it where it installs Debian's PoCL
(root, apt-get).  Elsewhere the test is skipped.
"""
import os
import subprocess
import sys

import gpu_path
import numpy as np
import pytest
from conftest import no_device_of, once_per_session, usable_devices

from lrt_cl.opencl.icd import single_platform_env

pytestmark = pytest.mark.oclgrind

#: where Debian and a source build put Oclgrind's ICD library
ICD_LIBRARIES = ("/usr/lib/oclgrind/liboclgrind-rt-icd.so", "/usr/lib/x86_64-linux-gnu/liboclgrind-rt-icd.so",
                 "/usr/local/lib/liboclgrind-rt-icd.so")
#: the workload takes about a minute under Oclgrind on this 2-core machine
TIMEOUT_S = 900
#: the platform of the comparison: PoCL, whose CPU code rounds as Oclgrind's interpreter does
POCL = "Portable Computing Language"


def oclgrind_library():
    return next((p for p in ICD_LIBRARIES if os.path.isfile(p)), None)


def _child_env(**extra):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return dict(os.environ, PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]), **extra)


def _outputs(path) -> dict:
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def oclgrind_outputs(tmp_path_factory):
    """(outputs, log text) of the workload on Oclgrind, once per test run."""
    if oclgrind_library() is None:
        pytest.skip("Oclgrind is not installed (Debian's oclgrind; make installs it as root with apt-get): "
                    f"none of {', '.join(ICD_LIBRARIES)}")
    return once_per_session("oclgrind", lambda: _run_on_oclgrind(tmp_path_factory))


def _run_on_oclgrind(tmp_path_factory):
    lib = oclgrind_library()
    tmp = tmp_path_factory.mktemp("oclgrind")
    vendors = tmp / "vendors"
    vendors.mkdir()
    (vendors / "oclgrind.icd").write_text(lib + "\n")
    log = tmp / "oclgrind.log"
    out = tmp / "outputs.npz"
    # not OCLGRIND_CHECK_API: pyopencl asks for OpenCL 2+ device parameters, which Oclgrind (1.2)
    # answers with CL_INVALID_VALUE and pyopencl handles
    # Oclgrind's .icd alone (and the pip PoCL, which pyopencl's loader adds): no bundled runtime
    env = single_platform_env(str(vendors / "oclgrind.icd"), _child_env(
        OCLGRIND_DATA_RACES="1", OCLGRIND_UNINITIALIZED="1", OCLGRIND_LOG=str(log), OCLGRIND_MAX_ERRORS="20"))
    for name in ("PYOPENCL_CTX", "LRT_CL_DEVICE", "OCL_ICD_DEFAULT_PLATFORM", "OCL_ICD_PLATFORM_SORT"):
        env.pop(name, None)
    proc = subprocess.run([sys.executable, gpu_path.__file__, str(out), "0:0", "Oclgrind"], env=env,
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    # the reports: the log, and any the simulator wrote to the child's output instead
    text = (log.read_text() if log.exists() else "") + "".join(
        line + "\n" for line in (proc.stdout + proc.stderr).splitlines() if line.startswith("Oclgrind"))
    assert proc.returncode == 0, f"the workload failed on Oclgrind (exit {proc.returncode}):\n{proc.stderr[-3000:]}\n{text[:3000]}"
    return _outputs(out), text


def test_the_gpu_path_has_no_race_bad_access_or_uninitialised_read(oclgrind_outputs):
    _, text = oclgrind_outputs
    assert text.strip() == "", f"Oclgrind reported:\n{text[:4000]}"


def test_the_gpu_path_on_oclgrind_is_the_same_bits_as_on_pocl(oclgrind_outputs, tmp_path):
    from lrt_cl.programs.device_choice import find_device
    simulated, _ = oclgrind_outputs
    pocl = [(info, d) for info, d in usable_devices() if POCL in info.platform]
    if not pocl:
        pytest.skip(no_device_of(POCL) + " (nothing to compare with)")
    best = find_device(None)
    spec = next((i.spec for i, d in pocl if d.int_ptr == best.int_ptr), pocl[0][0].spec)
    out = tmp_path / "pocl.npz"
    proc = subprocess.run([sys.executable, gpu_path.__file__, str(out), spec, POCL], env=_child_env(),
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 0, f"the workload failed on PoCL {spec} (exit {proc.returncode}):\n{proc.stderr[-3000:]}"
    here = _outputs(out)
    assert sorted(here) == sorted(simulated)
    # bit for bit: dtype, shape and bytes (NaN payloads and the sign of zero included)
    differ = [k for k in here if here[k].dtype != simulated[k].dtype or here[k].shape != simulated[k].shape
              or here[k].tobytes() != simulated[k].tobytes()]
    assert not differ, f"{len(differ)} of {len(here)} outputs differ between Oclgrind and PoCL: {differ[:12]}"
    # and the workload did work: chains moved, proposals were accepted and refused
    assert not np.array_equal(here["ref-f64-states"][:64], here["full-split-states"])
    accepted, invalid = here["full-split-counters"].reshape(3, -1).sum(axis=1)[:2]
    assert accepted > 0 and invalid > 0
