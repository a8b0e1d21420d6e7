"""The default device: which device runs when none is named, chosen by measured speed.

The rule (documented in docs/usage.md):

1. ``device=`` argument / ``--device`` option, else
2. the ``LRT_CL_DEVICE`` environment variable, else
3. pyopencl's own ``PYOPENCL_CTX`` (handled by ``pyopencl.create_some_context``), else
4. the fastest usable device of the best kind: GPUs before accelerators before CPUs; among
   several of that kind, by measured speed on a run's own work, then the newest PoCL, then
   the most compute units.  Simulators, devices that build nothing and those where the
   reference sampler runs at no width are never the default.

The devices of one kind (a machine's CPU implementations: Intel's runtime, Debian's PoCL, the
pip PoCL) differ in speed by up to 2x, and which one is fastest is a property of the machine
and its drivers, never of their names; so it is measured.  The measurement is the width probe's
own (lrt_cl.opencl.probe): the rate, in chain-steps per second, at which the probe timed the
chains program of RANKING_VARIANT at the width it took, on a run's chains in the bench's default
cell, at the default step parameters (the bench pilots its time step first: docs/performance.md,
"The default device and the width of each program").  It is cached with the probe's verdict, so
that every process of a machine (the test suite's workers, a sweep's runs) ranks the devices
alike, and `lrt-cl devices --recheck` measures anew.  The choice needs the chains program, so it
sits in the programs layer, above the probe engine.

The choice is one device per machine, not one per program: a run holds all its buffers (the
chains, the reference's histograms) in one context, and a sweep compares the variants' error
against seconds, which must be seconds of one device.
"""
from __future__ import annotations

import dataclasses
import os
import re

import pyopencl as cl

from lrt_cl.core.errors import DeviceError, DeviceFault
from lrt_cl.core.precision import Precision
from lrt_cl.core.variants import VARIANTS, StepBuild
from lrt_cl.opencl import icd
from lrt_cl.opencl.devices import DeviceInfo, builds_nothing, device_named, is_simulator, list_devices, queue_on
from lrt_cl.opencl.kernel_build import canary_error
from lrt_cl.opencl.probe import health, probe
from lrt_cl.programs.layout import chains_program

#: the variant whose run ranks the devices: the preprint's method (variant 1, "full")
RANKING_VARIANT = next(v for v in VARIANTS if v.number == 1)


@dataclasses.dataclass(frozen=True)
class Speed:
    """A device's measured rate on the ranking program."""
    chain_steps_per_s: float
    program: str          # probe.Program.label()
    width: int

    def describe(self) -> str:
        return f"{self.chain_steps_per_s:.3g} chain-steps/s ({self.program}, width {self.width}, a run's chains)"


def ranking_precision(devices) -> str:
    """f64 where every device has float64, else f32 (each device is ranked on the same work)."""
    return Precision.F64 if all(d.double_fp_config for d in devices) else Precision.F32


def ranking_build(precision: str) -> StepBuild:
    """The step build the devices are ranked on: in f32 the all-float32 one, which a device
    without float64 runs too (a float32 step otherwise takes its divergence term in float64)."""
    build = StepBuild(RANKING_VARIANT, precision)
    return build.all_float32() if precision == Precision.F32 else build


def measured_speed(device, precision: str) -> Speed | None:
    """The device's rate on RANKING_VARIANT's program in `precision` (probed once, cached);
    None where the program runs at no width or the probe timed nothing (LRT_CL_PROBE=0)."""
    program = chains_program(ranking_build(precision))
    verdict = probe(device, program)
    if not verdict.runs:
        return None
    rate = verdict.tried.get(str(verdict.width), {}).get("rate")
    return Speed(float(rate), program.label(), verdict.width) if rate else None


def fastest_first(devices) -> list:
    """`devices` ordered by measured speed, fastest first; those with no measurement after the
    others, in the order given (a stable sort)."""
    precision = ranking_precision(devices)
    rates = []
    for d in devices:
        speed = measured_speed(d, precision)
        rates.append(-speed.chain_steps_per_s if speed else float("inf"))
    return [devices[i] for i in sorted(range(len(devices)), key=rates.__getitem__)]


ENV_DEVICE = "LRT_CL_DEVICE"


def _pocl_version(platform_version: str) -> tuple[int, ...]:
    m = re.search(r"PoCL (\d+)\.(\d+)", platform_version)
    return (int(m.group(1)), int(m.group(2))) if m else (0, 0)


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
    return device_named(spec, devices)


def _best(devices) -> cl.Device:
    """The default device (rule 4 above): the fastest of `_candidates`."""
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
    if is_simulator(info):
        return "a simulator, used only when named"
    why = canary_error(dev)
    if why is not None:
        return builds_nothing(why)
    return health(dev)


def get_queue(spec: str | None = None) -> cl.CommandQueue:
    """The command queue on the chosen device (find_device; devices.queue_on)."""
    return queue_on(find_device(spec))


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
