"""The width probe's child process (lrt_cl.opencl.probe): builds one width of a program, runs
the family's workload, saves its outputs, and times it when the parent says go.

    python -m lrt_cl.opencl.probe_child TMP WIDTH

The workloads live in the mcmc layer (WORKLOADS_MODULE), above this one: the child looks
them up by module name, which is no import of the engine's (tests/test_layers.py)."""
from __future__ import annotations

import importlib
import json
import os
import sys
import time

import numpy as np
import pyopencl as cl

from lrt_cl.core.cache import device_key
from lrt_cl.core.errors import DeviceBuildsNothing, KernelBuildError
from lrt_cl.opencl.devices import device_named, queue_on
from lrt_cl.opencl.probe import DEVICE_EXIT, PROBE_TIMEOUT_S, TIMING_TIMEOUT_S, Program

#: the module of the workloads, per family: (queue, program, width) -> (outputs, timer)
WORKLOADS_MODULE = "lrt_cl.mcmc.probe_workloads"
#: the errors of a child's build and run that may be a verdict on the device (is_device_verdict)
DEVICE_ERRORS = (cl.Error, KernelBuildError, DeviceBuildsNothing)


def is_device_verdict(error: Exception) -> bool:
    """Whether an error of DEVICE_ERRORS is the device's (its compiler's, its driver's): the
    machine's memory is not."""
    return not isinstance(error, cl.MemoryError)


#: a timed repeat of a workload lasts at least this long (it runs the workload as many times):
#: one run of the reference's or the fastest chains' work is a few milliseconds, within the
#: machine's scheduling jitter
MIN_REPEAT_S = 0.03


TIMED_REPEATS = 5


def _best_seconds(queue, work, repeats: int = TIMED_REPEATS, min_repeat_s: float = MIN_REPEAT_S) -> float:
    """Seconds of one run of `work`: the best of `repeats` repeats, each of as many runs as
    last min_repeat_s (counted from a first run)."""
    t = time.perf_counter()
    work()
    queue.finish()
    runs = max(1, int(min_repeat_s / max(time.perf_counter() - t, 1e-6)) + 1)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(runs):
            work()
        queue.finish()
        times.append((time.perf_counter() - t) / runs)
    return min(times)


def _child(tmp: str, width: int) -> None:
    """Build and run `width`'s workload, save its outputs, mark it ready; time it once the
    parent says go.  An OpenCL error (a build that fails, a kernel missing from a program)
    exits with DEVICE_EXIT, a verdict on the device; any other error is the host's."""
    with open(os.path.join(tmp, "args.json")) as f:
        a = json.load(f)
    program = Program(**a["program"])
    try:
        queue = queue_on(device_named(a["device"]))
        if device_key(queue.device) != a["device_key"]:
            # the parent listed its platforms before lrt_cl registered a runtime that the child sees:
            # its "P:D" names another device here (a host error, no verdict)
            sys.exit(f"device {a['device']} is {device_key(queue.device)} in the probe's child, not {a['device_key']}")
        workloads = importlib.import_module(WORKLOADS_MODULE).WORKLOADS
        out, timed = workloads[program.family](queue, program, width)
        queue.finish()
    except DEVICE_ERRORS as e:
        if not is_device_verdict(e):
            raise
        print(f"OpenCL error: {type(e).__name__}: {e}", file=sys.stderr)
        # the verdict's reason, one line: the compiler's own where it refused a build
        if isinstance(e, KernelBuildError):
            reason = f"kernels/{e.entry} does not build: {e.compiler_line}"
        else:
            reason = f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''}"
        _put(tmp, f"w{width}.reason", lambda f: f.write(reason.encode()))
        sys.exit(DEVICE_EXIT)
    _put(tmp, f"w{width}.npz", lambda f: np.savez(f, **out))
    _put(tmp, f"w{width}.ready", lambda f: None)
    parent, deadline = os.getppid(), time.monotonic() + PROBE_TIMEOUT_S + TIMING_TIMEOUT_S
    go, skip = (os.path.join(tmp, f"w{width}.{what}") for what in ("go", "skip"))
    while not os.path.exists(go) and not os.path.exists(skip):
        if os.getppid() != parent or time.monotonic() > deadline:
            sys.exit("the probe's parent is gone")
        time.sleep(0.01)
    seconds, units = 0.0, 0
    if os.path.exists(go):
        try:
            work, units = timed()
            seconds = _best_seconds(queue, work)
        except Exception as e:        # the width's outputs stand; its time is unknown (no verdict)
            print(f"timing failed: {type(e).__name__}: {e}", file=sys.stderr)
            seconds = float("inf")
    _put(tmp, f"w{width}.done", lambda f: f.write(json.dumps(dict(seconds=seconds, units=units)).encode()))


def _put(tmp: str, name: str, write) -> None:
    """Write a file whole before its name appears (the parent polls for the names)."""
    part = os.path.join(tmp, "." + name + ".part")
    with open(part, "wb") as f:
        write(f)
    os.replace(part, os.path.join(tmp, name))


if __name__ == "__main__":
    _child(sys.argv[1], int(sys.argv[2]))
