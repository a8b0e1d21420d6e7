"""Many independent Markov chains on the device.

`Chains` owns the device buffers of one ensemble: the structure-of-arrays
state (with the cached ln I, L, b, dt of each state), the current bins, the
per-chain counters and statistics, and the per-group atomic histograms, which
are flushed into 64-bit host totals.  Its steps run on one of the schedules of
lrt_cl.programs.schedules (fused, split, walk), chosen from its Layout."""
from __future__ import annotations

import functools

import numpy as np
import pyopencl.array as cla

from lrt_cl.core.buffers import (
    COUNTERS,
    EV_UNIT,
    N_FIELDS,
    SCRATCH_BUFFERS,
    STATE,
    STATISTICS,
    device_bytes,
    ensemble_buffers,
    prepare_states,
    stencil_fields,
)
from lrt_cl.core.build_switches import WIDTHS
from lrt_cl.core.errors import ChainsError, OldCheckpointError, ResourceError, UsageError
from lrt_cl.core.precision import Precision, real_dtype
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import STEP_PARAM_FIELDS, StepParams
from lrt_cl.core.variants import StepBuild
from lrt_cl.opencl.devices import local_size_for
from lrt_cl.opencl.kernel_build import build_program, cell_buffer, typed_kernel
from lrt_cl.programs.chain_probes import ChainProbes
from lrt_cl.programs.layout import DEFAULT_SPLIT, WALK_STEPS, Layout, chosen_width, walks, walks_by_default
from lrt_cl.programs.schedules import Divergence64, FusedSchedule, SplitSchedule, WalkSchedule

DEFAULT_GROUPS = 64


def device_zeros(queue, count: int, dtype) -> cla.Array:
    """A device array of zeros, written from the host (clEnqueueWriteBuffer): Oclgrind's check
    of uninitialised values does not see clEnqueueFillBuffer's zeros (pyopencl's zeros) as
    written, and the counters' and histograms' zeros are read."""
    return cla.to_device(queue, np.zeros(count, dtype))


def check_resources(device, buffers: dict, local_size=None) -> None:
    """Refuse, before allocating, what exceeds the device's memory or work-group limits
    (buffers: buffers.ensemble_buffers)."""
    n = buffers["bins"][0]
    biggest, total = device_bytes(buffers)
    if biggest > device.max_mem_alloc_size:
        raise ResourceError(f"{n} chains need a {biggest / 2**20:.0f} MiB buffer, above the device's max allocation "
                            f"(CL_DEVICE_MAX_MEM_ALLOC_SIZE = {device.max_mem_alloc_size / 2**20:.0f} MiB)")
    if total > device.global_mem_size:
        raise ResourceError(f"{n} chains need {total / 2**20:.0f} MiB of device memory, above "
                            f"CL_DEVICE_GLOBAL_MEM_SIZE = {device.global_mem_size / 2**20:.0f} MiB")
    if n >= 2 ** 32:
        raise ResourceError(f"{n} chains exceed the 32-bit chain index of the kernels (max 2**32 - 1)")
    if local_size is not None and local_size > device.max_work_group_size:
        raise ResourceError(f"local size {local_size} exceeds CL_DEVICE_MAX_WORK_GROUP_SIZE = "
                            f"{device.max_work_group_size}")


class Chains:
    """An ensemble of n chains of one step program (``build``: the variant, precision and
    build switches) in one scene, with the step parameters ``params`` (method.md 6-11;
    ``dt_fixed`` is used by fixed-dt variants, ``dt_max`` and ``kappa`` by adaptive ones).
    ``groups`` is the number of per-group histograms (the MCSE's groups); ``layout`` how the
    steps are scheduled (``Layout``): none of it changes the chains or the counts, only the
    speed.  Two histograms per group: ``counts_by_group`` counts the current state after each
    step; ``expected_by_group`` adds, per step, a at the proposal's bin and 1 - a at the
    current state's (a the acceptance probability; Veach's expected values, method.md 4),
    unless ``expected`` is False (the cost's benchmark: the steps then store no weights)."""

    # the device buffers (buffers.ensemble_buffers names them and sizes them; set in __init__)
    state: cla.Array
    bins: cla.Array
    counters: cla.Array
    stats: cla.Array
    hist: cla.Array
    hist_expected: cla.Array   # the expected-value sums (PLUS, MINUS: kernels/entry/hist.cl), (low, high) uint pairs
    ev: cla.Array              # each chain's last expected-value pair (kernels/chain/state.h)
    sten: cla.Array
    prop: cla.Array            # the split step's proposals (and, with a stencil, order and valid_count)
    order: cla.Array
    valid_count: cla.Array
    bin_rows: cla.Array        # the walk kernel's rows of bins
    ev_rows: cla.Array         # and of expected-value pairs

    @property
    def layout(self) -> Layout:
        """The layout this ensemble runs, every choice resolved for its device (the run
        record's "schedule")."""
        s = self.schedule
        compacts = s if isinstance(s, SplitSchedule) and s.has_stencil else None
        return Layout(split=self.split, walk_steps=self.walk_steps, width=self.width,
                      atomic_count=not self._count_by_group, local_size=int(self.local_size[0]),
                      scan_items=None if compacts is None else compacts.compact_items,
                      compact_work_items=None if compacts is None else compacts.compact_launch[0][0])

    @property
    def layout_name(self) -> str:
        """The layout this ensemble runs: "walk", "split" or "fused"."""
        return self.schedule.name

    def __init__(self, queue, scene: Scene, build: StepBuild, n: int, seed: int, params: StepParams, *,
                 groups: int = DEFAULT_GROUPS, layout: Layout | None = None, expected: bool = True):
        layout = Layout() if layout is None else layout
        if n < 1:
            raise UsageError(f"chains must be >= 1, got {n}")
        if not 1 <= groups <= n:
            raise UsageError(f"groups must lie in [1, chains={n}], got {groups}")
        self.queue, self.scene, self.build, self.variant = queue, scene, build, build.variant
        self.n, self.seed, self.precision, self.groups = int(n), int(seed), build.precision, int(groups)
        self.step_params, self.expected = params, bool(expected)
        self.dtype = real_dtype(build.precision)
        self.split, self.walk_steps = self._split_and_walk(build, layout)
        self.stencil_fields = (stencil_fields(build.variant.div, build.scalar_constraints)
                               if build.variant.needs_stencil else 0)
        self._allocate(layout.local_size)
        self.options = {**build.options(), "LRT_EXPECTED": int(self.expected)}
        self.cell = cell_buffer(queue, scene, build.precision)
        self.kernel_args = params.kernel_args(self.dtype)
        self.kernel_arg = dict(zip(STEP_PARAM_FIELDS, self.kernel_args, strict=True))   # each as the kernels take it
        init = build_program(queue.context, scene, build.precision, "entry/init.cl", self.options)
        self._init = typed_kernel(init, "init_chains", build.precision)
        self.width = 1
        if self.split:
            self.width = chosen_width(queue.device, build, n, self.walk_steps > 1) if layout.width is None \
                else int(layout.width)
            if self.width not in WIDTHS or n % self.width:
                raise UsageError(f"width must be one of {WIDTHS} and divide chains={n}, got {layout.width}")
        self._build_count(layout)
        self._div64 = Divergence64(self, self.options, bool(self.stencil_fields)) if build.div_in_f64 else None
        self.schedule = self._schedule(layout)
        self.counts_by_group = np.zeros((groups, scene.bins), np.uint64)
        self.expected_units_by_group = np.zeros((groups, scene.bins), np.uint64)     # EV_UNIT-ths
        self.step_index = 0
        self._unflushed = 0
        # flush before any 32-bit counter could overflow
        self._flush_every = max(1, (2 ** 32 - 1) // -(-n // groups))

    @staticmethod
    def _split_and_walk(build: StepBuild, layout: Layout) -> tuple[bool, int]:
        """Whether the layout runs the split step, and the walk kernel's steps per launch (1:
        none), checked against what the build can run."""
        split = DEFAULT_SPLIT if layout.split is None else bool(layout.split)
        if build.div_in_f64 and not split:
            raise UsageError(f"{build.variant.name} in float32 evaluates its divergence term in a float64 program "
                             f"between its proposal and its decision: the split layout only (or "
                             f"StepBuild.all_float32(), the all-float32 step)")
        walk_steps = ((WALK_STEPS if walks_by_default(build.variant) else 1) if layout.walk_steps is None
                      else layout.walk_steps)
        if isinstance(walk_steps, bool) or int(walk_steps) != walk_steps or walk_steps < 1:
            raise UsageError(f"walk_steps must be an integer >= 1, got {walk_steps!r}")
        return split, int(walk_steps) if split and walks(build.variant) and walk_steps > 1 else 1

    def _allocate(self, local_size) -> None:
        """The ensemble's device buffers (buffers.ensemble_buffers: state, bins, counters, stats,
        hist, sten; prop for the split step, bin_rows for the walk), checked against the device
        first; and the work-group size of the launches over the chains."""
        buffers = ensemble_buffers(self.n, self.groups, self.scene.bins, self.dtype,
                                   proposal=self.split and self.walk_steps == 1, stencil=self.stencil_fields,
                                   bin_rows=self.walk_steps if self.walk_steps > 1 else 0)
        check_resources(self.queue.device, buffers, local_size)
        # results never depend on the work-group size (tests check it); None: local_size_for
        if local_size is not None and self.n % int(local_size):
            raise UsageError(f"chains ({self.n}) must be a multiple of local_size ({local_size})")
        self.local_size = (int(local_size),) if local_size else local_size_for(self.queue.device, (self.n,))
        for name, (count, dtype) in buffers.items():
            setattr(self, name, cla.empty(self.queue, count, dtype) if name in SCRATCH_BUFFERS
                    else device_zeros(self.queue, count, dtype))

    def _build_count(self, layout: Layout) -> None:
        """The histogram count: by atomic increments where the split step's work-items are single
        chains (the device's lanes are its work-items), else one work-item per group."""
        atomic_count = self.split and self.width == 1 if layout.atomic_count is None else layout.atomic_count
        self._count_by_group = not atomic_count
        hist = build_program(self.queue.context, self.scene, self.precision, "entry/hist.cl")
        count = "count_groups" if self._count_by_group else "count_bins"
        self._count = typed_kernel(hist, count + ("_expected" if self.expected else ""), self.precision)

    def _schedule(self, layout: Layout):
        if self.walk_steps > 1:
            return WalkSchedule(self, self.options, layout.local_size)
        if self.split:
            return SplitSchedule(self, self.options, layout, layout.local_size, self._div64)
        return FusedSchedule(self, self.options)

    # -- states --------------------------------------------------------------
    def _fill_caches(self, states, state, bins, stats, sten) -> np.ndarray:
        """init_chains on states (m x 6) in the given buffers of m chains: the caches of each
        state into `state`, its stencil's differences into `sten`; returns the ok flags (1 ok,
        0 not a valid path, 2 preconditioner not finite)."""
        m = len(states)
        host = np.zeros((N_FIELDS, m), self.dtype)
        host[STATE["V1"]:STATE["W"] + 3] = prepare_states(states, self.dtype).T
        state.set(host.ravel())
        ok = cla.empty(self.queue, m, np.int32)
        local = self.local_size if m == self.n else local_size_for(self.queue.device, (m,), self.local_size[0])
        if self._div64 is not None:
            self._div64.fill_states(self.queue, m, state, sten, self.stencil_fields)
        self._init(self.queue, (m,), local, self.cell, np.uint32(m), state.data, bins.data, ok.data, stats.data,
                   sten.data, *self.kernel_args)
        return ok.get()

    def set_states(self, states: np.ndarray) -> None:
        """Place the chains at states (n x 6: v1, w) and fill their caches."""
        states = np.asarray(states, dtype=np.float64)
        if states.shape != (self.n, 6):
            raise UsageError(f"states must have shape ({self.n}, 6), got {states.shape}")
        flags = self._fill_caches(states, self.state, self.bins, self.stats, self.sten)
        bad = np.flatnonzero(flags == 0)
        if len(bad):
            raise ChainsError(f"{len(bad)} starting states are not valid paths (first: chain {bad[0]})", bad)
        bad = np.flatnonzero(flags == 2)
        if len(bad):
            msg = (f"the preconditioner is not finite at {len(bad)} starting states (first: chain {bad[0]}): "
                   f"{self.precision} with h={self.step_params.h:g}, h2={self.step_params.h2:g} ")
            if self.precision == Precision.F32:
                msg += "is not accurate enough for this scene; use --precision f64"
            else:
                # measured: states within ~h2 of the E1 cut, whose stencil tilts omega2 across the
                # diaphragm plane (tests/test_edges.py)
                msg += ("reaches degenerate paths from these states (e.g. omega2 grazing the diaphragm "
                        "next to the E1 cut); start them elsewhere")
            raise ChainsError(msg, bad)

    @functools.cached_property
    def probes(self) -> ChainProbes:
        """What this ensemble's step program computes at given states (tests, experiments)."""
        return ChainProbes(self)

    def states(self) -> np.ndarray:
        s = self.state.get().reshape(N_FIELDS, self.n)
        return s[STATE["V1"]:STATE["W"] + 3].T.astype(np.float64)

    def log_intensity(self) -> np.ndarray:
        """ln I of each chain's current state, as the chains hold it (float64 copy)."""
        at = STATE["LOGI"] * self.n
        return self.state[at:at + self.n].get().astype(np.float64)

    # -- stepping ------------------------------------------------------------
    def _launch_count(self, bins, hist, hist_expected, rows: int = 1) -> None:
        """Add every chain's bin after each of the last `rows` steps to its group's histogram
        (the walk kernel's rows of bins, else the current bins), and in the same launch each
        step's expected-value weights to its group's expected-value sums."""
        ev = self.ev
        if isinstance(self.schedule, WalkSchedule):
            bins, ev = self.bin_rows, self.ev_rows
        args: tuple = (np.uint32(self.n), bins.data, hist.data, np.uint32(self.groups))
        expected = (ev.data, hist_expected.data) if self.expected else ()
        if self._count_by_group:
            self._count(self.queue, (self.groups,), (1,), *args, np.uint32(rows), *expected)
        else:
            ls = None if self.local_size is None else self.local_size + (1,)
            self._count(self.queue, (self.n, rows), ls, *args, *expected)

    def advance(self, steps: int) -> None:
        """Advance every chain by `steps` steps (per step one fused launch or the split
        step's launches; the walk kernel up to walk_steps steps per launch)."""
        left = int(steps)
        while left > 0:
            # a launch never takes the 32-bit histogram counters past a flush
            k = min(left, self.walk_steps, self._flush_every - self._unflushed)
            self.schedule.launch(self.state, self.bins, self.counters, self.stats, k)
            self._launch_count(self.bins, self.hist, self.hist_expected, k)
            self.step_index += k
            self._unflushed += k
            left -= k
            if self._unflushed >= self._flush_every:
                self.flush()

    def warm_up(self) -> None:
        """Launch each kernel once on scratch copies of the buffers, so that the
        driver's lazy compilation is not counted as device time of the run
        (the ensemble itself does not move)."""
        scratch = [b.copy() for b in (self.state, self.bins, self.counters, self.stats)]
        hist, hist_expected = (device_zeros(self.queue, h.size, h.dtype) for h in (self.hist, self.hist_expected))
        self.schedule.launch(*scratch, 1)
        self._launch_count(scratch[1], hist, hist_expected)
        self.queue.finish()

    def _clear_hist(self) -> None:
        # written from the host, as device_zeros (Oclgrind sees these zeros as written)
        self.hist.set(np.zeros(self.hist.size, self.hist.dtype))
        self.hist_expected.set(np.zeros(self.hist_expected.size, self.hist_expected.dtype))

    def flush(self) -> np.ndarray:
        """Move the device histograms into the 64-bit host totals; returns the counts' totals."""
        h = self.hist.get().reshape(self.groups, self.scene.bins)
        self.counts_by_group += h.astype(np.uint64)
        pairs = self.hist_expected.get().reshape(self.groups, 2, self.scene.bins, 2).astype(np.uint64)
        plus, minus = (pairs[:, k, :, 0] + (pairs[:, k, :, 1] << np.uint64(32)) for k in (0, 1))
        # kernels/entry/hist.cl: EV_UNIT x the counts + PLUS - MINUS (MINUS never exceeds the first term)
        self.expected_units_by_group += h.astype(np.uint64) * np.uint64(EV_UNIT) + plus - minus
        self._clear_hist()
        self._unflushed = 0
        return self.counts_by_group

    @property
    def expected_by_group(self) -> np.ndarray:
        """The expected-value histograms (groups x bins, float64 chain-steps; flushed totals,
        exact: EV_UNIT-ths below 2^53)."""
        if not self.expected:
            raise UsageError("this ensemble counts no expected values (Chains(..., expected=False))")
        return self.expected_units_by_group.astype(np.float64) / EV_UNIT

    def finish(self) -> None:
        self.queue.finish()

    def profile_launches(self, on_event) -> None:
        """Call on_event(name, event) after every later launch of a step's kernels (the
        schedule's kernel_names, and "count"): experiments/kernel_times.py times them on a
        profiling queue.  The chains do not change."""
        def recorded(launch, name):
            def launched(*args):
                event = launch(*args)
                on_event(name, event)
                return event
            return launched
        for name in self.schedule.kernel_names:
            if getattr(self.schedule, name, None) is not None:
                setattr(self.schedule, name, recorded(getattr(self.schedule, name), name))
        self._count = recorded(self._count, "count")

    # -- statistics ----------------------------------------------------------
    def statistics(self) -> dict:
        c = dict(zip(COUNTERS, self.counters.get().reshape(len(COUNTERS), self.n).astype(np.int64), strict=True))
        s = dict(zip(STATISTICS, self.stats.get().reshape(len(STATISTICS), self.n).astype(np.float64), strict=True))
        steps = self.step_index * self.n
        with np.errstate(invalid="ignore", divide="ignore"):
            return dict(
                acceptance=float(c["ACCEPTED"].sum() / steps) if steps else float("nan"),
                invalid_rate=float(c["INVALID"].sum() / steps) if steps else float("nan"),
                nan_count=int(c["NAN"].sum()),
                mean_dt=float(s["SUM_DT"].sum() / steps) if steps else float("nan"),
                min_dt=float(s["MIN_DT"].min()) if steps else float("nan"),
                max_drift_grad=float(s["MAX_GRAD"].max()),
                max_drift_div=float(s["MAX_DIV"].max()),
            )

    # -- checkpoints ---------------------------------------------------------
    def snapshot(self) -> dict:
        """Everything needed to continue exactly (flushes the histograms)."""
        self.flush()
        return dict(state=self.state.get(), bins=self.bins.get(), counters=self.counters.get(),
                    stats=self.stats.get(), counts_by_group=self.counts_by_group.copy(),
                    expected_units_by_group=self.expected_units_by_group.copy(), step_index=np.int64(self.step_index))

    def restore(self, snap: dict) -> None:
        for name, buf in (("state", self.state), ("bins", self.bins), ("counters", self.counters),
                          ("stats", self.stats)):
            arr = np.asarray(snap[name])
            if arr.shape != buf.shape or arr.dtype != buf.dtype:
                raise ChainsError(f"checkpoint field {name}: shape {arr.shape} {arr.dtype}, "
                                  f"expected {buf.shape} {buf.dtype}")
            buf.set(arr)
        cbg = np.asarray(snap["counts_by_group"], np.uint64)
        if cbg.shape != self.counts_by_group.shape:
            raise ChainsError("checkpoint histogram has the wrong shape")
        self.counts_by_group = cbg.copy()
        if "expected_units_by_group" not in snap:
            raise OldCheckpointError("the checkpoint holds no expected-value histogram (written before it was "
                                     "counted): it cannot be continued; start the run again")
        ebg = np.asarray(snap["expected_units_by_group"], np.uint64)
        if ebg.shape != self.expected_units_by_group.shape:
            raise ChainsError("checkpoint expected-value histogram has the wrong shape")
        self.expected_units_by_group = ebg.copy()
        self._clear_hist()
        self.step_index = int(snap["step_index"])
        self._unflushed = 0
