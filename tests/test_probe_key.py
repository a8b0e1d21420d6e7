"""A width verdict's cache key holds what decides the verdict -- the device and its driver, the
kernels, the workload's and the launching code, the engine's rule -- and nothing else: a reworded
message of the probe engine leaves every cached verdict valid (no device needed: a stand-in)."""
import json
import pathlib
import shutil
import subprocess
import sys

import pytest

import lrt_cl

PACKAGE = pathlib.Path(lrt_cl.__file__).parent

KEY_OF_A_STAND_IN = """
import json, types
from lrt_cl.opencl.probe import Program, probe_key
platform = types.SimpleNamespace(name="a platform", version="OpenCL 3.0 a driver")
device = types.SimpleNamespace(platform=platform, name="a device", driver_version="1.0")
print(json.dumps([probe_key(device, Program(family, "f32", "full" if family == "chains" else None))
                  for family in ("chains", "reference", "quadrature")]))
"""


def _keys(tmp_path, edit=None):
    """The keys of the three families' programs, computed by a copy of the package (with `edit`
    applied: (file in the package, old text, new text))."""
    root = tmp_path / ("edited" if edit else "as_is")
    shutil.copytree(PACKAGE, root / "lrt_cl", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(PACKAGE.parent / "kernels", root / "kernels")
    if edit:
        path, old, new = edit
        text = (root / "lrt_cl" / path).read_text()
        assert old in text, (path, old)
        (root / "lrt_cl" / path).write_text(text.replace(old, new))
    out = subprocess.run([sys.executable, "-c", KEY_OF_A_STAND_IN], capture_output=True, text=True, check=True,
                         cwd=root, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def keys_as_is(tmp_path_factory):
    return _keys(tmp_path_factory.mktemp("keys"))


def test_a_reworded_message_of_the_engine_keeps_every_verdict(keys_as_is, tmp_path):
    edited = _keys(tmp_path, ("opencl/probe.py", "was not cached: {e}", "could not be cached ({e})"))
    assert edited == keys_as_is


@pytest.mark.parametrize("edit, changed", [
    (("opencl/probe.py", "TIME_MARGIN = 0.05", "TIME_MARGIN = 0.1"), (0, 1, 2)),                # the rule
    (("opencl/probe.py", "return a.shape == b.shape and", "return a.shape == b.shape or"), (0, 1, 2)),
    (("mcmc/probe_workloads.py", "PROBE_STEPS = 6", "PROBE_STEPS = 7"), (0, 1, 2)),              # the workloads
    (("programs/chains.py", "class Chains:", "class Chains:  # a comment changes nothing\n    pass\n\n\nclass _Chains:"),
     (0,)),                                                                              # the launching code
    (("programs/schedules.py", "e.prop.data, e.sten.data,\n                    e.order.data", "e.sten.data, e.prop.data,\n                    e.order.data"),
     (0,)),                                                                       # a launch's arguments
    (("opencl/probe.py", "in CRASH_SIGNALS if rc < 0 else rc == DEVICE_EXIT", "in CRASH_SIGNALS if rc < 0 else rc != 0"),
     (0, 1, 2)),                                                          # which failures are verdicts
    (("programs/paths.py", "Batch evaluation of light paths", "Light paths"), ()),     # no family's code
])
def test_what_decides_a_verdict_is_in_its_key(keys_as_is, tmp_path, edit, changed):
    edited = _keys(tmp_path, edit)
    assert [i for i in range(3) if edited[i] != keys_as_is[i]] == list(changed)
