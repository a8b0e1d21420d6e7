"""Every variant x precision x step layout at the default chain count on every OpenCL
device of the machine, each case in a child process (lrt_cl/device_check.py), so that
a driver crash fails the case that names device, variant and precision."""
import glob
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from lrt_cl.device import list_devices
from lrt_cl.device_check import check_case
from lrt_cl.run import DEFAULT_CHAINS
from lrt_cl.variants import VARIANT_NAMES

DEVICES = [(info.spec, info.label, info.fp64) for info, _ in list_devices()]
CASES = [(spec, name, prec) for spec, _, fp64 in DEVICES for prec in (("f64", "f32") if fp64 else ("f32",))
         for name in VARIANT_NAMES]


@pytest.fixture(scope="module")
def results():
    # two children at a time: most of a case is the single-threaded kernel build
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {case: pool.submit(check_case, *case, DEFAULT_CHAINS) for case in CASES}
        return {case: f.result() for case, f in futures.items()}


@pytest.mark.parametrize("spec,variant,precision", CASES, ids=[f"{s}-{v}-{p}" for s, v, p in CASES])
def test_every_layout_runs(results, spec, variant, precision):
    label = dict((s, lab) for s, lab, _ in DEVICES)[spec]
    r = results[(spec, variant, precision)]
    assert r["ok"], f"{label}: {variant} {precision} with {DEFAULT_CHAINS} chains: {r['reason']}"
    assert len(r["rows"]) == 2 and all(row["steps_per_s"] > 0 for row in r["rows"])


def _pip_pocl_icd():
    import pyopencl
    hits = glob.glob(os.path.join(os.path.dirname(pyopencl.__file__), ".libs", "pocl.icd"))
    return hits[0] if hits else None


@pytest.mark.skipif(_pip_pocl_icd() is None, reason="pyopencl without the pip PoCL's ICD file")
def test_pip_pocl_is_among_the_devices_tested():
    # the pip build alone (OCL_ICD_VENDORS) must be one of the platforms above, also where
    # Debian's PoCL (or a GPU driver) is installed beside it
    code = ("import json, pyopencl as cl; print(json.dumps([(p.name.strip(), p.version.strip()) "
            "for p in cl.get_platforms()]))")
    env = dict(os.environ, OCL_ICD_VENDORS=_pip_pocl_icd())
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    pip_platforms = json.loads(out.stdout)
    assert len(pip_platforms) == 1
    tested = {(info.platform, info.platform_version) for info, _ in list_devices()
              if any(case[0] == info.spec for case in CASES)}
    assert tuple(pip_platforms[0]) in tested, f"pip PoCL {pip_platforms[0]} is not among {tested}"


def test_there_are_devices_to_test():
    assert CASES, "no OpenCL device found: the per-device cases would test nothing"


def test_a_crash_outside_the_child_is_not_cached(queue, monkeypatch, tmp_path):
    from lrt_cl import layout_probe
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    monkeypatch.setenv("LRT_CL_PROBE", "1")
    monkeypatch.setattr(layout_probe.subprocess, "run", lambda *a, **k: subprocess.CompletedProcess([], -9, "", ""))
    scene, states, kw = _probe_args(queue)
    with pytest.warns(RuntimeWarning, match="SIGKILL"):
        assert not layout_probe.choose_split(queue, scene, "metropolis", "f32", states, 3, **kw)
    assert not os.path.exists(layout_probe.cache_file())


def _probe_args(queue, n=256):
    from lrt_cl.scene import Scene
    from lrt_cl.start import exact_start
    scene = Scene.cell(100, 0.25)
    states, _ = exact_start(queue, scene, n, seed=3, precision="f32")
    kw = dict(dt_fixed=0.01, dt_max=0.3, kappa=1.0, h=3e-3, h2=1e-2, reg=4.0, groups=1, drop_det_m=False,
              scalar_constraints=False)
    return scene, states, kw


def test_layout_probe_runs_a_child_and_caches(queue, monkeypatch, tmp_path):
    from lrt_cl import layout_probe
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    monkeypatch.setenv("LRT_CL_PROBE", "1")
    scene, states, kw = _probe_args(queue)
    assert layout_probe.choose_split(queue, scene, "metropolis", "f32", states, 3, **kw)
    cached = json.load(open(layout_probe.cache_file()))
    assert list(cached.values()) == [{"runs": True}]
    # a second choice is answered from the cache: no child
    monkeypatch.setattr(layout_probe.subprocess, "run", lambda *a, **k: pytest.fail("probed twice"))
    assert layout_probe.choose_split(queue, scene, "metropolis", "f32", states, 3, **kw)


def test_a_child_killed_by_a_signal_means_the_fused_layout(queue, monkeypatch, tmp_path):
    from lrt_cl import layout_probe
    from lrt_cl.tuning import tuned_chains
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    monkeypatch.setenv("LRT_CL_PROBE", "1")
    crashed = subprocess.CompletedProcess([], -11, "", "")
    monkeypatch.setattr(layout_probe.subprocess, "run", lambda *a, **k: crashed)
    scene, states, kw = _probe_args(queue)
    with pytest.warns(RuntimeWarning, match="SIGSEGV"):
        ens, _ = tuned_chains(queue, scene, "nodiv", states, 3, "f32", dt_max=0.3)
    assert not ens.split
    assert list(json.load(open(layout_probe.cache_file())).values()) == [{"runs": False, "signal": "SIGSEGV"}]
    # an edited kernel is a new key: probed again
    monkeypatch.setattr(layout_probe, "sources_hash", lambda: "edited")
    monkeypatch.setattr(layout_probe.subprocess, "run", lambda *a, **k: subprocess.CompletedProcess([], 0, "", ""))
    with pytest.warns(RuntimeWarning, match="failed"):
        ens, _ = tuned_chains(queue, scene, "nodiv", states, 3, "f32", dt_max=0.3)
    assert not ens.split                              # a clean exit without the child's report is no proof
    ran = subprocess.CompletedProcess([], 0, '{"layout": "split", "steps": 2}\n', "")
    monkeypatch.setattr(layout_probe.subprocess, "run", lambda *a, **k: ran)
    ens, _ = tuned_chains(queue, scene, "nodiv", states, 3, "f32", dt_max=0.3)
    assert ens.split
