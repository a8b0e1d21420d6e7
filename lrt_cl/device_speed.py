"""A device's speed on a run's own kind of work, by which the default device is chosen.

The devices of one kind (a machine's CPU implementations: Intel's runtime, Debian's PoCL, the
pip PoCL) differ in speed by up to 2x, and which one is fastest is a property of the machine
and its drivers, never of their names; so it is measured.  The measurement is the width probe's
own (lrt_cl.widths): the rate, in chain-steps per second, at which the probe timed the program
of RANKING_VARIANT at the width it took, on a run's chains in the bench's default cell, at the
default step parameters (the bench pilots its time step first: docs/performance.md, "The
default device and the width of each program").  It is cached with the probe's verdict, so that
every process of a machine (the test suite's workers, a sweep's runs) ranks the devices alike,
and `lrt-cl devices --recheck` measures anew.

The choice is one device per machine, not one per program: a run holds all its buffers (the
chains, the reference's histograms) in one context, and a sweep compares the variants' error
against seconds, which must be seconds of one device.
"""
from __future__ import annotations

import dataclasses

from .variants import VARIANTS, StepBuild

#: the variant whose run ranks the devices: the preprint's method (variant 1, "full")
RANKING_VARIANT = next(v for v in VARIANTS if v.number == 1)


@dataclasses.dataclass(frozen=True)
class Speed:
    """A device's measured rate on the ranking program."""
    chain_steps_per_s: float
    program: str          # widths.Program.label()
    width: int

    def describe(self) -> str:
        return f"{self.chain_steps_per_s:.3g} chain-steps/s ({self.program}, width {self.width}, a run's chains)"


def ranking_precision(devices) -> str:
    """f64 where every device has float64, else f32 (each device is ranked on the same work)."""
    return "f64" if all(d.double_fp_config for d in devices) else "f32"


def ranking_build(precision: str) -> StepBuild:
    """The step build the devices are ranked on: in f32 the all-float32 one, which a device
    without float64 runs too (a float32 step otherwise takes its divergence term in float64)."""
    build = StepBuild(RANKING_VARIANT, precision)
    return build.all_float32() if precision == "f32" else build


def measured_speed(device, precision: str) -> Speed | None:
    """The device's rate on RANKING_VARIANT's program in `precision` (probed once, cached);
    None where the program runs at no width or the probe timed nothing (LRT_CL_PROBE=0)."""
    from .widths import chains_program, probe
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
