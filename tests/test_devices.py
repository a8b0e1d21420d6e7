"""Every variant x precision x step layout at the default chain count on every OpenCL
device of the machine, each case in a child process (lrt_cl/study/device_check.py), so that
a driver crash fails the case that names device, variant and precision."""

import glob
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from conftest import _test_devices, excluded_devices, once_per_session, usable_devices

from lrt_cl.core.build_switches import WIDTHS
from lrt_cl.core.variants import VARIANT_NAMES, StepBuild, get_variant
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
from lrt_cl.opencl.devices import list_devices
from lrt_cl.study.device_check import check_case

#: every device found but simulators, or those LRT_CL_TEST_DEVICES names
DEVICES = [(info.spec, info.label, info.fp64) for info, _ in list_devices()
           if info.spec in {spec for spec, _ in _test_devices(all_devices=True)}]
CASES = [(spec, name, prec) for spec, _, fp64 in DEVICES for prec in (("f64", "f32") if fp64 else ("f32",))
         for name in VARIANT_NAMES]
#: on a device other than the default, make test runs these variants of the matrix (make test-full
#: all nine): a split step with the divergence term (and, in float32, its float64 program), one
#: with the gradient alone, the walk, and an unadjusted variant.  A case on a device that the
#: suite's other tests have not built on compiles and probes every program of the case (about
#: 40 s on Debian's PoCL here); the nine on a second device would add 5-6 minutes to a cold suite.
OTHER_DEVICE_VARIANTS = ("full", "nodiv", "metropolis-T1", "nomala")
DEFAULT_SPECS = {spec for spec, _ in _test_devices(all_devices=False)}
if None in DEFAULT_SPECS:         # PYOPENCL_CTX chooses: the device it gives
    from lrt_cl.opencl.devices import queue_info
    from lrt_cl.programs.device_choice import get_queue
    DEFAULT_SPECS = {queue_info(get_queue(None)).spec}


def _case_param(spec, variant, precision):
    slow = spec not in DEFAULT_SPECS and variant not in OTHER_DEVICE_VARIANTS
    return pytest.param(spec, variant, precision, id=f"{spec}-{variant}-{precision}",
                        marks=[pytest.mark.slow] if slow else [])


@pytest.fixture(scope="module")
def results(request):
    # the cases this session runs (the others are deselected or skipped as slow), each once
    chosen = sorted({tuple(item.callspec.params[k] for k in ("spec", "variant", "precision"))
                     for item in request.session.items
                     if getattr(item, "originalname", None) == "test_every_layout_runs"
                     and not item.get_closest_marker("skip")})

    def compute():
        # two children at a time: most of a case is the single-threaded kernel build
        with ThreadPoolExecutor(max_workers=2) as pool:
            futures = {case: pool.submit(check_case, *case, DEFAULT_CHAINS) for case in chosen}
            return {case: f.result() for case, f in futures.items()}
    return once_per_session("device_matrix", compute)


@pytest.mark.parametrize("spec,variant,precision", [_case_param(*case) for case in CASES])
def test_every_layout_runs(results, spec, variant, precision):
    label = dict((s, lab) for s, lab, _ in DEVICES)[spec]
    r = results[(spec, variant, precision)]
    assert r["ok"], f"{label}: {variant} {precision} with {DEFAULT_CHAINS} chains: {r['reason']}"
    # the split step, the walk where the variant has no divergence term, and the fused (or width-1) one
    from lrt_cl.core.variants import get_variant
    from lrt_cl.programs.layout import walks
    assert len(r["rows"]) == 2 + walks(get_variant(variant)) and all(row["steps_per_s"] > 0 for row in r["rows"])


def _pip_pocl_icd():
    import pyopencl
    hits = glob.glob(os.path.join(os.path.dirname(pyopencl.__file__), ".libs", "pocl.icd"))
    return hits[0] if hits else None


@pytest.mark.skipif(_pip_pocl_icd() is None, reason="pyopencl without the pip PoCL's ICD file")
def test_pip_pocl_is_among_the_devices_tested():
    # the pip build alone (OCL_ICD_VENDORS) must be one of the platforms above, also where
    # Debian's PoCL (or a GPU driver) is installed beside it -- unless it builds nothing here
    from lrt_cl.opencl.icd import single_platform_env
    code = ("import json, pyopencl as cl; print(json.dumps([(p.name.strip(), p.version.strip()) "
            "for p in cl.get_platforms()]))")
    out = subprocess.run([sys.executable, "-c", code], env=single_platform_env(_pip_pocl_icd()),
                         capture_output=True, text=True, check=True)
    pip_platforms = json.loads(out.stdout)
    assert len(pip_platforms) == 1
    excluded = [e for e in excluded_devices() if any(i.spec == e[0] and (i.platform, i.platform_version)
                                                     == tuple(pip_platforms[0]) for i, _ in list_devices())]
    if excluded:
        pytest.skip("the pip PoCL builds nothing here: " + "; ".join(f"{s} ({lab}): {line}" for s, lab, line in excluded))
    tested = {(info.platform, info.platform_version) for info, _ in list_devices()
              if any(case[0] == info.spec for case in CASES)}
    assert tuple(pip_platforms[0]) in tested, f"pip PoCL {pip_platforms[0]} is not among {tested}"


def test_there_is_a_device_that_is_no_simulator():
    """The suite fails where every device but a simulator builds nothing: the tests would
    otherwise pass on nothing."""
    from lrt_cl.opencl.devices import is_simulator
    assert any(not is_simulator(i) for i, _ in usable_devices()), (
        "no OpenCL device other than a simulator builds the canary kernel: "
        + "; ".join(f"{s} ({lab}): {line}" for s, lab, line in excluded_devices()))


@pytest.mark.parametrize("spec,label,line", excluded_devices(), ids=[e[0] for e in excluded_devices()])
def test_a_device_that_builds_nothing_refuses_a_run_and_writes_nothing(spec, label, line, tmp_path):
    """`lrt-cl run --device` on an excluded device: exit 3 with the compiler's line, no output
    file, nothing in lrt_cl's cache but width verdicts (keyed by the build environment)."""
    cache = tmp_path / "cache"
    out = tmp_path / "run.npz"
    env = dict(os.environ, LRT_CL_CACHE=str(cache), LRT_CL_WIDTHS=str(cache / "widths.json"))
    proc = subprocess.run([sys.executable, "-m", "lrt_cl.cli", "run", "--variant", "metropolis", "--g", "100",
                           "--ra", "0.25", "--steps", "1e4", "--chains", "1024", "--device", spec, "--out", str(out)],
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 3, proc.stderr
    assert line in proc.stderr and "builds nothing" in proc.stderr, proc.stderr
    assert not out.exists() and not list(tmp_path.glob("run*"))
    left = [p.relative_to(cache).as_posix() for p in cache.rglob("*") if p.is_file()] if cache.exists() else []
    assert all(p.startswith("widths.json") for p in left), left


def test_there_are_devices_to_test():
    assert CASES, "no OpenCL device found: the per-device cases would test nothing"


def _fake_children(monkeypatch, behaviour):
    """probe_engine._run_children replaced: behaviour[w] is an output array (the child ran width w)
    or a (reason, verdict) pair (the child failed); returns the lists of widths asked."""
    from lrt_cl.opencl import probe as probe_engine
    asked = []

    def run_children(tmp, device, program, candidates):
        asked.append(list(candidates))
        out = {}
        for w in candidates:
            b = behaviour[w]
            if isinstance(b, tuple):
                out[w] = (None, *b)
                if w == 1:              # as the real children: nothing else tried
                    break
            else:
                np.savez(os.path.join(tmp, f"w{w}.npz"), state=b)
                out[w] = (dict(seconds={1: 3.0, 16: 1.0, 8: 2.0}[w], units=6), None, True)
        return out
    monkeypatch.setattr(probe_engine, "_run_children", run_children)
    return asked


@pytest.fixture
def probe_env(monkeypatch, tmp_path):
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    monkeypatch.setenv("LRT_CL_WIDTHS", str(tmp_path / "widths.json"))
    monkeypatch.setenv("LRT_CL_PROBE", "1")


def test_a_width_that_differs_from_width_1_is_not_used(queue, monkeypatch, probe_env):
    from lrt_cl.opencl import probe as probe_engine
    from lrt_cl.programs import layout
    ok, wrong = np.arange(6.0), np.arange(6.0)
    wrong[3] = np.nextafter(wrong[3], 9.0)                 # one ulp in one chain
    asked = _fake_children(monkeypatch, {1: ok, 16: wrong, 8: ok})
    prog = layout.chains_program(StepBuild(get_variant("metropolis"), "f64"))
    with pytest.warns(RuntimeWarning, match="width 16 not used.*differs from width 1 in state"):
        assert probe_engine.width_for(queue.device, prog) == 8
    assert asked == [[1, 16, 8]]
    # cached: answered without a child, and a chain count that 8 does not divide takes a kept width that does
    assert probe_engine.width_for(queue.device, prog) == 8 and asked == [[1, 16, 8]]
    assert probe_engine.width_for(queue.device, prog, divides=212) == 1


def test_a_crashing_width_is_skipped_and_the_rest_tried(queue, monkeypatch, probe_env):
    from lrt_cl.opencl import probe as probe_engine
    ok = np.arange(6.0)
    asked = _fake_children(monkeypatch, {1: ok, 16: ("killed by SIGABRT (LLVM ERROR: Do not know how to "
                                                      "scalarize)", True), 8: ok})
    with pytest.warns(RuntimeWarning, match="SIGABRT"):
        assert probe_engine.width_for(queue.device, probe_engine.Program("reference", "f32")) == 8
    assert asked == [[1, 16, 8]]


def test_a_program_that_fails_at_width_1_is_refused_with_its_reason(queue, monkeypatch, probe_env):
    from lrt_cl.core.errors import DeviceError
    from lrt_cl.opencl import probe as probe_engine
    _fake_children(monkeypatch, {1: ("exit 1: clCreateKernel failed: INVALID_KERNEL_NAME", True)})
    with pytest.raises(DeviceError, match="does not run on .*INVALID_KERNEL_NAME"):
        probe_engine.width_for(queue.device, probe_engine.Program("reference", "f32"))
    assert "INVALID_KERNEL_NAME" in probe_engine.health(queue.device)


def test_the_probe_runs_children_on_the_device(queue, probe_env):
    """The real children on this device: the walk kernel of metropolis-T1 in float32 and the
    quadrature, at every candidate width; a verdict for each width, width 1 always kept."""
    from lrt_cl.mcmc import probe_workloads
    from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
    from lrt_cl.opencl import probe as probe_engine
    from lrt_cl.programs import layout
    for prog in (layout.chains_program(StepBuild(get_variant("metropolis-T1"), "f32")), probe_engine.Program("quadrature", "f64")):
        verdict = probe_engine.probe(queue.device, prog)
        assert set(verdict.tried) == {"1", "16", "8"} and verdict.tried["1"]["ok"]
        assert verdict.width in WIDTHS and verdict.tried[str(verdict.width)]["ok"]
        # every width kept is timed (the default device is no simulator), its rate its work per second
        for t in verdict.tried.values():
            assert not t["ok"] or (t["rate"] > 0 and t["seconds"] > 0)
        if prog.family == "chains":
            # a run's chains, one launch of the walk (TIMED_STEPS steps of the split step): the
            # rate is chain-steps per second
            from lrt_cl.programs.layout import WALK_STEPS
            t = verdict.tried[str(verdict.width)]
            steps = WALK_STEPS if prog.walk else probe_workloads.TIMED_STEPS
            assert t["rate"] * t["seconds"] == pytest.approx(DEFAULT_CHAINS * steps)
    assert len(json.load(open(probe_engine.cache_file()))) == 2


def test_a_non_finite_reference_is_a_device_fault_and_not_cached(queue, monkeypatch, tmp_path):
    """A quadrature that comes out NaN (the pip PoCL's 16-lane build on an AVX-512 EPYC did)
    is the device's fault, not a result: refused before the cache, never the user's bad input."""
    from lrt_cl.core.errors import DeviceFault
    from lrt_cl.core.scene import Scene
    from lrt_cl.references import quadrature
    from lrt_cl.references.methods import reference
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    real = quadrature.quadrature_reference

    def nan_quadrature(*a, **k):
        res = real(*a, **k)
        res["rho"] = np.full_like(res["rho"], np.nan)
        return res
    monkeypatch.setattr(quadrature, "quadrature_reference", nan_quadrature)
    with pytest.raises(DeviceFault, match="non-finite rho"):
        reference(scene=Scene.cell(100.0, 0.25), queue=queue, eps=1e-4)
    assert not os.path.exists(os.path.join(str(tmp_path), "reference")) or not os.listdir(
        os.path.join(str(tmp_path), "reference"))


def test_a_device_that_runs_nothing_is_a_device_failure_exit_3(monkeypatch, tmp_path, capsys):
    from lrt_cl.cli.main import main
    from lrt_cl.opencl import probe as probe_engine
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    monkeypatch.setenv("LRT_CL_WIDTHS", str(tmp_path / "widths.json"))
    broken = probe_engine.Verdict(0, {"1": dict(ok=False, reason="killed by SIGABRT (LLVM ERROR: Do not know how "
                                                             "to scalarize this operator's operand!)")})
    monkeypatch.setattr(probe_engine, "probe", lambda device, program: broken)
    rc = main(["reference", "--g", "100", "--ra", "0.25", "--device", DEVICES[0][0],
                   "--out", str(tmp_path / "ref.npz")])
    err = capsys.readouterr().err
    assert rc == 3 and "device failure" in err and "SIGABRT" in err, err
    assert not (tmp_path / "ref.npz").exists()
    # and such a device is never the default
    from lrt_cl.core.errors import DeviceError
    from lrt_cl.programs.device_choice import find_device
    monkeypatch.delenv("LRT_CL_DEVICE", raising=False)
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)
    with pytest.raises(DeviceError, match="no OpenCL device runs the kernels.*SIGABRT"):
        find_device(None)


def _sabotage(monkeypatch, tmp_path, code: str) -> None:
    """The probe's children (real processes) start with `code` run first (a sitecustomize on
    their PYTHONPATH), as a miscompiling or crashing driver would act on them."""
    import lrt_cl
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(code)
    root = os.path.dirname(os.path.dirname(os.path.abspath(lrt_cl.__file__)))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hook), root, os.environ.get("PYTHONPATH", "")]))


#: wraps Chains.advance in the children: WIDTH_DOES(self) acts after each advance
SABOTAGE = """
import os, time
import numpy as np
import lrt_cl.programs.chains as c
_advance = c.Chains.advance
def advance(self, steps):
    _advance(self, steps)
    WIDTH_DOES(self)
c.Chains.advance = advance
"""


def test_the_children_catch_a_crash_and_a_one_ulp_difference(queue, probe_env, monkeypatch, tmp_path):
    """The real child processes: width 16 aborts (as LLVM does), width 8 moves one chain's
    state by one ulp (as a miscompiled vector compare or contraction would); both are caught,
    cached as verdicts, and width 1 is taken."""
    from lrt_cl.opencl import probe as probe_engine
    from lrt_cl.programs import layout
    _sabotage(monkeypatch, tmp_path, SABOTAGE.replace("WIDTH_DOES(self)", """
    if self.width == 16:
        os.abort()
    if self.width == 8:
        s = self.state.get()
        s[5] = np.nextafter(s[5], np.inf)
        self.state.set(s)"""))
    prog = layout.chains_program(StepBuild(get_variant("metropolis-T1"), "f32"))
    with pytest.warns(RuntimeWarning, match="width 16, 8 not used"):
        verdict = probe_engine.probe(queue.device, prog)
    assert verdict.width == 1
    assert verdict.tried["16"]["reason"].startswith("killed by SIGABRT")
    assert verdict.tried["8"]["reason"] == "differs from width 1 in state"
    assert probe_engine._cached(queue.device, prog) == verdict


def test_a_child_past_its_budget_gives_no_verdict(queue, probe_env, monkeypatch, tmp_path):
    from lrt_cl.opencl import probe as probe_engine
    from lrt_cl.programs import layout
    _sabotage(monkeypatch, tmp_path, SABOTAGE.replace("WIDTH_DOES(self)", """
    if self.width == 8:
        time.sleep(600)"""))
    monkeypatch.setattr(probe_engine, "PROBE_TIMEOUT_S", 40)
    prog = layout.chains_program(StepBuild(get_variant("metropolis-T1"), "f32"))
    with pytest.warns(RuntimeWarning, match="width 8 not used.*no result within 40 s"):
        verdict = probe_engine.probe(queue.device, prog)
    assert verdict.width == 16 or (verdict.width == 1 and verdict.tried["16"]["ok"])
    assert probe_engine._cached(queue.device, prog) is None         # slow is no verdict: probed again next time


@pytest.mark.parametrize("variant, walk", [("nodiv", True), ("nodiv", False), ("metropolis-T1", True)])
def test_the_probe_times_the_program_it_names(queue, variant, walk):
    """A walk program's probe runs the walk kernel (no proposal buffer: the split step's
    propose kernel is not launched), a split program's the split step, also for a variant
    with a stencil, whose default layout is the split step."""
    from lrt_cl.mcmc import probe_workloads
    from lrt_cl.programs import layout
    program = layout.chains_program(StepBuild(get_variant(variant), "f64"), walk)
    out, _ = probe_workloads._chains_workload(queue, program, 1)
    assert ("proposals" in out) != walk
