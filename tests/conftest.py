
import os
import subprocess
import sys

import numpy as np
import pytest

from lrt_cl.core.build_switches import WIDTHS

#: LRT_CL_FULL=1 (make test-full) runs the statistical tests at full size.
FULL = os.environ.get("LRT_CL_FULL", "") not in ("", "0")


#: which devices the tests that take `queue` run on: unset, the default device (and every
#: device found for the oracle tests); "all", every device found but simulators; else a
#: comma-separated list of device specs ("P:D" or a name substring, simulators included),
#: as pyopencl's PYOPENCL_TEST selects its test devices
ENV_TEST_DEVICES = "LRT_CL_TEST_DEVICES"


_DEVICES: dict = {}


def _split_devices() -> tuple[list, list]:
    """The devices found, split by the canary kernel (lrt_cl.opencl.kernel_build.canary_error, a
    one-line kernel: none of our sources, so that a broken kernel of ours fails the suite and
    excludes no device): (usable: (info, device) pairs, excluded: (spec, label, the compiler's
    line)).  A device that builds nothing is left out of every test and named in the summary;
    one that builds and runs our kernels wrong stays in, and fails them."""
    if not _DEVICES:
        from lrt_cl.opencl.devices import list_devices
        from lrt_cl.opencl.kernel_build import canary_error
        found = list_devices()
        why = {d.int_ptr: canary_error(d) for _, d in found}
        _DEVICES["usable"] = [(i, d) for i, d in found if why[d.int_ptr] is None]
        _DEVICES["excluded"] = [(i.spec, i.label, why[d.int_ptr]) for i, d in found if why[d.int_ptr] is not None]
    return _DEVICES["usable"], _DEVICES["excluded"]


def excluded_devices() -> list:
    """(spec, label, compiler's line) of each device that builds nothing."""
    return _split_devices()[1]


def usable_devices() -> list:
    """(info, device) of each device that builds the canary, simulators included."""
    return _split_devices()[0]


def no_device_of(platform: str) -> str:
    """The reason a test that compares with `platform` (a name substring) skips: none of
    its devices builds, and why."""
    gone = [f"{spec} ({label}): {line}" for spec, label, line in excluded_devices() if platform in label]
    return (f"no {platform} device works here: " + "; ".join(gone)) if gone else f"no {platform} device found"


def _test_devices(all_devices: bool) -> list:
    """(spec, label) of the devices to run a test on: of those that build (usable_devices)."""
    from lrt_cl.opencl.devices import is_simulator
    from lrt_cl.programs.device_choice import find_device
    found = usable_devices()
    chosen = os.environ.get(ENV_TEST_DEVICES, "").strip()
    if chosen and chosen != "all":
        specs = [find_device(s.strip()).int_ptr for s in chosen.split(",") if s.strip()]
        refused = [f"{spec} ({label}): {line}" for spec, label, line in excluded_devices()
                   if find_device(spec).int_ptr in specs]
        if refused:       # named, it is not skipped silently: every test would be
            raise pytest.UsageError(f"{ENV_TEST_DEVICES} names devices that build nothing: " + "; ".join(refused))
        return [(i.spec, i.label) for i, d in found if d.int_ptr in specs]
    if chosen == "all" or all_devices:
        return [(i.spec, i.label) for i, _ in found if not is_simulator(i)]
    best = default_spec()
    return [(i.spec, i.label) for i, _ in found if i.spec == best] or [(None, "default")]


def pytest_terminal_summary(terminalreporter):
    # the devices no test ran on, with the compiler's own line (a device that builds nothing)
    excluded = excluded_devices()
    if excluded:
        terminalreporter.section("OpenCL devices excluded: they build nothing, not even a one-line kernel")
        for spec, label, line in excluded:
            terminalreporter.line(f"{spec} ({label}): {line}")


def pytest_collection_modifyitems(config, items):
    # tests marked slow run at make test-full (LRT_CL_FULL=1) or when selected with -m slow
    if FULL or "slow" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="slow: make test-full (LRT_CL_FULL=1) or pytest -m slow")
    for item in items:
        if item.get_closest_marker("slow"):
            item.add_marker(skip)


def pytest_generate_tests(metafunc):
    if "queue" in metafunc.fixturenames:
        devices = _test_devices(all_devices=metafunc.definition.get_closest_marker("oracle") is not None)
        metafunc.parametrize("queue", [spec for spec, _ in devices], indirect=True, scope="session",
                             ids=[f"dev{spec}" for spec, _ in devices])


@pytest.fixture(scope="session")
def queue(request):
    from lrt_cl.programs.device_choice import get_queue
    return get_queue(getattr(request, "param", None))


def pytest_configure(config):
    # references computed by the tests are cached for the session only unless the caller
    # points LRT_CL_CACHE somewhere (CI keeps the default: fresh each run).  The width
    # verdicts (lrt_cl/opencl/probe.py) stay in the user's cache: they are keyed by the device, its
    # driver and every source they depend on, and probing each program anew costs a test run
    # 15-60 s a program.  Set before collection, which chooses the devices (probe.health).
    from lrt_cl.opencl.probe import ENV_CACHE_FILE, cache_file
    os.environ.setdefault(ENV_CACHE_FILE, cache_file())
    import tempfile
    if not os.environ.get("LRT_CL_CACHE"):
        os.environ["LRT_CL_CACHE"] = tempfile.mkdtemp(prefix="lrt_cl_test_cache.")
    # the folder of once_per_session: made by the first process (the xdist controller), whose
    # environment the workers inherit
    if not os.environ.get(ENV_SESSION):
        os.environ[ENV_SESSION] = tempfile.mkdtemp(prefix="lrt_cl_test_session.")
    if not hasattr(config, "workerinput"):
        _choose_the_default_device()


#: the "P:D" of the default device as the first process chose it, for the workers it starts
ENV_DEFAULT_SPEC = "LRT_CL_TEST_DEFAULT_DEVICE"


def _choose_the_default_device():
    """The default device is chosen by measured speed (lrt_cl.programs.device_choice, cached with the
    width verdicts): measured here, in the first process, while the machine is quiet, before
    the workers start, and handed to them (ENV_DEFAULT_SPEC), so that every worker collects
    the same tests even where a measurement could not be cached."""
    import warnings
    if os.environ.get(ENV_DEFAULT_SPEC) or os.environ.get(ENV_TEST_DEVICES) or os.environ.get("PYOPENCL_CTX"):
        return
    try:
        os.environ[ENV_DEFAULT_SPEC] = default_spec()
    except Exception as e:          # said again by the tests that need a device
        warnings.warn(f"no default OpenCL device: {type(e).__name__}: {e}", stacklevel=2)


def default_spec() -> str | None:
    """The "P:D" of the default device of this test run (None: PYOPENCL_CTX decides)."""
    from lrt_cl.opencl.devices import queue_device_info
    from lrt_cl.programs.device_choice import find_device
    spec = os.environ.get(ENV_DEFAULT_SPEC)
    if spec:
        return spec
    best = find_device(None)
    return None if best is None else queue_device_info(best).spec


ENV_SESSION = "LRT_CL_TEST_SESSION"


def once_per_session(name: str, compute):
    """compute() once per test run, whichever worker process asks first; the others wait
    for its result (pickled in the run's own folder).  For the costly module fixtures (the
    device matrix, the Oclgrind run), which pytest-xdist would otherwise run in each worker
    that takes one of their tests."""
    import fcntl
    import pickle
    path = os.path.join(os.environ[ENV_SESSION], name + ".pickle")
    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.exists(path):
            with open(path, "rb") as f:
                return pickle.load(f)
        result = compute()
        with open(path + ".tmp", "wb") as f:
            pickle.dump(result, f)
        os.replace(path + ".tmp", path)
        return result


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def lock_holder():
    """hold(directory) starts a process that takes the results-directory lock of
    `directory` and keeps it (until killed, at the latest at teardown); returns it."""
    procs = []

    def hold(directory):
        code = ("import time; from lrt_cl.core.results_io import DirectoryLock; "
                f"l = DirectoryLock({str(directory)!r}).__enter__(); print('held', flush=True); time.sleep(120)")
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        procs.append(proc)
        assert proc.stdout.readline().strip() == "held"
        return proc
    yield hold
    for proc in procs:
        proc.kill()
        proc.wait()


def kept_widths(queue, variant: str, precision: str, widths=WIDTHS, div_precision=None,
                walk: bool | None = None) -> tuple:
    """Those of `widths` that the width probe keeps for the variant's split program (its
    walk program where `walk`; None: the split layout's default) on the queue's device (lrt_cl/opencl/probe.py): the tests that name a width run it only where the
    device builds it right (the probe warns of the others)."""
    import warnings

    from lrt_cl.core.variants import StepBuild, get_variant
    from lrt_cl.opencl.probe import probe
    from lrt_cl.programs.layout import chains_program
    verdict = probe(queue.device, chains_program(StepBuild(get_variant(variant), precision,
                                                           div_precision=div_precision), walk))
    assert verdict.runs, f"the split step of {variant} {precision} runs at no width here: {verdict.tried}"
    kept = tuple(w for w in widths if verdict.tried.get(str(w), {}).get("ok"))
    if len(kept) < len(widths):
        warnings.warn(f"{variant} {precision}: widths {sorted(set(widths) - set(kept))} not tested on this device "
                      "(the width probe does not keep them)")
    return kept
