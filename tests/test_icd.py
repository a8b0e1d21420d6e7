"""The OpenCL implementations lrt_cl finds and refuses: the bundled runtimes' registration
(lrt_cl/opencl/icd.py), the context held beside its queue, the canary that tells a device that
builds nothing, and the compiler's own line in every reason a build failure gives."""
import gc
import json
import os
import subprocess
import sys
import weakref

import pyopencl as cl
import pytest
from conftest import usable_devices

from lrt_cl.core.errors import KernelBuildError
from lrt_cl.opencl import icd

INTEL = "Intel(R) OpenCL"
#: makes every PoCL build fail ("Invalid build option"), on any machine (docs/usage.md)
BREAK_POCL = {"POCL_EXTRA_BUILD_FLAGS": "-march=nonexistent"}


# -- registration ----------------------------------------------------------------------------------
@pytest.fixture
def intel_library(monkeypatch, tmp_path):
    """A stand-in library file for Intel's runtime: the rules, whatever is installed."""
    lib = tmp_path / "libintelocl.so"
    lib.write_bytes(b"")
    monkeypatch.setattr(icd, "library_path", lambda runtime: str(lib))
    return str(lib)


def test_registration_adds_the_library_once_to_the_other_filenames(intel_library):
    env = {"OCL_ICD_FILENAMES": "/opt/other.so"}
    status = icd.register(env)
    assert env["OCL_ICD_FILENAMES"] == f"/opt/other.so:{intel_library}"
    assert status[INTEL].startswith("registered")
    icd.register(env)                                         # a child registers again: nothing changes
    assert env["OCL_ICD_FILENAMES"] == f"/opt/other.so:{intel_library}"


def test_registration_keeps_a_vendors_folder_and_yields_to_one_icd_file_or_the_switch(intel_library, tmp_path):
    folder = {"OCL_ICD_VENDORS": str(tmp_path)}            # the system's drivers hidden: a user without root
    icd.register(folder)
    assert folder["OCL_ICD_FILENAMES"] == intel_library
    for env in ({"OCL_ICD_VENDORS": "/x/pocl.icd"}, {"OCL_ICD_VENDORS": "/x/libpocl.so"}, {icd.ENV_SWITCH: "0"}):
        before = dict(env)
        status = icd.register(env)
        assert env == before and "not registered" in status[INTEL]


def test_an_absent_runtime_is_said_in_one_line(monkeypatch):
    monkeypatch.setattr(icd, "library_path", lambda runtime: None)
    env: dict = {}
    status = icd.register(env)
    assert env == {} and status[INTEL] == "not installed (pip install 'lrt_cl[intel]')"


def test_a_single_platform_child_sees_one_icd_and_no_bundled_runtime(intel_library):
    env = icd.single_platform_env("/x/oclgrind.icd", {"OCL_ICD_FILENAMES": intel_library, "PATH": "/bin"})
    assert env["OCL_ICD_VENDORS"] == "/x/oclgrind.icd" and "OCL_ICD_FILENAMES" not in env
    icd.register(env)
    assert "OCL_ICD_FILENAMES" not in env and env["PATH"] == "/bin"


def test_devices_lists_the_bundled_runtimes(capsys):
    from lrt_cl.cli.main import main
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    said = {"registered", "installed, not registered", "not installed"}
    assert any(f"({INTEL}: {what}" in out for what in said), out


def test_a_registered_runtime_without_devices_is_said(monkeypatch):
    from lrt_cl.programs import device_choice
    monkeypatch.setattr(icd, "STATUS", {"Intel(R) OpenCL": "registered (/x/libintelocl.so)"})
    monkeypatch.setattr(device_choice, "list_devices", lambda: [])
    assert device_choice.device_table().endswith("(Intel(R) OpenCL: registered (/x/libintelocl.so), but it lists no device here)")


def test_recheck_drops_the_verdicts_of_the_device_named(monkeypatch, capsys):
    from lrt_cl.cli import devices as devices_command
    from lrt_cl.cli.main import main
    dropped = []
    monkeypatch.setattr(devices_command, "forget", lambda dev: dropped.append(dev.int_ptr) or 3)
    monkeypatch.setattr(devices_command, "device_table", lambda: "")
    spec, dev = next((i.spec, d) for i, d in usable_devices())
    assert main(["devices", "--recheck", "--device", spec]) == 0
    assert dropped == [dev.int_ptr] and "3 cached width verdicts dropped" in capsys.readouterr().out


# -- contexts ----------------------------------------------------------------------------------------
def test_get_queue_holds_the_context_of_its_queue(monkeypatch):
    """Intel's runtime frees a context that the host no longer holds, queue or not: the
    Python Context that get_queue made must outlive a garbage collection."""
    from lrt_cl.opencl import devices
    from lrt_cl.programs import device_choice
    made = []
    real = cl.Context

    def context(*args, **kwargs):
        ctx = real(*args, **kwargs)
        made.append(weakref.ref(ctx))
        return ctx
    monkeypatch.setattr(cl, "Context", context)
    monkeypatch.setattr(devices, "_QUEUES", {})
    queue = device_choice.get_queue(None)
    gc.collect()
    alive = [r() for r in made if r() is not None]
    assert any(c.int_ptr == queue.context.int_ptr for c in alive), "the queue's context was dropped"


@pytest.mark.skipif(not any(INTEL in i.platform for i, _ in usable_devices()),
                    reason=f"{INTEL} is not installed or builds nothing here (the intel extra)")
def test_a_run_on_intels_runtime_outlives_a_garbage_collection():
    import lrt_cl
    from lrt_cl.programs.device_choice import get_queue
    spec = next(i.spec for i, _ in usable_devices() if INTEL in i.platform)
    queue = get_queue(spec)
    gc.collect()
    assert queue.context.devices[0].int_ptr == queue.device.int_ptr
    rec = lrt_cl.run("metropolis", 100.0, 0.25, steps=2e4, chains=1024, seed=3, queue=queue, progress=False)
    assert rec["steps"] >= 2e4 and 0 < rec["acceptance"] < 1


# -- a device that builds nothing ---------------------------------------------------------------------
POCL_TEXT = ("clBuildProgram failed: BUILD_PROGRAM_FAILURE - clBuildProgram failed: BUILD_PROGRAM_FAILURE\n\n"
             "Build on <pyopencl.Device 'pthread-AMD EPYC' on 'Portable Computing Language' at 0x1>:\n\n"
             "error: unknown target CPU 'generic'\nDevice pthread-AMD EPYC failed to build the program\n\n"
             "(options: -I /a/very/long/include/path -I /another/one -cl-kernel-arg-info)")


def test_the_compiler_line_is_found_behind_pyopencls_text():
    from lrt_cl.opencl.kernel_build import compiler_line
    assert compiler_line(POCL_TEXT) == "error: unknown target CPU 'generic'"
    assert compiler_line("clBuildProgram failed: INVALID_BUILD_OPTIONS\n\nBuild on <d>:\n\n"
                         "Invalid build option: -march=nonexistent\n\n(options: -I x)") == \
        "Invalid build option: -march=nonexistent"
    assert compiler_line("clBuildProgram failed: INVALID_BUILD_OPTIONS") == "clBuildProgram failed: INVALID_BUILD_OPTIONS"


@pytest.mark.parametrize("kind", [cl.RuntimeError, cl.LogicError])
def test_a_refused_build_is_a_kernel_build_error_either_way(queue, monkeypatch, kind):
    """PoCL refuses with RuntimeError; an invalid option may come back as LogicError: both are
    KernelBuildError (exit 3) with the compiler's line first, before the include paths."""
    from lrt_cl.core.scene import Scene
    from lrt_cl.opencl import kernel_build

    class Refusing:
        def __init__(self, context, src):
            pass

        def build(self, **kwargs):
            raise kind(POCL_TEXT)
    monkeypatch.setattr(kernel_build.cl, "Program", Refusing)
    monkeypatch.setattr(kernel_build, "_PROGRAMS", {})                   # no program built before
    monkeypatch.setenv("LRT_CL_PROGRAM_CACHE", "0")                       # nor one kept on disk
    with pytest.raises(KernelBuildError, match=r"does not build: error: unknown target CPU 'generic' \(options") as e:
        kernel_build.build_program(queue.context, Scene.cell(3.0, 0.25), "f64", "entry/paths.cl")
    assert e.value.compiler_line == "error: unknown target CPU 'generic'"


def _pocl_usable():
    return next((i.spec for i, _ in usable_devices() if "Portable Computing Language" in i.platform), None)


CHILD_BUILDS = """
import json, sys
import pyopencl as cl
import lrt_cl
from lrt_cl.programs.device_choice import find_device
from lrt_cl.core.errors import KernelBuildError
from lrt_cl.opencl.kernel_build import canary_error
from lrt_cl.programs.lobe_sampler import ReferenceSampler
from lrt_cl.programs.chains import Chains
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import StepParams
from lrt_cl.core.variants import StepBuild, get_variant
dev = find_device(sys.argv[1])
ctx = cl.Context([dev]); queue = cl.CommandQueue(ctx)
out = dict(canary=canary_error(dev))
scene = Scene.cell(100.0, 0.25)
try:
    ReferenceSampler(queue, scene, "f32", lanes=1)
except KernelBuildError as e:
    out["reference"] = e.compiler_line
try:
    params = StepParams.defaults(scene, "f64", 0.5, dt_fixed=0.05, dt_max=0.3, kappa=0.5)
    Chains(queue, scene, StepBuild(get_variant("metropolis"), "f64"), 64, 1, params)
except KernelBuildError as e:
    out["chains"] = e.compiler_line
print(json.dumps(out))
"""


@pytest.mark.skipif(_pocl_usable() is None, reason="no PoCL device builds here")
def test_a_pocl_that_builds_nothing_says_why_in_every_build(tmp_path):
    """POCL_EXTRA_BUILD_FLAGS=-march=nonexistent: the canary, the reference sampler's and the
    chains' own builds all give PoCL's line."""
    env = dict(os.environ, **BREAK_POCL, LRT_CL_CACHE=str(tmp_path), LRT_CL_WIDTHS=str(tmp_path / "w.json"),
               LRT_CL_PROBE="0")
    proc = subprocess.run([sys.executable, "-c", CHILD_BUILDS, _pocl_usable()], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    said = json.loads(proc.stdout.strip().splitlines()[-1])
    line = "Invalid build option: -march=nonexistent"
    assert said == dict(canary=line, reference=line, chains=line), said


@pytest.mark.skipif(_pocl_usable() is None, reason="no PoCL device builds here")
def test_a_verdict_made_under_a_build_variable_does_not_outlive_it(tmp_path, monkeypatch):
    """The probe's verdict on a PoCL made to fail every build names the compiler's line and
    is keyed by the variable: without it the device is probed anew and runs; --recheck drops
    the verdicts."""
    from lrt_cl.opencl import probe as probe_engine
    from lrt_cl.programs.device_choice import find_device
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    monkeypatch.setenv("LRT_CL_WIDTHS", str(tmp_path / "widths.json"))
    monkeypatch.setenv("LRT_CL_PROBE", "1")
    dev = find_device(_pocl_usable())
    program = probe_engine.Program("reference", "f32")
    for k, v in BREAK_POCL.items():
        monkeypatch.setenv(k, v)
    broken = probe_engine.probe(dev, program)
    assert not broken.runs and "Invalid build option: -march=nonexistent" in broken.tried["1"]["reason"]
    assert probe_engine._cached(dev, program) == broken
    for k in BREAK_POCL:
        monkeypatch.delenv(k)
    assert probe_engine._cached(dev, program) is None
    assert probe_engine.probe(dev, program).runs
    assert probe_engine.forget(dev) == 2 and probe_engine._read_cache() == {}


#: in the probe's children: every build of our sources refused with LogicError (an invalid
#: option, as some drivers report it), the canary's build left alone
REFUSE_OUR_BUILDS = """
import pyopencl as cl
_build = cl.Program.build
def build(self, *args, **kwargs):
    if "#include" in str(self._source):
        raise cl.LogicError("clBuildProgram failed: INVALID_BUILD_OPTIONS\\n\\nBuild on <d>:\\n\\n"
                            "Invalid build option: -mplanted\\n\\n(options: -I /a/long/include/path)")
    return _build(self, *args, **kwargs)
cl.Program.build = build
"""


def test_the_probe_gives_the_compiler_line_of_a_refused_build(queue, tmp_path, monkeypatch):
    """The real children: a LogicError from the build of our kernels (the canary builds) is a
    verdict on the device whose reason is the compiler's line, whole."""
    import lrt_cl
    from lrt_cl.opencl import probe as probe_engine
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    monkeypatch.setenv("LRT_CL_WIDTHS", str(tmp_path / "widths.json"))
    monkeypatch.setenv("LRT_CL_PROBE", "1")
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(REFUSE_OUR_BUILDS)
    root = os.path.dirname(os.path.dirname(os.path.abspath(lrt_cl.__file__)))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hook), root, os.environ.get("PYTHONPATH", "")]))
    verdict = probe_engine.probe(queue.device, probe_engine.Program("reference", "f32"))
    assert not verdict.runs
    assert verdict.tried["1"]["reason"] == "exit 4: kernels/entry/reference.cl does not build: Invalid build option: -mplanted"
    assert probe_engine._cached(queue.device, probe_engine.Program("reference", "f32")) == verdict


# -- the kept binaries ---------------------------------------------------------------------------------
@pytest.mark.parametrize("spec", [i.spec for i, _ in usable_devices() if "Oclgrind" not in i.platform])
def test_a_program_is_built_once_per_device_and_then_loaded_with_its_argument_types(spec, tmp_path, monkeypatch):
    """The second build in a fresh context comes from the kept binary (program_cache), with the
    argument dtypes the source build reported (Intel's binaries carry none); a binary the
    driver refuses is built from source again; LRT_CL_PROGRAM_CACHE=0 keeps nothing."""
    from lrt_cl.core.scene import Scene
    from lrt_cl.opencl import kernel_build, program_cache
    from lrt_cl.programs.device_choice import find_device
    device = find_device(spec)
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    scene = Scene.cell(7.0, 0.25)

    monkeypatch.setattr(program_cache, "_ARG_TYPES", {})
    contexts = []                                # held: Intel's runtime frees a dropped one

    def build():
        monkeypatch.setattr(kernel_build, "_PROGRAMS", {})
        context = cl.Context([device])
        contexts.append(context)
        prg = kernel_build.build_program(context, scene, "f64", "entry/paths.cl")
        kernel = cl.Kernel(prg, "eval_paths")
        return program_cache.arg_type_names(kernel), kernel_build.kernel_arg_dtypes(kernel, "f64")
    first_kept, first = build()
    kept = sorted((tmp_path / "programs").iterdir())
    assert first_kept is None and [p.suffix for p in kept] == [".bin", ".json"]
    second_kept, second = build()
    assert second_kept is not None and second == first
    kept[0].write_bytes(b"not a binary")
    third_kept, third = build()
    assert third_kept is None and third == first and kept[0].read_bytes() != b"not a binary"
    monkeypatch.setenv("LRT_CL_PROGRAM_CACHE", "0")
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path / "off"))
    assert build()[1] == first and not (tmp_path / "off").exists()
