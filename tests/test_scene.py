import math

import numpy as np
import pytest

from lrt_cl.core.errors import SceneError
from lrt_cl.core.scene import Scene


def test_defaults_and_derived():
    s = Scene.cell(100, 0.25)
    assert s.b == pytest.approx(math.sqrt(1.25))
    assert s.section_radius == pytest.approx(math.sqrt(1.25) * math.sqrt(1 - 1 / 2.25))
    assert s.bin_solid_angles.sum() == pytest.approx(4 * math.pi)
    assert s.cos_edges[0] == 1.0 and s.cos_edges[-1] == -1.0
    assert np.all(np.diff(s.cos_edges) < 0)
    assert s.lobe_tolerances == (pytest.approx(0.6), pytest.approx(0.6))


@pytest.mark.parametrize("kw, field", [
    (dict(a=1.0), "a"), (dict(a=0.5), "a"), (dict(g1=0), "g1"), (dict(g2=-1), "g2"),
    (dict(ra=0), "ra"), (dict(ra=0.84), "ra"), (dict(ra=float("nan")), "ra"), (dict(f=0), "f"),
    (dict(g1=float("inf")), "g1"), (dict(bins=0), "bins"), (dict(bins=2.5), "bins"), (dict(ra="x"), "ra"),
    (dict(g1=True), "g1"),
])
def test_invalid_values_name_the_field(kw, field):
    with pytest.raises(SceneError, match=field):
        Scene(**kw)


def test_upper_hole_limit_is_the_section_radius():
    s = Scene()
    Scene(ra=0.999 * s.section_radius)
    with pytest.raises(SceneError, match="section"):
        Scene(ra=s.section_radius)
