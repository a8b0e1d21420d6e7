"""The build switches: every #define of a kernel build's generated header that the host sets
(opencl.kernel_build.scene_header), each with what it says.  A build that sets any other name is
refused before it compiles (check_switches): a misspelt switch would otherwise become a #define
that no kernel reads.  An experiment that tries a switch the table does not hold yet names it as
a NewSwitch (experiments/option_ab.py --new-switch)."""
from __future__ import annotations

from lrt_cl.core.errors import UsageError

SWITCHES = {
    # the precision and the scene's geometry (the cell itself is a kernel argument)
    "LRT_DOUBLE": "the working precision is float64 (0: float32)",
    "LRT_F": "the mirrors' focal distance f",
    "LRT_A": "the mirrors' semi-major axis a",
    "LRT_B2": "a^2 - f^2",
    "LRT_SAME_GLOSS": "both mirrors have the same glossiness",
    "LRT_NBINS": "the histogram's bins of the arrival angle",
    "LRT_BIN_SEARCH_TOP": "the largest power of two below the bin count (the bin search's first step)",
    # the variant (core.variants.Variant.build_options)
    "LRT_GRAD": "the drift has the gradient term",
    "LRT_DIV": "the drift has the divergence term",
    "LRT_PRECOND": "the proposal is preconditioned by M",
    "LRT_ADAPTIVE": "the time step adapts (kappa^2 / b^T M b, at most dt_max)",
    "LRT_HASTINGS": "the Metropolis-Hastings decision (0: every valid proposal accepted)",
    "LRT_NEEDS_STENCIL": "the step evaluates the chart's stencil",
    "LRT_SYMMETRIC_PROPOSAL": "the decision takes ln I(X') - ln I(X) alone",
    "LRT_BROKEN_TERM": "a broken control's term left out of the Hastings ratio (0: none)",
    # the step build (core.variants.StepBuild.options) and its ensemble
    "LRT_SCALAR_CONSTRAINTS": "the constraints' other layout, one scalar per constraint",
    "LRT_DIV_F64": "a float32 step takes its divergence term from a float64 program",
    "LRT_FACTOR_ROTATIONS": "the metric's factor by rotations (float32's rule)",
    "LRT_STORE_FLOAT": "a float64 program stores into a float32 ensemble's buffers",
    "LRT_EXPECTED": "the steps store their expected-value pairs",
    # the programs' layouts
    "LRT_WIDTH": "chains or samples per work-item (1, 8 or 16)",
    "LRT_COMPACT_ITEMS": "work-items of the split step's compaction",
    "LRT_ACC_DOUBLE": "the lobe sampler accumulates in float64",
    "LRT_LANE_RUNS": "a wide kernel's runs of lanes with equal work (0: lane by lane; the kernels' default 1)",
}


#: the values of LRT_WIDTH: the chains or samples per work-item that the wide kernels are written
#: for (kernels/lib/real.h: scalar code at 1, vector types of 8 and 16 lanes); which of them a device
#: runs right is tried (lrt_cl.opencl.probe)
WIDTHS = (1, 8, 16)


class NewSwitch(str):
    """A switch name that the table does not hold, set on purpose (an experiment's A/B of a
    switch before the kernels and the table have it)."""


def check_switches(options: dict) -> None:
    """Refuse the names of `options` that are neither in SWITCHES nor a NewSwitch, and a width
that is not one of WIDTHS."""
    unknown = [k for k in options if k not in SWITCHES and not isinstance(k, NewSwitch)]
    if unknown:
        raise UsageError(f"unknown build switch {', '.join(map(repr, unknown))}: the switches are "
                         f"lrt_cl.core.build_switches.SWITCHES (a new one: NewSwitch)")
    if "LRT_WIDTH" in options and int(options["LRT_WIDTH"]) not in WIDTHS:
        raise UsageError(f"LRT_WIDTH must be one of {WIDTHS}, got {options['LRT_WIDTH']!r}")
