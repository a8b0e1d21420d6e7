"""The nine algorithm variants of the preprint (method.md 10) as data.

A variant is a set of compile-time switches of the one step kernel
(kernels/step.cl, kernels/precond.cl) plus how its time step is chosen."""
from __future__ import annotations

import dataclasses

from .buffers import stencil_points


@dataclasses.dataclass(frozen=True)
class Variant:
    number: int
    name: str
    grad: bool          # drift has 1/2 D grad ln I
    div: bool           # drift has 1/2 div D
    precond: bool       # T from the constraints (else T = 1)
    adaptive: bool      # dt = min(dt_max, kappa^2 / b^T M b) (else fixed)
    hastings: bool      # Metropolis-Hastings correction (else the unadjusted rule)
    #: how the time step is set: "default" (method.md 8 defaults), "fixed-0.01"
    #: (the preprint's variant 2), "pilot" (fixed dt tuned by a pilot run),
    #: "pilot-max" (dt_max tuned by a pilot run), "pilot-max-of:NAME" (dt_max of
    #: the tuned Hastings twin, for an unadjusted variant that has no acceptance)
    dt_rule: str
    description: str

    def build_options(self, drop_det_m: bool = False, broken_term: str | None = None) -> dict:
        """The build switches of the variant; `broken_term` leaves one term out of the
        Hastings ratio (BROKEN_TERMS: the tests' broken controls; drop_det_m is "det_m")."""
        broken_term = resolve_broken_term(drop_det_m, broken_term)
        return {"LRT_GRAD": int(self.grad), "LRT_DIV": int(self.div), "LRT_PRECOND": int(self.precond),
                "LRT_ADAPTIVE": int(self.adaptive), "LRT_HASTINGS": int(self.hastings),
                "LRT_NEEDS_STENCIL": int(self.needs_stencil), "LRT_SYMMETRIC_PROPOSAL": int(self.symmetric_proposal),
                "LRT_BROKEN_TERM": BROKEN_TERMS.get(broken_term, 0)}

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
        charts' Jacobians cancel exactly in every variant's ratio: kernels/decide.cl.)"""
        if term not in BROKEN_TERMS:
            raise ValueError(f"term must be one of {tuple(BROKEN_TERMS)}, got {term!r}")
        return self.hastings and {"det_m": self.precond, "dt": self.adaptive,
                                  "reverse_drift": self.grad or self.div}[term]

    @property
    def paths_per_step(self) -> int:
        """Path evaluations per step with a valid proposal (cost model)."""
        return 1 + (stencil_points(self.div) if self.needs_stencil else 0)


#: the terms of the Hastings ratio a broken control may leave out (kernels/decide.cl
#: LRT_BROKEN_TERM): 1/2 ln det M, the dt normalisation -2 ln dt, the reverse
#: proposal's drift
BROKEN_TERMS = {"det_m": 1, "dt": 2, "reverse_drift": 3}


def resolve_broken_term(drop_det_m: bool = False, broken_term: str | None = None) -> str | None:
    """The one broken term asked for: `broken_term` checked, or "det_m" for drop_det_m."""
    if broken_term is not None and broken_term not in BROKEN_TERMS:
        raise ValueError(f"broken_term must be one of {tuple(BROKEN_TERMS)}, got {broken_term!r}")
    if drop_det_m:
        if broken_term not in (None, "det_m"):
            raise ValueError("drop_det_m and another broken_term: one broken term at a time")
        return "det_m"
    return broken_term


VARIANTS = (
    Variant(1, "full", True, True, True, True, True, "default", "gradient + divergence, T from constraints, adaptive dt"),
    Variant(2, "full-fixdt", True, True, True, False, True, "fixed-0.01", "as full, with the preprint's fixed dt = 0.01"),
    Variant(3, "nodiv", True, False, True, True, True, "default", "gradient drift only"),
    Variant(4, "nograd", False, True, True, True, True, "default", "divergence drift only"),
    Variant(5, "metropolis", False, False, True, False, True, "pilot", "preconditioned random-walk Metropolis"),
    Variant(6, "vardt-T1", True, False, False, True, True, "pilot-max", "MALA with T = 1, adaptive dt"),
    Variant(7, "metropolis-T1", False, False, False, False, True, "pilot", "random-walk Metropolis, T = 1"),
    Variant(8, "nomala-T1", True, False, False, True, False, "pilot-max-of:vardt-T1", "unadjusted Langevin, T = 1"),
    Variant(9, "nomala", True, True, True, True, False, "default", "unadjusted Langevin, full drift"),
)
VARIANT_NAMES = tuple(v.name for v in VARIANTS)
HASTINGS_VARIANTS = tuple(v.name for v in VARIANTS if v.hastings)


def get_variant(name) -> Variant:
    """A variant by name or number (1-9); a Variant is returned as it is."""
    if isinstance(name, Variant):
        return name
    for v in VARIANTS:
        if str(name) == v.name or str(name) == str(v.number):
            return v
    raise ValueError(f"unknown variant {name!r}; choose one of {', '.join(VARIANT_NAMES)}")


#: [decision] method.md 6, 8, 11 defaults.
DELTA_MAX = 0.5            # largest step per unit time (rad): eps = 1 / DELTA_MAX^2
KAPPA = 1.0                # drift moves at most KAPPA noise sigmas (whitened)
DT_MAX = 0.3               # dt_max of preconditioned variants
DT_FIXED_PREPRINT = 0.01   # variant 2
#: finite-difference steps per precision: (h, h2).  float64 from method.md 11
#: (G and grad ln I good to <= 7e-9 relative on every cell); float32 measured
#: by experiments/fd_steps.py (docs/stability.md): h = 3e-3 keeps G and grad
#: within 6.6e-4 and, with h2 = 1e-2, gives the most accurate float32
#: divergence term (0.18-4 % against float64; h2 = 3e-2 gives 0.08-21 %).
FD_STEPS = {"f64": (1e-5, 2e-4), "f32": (3e-3, 1e-2)}
#: where the float32 divergence term matches the float64 oracle at the default FD steps: the
#: grid cells and g = 1, r_a = 0.25; at g = 1e6, or r_a = 1e-3, it is biased by +110..+450 %
#: (tests/test_oracle.py F32_DIV_BROKEN, docs/stability.md "Float32 divergence term at the extremes")
F32_DIVERGENCE_MAX_G = 1e4
F32_DIVERGENCE_MIN_RA = 0.025


def f32_divergence_warning(variant, scene, precision: str) -> str | None:
    """A warning where a float32 run's divergence term is outside the range it was checked in."""
    v = get_variant(variant)
    if precision != "f32" or not v.div:
        return None
    if max(scene.g1, scene.g2) <= F32_DIVERGENCE_MAX_G and scene.ra >= F32_DIVERGENCE_MIN_RA:
        return None
    return (f"{v.name} in float32 at g = {max(scene.g1, scene.g2):g}, r_a = {scene.ra:g}: its divergence term "
            f"is checked only for g <= {F32_DIVERGENCE_MAX_G:g} and r_a >= {F32_DIVERGENCE_MIN_RA:g} and is "
            f"known to be wrong beyond (docs/stability.md); the chain follows another drift "
            f"({'still exact' if v.hastings else 'biased'}). Use precision f64 for this scene")


#: acceptance targets of the pilot: random-walk (0.234) and Langevin (0.574) optima
PILOT_TARGET_RW = 0.234
PILOT_TARGET_MALA = 0.574
