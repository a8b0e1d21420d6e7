"""How an ensemble's steps are laid out on the device (Layout), which layouts and widths a
variant's program can take, and the layout chooser (choose_split): the policy between the
chains (lrt_cl.programs.chains) and the width probe (lrt_cl.opencl.probe)."""
from __future__ import annotations

import dataclasses
import warnings

from lrt_cl.core.errors import UsageError
from lrt_cl.core.variants import StepBuild, Variant
from lrt_cl.opencl.probe import Program, probe, width_for

#: the default step layout of every variant: the split step (kernels/entry/step_split.cl; the walk kernel
#: for the variants without a stencil), vector code where PoCL runs the fused step scalar
#: (docs/performance.md, rule V1); all layouts give identical chains
DEFAULT_SPLIT = True


#: steps per launch of the walk kernel (kernels/entry/walk.cl), the split step of the variants without a
#: stencil: the chains stay in registers for that many steps, and the histogram count reads as many
#: rows of bins (4 bytes per chain and step) after each launch (docs/performance.md)
WALK_STEPS = 16


@dataclasses.dataclass(frozen=True)
class Layout:
    """How the steps of an ensemble are scheduled on the device.  None of it changes the
    chains: every layout gives the same bits (tests/test_chains.py).

    split: the split step (propose, stencil and accept kernels; or the walk kernel, as
        walk_steps says), False the fused kernel, None the default (``DEFAULT_SPLIT``;
        tuning.tuned_chains: the layout chooser's choice, tuning.chosen_schedule);
    walk_steps: steps per launch of the walk kernel (None: ``WALK_STEPS`` where
        ``walks_by_default``, else 1; 1: the propose, stencil and accept kernels instead;
        ignored by the variants with the divergence term, which the walk cannot run);
    width: chains per work-item of the split step's vector kernels (None: ``chosen_width``);
    atomic_count: the histogram count by atomic increments (None: where the split step runs
        one chain per work-item);
    local_size: the work-group size of every launch over the chains (None: devices.local_size_for;
        a launch whose size it does not divide takes local_size_for's);
    scan_items: the work-items of compact_valid's one work-group (1: a serial pass; more: a
        work-group scan; None: ``compact_items``, by the width);
    compact_work_items: the work-items of the kernels on compact positions (stencil, accept),
        each a contiguous run of the blocks of valid proposals (None: one per block where the
        width is 1, else a few per compute unit: ``compact_launch``).

    The GPU path (``Layout.named("gpu")``) is one chain per work-item everywhere: width 1 (and
    so, by default, a work-group scan of up to SCAN_COMPACT_ITEMS work-items and one work-item
    per block), atomic counts; any device can run it."""
    split: bool | None = None
    walk_steps: int | None = None
    width: int | None = None
    atomic_count: bool | None = None
    local_size: int | None = None
    scan_items: int | None = None
    compact_work_items: int | None = None

    #: the names `lrt-cl bench --layouts` takes
    NAMES = ("auto", "fused", "split", "walk", "gpu")

    @classmethod
    def named(cls, name: str) -> Layout:
        """auto (the default), fused (one kernel), split (propose/tally/compact/stencil/accept, also for the
        variants without a stencil), walk (many steps per launch where the variant has no
        divergence term; the split step elsewhere) or gpu (the default layout at one chain per
        work-item, as on a GPU)."""
        layouts = {"auto": cls(), "fused": cls(split=False), "split": cls(split=True, walk_steps=1),
                   "walk": cls(split=True, walk_steps=WALK_STEPS),
                   "gpu": cls(split=True, width=1, atomic_count=True)}
        if name not in layouts:
            raise UsageError(f"layout must be one of {cls.NAMES}, got {name!r}")
        return layouts[name]

    def to_json(self) -> dict:
        """The layout as a run record keeps it ("schedule")."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> Layout:
        return cls(**{f.name: d.get(f.name) for f in dataclasses.fields(cls)})


def walks(variant: Variant) -> bool:
    """Whether the many-step walk kernel (kernels/entry/walk.cl) can run the variant: every
    variant without the divergence term (whose 64 stencil paths need the split step)."""
    return not variant.div


def walks_by_default(variant: Variant) -> bool:
    """Whether the split layout runs the variant as the walk kernel unless told otherwise
    (Layout.walk_steps None)."""
    return not variant.needs_stencil


def chosen_width(device, build: StepBuild, n: int, walk: bool = False) -> int:
    """Chains per work-item of the variant's split step (or walk kernel) on `device`: the
    fastest width that the width probe found to build, run and follow width 1 bit for bit
    there (lrt_cl/opencl/probe.py), among those that divide n."""
    return width_for(device, chains_program(build, walk), divides=n)


def chains_program(build: StepBuild, walk: bool | None = None) -> Program:
    """The program of a step build's split step; `walk` None: the walk kernel where the
    split layout runs it by default (walks_by_default).  A broken control's
    build takes its variant's program (Program)."""
    if walk is None:
        walk = walks_by_default(build.variant)
    return Program("chains", build.precision, build.variant.name, build.scalar_constraints, bool(walk),
                   build.div_precision)


def choose_split(device, build: StepBuild) -> bool:
    """The layout chooser: the split step (DEFAULT_SPLIT) where the variant's split
    program runs on the device at some width, else the fused step (with a warning)."""
    if not DEFAULT_SPLIT:
        return False
    program = chains_program(build)
    verdict = probe(device, program)
    if not verdict.runs:
        warnings.warn(f"the split step of {program.label()} does not run on {device.name.strip()} "
                      f"({verdict.tried.get('1', {}).get('reason')}); using the fused layout", RuntimeWarning,
                      stacklevel=2)
    return verdict.runs
