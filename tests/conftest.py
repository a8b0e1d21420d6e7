import os
import subprocess
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

#: LRT_CL_FULL=1 (make test-full) runs the statistical tests at full size.
FULL = os.environ.get("LRT_CL_FULL", "") not in ("", "0")


@pytest.fixture(scope="session")
def queue():
    from lrt_cl.device import get_queue
    return get_queue()


@pytest.fixture(scope="session", autouse=True)
def _cache_dir(tmp_path_factory):
    # references computed by the tests are cached for the session only unless
    # the caller points LRT_CL_CACHE somewhere (CI keeps the default: fresh each run)
    if not os.environ.get("LRT_CL_CACHE"):
        os.environ["LRT_CL_CACHE"] = str(tmp_path_factory.mktemp("lrt_cl_cache"))


@pytest.fixture(scope="session", autouse=True)
def _no_layout_probe():
    # the layout chooser's child-process probe (lrt_cl/layout_probe.py) would run once per
    # variant x precision x chain count of every test run; tests/test_devices.py runs every
    # layout in child processes and tests the probe itself
    os.environ.setdefault("LRT_CL_PROBE", "0")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def lock_holder():
    """hold(directory) starts a process that takes the results-directory lock of
    `directory` and keeps it (until killed, at the latest at teardown); returns it."""
    procs = []

    def hold(directory):
        code = ("import time; from lrt_cl.results_io import DirectoryLock; "
                f"l = DirectoryLock({str(directory)!r}).__enter__(); print('held', flush=True); time.sleep(120)")
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        procs.append(proc)
        assert proc.stdout.readline().strip() == "held"
        return proc
    yield hold
    for proc in procs:
        proc.kill()
        proc.wait()
