"""Many independent Markov chains on the device (kernels/step.cl).

`Chains` owns the device buffers of one ensemble: the structure-of-arrays
state (with the cached ln I, L, b, dt of each state), the current bins, the
per-chain counters and statistics, and the per-group atomic histograms, which
are flushed into 64-bit host totals."""
from __future__ import annotations

import numpy as np
import pyopencl.array as cla

from lrt_cl.core.buffers import (
    COUNTERS,
    DIV_SHARES,
    EV_UNIT,
    N_FIELDS,
    SCRATCH_BUFFERS,
    STATE,
    STATISTICS,
    STENCIL_BLOCK,
    constraint_count,
    device_bytes,
    ensemble_buffers,
    pair_fields,
    stencil_fields,
)
from lrt_cl.core.errors import ChainsError, OldCheckpointError, ResourceError, UsageError
from lrt_cl.core.precision import real_dtype
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import STEP_PARAM_FIELDS, StepParams
from lrt_cl.core.variants import StepBuild
from lrt_cl.opencl.devices import local_size_for
from lrt_cl.opencl.kernel_build import Launch, build_program, cell_buffer, typed_kernel
from lrt_cl.programs.layout import (
    DEFAULT_SPLIT,
    WALK_STEPS,
    WIDTHS,
    Layout,
    chosen_width,
    compact_items,
    compact_launch,
    split_stencil_points,
    walks,
    walks_by_default,
)

DEFAULT_GROUPS = 64


def prepare_states(states, dtype) -> np.ndarray:
    """States (n x 6) as the chains hold them: v1 and w normalised in float64,
    then rounded to the working precision (start.py checks validity on exactly
    these values, so a start state cannot cross an edge by rounding)."""
    s = np.asarray(states, dtype=np.float64).copy()
    s[:, :3] /= np.linalg.norm(s[:, :3], axis=1, keepdims=True)
    s[:, 3:] /= np.linalg.norm(s[:, 3:], axis=1, keepdims=True)
    return s.astype(dtype)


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
    hist_expected: cla.Array   # the expected-value sums (PLUS, MINUS: kernels/hist.cl), (low, high) uint pairs
    ev: cla.Array              # each chain's last expected-value pair (kernels/state.h)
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
        compacts = self._compact is not None
        return Layout(split=self.split, walk_steps=self.walk_steps, width=self.width,
                      atomic_count=not self._count_by_group, local_size=int(self.local_size[0]),
                      scan_items=self._compact_items if compacts else None,
                      compact_work_items=self._compact_launch[0][0] if compacts else None)

    @property
    def layout_name(self) -> str:
        """The layout this ensemble runs: "walk", "split" or "fused"."""
        return "walk" if self.walk_steps > 1 else ("split" if self.split else "fused")

    def __init__(self, queue, scene: Scene, build: StepBuild, n: int, seed: int, params: StepParams, *,
                 groups: int = DEFAULT_GROUPS, layout: Layout | None = None, expected: bool = True):
        layout = Layout() if layout is None else layout
        variant, precision = build.variant, build.precision
        if n < 1:
            raise UsageError(f"chains must be >= 1, got {n}")
        if not 1 <= groups <= n:
            raise UsageError(f"groups must lie in [1, chains={n}], got {groups}")
        split = DEFAULT_SPLIT if layout.split is None else bool(layout.split)
        if build.div_in_f64 and not split:
            raise UsageError(f"{build.variant.name} in float32 evaluates its divergence term in a float64 program "
                             f"between its proposal and its decision: the split layout only (or "
                             f"StepBuild.all_float32(), the all-float32 step)")
        walk_steps = ((WALK_STEPS if walks_by_default(variant) else 1) if layout.walk_steps is None
                      else layout.walk_steps)
        if isinstance(walk_steps, bool) or int(walk_steps) != walk_steps or walk_steps < 1:
            raise UsageError(f"walk_steps must be an integer >= 1, got {walk_steps!r}")
        local_size = layout.local_size
        self.walk_steps = int(walk_steps) if split and walks(variant) and walk_steps > 1 else 1
        self.dtype = real_dtype(precision)
        self._stencil_fields = stencil_fields(variant.div, build.scalar_constraints) if variant.needs_stencil else 0
        self._scalar_constraints = build.scalar_constraints
        buffers = ensemble_buffers(n, groups, scene.bins, self.dtype, proposal=split and self.walk_steps == 1,
                                   stencil=self._stencil_fields,
                                   bin_rows=self.walk_steps if self.walk_steps > 1 else 0)
        check_resources(queue.device, buffers, local_size)
        self.queue, self.scene, self.build, self.variant = queue, scene, build, variant
        self.n, self.seed, self.precision, self.groups = int(n), int(seed), precision, int(groups)
        self.step_params = params
        self.expected = bool(expected)
        opts = {**build.options(), "LRT_EXPECTED": int(self.expected)}
        self._cell = cell_buffer(queue, scene, precision)
        prg = build_program(queue.context, scene, precision, "step.cl", opts)
        self._init = typed_kernel(prg, "init_chains", precision)
        self._step = None if build.div_in_f64 else typed_kernel(prg, "mcmc_step", precision)
        self._opts = opts
        self._probes: dict = {}
        # results never depend on the work-group size (tests check it); None: local_size_for
        if local_size is not None and n % int(local_size):
            raise UsageError(f"chains ({n}) must be a multiple of local_size ({local_size})")
        self.local_size = (int(local_size),) if local_size else local_size_for(queue.device, (n,))
        self._params = params.kernel_args(self.dtype)
        self._param = dict(zip(STEP_PARAM_FIELDS, self._params, strict=True))     # each as the kernels take it
        # state, bins, counters, stats, hist, sten; prop (split) or bin_rows (walk)
        for name, (count, dtype) in buffers.items():
            setattr(self, name, cla.empty(queue, count, dtype) if name in SCRATCH_BUFFERS
                    else device_zeros(queue, count, dtype))
        # the split step (kernels/step_split.cl): five launches per step (two for a variant without a
        # stencil), vector code of `width` chains per work-item
        self.split = split
        self.width = 1
        if self.split:
            self.width = (chosen_width(queue.device, build, n, self.walk_steps > 1)
                          if layout.width is None else int(layout.width))
            if self.width not in WIDTHS or n % self.width:
                raise UsageError(f"width must be one of {WIDTHS} and divide chains={n}, got {layout.width}")
        # the histogram count: by atomic increments where the split step's work-items are single
        # chains (the device's lanes are its work-items), else one work-item per group
        atomic_count = self.split and self.width == 1 if layout.atomic_count is None else layout.atomic_count
        self._count_by_group = not atomic_count
        hist = build_program(queue.context, scene, precision, "hist.cl")
        count = "count_groups" if self._count_by_group else "count_bins"
        self._count = typed_kernel(hist, count + ("_expected" if self.expected else ""), precision)
        items = n // self.width
        self._wide_local = local_size_for(queue.device, (items,), local_size)
        self._compact: Launch | None = None
        self._stencil: Launch | None = None
        if self.walk_steps > 1:
            # the walk kernel (kernels/walk.cl): walk_steps steps per launch, vector code of `width` chains
            # per work-item; the bins of every step into rows that the count reads after the launch
            walk = build_program(queue.context, scene, precision, "walk.cl", {**opts, "LRT_WIDTH": self.width})
            self._walk = typed_kernel(walk, "walk_steps", precision)
        elif self.split:
            # propose, tally, compact, stencil and accept: one width-generic program (kernels/step_split.cl);
            # only the valid proposals pay for the stencil, the preconditioner and the decision (compact.cl)
            scan_items = layout.scan_items
            self._compact_items = compact_items(queue.device, self.width) if scan_items is None else int(scan_items)
            if not 1 <= self._compact_items <= queue.device.max_work_group_size:
                raise UsageError(f"scan_items must lie in [1, {queue.device.max_work_group_size}] (the device's "
                                 f"max work-group size), got {scan_items}")
            work_items = layout.compact_work_items
            if work_items is not None and int(work_items) < 1:
                raise UsageError(f"compact_work_items must be >= 1, got {work_items}")
            self._compact_launch = compact_launch(queue.device, items, self.width, work_items, local_size)
            wide = build_program(queue.context, scene, precision, "step_split.cl",
                                 {**opts, "LRT_WIDTH": self.width, "LRT_COMPACT_ITEMS": self._compact_items})
            self._propose = typed_kernel(wide, "propose_step", precision)
            if self._stencil_fields:
                self._tally = typed_kernel(wide, "tally_starts", precision)
                self._compact = typed_kernel(wide, "compact_valid", precision)
                self._stencil = typed_kernel(wide, "stencil_paths", precision)
                self._accept = typed_kernel(wide, "accept_proposals", precision)
            else:
                self._accept = typed_kernel(wide, "accept_step", precision)
            self.stencil_points = split_stencil_points(variant)
        # a float32 step's divergence term in float64 (kernels/stencil.h LRT_DIV_F64): the kernels of a float64
        # program on this ensemble's buffers (LRT_STORE_FLOAT, kernels/stencil.cl), at the split step's width for
        # the proposals and at width 1 for init_chains' states, each with a float64 stencil scratch of its own
        self._div64: dict = {}
        if build.div_in_f64:
            div_opts = {**opts, "LRT_STORE_FLOAT": 1, "LRT_FACTOR_ROTATIONS": 0}     # float64's metric rule
            states64 = build_program(queue.context, scene, "f64", "stencil.cl", {**div_opts, "LRT_WIDTH": 1})
            self._div64 = dict(cell=cell_buffer(queue, scene, "f64"), params=params.kernel_args(np.float64),
                               states=typed_kernel(states64, "divergence_states", "f64"))
            if self._stencil is not None:
                wide64 = build_program(queue.context, scene, "f64", "stencil.cl", {**div_opts, "LRT_WIDTH": self.width})
                self._div64["paths"] = typed_kernel(wide64, "divergence_paths", "f64")
                self._div64["sten64"] = cla.empty(queue, n * self._stencil_fields, np.float64)
        self.counts_by_group = np.zeros((groups, scene.bins), np.uint64)
        self.expected_units_by_group = np.zeros((groups, scene.bins), np.uint64)     # EV_UNIT-ths
        self.step_index = 0
        self._unflushed = 0
        # flush before any 32-bit counter could overflow
        self._flush_every = max(1, (2 ** 32 - 1) // -(-n // groups))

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
        if self._div64:
            sten64 = cla.empty(self.queue, m * self._stencil_fields, np.float64)
            self._div64["states"](self.queue, (m, DIV_SHARES), None, self._div64["cell"], np.uint32(m), state.data,
                                  sten64.data, sten.data, *self._div64["params"])
        self._init(self.queue, (m,), local, self._cell, np.uint32(m), state.data, bins.data, ok.data, stats.data,
                   sten.data, *self._params)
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
            if self.precision == "f32":
                msg += "is not accurate enough for this scene; use --precision f64"
            else:
                # measured: states within ~h2 of the E1 cut, whose stencil tilts omega2 across the
                # diaphragm plane (tests/test_edges.py)
                msg += ("reaches degenerate paths from these states (e.g. omega2 grazing the diaphragm "
                        "next to the E1 cut); start them elsewhere")
            raise ChainsError(msg, bad)

    def states(self) -> np.ndarray:
        s = self.state.get().reshape(N_FIELDS, self.n)
        return s[STATE["V1"]:STATE["W"] + 3].T.astype(np.float64)

    def log_intensity(self) -> np.ndarray:
        """ln I of each chain's current state, as the chains hold it (float64 copy)."""
        at = STATE["LOGI"] * self.n
        return self.state[at:at + self.n].get().astype(np.float64)

    # -- stepping ------------------------------------------------------------
    def _launch_step(self, state, bins, counters, stats, steps: int = 1) -> None:
        """Enqueue `steps` steps from step_index (more than one only for the walk kernel)."""
        n, seed, step = np.uint32(self.n), np.uint32(self.seed), np.uint64(self.step_index)
        if self.walk_steps > 1:
            self._walk(self.queue, (self.n // self.width,), self._wide_local, self._cell, n, state.data, bins.data,
                       self.bin_rows.data, self.ev_rows.data, counters.data, stats.data, self.sten.data, seed, step,
                       np.uint32(steps), *self._params)
            return
        assert steps == 1
        if not self.split:
            assert self._step is not None
            self._step(self.queue, (self.n,), self.local_size, self._cell, n, state.data, bins.data, self.ev.data,
                       counters.data, stats.data, self.sten.data, seed, step, *self._params)
            return
        items = (self.n // self.width,)
        self._propose(self.queue, items, self._wide_local, self._cell, n, state.data, self.prop.data, seed, step)
        if self._stencil is None:
            # no stencil, no compaction: accept_step decides every chain
            self._accept(self.queue, items, self._wide_local, n, state.data, bins.data, self.ev.data, counters.data,
                         stats.data, self.prop.data, *self._params)
            return
        assert self._compact is not None
        self._tally(self.queue, items, self._wide_local, n, state.data, self.prop.data, self.ev.data, counters.data,
                    stats.data)
        k = (self._compact_items,)
        self._compact(self.queue, k, k, n, self.prop.data, self.order.data, self.valid_count.data)
        size, ls = self._compact_launch
        ls2 = None if ls is None else ls + (1,)
        blocks = self.stencil_points // STENCIL_BLOCK
        h, h_div, h2 = (self._param[f] for f in ("h", "h_div", "h2"))
        if self._div64:
            # block 0 (G) in this program, the divergence term in the float64 one
            self._stencil(self.queue, size + (1,), ls2, self._cell, n, self.prop.data, self.order.data,
                          self.valid_count.data, self.sten.data, h, h_div, h2)
            self._div64["paths"](self.queue, size + (DIV_SHARES,), ls2, self._div64["cell"], n, self.prop.data,
                                 self.order.data, self.valid_count.data, self._div64["sten64"].data, self.sten.data,
                                 *self._div64["params"])
        else:
            self._stencil(self.queue, size + (blocks,), ls2, self._cell, n, self.prop.data, self.order.data,
                          self.valid_count.data, self.sten.data, h, h_div, h2)
        self._accept(self.queue, size, ls, n, state.data, bins.data, self.ev.data, counters.data, self.prop.data,
                     self.sten.data, self.order.data, self.valid_count.data, *self._params)

    def _launch_count(self, bins, hist, hist_expected, rows: int = 1) -> None:
        """Add every chain's bin after each of the last `rows` steps to its group's histogram
        (the walk kernel's rows of bins, else the current bins), and in the same launch each
        step's expected-value weights to its group's expected-value sums."""
        ev = self.ev
        if self.walk_steps > 1:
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
            self._launch_step(self.state, self.bins, self.counters, self.stats, k)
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
        self._launch_step(*scratch)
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
        # kernels/hist.cl: EV_UNIT x the counts + PLUS - MINUS (MINUS never exceeds the first term)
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

    #: the launches of a step and of the count, by the names profile_launches reports
    LAUNCHES = ("_propose", "_tally", "_compact", "_stencil", "_accept", "_walk", "_step", "_count")

    def profile_launches(self, on_event) -> None:
        """Call on_event(name, event) after every later launch of a step's kernels (LAUNCHES,
        without the leading underscore): experiments/kernel_times.py times them on a profiling
        queue.  The chains do not change."""
        for name in self.LAUNCHES:
            launch = getattr(self, name, None)
            if launch is None:
                continue

            def recorded(*args, _launch=launch, _name=name[1:]):
                event = _launch(*args)
                on_event(_name, event)
                return event
            setattr(self, name, recorded)

    # -- probes (tests and experiments) ----------------------------------------
    def cached_states(self, states) -> tuple:
        """The caches init_chains fills for states (m x 6, normalised as set_states does) in
        buffers of their own: (state buffer of m chains, stencil differences, ok flags)."""
        states = np.asarray(states, dtype=np.float64)
        m = len(states)
        b = ensemble_buffers(m, 1, 1, self.dtype, stencil=self._stencil_fields)
        state, bins, stats, sten = (cla.empty(self.queue, *b[k]) for k in ("state", "bins", "stats", "sten"))
        return state, sten, self._fill_caches(states, state, bins, stats, sten)

    def preconditioners(self, states) -> dict:
        """The cached quantities of states (m x 6) as init_chains computes them (float64 copies):
        log_i, L (m x 10, packed by rows), b (m x 4), dt, grad_w = |L^T b_grad|, div_w =
        |L^T b_div|, and ok (a valid path with a finite preconditioner)."""
        state, _, ok = self.cached_states(states)
        s = state.get().reshape(N_FIELDS, len(ok)).astype(np.float64)
        f = STATE
        return dict(log_i=s[f["LOGI"]], L=s[f["L"]:f["L"] + 10].T, b=s[f["B"]:f["B"] + 4].T, dt=s[f["DT"]],
                    grad_w=s[f["GRAD_W"]], div_w=s[f["DIV_W"]], ok=ok == 1)

    def chart_derivatives(self, states) -> dict:
        """The central differences at u = 0 of each state's chart that its preconditioner is
        built from (init_chains' stencil, kernels/stencil.h): G (m x N_CONSTRAINTS x 4), the
        constraint Jacobian, and grad (m x 4), of ln I_sm -- each difference divided by 2h in the
        working precision, as the kernels divide it."""
        if not self._stencil_fields:
            raise UsageError(f"variant {self.variant.name} has no chart stencil")
        _, sten, ok = self.cached_states(states)
        m, nc = len(ok), constraint_count(self._scalar_constraints)
        d = sten.get().reshape(-1, pair_fields(self._scalar_constraints), m)[:4]   # pairs +-h e_j, j = 0..3
        d = d * (self.dtype(0.5) / self._param["h"])
        return dict(G=d[:, :nc].transpose(2, 1, 0).astype(np.float64), grad=d[:, nc].T.astype(np.float64))

    def _probe_kernels(self) -> dict:
        """The variant's probe kernels (kernels/probes.cl: tests and experiments), built on
        first use: proposal_log_q, proposal_log_ratio."""
        if not self._probes:
            prg = build_program(self.queue.context, self.scene, self.precision, "probes.cl", self._opts)
            self._probes = {k: typed_kernel(prg, k, self.precision) for k in ("proposal_log_q", "proposal_log_ratio")}
        return self._probes

    def _probe(self, name, *buffers) -> np.ndarray:
        m = buffers[0].shape[0] // N_FIELDS
        out = cla.empty(self.queue, m, self.dtype)
        self._probe_kernels()[name](self.queue, (m,), local_size_for(self.queue.device, (m,), self.local_size[0]),
                                   np.uint32(m),
                                   *(b.data for b in buffers), out.data)
        return out.get().astype(np.float64)

    def proposal_log_q(self, from_states, to_states) -> np.ndarray:
        """ln q(X -> X') of this variant for pairs of states (m x 6 each)."""
        state, _, _ = self.cached_states(from_states)
        to = cla.to_device(self.queue, np.ascontiguousarray(to_states, self.dtype))
        return self._probe("proposal_log_q", state, to)

    def proposal_log_ratio(self, from_states, to_states) -> np.ndarray:
        """ln q(X' -> X) - ln q(X -> X') of this variant for pairs X -> X' (m x 6 each),
        as the Metropolis-Hastings decision computes it (except at metropolis-T1,
        whose decision leaves it out: its proposal is symmetric)."""
        return self._probe("proposal_log_ratio", self.cached_states(from_states)[0], self.cached_states(to_states)[0])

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
