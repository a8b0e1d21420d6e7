"""The path kernel (kernels/model/path.h) against the independent numpy twin (tests/twin.py)."""
import numpy as np
import pytest
from twin import random_states, twin_eval

from lrt_cl.core.scene import Scene
from lrt_cl.programs.paths import evaluate_paths

CELLS = [(100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025)]
#: float32 agreement, measured on 1e5 states (max over the grid): |d ln I| / max(1, |ln I|)
#: <= 4e-5 and constraints <= 1.1e-5 absolute; the tolerances leave a factor ~10.
F32_TOL_LOG_I = 5e-4
F32_TOL_CONSTRAINTS = 2e-4


@pytest.mark.parametrize("g, ra", CELLS)
def test_kernel_matches_twin_f64(queue, g, ra):
    rng = np.random.default_rng(int(g + 1000 * ra))
    states = random_states(rng, 100_000, spread=min(6 / np.sqrt(g), 2 * ra))
    k = evaluate_paths(queue, Scene.cell(g, ra), states, "f64")
    t = twin_eval(states, g, g, ra)
    assert 0.05 < t["valid"].mean() < 0.95, "the sample must hold valid and invalid states"
    np.testing.assert_array_equal(k["valid"], t["valid"])
    v = t["valid"]
    rel = np.abs(k["log_i"][v] - t["log_i"][v]) / np.maximum(1.0, np.abs(t["log_i"][v]))
    assert rel.max() < 1e-9
    crel = np.abs(k["constraints"][v] - t["constraints"][v]) / np.maximum(1.0, np.abs(t["constraints"][v]))
    assert crel.max() < 1e-9
    assert np.abs(k["cos_alpha"][v] - t["cos_alpha"][v]).max() < 1e-12
    edges = Scene.cell(g, ra).cos_edges
    expect_bin = np.searchsorted(-edges, -t["cos_alpha"][v], side="left") - 1
    expect_bin = np.clip(expect_bin, 0, len(edges) - 2)
    assert np.mean(k["bin"][v] == expect_bin) > 0.9999


@pytest.mark.parametrize("g, ra", CELLS)
def test_kernel_matches_twin_f32(queue, g, ra):
    rng = np.random.default_rng(7 + int(g))
    states = random_states(rng, 100_000, spread=min(6 / np.sqrt(g), 2 * ra))
    k = evaluate_paths(queue, Scene.cell(g, ra), states.astype(np.float32), "f32")
    t = twin_eval(states.astype(np.float32).astype(np.float64), g, g, ra)
    both = k["valid"] & t["valid"]
    # validity may differ only for states within float32 rounding of an edge
    assert np.mean(k["valid"] != t["valid"]) < 1e-3
    rel = np.abs(k["log_i"][both] - t["log_i"][both]) / np.maximum(1.0, np.abs(t["log_i"][both]))
    assert rel.max() < F32_TOL_LOG_I
    assert np.abs(k["constraints"][both] - t["constraints"][both]).max() < F32_TOL_CONSTRAINTS


def test_focal_property(rng):
    """Any ray from S reflects off E1 through A: the mirror reflection of v1 is (A - x1)/|A - x1|."""
    states = random_states(rng, 20000)
    t = twin_eval(states, 100, 100, 0.25)
    s1_focal = -t["x1"] / np.linalg.norm(t["x1"], axis=1, keepdims=True)
    assert np.abs(t["s1"] - s1_focal).max() < 1e-12


@pytest.mark.parametrize("g, ra", [(100.0, 0.25), (1e6, 1e-3)])
def test_kernel_mirror_paths_are_specular_at_both_mirrors(queue, rng, g, ra):
    """The focal properties on the kernel's own path evaluation: with w = (1, 0, 0) segment 2
    leaves E1 along the kernel's s1 and must pass through the hole's centre A (E1's focus),
    reflect off E2 exactly towards D (E2's other focus) and make both reflections mirror-like.
    Predicted here in closed form from v1 alone: x1 = S + t1 v1 at E1's focal distance
    t1 = b^2 / (a - f v1.x), omega2 = (A - x1) / |x1|, x2 = A + r omega2 at E2's focal distance
    r = b^2 / (a - f omega2.x), omega3 = (D - x2) / |D - x2|; then every constraint is 0 (w_perp,
    the hole offset, omega3 - s2), cos alpha = omega3.x and ln I_sm = -2 ln |D - x2| (both lobe
    cosines 1, cos gamma = cos sigma at both mirrors)."""
    sc = Scene.cell(g, ra)
    a, f, b2 = sc.a, sc.f, sc.b ** 2
    v1 = _unit(rng.normal(size=(20000, 3)) * [0.5, 1, 1] + [1.0, 0, 0])
    S, D = np.array([-2 * f, 0, 0]), np.array([2 * f, 0, 0])
    x1 = S + (b2 / (a - f * v1[:, 0]))[:, None] * v1
    om2 = _unit(-x1)
    x2 = (b2 / (a - f * om2[:, 0]))[:, None] * om2
    to_d = D - x2
    r3 = np.linalg.norm(to_d, axis=1)
    expect_valid = x1[:, 0] <= 0
    assert 0.2 < expect_valid.mean() < 0.95      # both sides of E1's cut x = 0
    k = evaluate_paths(queue, sc, np.concatenate([v1, np.tile([1.0, 0, 0], (len(v1), 1))], 1), "f64")
    np.testing.assert_array_equal(k["valid"], expect_valid)
    v = expect_valid
    # scaled constraints: |c| ~ 1e-16 x (1 / tolerance: up to 1e3 here) x the path's condition
    assert np.abs(k["constraints"][v]).max() < 1e-9
    assert np.abs(k["cos_alpha"][v] - to_d[v, 0] / r3[v]).max() < 1e-12
    assert np.abs(k["log_i"][v] + 2 * np.log(r3[v])).max() < 1e-10


def _unit(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _w_for(t, om2):
    """State w that gives segment-2 direction om2 in the frame of s1 (twin's frame)."""
    return np.stack([np.sum(om2 * t["s1"], 1), np.sum(om2 * t["p"], 1), np.sum(om2 * t["q"], 1)], axis=1)


def test_validity_at_hole_rim(queue, rng):
    g, ra = 100.0, 0.25
    n = 4000
    v1 = _unit(rng.normal(size=(n, 3)) * [0.3, 1, 1] - [1, 0, 0])
    base = twin_eval(np.concatenate([v1, np.tile([1.0, 0, 0], (n, 1))], 1), g, g, ra)
    keep = base["x1"][:, 0] < -0.05
    v1, x1 = v1[keep], base["x1"][keep]
    phi = rng.uniform(0, 2 * np.pi, len(v1))
    rim = np.stack([np.zeros_like(phi), np.cos(phi), np.sin(phi)], 1)
    for scale, inside in ((1 - 1e-9, True), (1 + 1e-9, False)):
        om2 = _unit(ra * scale * rim - x1)
        tb = twin_eval(np.concatenate([v1, np.tile([1.0, 0, 0], (len(v1), 1))], 1), g, g, ra)
        states = np.concatenate([v1, _w_for(tb, om2)], 1)
        t = twin_eval(states, g, g, ra)
        k = evaluate_paths(queue, Scene.cell(g, ra), states, "f64")
        np.testing.assert_array_equal(k["valid"], t["valid"])
        rho = np.hypot(t["xa"][:, 1], t["xa"][:, 2])
        assert np.all((rho <= ra) == inside)
        assert np.all(np.isfinite(k["log_i"]))
        if inside:
            assert k["valid"].mean() > 0.5     # most rim paths pass the other tests
        else:
            assert not k["valid"].any()


def test_validity_at_cut_and_grazing(queue, rng):
    """States straddling x1_x = 0 (the E1 cut) and cos(gamma1) = 0 (grazing exit
    from E1): kernel and twin agree, nothing beyond the cut is valid, and ln I
    stays finite."""
    sc = Scene.cell(100.0, 0.8)   # a big hole, so that the cut is nearly reachable
    rs = sc.section_radius
    S = np.array([-2.0, 0, 0])
    n = 2000
    phi = rng.uniform(0, 2 * np.pi, n)
    out = []
    for dx in (-1e-7, 1e-7):
        x = dx
        r = sc.b * np.sqrt(1 - ((x + 1) / 1.5) ** 2)
        p1 = np.stack([np.full(n, x), r * np.cos(phi), r * np.sin(phi)], 1)
        v1 = _unit(p1 - S)
        w = _unit(np.concatenate([np.ones((n, 1)), 0.3 * rng.normal(size=(n, 2))], 1))
        st = np.concatenate([v1, w], 1)
        t = twin_eval(st, sc.g1, sc.g2, sc.ra)
        k = evaluate_paths(queue, sc, st, "f64")
        np.testing.assert_array_equal(k["valid"], t["valid"])
        exists = t["om2"][:, 0] > 0.05     # segment 2 reaches the diaphragm plane
        assert np.all(np.isfinite(k["log_i"][exists]))
        if dx > 0:
            assert not k["valid"].any()
        out.append(t)
    assert abs(rs - sc.b * np.sqrt(1 - 1 / 2.25)) < 1e-15
    # grazing exit: omega2 = tangent +- 1e-9 normal at x1
    v1 = _unit(rng.normal(size=(n, 3)) - [1.5, 0, 0])
    t0 = twin_eval(np.concatenate([v1, np.tile([1.0, 0, 0], (n, 1))], 1), 100, 100, 0.25)
    tang = _unit(np.cross(t0["n1"], rng.normal(size=(n, 3))))
    for sgn in (-1, 1):
        om2 = _unit(tang + sgn * 1e-9 * t0["n1"])
        st = np.concatenate([v1, _w_for(t0, om2)], 1)
        t = twin_eval(st, 100, 100, 0.25)
        k = evaluate_paths(queue, Scene.cell(100, 0.25), st, "f64")
        np.testing.assert_array_equal(k["valid"], t["valid"])
        assert np.all(np.sign(t["cg1"]) == sgn)
        if sgn < 0:
            assert not k["valid"].any()


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_the_cell_argument_has_the_bits_the_compiler_gave_the_same_constants(queue, precision):
    """kernel_build.cell_values forms each field of the cell as the compiler folded the same
    expression of literals when the cell was compiled in (float32 builds take
    -cl-single-precision-constant): a kernel computes those expressions, and every field
    matches bit for bit, at cells where the reciprocals round differently."""
    import math

    import pyopencl as cl
    import pyopencl.array as cla

    from lrt_cl.core.precision import real_dtype
    from lrt_cl.opencl.kernel_build import CELL_FIELDS, cell_values
    scenes = [Scene.cell(100.0, 0.25), Scene.cell(1e4, 0.025), Scene.cell(1.0, 1e-3), Scene.cell(1e6, 0.25),
              Scene(g1=30.0, g2=3e3, ra=0.3), Scene.cell(7.0, 0.123456789)]
    real = "double" if precision == "f64" else "float"
    lines = []
    for k, sc in enumerate(scenes):
        d1, d2 = (repr(x) for x in sc.lobe_tolerances)
        g1, g2, ra = (repr(float(x)) for x in (sc.g1, sc.g2, sc.ra))
        norm = repr(math.log((sc.g1 + 1.0) / (2.0 * math.pi)))
        exprs = dict(g1=g1, g2=g2, ra=ra, inv_ra=f"1.0 / {ra}", lobe_tol1=d1, lobe_tol2=d2,
                     inv_lobe_tol1=f"1.0 / {d1}", inv_lobe_tol2=f"1.0 / {d2}", log_lobe_norm1=norm)
        assert set(exprs) == set(CELL_FIELDS)
        lines += [f"out[{k * len(CELL_FIELDS) + j}] = ({real})({exprs[f]});" for j, f in enumerate(CELL_FIELDS)]
    src = ("#pragma OPENCL EXTENSION cl_khr_fp64 : enable\n" if precision == "f64" else "") + \
        f"kernel void k(global {real} *out) {{\n" + "\n".join(lines) + "\n}\n"
    options = ["-cl-single-precision-constant"] if precision == "f32" else []
    prg = cl.Program(queue.context, src).build(options=options)
    out = cla.empty(queue, len(scenes) * len(CELL_FIELDS), real_dtype(precision))
    cl.Kernel(prg, "k")(queue, (1,), (1,), out.data)
    compiled = out.get().reshape(len(scenes), len(CELL_FIELDS))
    for k, sc in enumerate(scenes):
        host = cell_values(sc, precision)
        assert host.tobytes() == compiled[k].tobytes(), (sc, host, compiled[k])
