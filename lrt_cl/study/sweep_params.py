"""What a sweep runs (SweepParams), checked as it is made: the manifest of a results
directory keeps it as "params" (lrt_cl.study.sweeper)."""
from __future__ import annotations

import dataclasses

import numpy as np

from lrt_cl.core.checks import check_seed, positive
from lrt_cl.core.errors import UsageError
from lrt_cl.core.estimators import check_estimator
from lrt_cl.core.precision import Precision
from lrt_cl.core.scene import GRID_G, GRID_RA, Scene
from lrt_cl.core.variants import VARIANT_NAMES, get_variant
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS
from lrt_cl.references.methods import METHODS
from lrt_cl.references.monte_carlo import check_target_eps

DEFAULT_REFERENCE_SAMPLES = 2e7


def _check_list(name, values, check):
    if not values:
        raise UsageError(f"{name} must not be empty")
    return [check(v) for v in values]


def _number_entry(name):
    """float() of one list entry, its error naming the list."""
    def conv(v):
        try:
            return float(v)
        except (TypeError, ValueError) as e:
            raise UsageError(f"{name}: {v!r} is not a number ({e})") from None
    return conv


@dataclasses.dataclass(frozen=True)
class SweepParams:
    """What a sweep runs, checked as it is made (the manifest keeps it as "params"): the
    cells g x ra, the variants (by name, as the manifest keeps them; names and numbers are
    resolved here), each run ending after `steps` chain-steps, `seconds` of device time or at
    `target_mcse` (any of them; several: whichever comes first); the references
    (lrt_cl.references.methods): the quadrature (``reference_method``, the default unless
    reference_samples is given; ``reference_eps`` its error target) or Monte Carlo with
    `reference_samples` samples each (default 2e7), or, with `reference_eps`, as many as
    reach that eps_est."""
    g: tuple = tuple(GRID_G)
    ra: tuple = tuple(GRID_RA)
    variants: tuple = VARIANT_NAMES
    steps: float | None = 1e6
    seconds: float | None = None
    target_mcse: float | None = None
    chains: int = DEFAULT_CHAINS
    seed: int = 0
    precision: str = "f64"
    reference_method: str | None = None
    reference_samples: float | None = None
    reference_eps: float | None = None
    estimator: str | None = None        # None: each variant's default (lrt_cl.core.estimators)

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)
        put("g", tuple(_check_list("g", list(self.g), _number_entry("g"))))
        put("ra", tuple(_check_list("ra", list(self.ra), _number_entry("ra"))))
        # the Python API's and the manifest's entry point: names resolved here
        put("variants", tuple(_check_list("variants", list(self.variants), lambda v: get_variant(v).name)))
        for gi in self.g:
            for ri in self.ra:
                Scene.cell(gi, ri)                      # every cell checked before anything is written
        put("precision", Precision.of(self.precision))
        if self.steps is None and self.seconds is None and self.target_mcse is None:
            raise UsageError("give steps per run, seconds per run or target_mcse (any of them)")
        method, samples = self.reference_method, self.reference_samples
        if method is None:                # given samples ask for Monte Carlo
            method = "quadrature" if samples is None else "mc"
        if method not in METHODS:
            raise UsageError(f"reference_method must be one of {METHODS}, got {method!r}")
        if method == "quadrature" and samples is not None:
            raise UsageError("reference_samples applies to reference_method 'mc' only")
        if method == "mc" and samples is not None and self.reference_eps is not None:
            raise UsageError("give reference_samples or reference_eps for reference_method 'mc', not both")
        if method == "mc" and samples is None and self.reference_eps is None:
            samples = DEFAULT_REFERENCE_SAMPLES
        put("reference_method", method)
        for name, val in (("steps", self.steps), ("chains", self.chains), ("reference_samples", samples)):
            if val is None and name in ("steps", "reference_samples"):
                continue
            if not (isinstance(val, (int, float, np.number)) and np.isfinite(val) and val >= 1):
                raise UsageError(f"{name} must be a number >= 1, got {val!r}")
        put("steps", None if self.steps is None else float(self.steps))
        put("chains", int(self.chains))
        put("reference_samples", None if samples is None else float(samples))
        put("seconds", None if self.seconds is None else positive("seconds", self.seconds))
        put("target_mcse", None if self.target_mcse is None else positive("target_mcse", self.target_mcse))
        put("seed", check_seed(self.seed))
        if self.reference_eps is not None:
            put("reference_eps", check_target_eps(self.reference_eps, "reference_eps"))
        if self.estimator is not None:
            check_estimator(self.estimator)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_json(cls, d: dict) -> SweepParams:
        """The manifest's params (of any format this module reads: a sweep from before the
        quadrature has no reference_method, and took Monte Carlo references; one from before
        the expected-value histogram has no estimator, and its runs used the current one)."""
        d = {"reference_method": "mc", "estimator": "current", **d}
        if d["reference_method"] == "mc" and d.get("reference_eps") is not None:
            d["reference_samples"] = None     # the default that older sweeps recorded beside an eps target, unused
        return cls(**{f.name: d[f.name] for f in dataclasses.fields(cls) if f.name in d})
