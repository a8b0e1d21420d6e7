"""The three schedules of an ensemble's steps on the device, each built once for its ensemble
(lrt_cl.programs.chains): every schedule gives the same chains bit for bit (tests/test_chains.py).

- FusedSchedule: one launch of kernels/entry/step.cl's mcmc_step per step;
- SplitSchedule: the split step of kernels/entry/step_split.cl -- propose, then with a stencil tally,
  compact, stencil and accept (only the valid proposals pay for the stencil, the preconditioner
  and the decision: chain/compact.h), else accept_step -- vector code of `width` chains per work-item;
- WalkSchedule: kernels/entry/walk.cl, `walk_steps` steps per launch of the variants without the
  divergence term, their bins into rows that the histogram count reads after the launch.

A float32 step that takes its divergence term in float64 (kernels/chain/stencil.h LRT_DIV_F64) runs
the kernels of a float64 program on the ensemble's buffers (Divergence64)."""
from __future__ import annotations

import numpy as np
import pyopencl.array as cla

from lrt_cl.core.buffers import DIV_SHARES, STENCIL_BLOCK
from lrt_cl.core.errors import UsageError
from lrt_cl.core.variants import Variant
from lrt_cl.opencl.devices import local_size_for
from lrt_cl.opencl.kernel_build import Launch, build_program, cell_buffer, typed_kernel
from lrt_cl.programs.layout import Layout

#: work-items of the split step's compaction of the valid proposals where the chains are one
#: per work-item (kernels/chain/compact.h: a work-group scan; one work-item, a serial pass, where a
#: work-item is a vector of chains)
SCAN_COMPACT_ITEMS = 256


def compact_items(device, width: int) -> int:
    """Work-items of the one work-group that compacts the valid proposals (kernels/chain/compact.h):
    a serial pass where the work-items are vectors of chains (width > 1: the device's lanes are
    inside each work-item, and its cores are few), a work-group scan where they are single
    chains (the device's lanes are its work-items)."""
    if width > 1:
        return 1
    return min(SCAN_COMPACT_ITEMS, device.max_work_group_size)


#: work-items of the kernels on compact positions (stencil, preconditioner) per compute unit
#: where a work-item is a vector of chains: each takes a contiguous run of the blocks of valid
#: proposals (kernels/chain/compact.h), a few per core so that the cores finish together
VECTOR_COMPACT_ITEMS_PER_UNIT = 8


def compact_launch(device, items: int, width: int, work_items: int | None = None,
                   local_size: int | None = None) -> tuple:
    """(global, local) size of the split step's kernels on compact positions: `work_items`
    work-items, each a contiguous run of the blocks (kernels/chain/compact.h).  By default, where a
    work-item is a vector of chains, a few per compute unit, each a work-group of its own; else
    one per block, in groups of `local_size` (or local_size_for)."""
    if work_items is None:
        work_items = items if width == 1 else VECTOR_COMPACT_ITEMS_PER_UNIT * device.max_compute_units
    k = max(1, min(int(work_items), items))
    if width > 1:
        return (k,), (1,)
    return (k,), local_size_for(device, (k,), local_size)


def split_stencil_points(variant: Variant) -> int:
    """Stencil paths per proposal of the split step: every path of a step but X' itself."""
    return variant.paths_per_step - 1


class Divergence64:
    """The float64 program of a float32 step's divergence term: at width 1 for the states that
    init_chains fills, at the split step's width for its proposals (where there is a stencil),
    each with a float64 stencil scratch of its own (LRT_STORE_FLOAT: kernels/chain/stencil_kernels.h)."""

    def __init__(self, ens, opts: dict, stencil: bool):
        queue, scene = ens.queue, ens.scene
        div_opts = {**opts, "LRT_STORE_FLOAT": 1, "LRT_FACTOR_ROTATIONS": 0}     # float64's metric rule
        states64 = build_program(queue.context, scene, "f64", "entry/divergence64.cl", {**div_opts, "LRT_WIDTH": 1})
        self.cell = cell_buffer(queue, scene, "f64")
        self.params = ens.step_params.kernel_args(np.float64)
        self.states = typed_kernel(states64, "divergence_states", "f64")
        if stencil:
            wide64 = build_program(queue.context, scene, "f64", "entry/divergence64.cl",
                                   {**div_opts, "LRT_WIDTH": ens.width})
            self.paths = typed_kernel(wide64, "divergence_paths", "f64")
            self.sten64 = cla.empty(queue, ens.n * ens.stencil_fields, np.float64)

    def fill_states(self, queue, m: int, state, sten, stencil_fields: int) -> None:
        """The divergence term of m states into `sten`, before init_chains (float64 scratch)."""
        sten64 = cla.empty(queue, m * stencil_fields, np.float64)
        self.states(queue, (m, DIV_SHARES), None, self.cell, np.uint32(m), state.data, sten64.data, sten.data,
                    *self.params)


class FusedSchedule:
    """One launch of the fused step (kernels/entry/step.cl) per step."""
    name = "fused"
    kernel_names = ("step",)

    def __init__(self, ens, opts: dict):
        self.ens = ens
        program = build_program(ens.queue.context, ens.scene, ens.precision, "entry/step.cl", opts)
        self.step = typed_kernel(program, "mcmc_step", ens.precision)

    def launch(self, state, bins, counters, stats, steps: int) -> None:
        e = self.ens
        self.step(e.queue, (e.n,), e.local_size, e.cell, np.uint32(e.n), state.data, bins.data, e.ev.data,
                  counters.data, stats.data, e.sten.data, np.uint32(e.seed), np.uint64(e.step_index), *e.kernel_args)


class WalkSchedule:
    """The ensemble's walk_steps steps per launch of the walk kernel (kernels/entry/walk.cl), vector
    code of `width` chains per work-item; the bins of every step into rows that the count reads
    after the launch."""
    name = "walk"
    kernel_names = ("walk",)

    def __init__(self, ens, opts: dict, local_size):
        self.ens = ens
        program = build_program(ens.queue.context, ens.scene, ens.precision, "entry/walk.cl",
                                {**opts, "LRT_WIDTH": ens.width})
        self.walk = typed_kernel(program, "walk_steps", ens.precision)
        self.wide_local = local_size_for(ens.queue.device, (ens.n // ens.width,), local_size)

    def launch(self, state, bins, counters, stats, steps: int) -> None:
        e = self.ens
        self.walk(e.queue, (e.n // e.width,), self.wide_local, e.cell, np.uint32(e.n), state.data, bins.data,
                  e.bin_rows.data, e.ev_rows.data, counters.data, stats.data, e.sten.data, np.uint32(e.seed),
                  np.uint64(e.step_index), np.uint32(steps), *e.kernel_args)


class SplitSchedule:
    """The split step (kernels/entry/step_split.cl): propose, tally, compact, stencil and accept where
    the variant has a stencil (the stencil in the float64 program where `div64` is given), else
    propose and accept_step; one width-generic program."""
    name = "split"
    kernel_names = ("propose", "tally", "compact", "stencil", "accept")

    def __init__(self, ens, opts: dict, layout, local_size, div64: Divergence64 | None):
        device, width = ens.queue.device, ens.width
        self.ens, self.div64 = ens, div64
        items = ens.n // width
        self.wide_local = local_size_for(device, (items,), local_size)
        scan_items = layout.scan_items
        self.compact_items = compact_items(device, width) if scan_items is None else int(scan_items)
        if not 1 <= self.compact_items <= device.max_work_group_size:
            raise UsageError(f"scan_items must lie in [1, {device.max_work_group_size}] (the device's "
                             f"max work-group size), got {scan_items}")
        work_items = layout.compact_work_items
        if work_items is not None and int(work_items) < 1:
            raise UsageError(f"compact_work_items must be >= 1, got {work_items}")
        self.compact_launch = compact_launch(device, items, width, work_items, local_size)
        program = build_program(ens.queue.context, ens.scene, ens.precision, "entry/step_split.cl",
                                {**opts, "LRT_WIDTH": width, "LRT_COMPACT_ITEMS": self.compact_items})
        self.propose = typed_kernel(program, "propose_step", ens.precision)
        self.has_stencil = bool(ens.stencil_fields)
        self.tally: Launch | None = None
        self.compact: Launch | None = None
        self.stencil: Launch | None = None
        if self.has_stencil:
            self.tally, self.compact, self.stencil, self.accept = (
                typed_kernel(program, k, ens.precision)
                for k in ("tally_starts", "compact_valid", "stencil_paths", "accept_proposals"))
        else:
            self.accept = typed_kernel(program, "accept_step", ens.precision)
        self.stencil_points = split_stencil_points(ens.variant)

    def launch(self, state, bins, counters, stats, steps: int) -> None:
        e = self.ens
        n, seed, step = np.uint32(e.n), np.uint32(e.seed), np.uint64(e.step_index)
        items = (e.n // e.width,)
        self.propose(e.queue, items, self.wide_local, e.cell, n, state.data, e.prop.data, seed, step)
        if not self.has_stencil:
            # no stencil, no compaction: accept_step decides every chain
            self.accept(e.queue, items, self.wide_local, n, state.data, bins.data, e.ev.data, counters.data,
                        stats.data, e.prop.data, *e.kernel_args)
            return
        tally, compact, stencil = self.tally, self.compact, self.stencil
        assert tally is not None and compact is not None and stencil is not None
        tally(e.queue, items, self.wide_local, n, state.data, e.prop.data, e.ev.data, counters.data, stats.data)
        k = (self.compact_items,)
        compact(e.queue, k, k, n, e.prop.data, e.order.data, e.valid_count.data)
        size, ls = self.compact_launch
        ls2 = None if ls is None else ls + (1,)
        h, h_div, h2 = (e.kernel_arg[f] for f in ("h", "h_div", "h2"))
        compacted = (e.prop.data, e.order.data, e.valid_count.data)
        if self.div64 is not None:
            # block 0 (G) in this program, the divergence term in the float64 one
            stencil(e.queue, size + (1,), ls2, e.cell, n, *compacted, e.sten.data, h, h_div, h2)
            d = self.div64
            d.paths(e.queue, size + (DIV_SHARES,), ls2, d.cell, n, *compacted, d.sten64.data, e.sten.data, *d.params)
        else:
            blocks = self.stencil_points // STENCIL_BLOCK
            stencil(e.queue, size + (blocks,), ls2, e.cell, n, *compacted, e.sten.data, h, h_div, h2)
        self.accept(e.queue, size, ls, n, state.data, bins.data, e.ev.data, counters.data, e.prop.data, e.sten.data,
                    e.order.data, e.valid_count.data, *e.kernel_args)


#: the schedules by name: a run records the name of the one it runs (RunConfig.layout)
SCHEDULES = {s.name: s for s in (FusedSchedule, SplitSchedule, WalkSchedule)}


def layout_of_schedule(name: str | None) -> Layout:
    """The Layout of a run's recorded schedule ("fused", "split", "walk"; None: the default).
    "split" is the split step that still walks where the variant walks by default
    (Layout(split=True)) -- unlike Layout.named("split"), the bench's split step, which never
    walks."""
    return Layout.named(name) if name in (FusedSchedule.name, WalkSchedule.name) else Layout(split=True)
