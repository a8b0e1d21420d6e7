"""The nine algorithm variants of the preprint (method.md 10) as data.

A variant is a set of compile-time switches of the one step kernel
(kernels/entry/step.cl, kernels/model/precond.h) plus how its time step is chosen."""
from __future__ import annotations

import dataclasses
import enum

from lrt_cl.core.buffers import stencil_points
from lrt_cl.core.errors import UsageError
from lrt_cl.core.precision import Precision
from lrt_cl.core.step_params import DIV_PRECISION, StepParams


class DtRule(enum.Enum):
    """How a variant's time step is set (method.md 8, 10)."""
    DEFAULT = "default"               # the method.md 8 defaults (dt_max, kappa)
    FIXED_PREPRINT = "fixed-0.01"     # the preprint's fixed dt = 0.01 (variant 2)
    PILOT = "pilot"                   # a fixed dt tuned by a pilot run
    PILOT_MAX = "pilot-max"           # dt_max tuned by a pilot run (of `pilot_twin` where given)


@dataclasses.dataclass(frozen=True)
class Variant:
    number: int
    name: str
    grad: bool          # drift has 1/2 D grad ln I
    div: bool           # drift has 1/2 div D
    precond: bool       # T from the constraints (else T = 1)
    adaptive: bool      # dt = min(dt_max, kappa^2 / b^T M b) (else fixed)
    hastings: bool      # Metropolis-Hastings correction (else the unadjusted rule)
    dt_rule: DtRule
    description: str
    #: the Hastings variant whose pilot tunes this one's dt_max (an unadjusted variant has no
    #: acceptance rate of its own); None: its own pilot
    pilot_twin: str | None = None

    @property
    def tuned_variant(self) -> Variant:
        """The variant whose pilot run sets this one's time step."""
        return self if self.pilot_twin is None else _BY_NAME[self.pilot_twin]

    def build_options(self, drop_det_m: bool = False, broken_term: str | None = None) -> dict:
        """The build switches of the variant; `broken_term` leaves one term out of the
        Hastings ratio (BROKEN_TERMS: the tests' broken controls; drop_det_m is "det_m")."""
        broken_term = resolve_broken_term(drop_det_m, broken_term)
        return {"LRT_GRAD": int(self.grad), "LRT_DIV": int(self.div), "LRT_PRECOND": int(self.precond),
                "LRT_ADAPTIVE": int(self.adaptive), "LRT_HASTINGS": int(self.hastings),
                "LRT_NEEDS_STENCIL": int(self.needs_stencil), "LRT_SYMMETRIC_PROPOSAL": int(self.symmetric_proposal),
                "LRT_BROKEN_TERM": 0 if broken_term is None else BROKEN_TERMS[broken_term]}

    @property
    def symmetric_proposal(self) -> bool:
        """T = 1, no drift, fixed dt: q(X -> X') = q(X' -> X), and the decision
        takes ln I(X') - ln I(X) alone (build switch LRT_SYMMETRIC_PROPOSAL)."""
        return not (self.precond or self.grad or self.div or self.adaptive)

    @property
    def needs_stencil(self) -> bool:
        """Whether a state needs the chart stencil (for G or grad ln I; build switch
        LRT_NEEDS_STENCIL): every variant but metropolis-T1."""
        return self.precond or self.grad

    def has_ratio_term(self, term: str) -> bool:
        """Whether `term` (BROKEN_TERMS) can change the variant's Hastings ratio: T = 1 has
        no det M, a fixed dt no dt term, a variant without drift no reverse drift.  (The
        charts' Jacobians cancel exactly in every variant's ratio: kernels/chain/decide.h.)"""
        if term not in BROKEN_TERMS:
            raise UsageError(f"term must be one of {tuple(BROKEN_TERMS)}, got {term!r}")
        return self.hastings and {"det_m": self.precond, "dt": self.adaptive,
                                  "reverse_drift": self.grad or self.div}[term]

    @property
    def paths_per_step(self) -> int:
        """Path evaluations per step with a valid proposal (cost model)."""
        return 1 + (stencil_points(self.div) if self.needs_stencil else 0)


#: the terms of the Hastings ratio a broken control may leave out (kernels/chain/decide.h
#: LRT_BROKEN_TERM): 1/2 ln det M, the dt normalisation -2 ln dt, the reverse
#: proposal's drift
BROKEN_TERMS = {"det_m": 1, "dt": 2, "reverse_drift": 3}


def resolve_broken_term(drop_det_m: bool = False, broken_term: str | None = None) -> str | None:
    """The one broken term asked for: `broken_term` checked, or "det_m" for drop_det_m."""
    if broken_term is not None and broken_term not in BROKEN_TERMS:
        raise UsageError(f"broken_term must be one of {tuple(BROKEN_TERMS)}, got {broken_term!r}")
    if drop_det_m:
        if broken_term not in (None, "det_m"):
            raise UsageError("drop_det_m and another broken_term: one broken term at a time")
        return "det_m"
    return broken_term


VARIANTS = (
    Variant(number=1, name="full", grad=True, div=True, precond=True, adaptive=True, hastings=True,
            dt_rule=DtRule.DEFAULT, description="gradient + divergence, T from constraints, adaptive dt"),
    Variant(number=2, name="full-fixdt", grad=True, div=True, precond=True, adaptive=False, hastings=True,
            dt_rule=DtRule.FIXED_PREPRINT, description="as full, with the preprint's fixed dt = 0.01"),
    Variant(number=3, name="nodiv", grad=True, div=False, precond=True, adaptive=True, hastings=True,
            dt_rule=DtRule.DEFAULT, description="gradient drift only"),
    Variant(number=4, name="nograd", grad=False, div=True, precond=True, adaptive=True, hastings=True,
            dt_rule=DtRule.DEFAULT, description="divergence drift only"),
    Variant(number=5, name="metropolis", grad=False, div=False, precond=True, adaptive=False, hastings=True,
            dt_rule=DtRule.PILOT, description="preconditioned random-walk Metropolis"),
    Variant(number=6, name="vardt-T1", grad=True, div=False, precond=False, adaptive=True, hastings=True,
            dt_rule=DtRule.PILOT_MAX, description="MALA with T = 1, adaptive dt"),
    Variant(number=7, name="metropolis-T1", grad=False, div=False, precond=False, adaptive=False, hastings=True,
            dt_rule=DtRule.PILOT, description="random-walk Metropolis, T = 1"),
    Variant(number=8, name="nomala-T1", grad=True, div=False, precond=False, adaptive=True, hastings=False,
            dt_rule=DtRule.PILOT_MAX, pilot_twin="vardt-T1", description="unadjusted Langevin, T = 1"),
    Variant(number=9, name="nomala", grad=True, div=True, precond=True, adaptive=True, hastings=False,
            dt_rule=DtRule.DEFAULT, description="unadjusted Langevin, full drift"),
)
_BY_NAME = {v.name: v for v in VARIANTS}
VARIANT_NAMES = tuple(v.name for v in VARIANTS)
HASTINGS_VARIANTS = tuple(v.name for v in VARIANTS if v.hastings)


def get_variant(name) -> Variant:
    """A variant by name or number (1-9); a Variant is returned as it is."""
    if isinstance(name, Variant):
        return name
    for v in VARIANTS:
        if str(name) == v.name or str(name) == str(v.number):
            return v
    raise UsageError(f"unknown variant {name!r}; choose one of {', '.join(VARIANT_NAMES)}")


@dataclasses.dataclass(frozen=True)
class StepBuild:
    """The build switches of a step program, as one value: the variant, the precision, the
    constraint layout and, for the tests' broken controls, the one Hastings term left out
    (BROKEN_TERMS; "det_m" is drop_det_m).  ``div_precision``: the precision of the
    divergence term's stencil paths (None for a variant without the term; by default
    step_params.DIV_PRECISION, float64: a float32 step then evaluates them in a float64
    program, kernels/chain/stencil.h LRT_DIV_F64; "f32" is the all-float32 step, whose term is
    wrong at the extremes).  ``extra_options``: (name, value) pairs of kernel #defines that
    a study sets beside the variant's (experiments/option_ab.py measures one).
    ``options()`` are the program's #defines."""
    variant: Variant
    precision: str = "f64"
    scalar_constraints: bool = False
    broken_term: str | None = None
    extra_options: tuple = ()
    div_precision: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "precision", Precision.of(self.precision))
        resolve_broken_term(False, self.broken_term)
        object.__setattr__(self, "scalar_constraints", bool(self.scalar_constraints))
        div = None
        if self.variant.div:
            div = DIV_PRECISION if self.div_precision is None else self.div_precision
            div = Precision.of(div)
            if self.precision == Precision.F64 and div != Precision.F64:
                raise UsageError("a float64 step evaluates its divergence term in float64 (div_precision f32 "
                                 "is a float32 step's)")
        object.__setattr__(self, "div_precision", div)

    @property
    def div_in_f64(self) -> bool:
        """Whether the divergence term's stencil paths are a float64 program's in a float32 step."""
        return self.precision == Precision.F32 and self.div_precision == Precision.F64

    def options(self) -> dict:
        """The #defines; float32 rotates G's rows into the metric's factor (kernels/lib/linalg4.h
        factor_add_row: M = G^T G + eps I would square a condition that reaches 1 / eps32 at the
        narrowest holes), float64 sums M and factors it (its condition is far from 1 / eps64)."""
        return {**self.variant.build_options(broken_term=self.broken_term),
                "LRT_SCALAR_CONSTRAINTS": int(self.scalar_constraints), "LRT_DIV_F64": int(self.div_in_f64),
                "LRT_FACTOR_ROTATIONS": int(self.precision == Precision.F32), **dict(self.extra_options)}

    def with_variant(self, variant: Variant) -> StepBuild:
        """The same switches for another variant (a pilot of the Hastings twin)."""
        return dataclasses.replace(self, variant=variant, div_precision=self.div_precision if variant.div else None)

    def all_float32(self) -> StepBuild:
        """This step with its divergence term in float32 too (a device without float64 or
        without the split step)."""
        return dataclasses.replace(self, div_precision=Precision.F32 if self.variant.div else None)

    def default_params(self, scene, **kw):
        """step_params.StepParams.defaults for this build (its divergence term's steps)."""
        return StepParams.defaults(scene, self.precision, div_precision=self.div_precision or DIV_PRECISION, **kw)


def f32_divergence_warning(build: StepBuild) -> str | None:
    """Why a step whose divergence term is float32 (StepBuild.all_float32) does not follow the
    float64 drift: None for any other step."""
    if build.precision != Precision.F32 or build.div_precision != Precision.F32:
        return None
    v = build.variant
    return (f"{v.name} in float32 with its divergence term in float32 too: the term is not the float64 drift "
            f"(biased by up to +450 % at the extremes and by 1-23 % from its steps on the grid, docs/stability.md); "
            f"the chains follow another drift ({'the target is still exact' if v.hastings else 'biased'})")


#: where the unadjusted variant's float32 chains leave float64's: narrow lobes (g >= 1e4) with
#: wide holes (r_a >= 0.25).  Measured (4096 chains from the exact start, seed 3): float32 nomala's
#: NaN proposals grow with the steps (g = 1e4, r_a = 0.79: 5 after 64 steps, 664 after 512;
#: g = 1e6, r_a = 0.25: 0, then 97 after 512), float64's stay at 0 -- the float32 chains reach
#: states that float64's do not, so their bias is not float64's (docs/stability.md)
F32_UNADJUSTED_MIN_G = 1e4
F32_UNADJUSTED_MAX_RA = 0.25


def f32_unadjusted_refusal(build: StepBuild, scene) -> str | None:
    """Why a float32 run of an unadjusted variant with the divergence term is refused on
    `scene`, or None."""
    if build.precision != Precision.F32 or build.variant.hastings or not build.variant.div:
        return None
    if max(scene.g1, scene.g2) < F32_UNADJUSTED_MIN_G or scene.ra < F32_UNADJUSTED_MAX_RA:
        return None
    return (f"{build.variant.name} in float32 at g = {max(scene.g1, scene.g2):g}, r_a = {scene.ra:g} is refused: "
            f"where g >= {F32_UNADJUSTED_MIN_G:g} and r_a >= {F32_UNADJUSTED_MAX_RA:g} its float32 chains reach "
            f"states that float64's do not (NaN proposals that grow with the steps, docs/stability.md), and an "
            f"unadjusted chain's bias is its drift's; use precision f64")


#: acceptance targets of the pilot: random-walk (0.234) and Langevin (0.574) optima
PILOT_TARGET_RW = 0.234
PILOT_TARGET_MALA = 0.574
