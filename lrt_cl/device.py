"""OpenCL device discovery and choice.

The rule for the default device (documented in docs/usage.md):

1. ``device=`` argument / ``--device`` option, else
2. the ``LRT_CL_DEVICE`` environment variable, else
3. pyopencl's own ``PYOPENCL_CTX`` (handled by ``pyopencl.create_some_context``), else
4. the fastest usable device of the best kind: GPUs before accelerators before CPUs; among
   several of that kind, by measured speed on a run's own work (lrt_cl.device_speed: cached
   with the width probe's verdicts), then the newest PoCL, then the most compute units.
   Simulators, devices that build nothing and those where the reference sampler runs at no
   width are never the default.

A device spec is ``"P:D"`` (platform and device index, as ``lrt-cl devices``
lists them) or a case-insensitive substring of "platform name / device name".
"""
from __future__ import annotations

import dataclasses
import os
import re

import pyopencl as cl

from . import icd
from .errors import DeviceBuildsNothing, DeviceChoiceError, DeviceError, DeviceFault
from .kernel_build import canary_error

ENV_DEVICE = "LRT_CL_DEVICE"




@dataclasses.dataclass(frozen=True)
class DeviceInfo:
    platform_index: int
    device_index: int
    platform: str
    platform_version: str
    name: str
    kind: str
    fp64: bool
    compute_units: int
    max_work_group_size: int
    global_mem_bytes: int
    max_alloc_bytes: int
    local_mem_bytes: int
    extensions: tuple[str, ...]

    @property
    def spec(self) -> str:
        return f"{self.platform_index}:{self.device_index}"

    @property
    def label(self) -> str:
        return f"{self.platform} / {self.name}"

    @property
    def int64_atomics(self) -> bool:
        return "cl_khr_int64_base_atomics" in self.extensions


def _kind(dev) -> str:
    t = dev.type
    if t & cl.device_type.GPU:
        return "GPU"
    if t & cl.device_type.ACCELERATOR:
        return "ACCELERATOR"
    if t & cl.device_type.CPU:
        return "CPU"
    return "OTHER"


def _info(pi: int, di: int, plat, dev) -> DeviceInfo:
    return DeviceInfo(
        platform_index=pi, device_index=di, platform=plat.name.strip(),
        platform_version=plat.version.strip(), name=dev.name.strip(), kind=_kind(dev),
        fp64=bool(dev.double_fp_config), compute_units=int(dev.max_compute_units),
        max_work_group_size=int(dev.max_work_group_size),
        global_mem_bytes=int(dev.global_mem_size), max_alloc_bytes=int(dev.max_mem_alloc_size),
        local_mem_bytes=int(dev.local_mem_size), extensions=tuple(dev.extensions.split()))


def list_devices() -> list[tuple[DeviceInfo, cl.Device]]:
    """Every OpenCL device on every platform, with its capabilities."""
    out: list[tuple[DeviceInfo, cl.Device]] = []
    try:
        platforms = cl.get_platforms()
    except cl.Error:
        return out
    for pi, plat in enumerate(platforms):
        try:
            devs = plat.get_devices()
        except cl.Error:
            continue
        for di, dev in enumerate(devs):
            out.append((_info(pi, di, plat, dev), dev))
    return out


def _pocl_version(platform_version: str) -> tuple[int, ...]:
    m = re.search(r"PoCL (\d+)\.(\d+)", platform_version)
    return (int(m.group(1)), int(m.group(2))) if m else (0, 0)


#: platforms that simulate a device (Oclgrind: races, bounds and uninitialised reads checked,
#: hundreds of times slower): never the default device, and among "every device" only when named
SIMULATOR_PLATFORMS = ("Oclgrind",)


def is_simulator(info: DeviceInfo) -> bool:
    return any(s.lower() in info.platform.lower() for s in SIMULATOR_PLATFORMS)


def _rank(info: DeviceInfo):
    kind_rank = {"GPU": 3, "ACCELERATOR": 2, "CPU": 1}.get(info.kind, 0)
    return (not is_simulator(info), kind_rank, _pocl_version(info.platform_version), info.compute_units)


def find_device(spec: str | None = None) -> cl.Device | None:
    """The device named by spec (or by the environment), or the best one.

    Returns None when PYOPENCL_CTX should decide (no spec, variable set)."""
    devices = list_devices()
    if not devices:
        raise DeviceError("no OpenCL device found: install PoCL (pip install pocl-binary-distribution)")
    spec = spec if spec is not None else os.environ.get(ENV_DEVICE) or None
    if spec is None:
        if os.environ.get("PYOPENCL_CTX"):
            return None
        return _best(devices)
    spec = str(spec).strip()
    m = re.fullmatch(r"(\d+):(\d+)", spec)
    for info, dev in devices:
        if m and (info.platform_index, info.device_index) == (int(m.group(1)), int(m.group(2))):
            return dev
    if not m:
        hits = [dev for info, dev in devices if spec.lower() in info.label.lower()]
        if hits:
            return hits[0]
    known = ", ".join(f"{i.spec} ({i.label})" for i, _ in devices)
    raise DeviceChoiceError(f"unknown device {spec!r}; available: {known}")


def _best(devices) -> cl.Device:
    """The default device (rule 4 above): the fastest of `_candidates`."""
    from .device_speed import fastest_first
    candidates = _candidates(devices)
    key = tuple(d.int_ptr for d in candidates)
    if key not in _DEFAULTS:        # once per process: each asks the cache of verdicts
        _DEFAULTS[key] = candidates[0] if len(candidates) == 1 else fastest_first(candidates)[0]
    return _DEFAULTS[key]


#: per set of candidate devices, the default device chosen among them (in this process)
_DEFAULTS: dict[tuple, cl.Device] = {}


def _candidates(devices, why_unusable=None) -> list:
    """The devices the default is chosen from: those of the best kind that has a device
    running the kernels (`why_unusable(info, dev)` None; default `unusable`), in _rank order;
    the devices of a lesser kind are not asked.  DeviceFault, naming each device's reason,
    where none runs them."""
    why_unusable = unusable if why_unusable is None else why_unusable
    reasons = []
    ranked = sorted(devices, key=lambda d: _rank(d[0]), reverse=True)
    for kind in dict.fromkeys(_rank(info)[1] for info, _ in ranked):
        usable = []
        for info, dev in (d for d in ranked if _rank(d[0])[1] == kind):
            why = why_unusable(info, dev)
            if why is None:
                usable.append(dev)
            else:
                reasons.append(f"{info.spec} ({info.label}): {why}")
        if usable:
            return usable
    raise DeviceFault("no OpenCL device runs the kernels: " + "; ".join(reasons))


def unusable(info: DeviceInfo, dev: cl.Device) -> str | None:
    """Why `dev` is not a default device, in one line (None: it is one)."""
    from .widths import health
    if is_simulator(info):
        return "a simulator, used only when named"
    why = canary_error(dev)
    if why is not None:
        return builds_nothing(why)
    return health(dev)


def builds_nothing(compiler_line: str) -> str:
    return f"builds nothing, not even a one-line kernel: {compiler_line}"


#: work-items per work-group that the host asks of every device (at most its own limit).  PoCL
#: runs a work-group on one worker thread and keeps the private values that live across the
#: kernel's loops in per-group context arrays on that thread's stack (8 MiB: glibc's default from
#: RLIMIT_STACK); left to choose, PoCL 3.0 takes groups of up to 4096 work-items, and the split
#: step's full f64 stencil (2304 of 16-chain work-items) overflows it (docs/stability.md,
#: experiments/pocl_stack.py).  64 leaves 128 KiB of stack per work-item, and is a whole number
#: of a GPU's SIMT lanes.
GROUP_ITEMS = 64


def local_size_for(device, global_size, preferred: int | None = None) -> tuple:
    """The local size of a launch of `global_size` work-items (a tuple) on `device`: `preferred`
    work-items along the first dimension where given and it divides the size, else the largest
    group of at most GROUP_ITEMS (and the device's maximum) that divides it; 1 along the others.
    Results never depend on the work-group size (tests/test_chains.py)."""
    first = int(global_size[0])
    rest = (1,) * (len(global_size) - 1)
    if preferred and first % int(preferred) == 0 and int(preferred) <= device.max_work_group_size:
        return (int(preferred),) + rest
    top = max(1, min(GROUP_ITEMS, int(device.max_work_group_size), first))
    items = next(k for k in range(top, 0, -1) if first % k == 0) if first else 1
    return (items,) + rest


#: per device, the context and the queue of get_queue.  The context is held beside its queue:
#: Intel's CPU runtime frees a context when the host's last handle to it goes, even while a
#: queue uses it (queue.context then fails with INVALID_CONTEXT); PoCL keeps it alive itself.
_QUEUES: dict[object, tuple[cl.Context, cl.CommandQueue]] = {}


def get_queue(spec: str | None = None) -> cl.CommandQueue:
    """A command queue (with profiling) on the chosen device; contexts are reused.  A device
    that builds not even the canary kernel is refused here (DeviceBuildsNothing, naming the
    compiler's line), before any work or output."""
    dev = find_device(spec)
    key = dev.int_ptr if dev is not None else "PYOPENCL_CTX"
    if key not in _QUEUES:
        ctx = cl.Context([dev]) if dev is not None else cl.create_some_context(interactive=False)
        why = canary_error(ctx.devices[0])
        if why is not None:
            info = queue_device_info(ctx.devices[0])
            raise DeviceBuildsNothing(f"{info.spec} ({info.label}) {builds_nothing(why)}")
        queue = cl.CommandQueue(ctx, properties=cl.command_queue_properties.PROFILING_ENABLE)
        _QUEUES[key] = (ctx, queue)
    return _QUEUES[key][1]


def queue_info(queue) -> DeviceInfo:
    return queue_device_info(queue.device)


def queue_device_info(dev: cl.Device) -> DeviceInfo:
    for info, d in list_devices():
        if d.int_ptr == dev.int_ptr:
            return info
    return _info(-1, -1, dev.platform, dev)


def device_table() -> str:
    """The text `lrt-cl devices` prints."""
    rows = list_devices()
    # a registered runtime that shows no device refuses this CPU (it is Intel's, and may)
    runtimes = [f"({name}: {what}" + (", but it lists no device here" if what.startswith("registered") and
                                      not any(i.platform == name for i, _ in rows) else "") + ")"
                for name, what in icd.STATUS.items()]
    if not rows:
        return "\n".join(["no OpenCL devices found"] + runtimes)
    try:
        best = find_device(None) if not os.environ.get("PYOPENCL_CTX") else None
    except DeviceError:
        best = None
    from .device_speed import measured_speed, ranking_precision
    why = {dev.int_ptr: unusable(info, dev) for info, dev in rows}
    try:          # the devices the star was chosen from by these speeds (one alone: no speed asked)
        rated = _candidates(rows, lambda info, dev: why[dev.int_ptr])
    except DeviceFault:
        rated = []
    rated = rated if len(rated) > 1 else []
    precision = ranking_precision(rated)
    lines = []
    for info, dev in rows:
        mark = "*" if best is not None and dev.int_ptr == best.int_ptr else " "
        lines.append(f"{mark} {info.spec}  {info.kind:<4} {info.label}"
                     + (f"\n      NOT USED by default: {why[dev.int_ptr]}" if why[dev.int_ptr] else ""))
        if dev in rated:
            speed = measured_speed(dev, precision)
            lines.append("      speed: " + (speed.describe() if speed else
                                        "not measured (LRT_CL_PROBE=0, or the program runs at no width)"))
        lines.append(
            f"      {info.platform_version}\n"
            f"      fp64={'yes' if info.fp64 else 'no'}  int64 atomics={'yes' if info.int64_atomics else 'no'}"
            f"  compute units={info.compute_units}  max work-group={info.max_work_group_size}"
            f"  global mem={info.global_mem_bytes / 2**30:.1f} GiB  max alloc={info.max_alloc_bytes / 2**30:.1f} GiB"
            f"  local mem={info.local_mem_bytes // 1024} KiB")
    lines.append("(* = default device: of the best kind, the fastest by its speed; "
                 "override with --device P:D, LRT_CL_DEVICE or PYOPENCL_CTX)")
    return "\n".join(lines + runtimes)
