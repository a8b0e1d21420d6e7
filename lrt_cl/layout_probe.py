"""Whether the split step layout runs on a device: tried once in a child process and
remembered.

A driver bug in a kernel launch kills the process that made it (PoCL 3.0 overflowing
its worker's stack was one: docs/stability.md), so the layout chooser
(`tuning.tuned_chains` with ``split=None``) does not learn by crashing: a child
process builds the ensemble with the split layout, advances it two steps and exits.
A clean exit or a death by a signal is cached per (device, driver, package version,
kernel sources, variant, precision, chains) in $LRT_CL_CACHE/layouts.json; a child
that is neither (a timeout, a Python error) is not cached and the run takes the
fused layout for now.  Only a death by a signal of a crash (SIGSEGV, SIGBUS, SIGILL,
SIGFPE, SIGABRT) is cached as "does not run"; a child killed from outside (SIGKILL by
the OOM killer, SIGTERM) is not.  ``LRT_CL_PROBE=0`` skips the probe (the split layout
is taken).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import warnings

import numpy as np

from . import __version__
from .kernel_build import sources_hash

ENV_PROBE = "LRT_CL_PROBE"
#: seconds a probe may take (building the full f64 split program on pip PoCL: about 10 s)
PROBE_TIMEOUT_S = 600
#: the signals of a crash in the driver (cached); others come from outside the child
CRASH_SIGNALS = (signal.SIGSEGV, signal.SIGBUS, signal.SIGILL, signal.SIGFPE, signal.SIGABRT)
#: the keywords of Chains that change the program or its buffers (part of the key)
KEYED_CHAIN_KW = ("scene", "drop_det_m", "scalar_constraints", "groups", "broken_term")


def cache_file() -> str:
    from .reference import cache_dir
    return os.path.join(cache_dir(), "layouts.json")


def _device_key(device) -> dict:
    return dict(platform=device.platform.name.strip(), platform_version=device.platform.version.strip(),
                device=device.name.strip(), driver=device.driver_version.strip())


def probe_key(device, variant: str, precision: str, chains: int, chain_kw: dict) -> str:
    from .device import CPU_GROUP_ITEMS
    return json.dumps(dict(_device_key(device), version=__version__, kernels=sources_hash(), variant=variant,
                           precision=precision, chains=int(chains), layout="split", group_items=CPU_GROUP_ITEMS,
                           **{k: chain_kw.get(k) for k in KEYED_CHAIN_KW}), sort_keys=True)


def _read_cache() -> dict:
    try:
        with open(cache_file()) as f:
            data = json.load(f)
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _write_cache(key: str, entry: dict) -> None:
    path = cache_file()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    data = _read_cache()
    data[key] = entry
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".layouts.")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def device_spec(device) -> str:
    """The "P:D" spec of a device, for the child process."""
    from .device import list_devices
    for info, dev in list_devices():
        if dev.int_ptr == device.int_ptr:
            return info.spec
    raise LookupError(f"device {device.name} not found among the platforms")


def split_layout_runs(queue, variant: str, precision: str, states: np.ndarray, chain_kw: dict) -> bool:
    """Whether the split layout of `variant` runs for these states and Chains keywords
    (dt_fixed, dt_max, kappa, h, h2, reg, ...) on the queue's device; probed in a
    child process the first time, cached after."""
    if os.environ.get(ENV_PROBE, "1") == "0":
        return True
    key = probe_key(queue.device, variant, precision, len(states), chain_kw)
    hit = _read_cache().get(key)
    if isinstance(hit, dict) and isinstance(hit.get("runs"), bool):
        return hit["runs"]
    with tempfile.TemporaryDirectory(prefix="lrt_cl_probe.") as tmp:
        np.save(os.path.join(tmp, "states.npy"), np.asarray(states, np.float64))
        with open(os.path.join(tmp, "args.json"), "w") as f:
            json.dump(dict(device=device_spec(queue.device), variant=variant, precision=precision,
                           chain_kw=chain_kw), f)
        cmd = [sys.executable, "-m", "lrt_cl.layout_probe", tmp]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=PROBE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            warnings.warn(f"the split-layout probe of {variant} {precision} did not finish in "
                          f"{PROBE_TIMEOUT_S} s; using the fused layout for this run", RuntimeWarning, stacklevel=2)
            return False
    done = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
    if proc.returncode == 0 and done == [{"layout": "split", "steps": 2}]:
        _write_cache(key, dict(runs=True))
        return True
    if -proc.returncode in CRASH_SIGNALS:
        sig = signal.Signals(-proc.returncode).name
        _write_cache(key, dict(runs=False, signal=sig))
        warnings.warn(f"the split step of {variant} {precision} with {len(states)} chains killed a probe "
                      f"process on {queue.device.name} ({sig}); using the fused layout (cached in "
                      f"{cache_file()})", RuntimeWarning, stacklevel=2)
        return False
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
    how = f"killed by {signal.Signals(-proc.returncode).name}" if proc.returncode < 0 else f"exit {proc.returncode}"
    warnings.warn(f"the split-layout probe of {variant} {precision} failed ({how}: {tail[0]}); "
                  "using the fused layout for this run", RuntimeWarning, stacklevel=2)
    return False


def choose_split(queue, scene, variant: str, precision: str, states: np.ndarray, seed: int, **chain_kw) -> bool:
    """The layout chooser: the split step (chains.DEFAULT_SPLIT) where a probe found it to
    run on this device, else the fused step."""
    from .chains import DEFAULT_SPLIT
    if not DEFAULT_SPLIT:
        return False
    return split_layout_runs(queue, variant, precision, states,
                             dict(chain_kw, scene=scene.as_dict(), seed=int(seed)))


def _child(tmp: str) -> None:
    from .chains import Chains
    from .device import get_queue
    from .scene import Scene
    from .variants import get_variant
    with open(os.path.join(tmp, "args.json")) as f:
        a = json.load(f)
    states = np.load(os.path.join(tmp, "states.npy"))
    kw = dict(a["chain_kw"])
    scene = Scene(**kw.pop("scene"))
    queue = get_queue(a["device"])
    ens = Chains(queue, scene, get_variant(a["variant"]), len(states), kw.pop("seed"), a["precision"],
                 split=True, **kw)
    ens.set_states(states)
    ens.advance(2)
    ens.finish()
    print(json.dumps(dict(layout="split" if ens.split else "fused", steps=ens.step_index)), flush=True)


if __name__ == "__main__":
    _child(sys.argv[1])
