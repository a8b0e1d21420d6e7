"""OpenCL device discovery: every device of every platform, with its capabilities; a device by
its spec; the one queue per device that the package shares; the local size of a launch.

Which device is the default when none is named is a choice by measured speed, on top of the
probe (lrt_cl.programs.device_choice).

A device spec is ``"P:D"`` (platform and device index, as ``lrt-cl devices``
lists them) or a case-insensitive substring of "platform name / device name".
"""
from __future__ import annotations

import dataclasses
import re

import pyopencl as cl

from lrt_cl.core.errors import DeviceBuildsNothing, DeviceChoiceError
from lrt_cl.opencl.kernel_build import canary_error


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


#: platforms that simulate a device (Oclgrind: races, bounds and uninitialised reads checked,
#: hundreds of times slower): never the default device, and among "every device" only when named
SIMULATOR_PLATFORMS = ("Oclgrind",)


def is_simulator(info: DeviceInfo) -> bool:
    return any(s.lower() in info.platform.lower() for s in SIMULATOR_PLATFORMS)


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


#: per device, the context and the queue of queue_on.  The context is held beside its queue:
#: Intel's CPU runtime frees a context when the host's last handle to it goes, even while a
#: queue uses it (queue.context then fails with INVALID_CONTEXT); PoCL keeps it alive itself.
_QUEUES: dict[object, tuple[cl.Context, cl.CommandQueue]] = {}


def device_named(spec: str, devices=None) -> cl.Device:
    """The device of `spec` ("P:D", or a substring of its label) among `devices` (default:
    list_devices()); DeviceChoiceError naming the devices there are where none matches."""
    devices = list_devices() if devices is None else devices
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


def queue_on(dev: cl.Device | None) -> cl.CommandQueue:
    """The command queue (with profiling) on `dev` (None: the one PYOPENCL_CTX names); one
    context and queue per device, reused.  A device that builds not even the canary kernel is
    refused here (DeviceBuildsNothing, naming the compiler's line), before any work or output."""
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


