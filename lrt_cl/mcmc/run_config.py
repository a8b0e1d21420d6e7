"""A run as two frozen values: `RunSpec`, what is asked (checked when it is made), and
`RunConfig`, what was resolved on a device (the time steps after the pilot, the start,
the reference, the layout), which a run record and a checkpoint keep as JSON.

The record's format: ``RunConfig.to_json()`` is a flat dict (the keys the record has
always had, and ``format``); ``RunConfig.from_json`` also reads the records written
before the format was numbered (format 1)."""
from __future__ import annotations

import dataclasses
from typing import Any

from lrt_cl.core.checks import check_seed, positive
from lrt_cl.core.errors import UsageError
from lrt_cl.core.estimators import check_estimator, default_estimator
from lrt_cl.core.precision import Precision
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import DELTA_MAX, KAPPA, StepParams
from lrt_cl.core.variants import StepBuild, Variant, get_variant, resolve_broken_term
from lrt_cl.programs.chains import DEFAULT_GROUPS
from lrt_cl.programs.layout import Layout

#: the format of a run record's config (1: the records before it was numbered)
RUN_FORMAT = 2
#: chains of a run unless asked (and of a sweep's runs, a plan's pilots, the device check)
DEFAULT_CHAINS = 16384
#: error-series points per decade of steps
RECORD_PER_DECADE = 10
#: the step cap of a run given only a time budget (record points are log-spaced up to it)
MAX_BUDGET_STEPS = 1e13


def check_time_step_options(v: Variant, dt=None, dt_max=None, kappa=None) -> None:
    """Refuse a time-step option that the variant would ignore (method.md 8, 10): dt is the
    step of fixed-dt variants, dt_max and kappa bound the step of adaptive ones."""
    kind = "adaptive-dt" if v.adaptive else "fixed-dt"
    ignored = [name for name, val, used in (("dt", dt, not v.adaptive), ("dt_max", dt_max, v.adaptive),
                                            ("kappa", kappa, v.adaptive)) if val is not None and not used]
    if ignored:
        use = "dt_max and kappa" if v.adaptive else "dt"
        raise UsageError(f"{v.name} is a {kind} variant and would ignore {' and '.join(ignored)}; "
                         f"it takes {use}")


@dataclasses.dataclass(frozen=True, eq=False)
class RunSpec:
    """What a run is asked to do, checked as it is made.  It ends after `steps` chain-steps,
    `seconds` of device time or at `target_mcse` (any of them; whichever comes first).
    ``variant`` may be given by name or number (resolved here); ``start`` is "exact",
    another start mode, a states file or an (n, 6) array (lrt_cl.mcmc.start); ``chains`` None:
    DEFAULT_CHAINS, or as many as the given states.  ``dt``, ``dt_max``: the time steps
    (None: the variant's rule, a pilot where it has one); ``h``, ``h2`` the FD steps (None:
    the precision's); ``step_scale``: the variant's time step so resolved (dt of a fixed-dt
    variant, dt_max of an adaptive one) times this, as a planner tries several
    (tuning.scale_time_step); ``broken_term``: the tests' broken controls (variants.BROKEN_TERMS);
    ``estimator``: the histogram the stop rule, the plots and plans use ("current" or
    "expected", lrt_cl.core.estimators; None: the variant's default)."""
    variant: Variant
    scene: Scene
    steps: float | None = 1e6
    seconds: float | None = None
    target_mcse: float | None = None
    chains: int | None = None
    seed: int = 0
    precision: str = "f64"
    start: Any = "exact"
    groups: int = DEFAULT_GROUPS
    dt: float | None = None
    dt_max: float | None = None
    kappa: float = KAPPA
    h: float | None = None
    h2: float | None = None
    delta_max: float = DELTA_MAX
    broken_term: str | None = None
    scalar_constraints: bool = False
    record_per_decade: int = RECORD_PER_DECADE
    estimator: str | None = None
    step_scale: float = 1.0

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)
        put("variant", get_variant(self.variant))          # the Python API's entry point: a name resolved here
        put("precision", Precision.of(self.precision))
        if not isinstance(self.scene, Scene):
            raise UsageError(f"scene must be a Scene, got {self.scene!r}")
        if self.steps is None and self.seconds is None and self.target_mcse is None:
            raise UsageError("give steps, seconds or target_mcse (any of them: whichever ends first)")
        for name in ("steps", "seconds", "target_mcse", "dt", "dt_max", "h", "h2"):
            if getattr(self, name) is not None:
                put(name, positive(name, getattr(self, name)))
        if self.chains is not None:
            put("chains", positive("chains", self.chains, integer=True))
        put("seed", check_seed(self.seed))
        put("kappa", positive("kappa", self.kappa))
        put("step_scale", positive("step_scale", self.step_scale))
        put("delta_max", positive("delta_max", self.delta_max))
        put("groups", positive("groups", self.groups, integer=True))
        put("record_per_decade", positive("record_per_decade", self.record_per_decade, integer=True))
        put("broken_term", resolve_broken_term(False, self.broken_term))
        put("scalar_constraints", bool(self.scalar_constraints))
        check_time_step_options(self.variant, dt=self.dt, dt_max=self.dt_max)
        put("estimator", check_estimator(self.chosen_estimator))

    @property
    def chosen_estimator(self) -> str:
        """The estimator, the variant's default resolved (as __post_init__ stores it)."""
        return default_estimator(self.variant) if self.estimator is None else self.estimator

    @property
    def build(self) -> StepBuild:
        return StepBuild(self.variant, self.precision, self.scalar_constraints, self.broken_term)

    def step_params(self, build: StepBuild | None = None) -> StepParams:
        """The step parameters before any pilot (StepParams.defaults with the options given) of
        `build` (default: this run's; tuning.device_build may have changed its divergence term)."""
        build = self.build if build is None else build
        return build.default_params(self.scene, delta_max=self.delta_max, h=self.h, h2=self.h2, kappa=self.kappa)


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """A run as resolved on its device: every parameter, what the pilot chose, where the
    chains started, the reference's description, the device and the layout chosen there
    (``layout``: "split", "walk" or "fused", tuning.chosen_schedule; ``schedule``: every choice of the Layout) and the
    estimator its stop rule, plots and plans use."""
    build: StepBuild
    scene: Scene
    params: StepParams
    chains: int
    seed: int
    groups: int
    iterations: int
    steps: int | None
    steps_requested: float | None
    seconds_budget: float | None
    target_mcse: float | None
    delta_max: float
    start: dict
    pilot: dict | None
    record_per_decade: int
    reference: dict
    device: str
    version: str
    layout: str | None = None
    schedule: Layout | None = None
    estimator: str = "current"

    @property
    def variant(self) -> Variant:
        return self.build.variant

    @property
    def precision(self) -> str:
        return self.build.precision

    def replace(self, **changes) -> RunConfig:
        return dataclasses.replace(self, **changes)

    def to_json(self) -> dict:
        """The record's config: flat, as `lrt-cl run` files have always kept it, and its format."""
        b = self.build
        return dict(format=RUN_FORMAT, variant=b.variant.name, variant_number=b.variant.number,
                    scene=self.scene.as_dict(), precision=b.precision, steps=self.steps,
                    steps_requested=self.steps_requested, seconds_budget=self.seconds_budget,
                    target_mcse=self.target_mcse, chains=self.chains, iterations=self.iterations, seed=self.seed,
                    start=self.start, groups=self.groups, **self.params.to_json(), delta_max=self.delta_max,
                    div_precision=b.div_precision, drop_det_m=b.broken_term == "det_m", broken_term=b.broken_term,
                    scalar_constraints=b.scalar_constraints, pilot=self.pilot,
                    record_per_decade=self.record_per_decade, reference=self.reference, device=self.device,
                    version=self.version, layout=self.layout,
                    schedule=None if self.schedule is None else self.schedule.to_json(), estimator=self.estimator)

    @classmethod
    def from_json(cls, d: dict) -> RunConfig:
        """A record's or a checkpoint's config (format 1 or RUN_FORMAT): the variant's name is
        resolved here, where the file is read."""
        fmt = d.get("format", 1)
        if fmt not in (1, RUN_FORMAT):
            raise UsageError(f"run config of format {fmt!r}: this lrt_cl reads formats 1 and {RUN_FORMAT}")
        broken = d.get("broken_term") or resolve_broken_term(bool(d.get("drop_det_m", False)))
        variant = get_variant(d["variant"])
        # records from before div_precision: a float32 step was float32 throughout
        div = d.get("div_precision", d["precision"] if variant.div else None)
        build = StepBuild(variant, d["precision"], bool(d.get("scalar_constraints", False)), broken,
                          div_precision=div)
        schedule = d.get("schedule")
        return cls(build=build, scene=Scene(**d["scene"]), params=StepParams.from_json(d), chains=int(d["chains"]),
                   seed=int(d["seed"]), groups=int(d["groups"]), iterations=int(d["iterations"]),
                   steps=d.get("steps"), steps_requested=d.get("steps_requested"),
                   seconds_budget=d.get("seconds_budget"), target_mcse=d.get("target_mcse"),
                   delta_max=float(d.get("delta_max", DELTA_MAX)), start=d.get("start", {}), pilot=d.get("pilot"),
                   record_per_decade=int(d.get("record_per_decade", RECORD_PER_DECADE)),
                   reference=d.get("reference", {}), device=d.get("device", ""), version=d.get("version", ""),
                   layout=d.get("layout"), schedule=None if schedule is None else Layout.from_json(schedule),
                   # records from before the expected-value histogram had only the current one
                   estimator=check_estimator(d.get("estimator", "current")))
