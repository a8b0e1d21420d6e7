"""The optical scene of method.md section 1, as validated data.

Units: the focal half-distance f.  Source S = (-2f, 0, 0), hole centre
A = (0, 0, 0), detector D = (2f, 0, 0).  Mirror E1 has foci S and A, mirror E2
has foci A and D; both are ellipsoids of revolution with semi-major axis a.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from lrt_cl.core.errors import SceneError, UsageError

#: [decision] semi-major axis of both mirrors; the preprint gives no dimensions.
DEFAULT_A = 1.5
#: The study grid of the preprint (its table has a typo in the last cell).
GRID_G = (100.0, 1.0e4)
GRID_RA = (0.25, 0.025)
#: [decision] histogram of the arrival angle alpha: 180 bins of 1 degree.
DEFAULT_BINS = 180
#: [decision] lobe tolerance delta_theta = LOBE_TOLERANCE_SIGMAS / sqrt(g).
LOBE_TOLERANCE_SIGMAS = 6.0




def _finite_number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SceneError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise SceneError(f"{name} must be finite, got {value}")
    return value


@dataclasses.dataclass(frozen=True)
class Scene:
    """Two confocal glossy ellipsoidal mirrors, a hole and a point detector.

    Parameters
    ----------
    g1, g2 : glossiness (Gaussian-lobe exponent) of E1 and E2, > 0.
    ra : hole radius, 0 < ra < the radius of E1's section by the plane x = 0.
    f : focal half-distance (the unit of length), > 0.
    a : semi-major axis of both mirrors, a > f.
    bins : number of equal bins of the arrival angle alpha in [0, 180] deg, >= 1.
    """

    g1: float = 100.0
    g2: float = 100.0
    ra: float = 0.25
    f: float = 1.0
    a: float = DEFAULT_A
    bins: int = DEFAULT_BINS

    def __post_init__(self):
        f = _finite_number("f", self.f)
        a = _finite_number("a", self.a)
        g1 = _finite_number("g1", self.g1)
        g2 = _finite_number("g2", self.g2)
        ra = _finite_number("ra", self.ra)
        if f <= 0:
            raise SceneError(f"f must be > 0, got {f}")
        if not a > f:
            raise SceneError(f"a must be > f = {f}, got {a}")
        for name, g in (("g1", g1), ("g2", g2)):
            if g <= 0:
                raise SceneError(f"{name} must be > 0, got {g}")
        if isinstance(self.bins, bool) or not isinstance(self.bins, (int, np.integer)):
            raise SceneError(f"bins must be an integer, got {self.bins!r}")
        if self.bins < 1:
            raise SceneError(f"bins must be >= 1, got {self.bins}")
        for name, v in (("f", f), ("a", a), ("g1", g1), ("g2", g2), ("ra", ra)):
            object.__setattr__(self, name, v)
        object.__setattr__(self, "bins", int(self.bins))
        limit = self.section_radius
        if not 0 < ra < limit:
            raise SceneError(f"ra must lie in (0, {limit:.6g}) (the radius of E1's section by x = 0), got {ra}")

    @classmethod
    def cell(cls, g: float, ra: float, **kw) -> Scene:
        """The scene of one grid cell: the same glossiness g on both mirrors."""
        return cls(g1=g, g2=g, ra=ra, **kw)

    @property
    def b(self) -> float:
        """Semi-minor axis sqrt(a^2 - f^2)."""
        return math.sqrt(self.a ** 2 - self.f ** 2)

    @property
    def section_radius(self) -> float:
        """Radius of either mirror's section by the diaphragm plane x = 0."""
        return self.b * math.sqrt(1.0 - (self.f / self.a) ** 2)

    @property
    def lobe_tolerances(self) -> tuple[float, float]:
        """delta_theta per mirror: the largest allowed lobe angle, 6/sqrt(g)."""
        return (LOBE_TOLERANCE_SIGMAS / math.sqrt(self.g1), LOBE_TOLERANCE_SIGMAS / math.sqrt(self.g2))

    @property
    def edges_deg(self) -> np.ndarray:
        return np.linspace(0.0, 180.0, self.bins + 1)

    @property
    def cos_edges(self) -> np.ndarray:
        """cos of the bin edges, decreasing from 1 to -1 (exact at both ends)."""
        c = np.cos(np.deg2rad(self.edges_deg))
        c[0], c[-1] = 1.0, -1.0
        return c

    @property
    def bin_solid_angles(self) -> np.ndarray:
        """Delta Omega_i = 2 pi (cos alpha_i - cos alpha_{i+1})."""
        c = self.cos_edges
        return 2.0 * np.pi * (c[:-1] - c[1:])

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def label(self) -> str:
        g = f"g={self.g1:g}" if self.g1 == self.g2 else f"g1={self.g1:g},g2={self.g2:g}"
        return f"{g}, ra={self.ra:g}"


def _scene_of(g, ra, scene) -> Scene:
    if scene is None:
        if g is None or ra is None:
            raise UsageError("give g and ra, or a Scene")
        return Scene.cell(g, ra)
    if g is not None or ra is not None:
        raise UsageError("give g and ra, or a Scene, not both")
    return scene
