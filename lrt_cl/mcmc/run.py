"""One run: an ensemble of chains of one variant in one scene, with its error
series (method.md 3) and run statistics.  `lrt_cl.run(...)` and `lrt-cl run`."""
from __future__ import annotations

import json
import math
import time

import numpy as np

from lrt_cl.core.errors import ResultFileError, UsageError
from lrt_cl.core.estimators import RECORD_KEYS
from lrt_cl.core.progress import Progress
from lrt_cl.core.results_io import json_field, load_npz, save_npz_atomic
from lrt_cl.core.scene import Scene
from lrt_cl.core.stats import errors_against, group_error
from lrt_cl.core.variants import f32_unadjusted_refusal
from lrt_cl.core.version import __version__
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS, MAX_BUDGET_STEPS, RECORD_PER_DECADE, RunConfig, RunSpec
from lrt_cl.mcmc.start import given_start, resolve_start, start_states
from lrt_cl.mcmc.tuning import tuned_chains
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.programs.layout import choose_split
from lrt_cl.programs.schedules import FusedSchedule, SplitSchedule, WalkSchedule, layout_of_schedule
from lrt_cl.references.methods import reference as compute_reference
from lrt_cl.references.store import check_reference, load_reference, reference_record

RUN_FIELDS = {"counts": (1,), "counts_by_group": (2,), "steps": (0,), "seconds": (0,), "acceptance": (0,),
              "err_steps": (1,), "err_eps": (1,), "err_eps_omega": (1,), "err_seconds": (1,), "config": (0,)}


def record_points(n_iter: int, per_decade: int = RECORD_PER_DECADE) -> np.ndarray:
    """Iteration counts (1..n_iter) at which the error is recorded, log-spaced."""
    if n_iter < 1:
        return np.zeros(0, np.int64)
    # twice the density before rounding, so that merging neighbours at small
    # counts still leaves at least per_decade points in every decade
    k = max(1, int(math.ceil(2 * per_decade * math.log10(max(n_iter, 1)))))
    pts = np.unique(np.round(np.logspace(0, math.log10(n_iter), k + 1)).astype(np.int64))
    return pts[(pts >= 1) & (pts <= n_iter)]

#: seconds between a run's checkpoints (RunSession.advance; a sweep's runs, the CLI's default)
CHECKPOINT_INTERVAL_S = 30.0


class RunSession:
    """A run that can be advanced in pieces, checkpointed and resumed exactly.

    `RunSession.new(RunSpec(...))` draws the starting states,
    tunes the time step and places the chains; `advance()` runs to the end
    (calling `on_checkpoint(session)` every `checkpoint_interval` seconds);
    `record()` gives the run record.  `snapshot()` / `RunSession.restore()`
    round-trip everything, so a resumed run ends with the same counts."""

    def __init__(self, config: RunConfig, ref: dict, queue, ens: Chains, series=None, seconds=0.0, done=0):
        self.config, self.ref, self.queue, self.ens = config, ref, queue, ens
        self.scene = config.scene
        self.rho_ref = np.asarray(ref["rho"], np.float64)
        self.series = series or {k: [] for k in SERIES}
        self.seconds, self.done = float(seconds), int(done)
        self.points = record_points(config.iterations, config.record_per_decade)

    @classmethod
    def new(cls, spec: RunSpec, *, reference=None, queue=None, device=None) -> RunSession:
        """Draw the starting states, tune the time steps and place the chains of `spec`.
        ``reference``: a reference dict, a path to one, or None (the quadrature reference,
        computed and cached)."""
        scene, precision, build = spec.scene, spec.precision, spec.build
        refused = f32_unadjusted_refusal(build, scene)       # before anything is computed
        if refused:
            raise UsageError(refused)
        start_mode, given, start_source = resolve_start(spec.start)
        chains = spec.chains if spec.chains is not None else DEFAULT_CHAINS if given is None else len(given)
        if given is not None and len(given) != chains:
            raise UsageError(f"{len(given)} start states given for {chains} chains")
        budget_only = spec.steps is None
        steps: float = MAX_BUDGET_STEPS if spec.steps is None else spec.steps
        n_iter = max(1, int(math.ceil(steps / chains)))
        ref = _resolve_reference(reference, scene, queue, device)
        queue = queue or get_queue(device)
        if given is None:
            states, start_info = start_states(queue, scene, chains, spec.seed, precision, start_mode)
        else:
            states, start_info = given_start(queue, scene, given, precision, start_source)
        # a run's pilot tunes the correct kernel: a broken control run through lrt_cl.mcmc.run keeps the time
        # step of its correct twin (validation.stationarity_test pilots the broken one, as a bug is tuned)
        ens, pilot = tuned_chains(queue, scene, build, states, spec.seed, groups=spec.groups, params=spec.step_params,
                                  dt=spec.dt, dt_max=spec.dt_max, pilot_twin=True, step_scale=spec.step_scale)
        ens.warm_up()
        # a run with a time budget alone has no step count; `iterations` is then the cap that
        # places its record points; every scheduling choice, as made on this device (none of them
        # changes the chains)
        config = RunConfig(build=ens.build, scene=scene, params=ens.step_params, chains=chains, seed=spec.seed,
                           groups=spec.groups, iterations=n_iter, steps=None if budget_only else n_iter * chains,
                           steps_requested=None if budget_only else steps, seconds_budget=spec.seconds,
                           target_mcse=spec.target_mcse, delta_max=spec.delta_max, start=start_info, pilot=pilot,
                           record_per_decade=spec.record_per_decade, reference=reference_record(ref),
                           device=queue_info(queue).label, version=__version__, layout=ens.layout_name,
                           schedule=ens.layout, estimator=spec.chosen_estimator)
        return cls(config, ref, queue, ens)

    @staticmethod
    def _chains(config: RunConfig, queue) -> Chains:
        return Chains(queue, config.scene, config.build, config.chains, config.seed, config.params,
                      groups=config.groups, layout=layout_of_schedule(config.layout))

    @property
    def budget(self) -> float | None:
        """The run's time budget in device seconds (None: steps alone end it)."""
        return self.config.seconds_budget

    @property
    def out_of_time(self) -> bool:
        return self.budget is not None and self.seconds >= self.budget

    @property
    def target_reached(self) -> bool:
        """Whether the reference-free error estimate (the MCSE, stats.group_error) of the run's
        estimator has reached the run's target at its last record point."""
        target = self.config.target_mcse
        mcse = self.series[RECORD_KEYS[self.config.estimator]["err_mcse"]]
        return target is not None and bool(mcse) and mcse[-1] <= target

    @property
    def stopped(self) -> str:
        """What ended the run: "target", "steps" or "seconds" ("" while it goes on)."""
        if self.target_reached:
            return "target"
        if self.done >= self.config.iterations:
            return "steps"
        return "seconds" if self.out_of_time else ""

    @property
    def finished(self) -> bool:
        return bool(self.stopped)

    def advance(self, progress=None, on_checkpoint=None, checkpoint_interval: float = CHECKPOINT_INTERVAL_S,
                label: str | None = None) -> None:
        """Run to the end (the last step, the time budget, or the target MCSE, checked at the
        record points), recording the error at every record point and, where the budget ends
        the run, at its last step."""
        chains = self.config.chains
        label = label or f"{self.config.variant.name} {self.scene.label()}"
        budget = self.budget

        def shown() -> float:
            return self.done * chains if budget is None else min(self.seconds, budget)
        if budget is None:
            bar = Progress(self.config.iterations * chains, label, "steps", enabled=progress, initial=shown())
        else:
            bar = Progress(budget, label, "device s", enabled=progress, initial=shown())
        last_ckpt = time.perf_counter()
        # a chunk takes about a second, so checkpoints and the bar stay timely
        rate = None
        points = [int(p) for p in self.points[self.points > self.done]]
        while points and not self.out_of_time and not self.target_reached:
            # the point where the last record point puts the target's crossing (a resumed run too)
            extra = self._target_point()
            if extra is not None and self.done < extra < points[0]:
                points.insert(0, extra)
            p = points.pop(0)
            while self.done < p and not self.out_of_time:
                # the first chunk (also after a restore, possibly far from its next point) is one
                # iteration, which measures the rate that sizes the rest
                chunk = 1 if rate is None else max(1, min(int(p) - self.done, int(rate)))
                if self.budget is not None and rate is not None:
                    # the budget's last chunk ends near it, not a second past it
                    chunk = max(1, min(chunk, int(rate * (self.budget - self.seconds)) + 1))
                t0 = time.perf_counter()
                self.ens.advance(chunk)
                self.ens.finish()
                dtime = time.perf_counter() - t0
                self.seconds += dtime
                self.done += chunk
                rate = chunk / max(dtime, 1e-6)
                bar.update(shown())
                if on_checkpoint is not None and time.perf_counter() - last_ckpt >= checkpoint_interval \
                        and self.done < p:
                    on_checkpoint(self)
                    last_ckpt = time.perf_counter()
            bar.update(shown(), f"eps {self._record_point():.3g}")
            if on_checkpoint is not None and time.perf_counter() - last_ckpt >= checkpoint_interval:
                on_checkpoint(self)
                last_ckpt = time.perf_counter()
        if not self.series["err_steps"] or self.series["err_steps"][-1] != self.done * chains:
            self._record_point()        # a budget that ran out between checkpoint and record point
        bar.close()

    def _target_point(self) -> int | None:
        """An extra record point where the MCSE should reach the target, if it has not: from
        MCSE^2 * steps constant (eps ~ steps^-1/2) at the last record point, the step it
        crosses the target at, 1 % further (and at least 2 % past that point).  So a run stops
        near its target, not up to a record spacing (10^(1/RECORD_PER_DECADE)) past it; a
        function of the series alone, so that a resumed run stops where it would have."""
        target = self.config.target_mcse
        mcse = self.series[RECORD_KEYS[self.config.estimator]["err_mcse"]]
        if target is None or not mcse or not math.isfinite(mcse[-1]) or mcse[-1] <= target:
            return None
        at = self.series["err_steps"][-1] // self.config.chains      # the last record point's iteration
        if at < 1:
            return None
        needed = at * (mcse[-1] / target) ** 2
        point = int(max(1.01 * needed, 1.02 * at)) + 1
        return point if point < self.config.iterations else None

    def _record_point(self) -> float:
        """Append the errors at the current step to the series (both estimators); returns the
        run's estimator's eps."""
        cbg = self.ens.flush()
        dom = self.scene.bin_solid_angles
        eps, eps_o = errors_against(cbg.sum(axis=0), dom, self.rho_ref)
        self.series["err_steps"].append(self.done * self.config.chains)
        self.series["err_eps"].append(eps)
        self.series["err_eps_omega"].append(eps_o)
        self.series["err_mcse"].append(group_error(cbg, dom)["eps_mcse"])
        ebg = self.ens.expected_by_group
        self.series["err_eps_expected"].append(errors_against(ebg.sum(axis=0), dom, self.rho_ref)[0])
        self.series["err_mcse_expected"].append(group_error(ebg, dom)["eps_mcse"])
        self.series["err_seconds"].append(self.seconds)
        return self.series[RECORD_KEYS[self.config.estimator]["err_eps"]][-1]

    def snapshot(self) -> dict:
        snap = {"ckpt_" + k: v for k, v in self.ens.snapshot().items()}
        for k, v in self.series.items():
            snap["ckpt_series_" + k] = np.asarray(v, np.int64 if k == "err_steps" else np.float64)
        snap.update(ckpt_seconds=np.float64(self.seconds), ckpt_done=np.int64(self.done),
                    config=np.str_(json.dumps(self.config.to_json(), sort_keys=True)))
        return snap

    @classmethod
    def restore(cls, snap: dict, ref: dict, queue) -> RunSession:
        config = RunConfig.from_json(json.loads(str(snap["config"])))
        if config.layout is None or config.device != queue_info(queue).label:
            # a checkpoint from another device (or from before layouts were recorded): choose anew
            # (the walk where the checkpoint's run walked: the invalid rate is the scene's, not the device's)
            split = choose_split(queue.device, config.build)
            walk = config.layout == WalkSchedule.name
            config = config.replace(layout=(WalkSchedule.name if walk else SplitSchedule.name) if split
                                    else FusedSchedule.name,
                                    device=queue_info(queue).label)
        ens = cls._chains(config, queue)
        config = config.replace(schedule=ens.layout)
        ens.restore({k[5:]: snap[k] for k in snap if k.startswith("ckpt_") and not k.startswith("ckpt_series_")
                     and k not in ("ckpt_seconds", "ckpt_done")})
        ens.warm_up()
        series = {k: list(np.asarray(snap["ckpt_series_" + k]).tolist()) for k in SERIES}
        return cls(config, ref, queue, ens, series, float(snap["ckpt_seconds"]), int(snap["ckpt_done"]))

    def state_source(self) -> dict:
        """Where the chains' current states come from, for a states file (start.save_states)."""
        c = self.config
        return dict(variant=c.variant.name, scene=c.scene.as_dict(), precision=c.precision, seed=c.seed,
                    chains=c.chains, steps=int(self.done * c.chains), start=c.start.get("mode"))

    def record(self) -> dict:
        cbg = self.ens.counts_by_group
        dom = self.scene.bin_solid_angles
        counts = cbg.sum(axis=0).astype(np.uint64)
        stats = self.ens.statistics()
        ge = group_error(cbg, dom)
        total = int(self.done * self.config.chains)
        sec = self.seconds
        stopped = self.stopped or "seconds"
        out = dict(counts=counts, counts_by_group=cbg.copy(), steps=np.int64(total), seconds=np.float64(sec),
                   stopped=np.str_(stopped),
                   acceptance=np.float64(stats["acceptance"]), rho=ge["rho"], rho_err=ge["rho_err"],
                   rho_ref=self.rho_ref, eps=np.float64(self.series["err_eps"][-1]),
                   eps_omega=np.float64(self.series["err_eps_omega"][-1]), eps_mcse=np.float64(ge["eps_mcse"]),
                   ess=np.float64(ge["ess"]), ess_per_s=np.float64(ge["ess"] / sec if sec > 0 else float("inf")),
                   steps_per_s=np.float64(total / sec if sec > 0 else float("inf")),
                   config=np.str_(json.dumps(self.config.to_json(), sort_keys=True)))
        ebg = self.ens.expected_by_group
        ge_expected = group_error(ebg, dom)
        out.update(expected_by_group=ebg, eps_expected=np.float64(self.series["err_eps_expected"][-1]),
                   eps_mcse_expected=np.float64(ge_expected["eps_mcse"]), ess_expected=np.float64(ge_expected["ess"]),
                   estimator=np.str_(self.config.estimator))
        for k, val in stats.items():
            out[k] = np.float64(val) if isinstance(val, float) else np.int64(val)
        for k, val in self.series.items():
            out[k] = np.asarray(val, np.int64 if k == "err_steps" else np.float64)
        return out


SERIES = ("err_steps", "err_eps", "err_eps_omega", "err_mcse", "err_eps_expected", "err_mcse_expected", "err_seconds")


def _resolve_reference(reference, scene, queue, device) -> dict:
    if reference is None:
        ref = compute_reference(scene=scene, queue=queue, device=device)
    elif isinstance(reference, str):
        ref = load_reference(reference)
    else:
        check_reference(reference, "the reference given")
        ref = reference
    if np.asarray(ref["rho"]).shape != (scene.bins,):
        raise UsageError(f"reference has {np.asarray(ref['rho']).shape[0]} bins, the scene {scene.bins}")
    return ref


def run(variant, g=None, ra=None, steps=1e6, *, seconds=None, progress: bool | None = None, reference=None,
        queue=None, device=None, scene=None, drop_det_m: bool = False, **options) -> dict:
    """Run `steps` total chain-steps of a variant in the cell (g, ra) (or `scene`), or for
    `seconds` of device time (with steps=None), or until the reference-free error estimate
    is at most `target_mcse` (checked at the record points, RECORD_PER_DECADE per decade of
    steps): whichever ends first; returns the run record.  ``stopped`` says which ended it:
    "steps", "seconds" or "target".

    The record has ``counts`` (bins, uint64), ``counts_by_group``, ``steps``,
    ``seconds`` (device wall-clock), ``acceptance``, the error series
    ``err_steps``, ``err_eps``, ``err_eps_omega``, ``err_mcse``,
    ``err_seconds``; the expected-value histogram ``expected_by_group`` (groups x bins,
    float64 chain-steps), ``eps_expected``, ``eps_mcse_expected``, ``ess_expected`` and the
    series ``err_eps_expected``, ``err_mcse_expected``; ``estimator``, the one of the two
    (lrt_cl.core.estimators) that ended the run at target_mcse; the run statistics (invalid_rate, nan_count, mean_dt,
    min_dt, max_drift_grad, max_drift_div, eps_mcse, ess, ess_per_s) and
    ``config`` (JSON text of RunConfig.to_json()).  ``reference`` is a reference
    dict, a path to a reference npz, or None (the quadrature reference, computed
    and cached).  ``options``: the other fields of RunSpec (target_mcse, chains, seed,
    precision, start, groups, dt, dt_max, step_scale, kappa, h, h2, delta_max, scalar_constraints,
    record_per_decade, estimator); ``drop_det_m``: the broken control that leaves 1/2 ln det M out."""
    if scene is None:
        if g is None or ra is None:
            raise UsageError("give g and ra, or a Scene")
        scene = Scene.cell(g, ra)
    spec = RunSpec(variant, scene, steps, seconds=seconds, broken_term="det_m" if drop_det_m else None, **options)
    session = RunSession.new(spec, reference=reference, queue=queue, device=device)
    session.advance(progress=progress)
    return session.record()


def save_run(path: str, record: dict) -> None:
    save_npz_atomic(path, **record)


def load_run(path: str) -> dict:
    """A run npz (checked, no pickles); ``config`` is parsed into a dict."""
    data = load_npz(path, RUN_FIELDS, "run")
    data["config"] = json_field(data, "config", path)
    if data["counts_by_group"].shape[1] != data["counts"].shape[0]:
        raise ResultFileError(f"{path}: counts_by_group does not match counts")
    return data
