"""The parameters of a step (method.md 6-11) as one frozen value, and their defaults.

`StepParams` is what every step kernel takes: the finite-difference steps h (of G and
grad ln I), h_div and h2 (of the divergence term's Jacobians and of their difference), the
regularisation eps = 1 / Delta_max^2, the fixed dt (fixed-dt variants), dt_max and kappa
(adaptive ones).  `STEP_PARAM_FIELDS` is the kernels' argument order: the build header's
STEP_PARAM_ARGS and step_params_t are generated from it (kernel_build.scene_header)."""
from __future__ import annotations

import dataclasses

import numpy as np

from lrt_cl.core.checks import positive
from lrt_cl.core.precision import Precision

#: [decision] method.md 6, 8, 11 defaults.
DELTA_MAX = 0.5            # largest step per unit time (rad): eps = 1 / DELTA_MAX^2
KAPPA = 1.0                # drift moves at most KAPPA noise sigmas (whitened)
DT_MAX = 0.3               # dt_max of preconditioned variants
DT_FIXED_PREPRINT = 0.01   # variant 2
#: finite-difference steps of the points evaluated in each precision: h of G and grad ln I,
#: (h_div, h2) of the divergence term.  float64 from method.md 11 (G and grad ln I good to
#: <= 7e-9 relative on every cell).  float32 measured (docs/stability.md, "Finite-difference
#: steps"): h = 1e-3 gives G within 2.1e-4 relative (99th percentile) on every cell of the
#: grid and the extremes, and its stencil reaches a third as far as 3e-3 did towards the edges
#: of path space; (3e-3, 1e-2) gave the all-float32 divergence term its best accuracy (0.18-4 %
#: against float64 on the grid).  A step's divergence term takes the steps of DIV_PRECISION.
FD_STEPS = {"f64": dict(h=1e-5, h_div=1e-5, h2=2e-4), "f32": dict(h=1e-3, h_div=3e-3, h2=1e-2)}
#: [decision] the precision of the divergence term's stencil paths, in every precision of the
#: step: in float32 the term is biased by up to +450 % at the extremes, and by 1-23 % from its
#: steps on the grid (docs/stability.md, "Float32 divergence term"); variants.StepBuild
#: div_precision="f32" is the all-float32 step, for comparison and for devices without float64
DIV_PRECISION = "f64"

#: the step parameters of the kernels, in their argument order (kappa2 = kappa^2)
STEP_PARAM_FIELDS = ("h", "h_div", "h2", "reg", "dt_fixed", "dt_max", "kappa2")


@dataclasses.dataclass(frozen=True)
class StepParams:
    """h: the finite-difference step of the chart derivatives G and grad ln I; h_div, h2: those
    of the divergence term (the Jacobians at +-h2 e_k, with step h_div, and their difference);
    reg: the metric's regularisation eps = 1 / Delta_max^2; dt_fixed: the time step of the
    fixed-dt variants; dt_max, kappa: the bound and scale of the adaptive step (method.md 8)."""
    h: float
    h_div: float
    h2: float
    reg: float
    dt_fixed: float
    dt_max: float
    kappa: float

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, positive(f.name, getattr(self, f.name)))

    @classmethod
    def defaults(cls, scene, precision: str, delta_max: float = DELTA_MAX, *, div_precision: str = DIV_PRECISION,
                 h: float | None = None, h_div: float | None = None, h2: float | None = None,
                 dt_fixed: float = DT_FIXED_PREPRINT, dt_max: float = DT_MAX, kappa: float = KAPPA) -> StepParams:
        """The method's defaults for `scene` in `precision`, the divergence term's stencil paths
        in `div_precision` (variants.StepBuild.div_precision): the FD steps of the precision each
        set of points is evaluated in (FD_STEPS), unless given (the scene decides nothing yet),
        dt_fixed and dt_max before any pilot."""
        Precision.of(precision)
        Precision.of(div_precision)
        div = FD_STEPS[div_precision]
        return cls(h=FD_STEPS[precision]["h"] if h is None else h,
                   h_div=div["h_div"] if h_div is None else h_div, h2=div["h2"] if h2 is None else h2,
                   reg=1.0 / positive("delta_max", delta_max) ** 2, dt_fixed=dt_fixed, dt_max=dt_max, kappa=kappa)

    def with_time_steps(self, dt_fixed: float | None = None, dt_max: float | None = None) -> StepParams:
        """These parameters with the time steps a pilot (or the user) set."""
        return dataclasses.replace(self, dt_fixed=self.dt_fixed if dt_fixed is None else dt_fixed,
                                   dt_max=self.dt_max if dt_max is None else dt_max)

    def kernel_args(self, dtype) -> tuple:
        """The kernels' arguments (STEP_PARAM_FIELDS) in the build's real type: kappa^2 is
        formed in float64 and then rounded, once."""
        values = dict(h=self.h, h_div=self.h_div, h2=self.h2, reg=self.reg, dt_fixed=self.dt_fixed,
                      dt_max=self.dt_max, kappa2=self.kappa ** 2)
        return tuple(np.dtype(dtype).type(values[f]) for f in STEP_PARAM_FIELDS)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> StepParams:
        """Also a record from before h_div, whose divergence term took h."""
        return cls(**{f.name: d[f.name] if f.name != "h_div" else d.get("h_div", d["h"])
                      for f in dataclasses.fields(cls)})
