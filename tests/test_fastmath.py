"""The arithmetic log / log1p / expm1 / sincos of kernels/lib/fastmath.h against numpy."""
import numpy as np
import pyopencl as cl
import pyopencl.array as cla
import pytest

from lrt_cl.core.scene import Scene
from lrt_cl.opencl.kernel_build import scene_header
from lrt_cl.opencl.kernel_sources import kernel_dir

SRC = """
#include "lib/fastmath.h"
kernel void f(global const real_t *x, global const real_t *y, global real_t *lg, global real_t *l1p, global real_t *em1,
              global real_t *c, global real_t *s)
{
    size_t i = get_global_id(0);
    real_t v = x[i];
    lg[i] = fast_log(v);
    l1p[i] = fast_log1p(y[i]);
    em1[i] = fast_expm1(-v);
    real_t cc;
    s[i] = sincos_turn(v - floor(v), &cc);
    c[i] = cc;
}
"""


@pytest.mark.parametrize("precision, dtype, rtol", [("f64", np.float64, 4e-16), ("f32", np.float32, 4e-7)])
def test_fastmath_against_numpy(queue, precision, dtype, rtol):
    rng = np.random.default_rng(5)
    x = np.concatenate([np.exp(rng.uniform(-40, 40, 20000)), rng.uniform(0.5, 1.5, 20000),
                        1 + np.exp(rng.uniform(-30, -1, 20000)) * rng.choice([-1, 1], 20000)]).astype(dtype)
    prg = cl.Program(queue.context, scene_header(Scene(), precision) + SRC).build(
        options=["-I", kernel_dir()])
    y = (np.exp(rng.uniform(-60, np.log(0.25), x.size)) * rng.choice([-1, 1], x.size)).astype(dtype)
    d, dy = cla.to_device(queue, x), cla.to_device(queue, y)
    outs = [cla.empty_like(d) for _ in range(5)]
    prg.f(queue, x.shape, None, d.data, dy.data, *[o.data for o in outs])
    lg, l1p, em1, c, s = (o.get().astype(np.float64) for o in outs)
    xd = x.astype(np.float64)
    # absolute error in ln x relative to max(1, |ln x|)
    assert np.max(np.abs(lg - np.log(xd)) / np.maximum(1, np.abs(np.log(xd)))) < 8 * rtol
    ref = np.log1p(y.astype(np.float64))
    assert np.max(np.abs(l1p - ref) / np.abs(ref)) < 8 * rtol   # relative: tiny arguments keep full accuracy
    ref = np.expm1(-xd)
    m = xd < 50
    assert np.max(np.abs(em1[m] - ref[m]) / np.abs(ref[m])) < 8 * rtol
    t = xd - np.floor(xd)
    assert np.max(np.abs(c - np.cos(2 * np.pi * t))) < 8 * rtol
    assert np.max(np.abs(s - np.sin(2 * np.pi * t))) < 8 * rtol


LOG1P_SRC = """
#include "lib/fastmath.h"
kernel void f(global const scalar_t *y, global scalar_t *out)
{
    size_t i = get_global_id(0);
    LANES_REAL(i, out) = fast_log1p(LANES_REAL(i, y));
}
"""


def scalar_and_lanes(queue, precision, src, x) -> list:
    """The outputs of kernel f(x, out) of `src` built as scalar code and as 16-lane code."""
    out = []
    for width in (1, 16):
        header = scene_header(Scene(), precision, {"LRT_WIDTH": width})
        prg = cl.Program(queue.context, header + src).build(options=["-I", kernel_dir()])
        d, o = cla.to_device(queue, x), cla.empty(queue, x.size, x.dtype)
        prg.f(queue, (x.size // width,), None, d.data, o.data)
        out.append(o.get())
    return out


@pytest.mark.parametrize("precision, dtype", [("f64", np.float64), ("f32", np.float32)])
def test_vector_log1p_is_the_scalar_log1p(queue, precision, dtype):
    """fast_log1p of width-16 code (one division for both of its forms) gives the
    values of the scalar form, over both forms' ranges and the special values."""
    rng = np.random.default_rng(8)
    y = np.concatenate([np.exp(rng.uniform(-60, 40, 30000)) * rng.choice([-1, 1], 30000) - 1,
                        rng.uniform(-0.99, 3, 30000), np.exp(rng.uniform(-60, -1, 30000)) * rng.choice([-1, 1], 30000),
                        [0.0, -0.0, -1.0, -2.0, np.inf, -np.inf, np.nan, -0.2928932188134524, 0.41421356237309515]])
    y = np.resize(y, -(-y.size // 16) * 16).astype(dtype)
    out = scalar_and_lanes(queue, precision, LOG1P_SRC, y)
    np.testing.assert_array_equal(out[1], out[0])      # NaN where NaN; +0 and -0 compare equal
    with np.errstate(invalid="ignore", divide="ignore"):
        ref = np.log1p(y.astype(np.float64))
    fin = np.isfinite(ref)
    assert np.array_equal(np.isnan(out[1]), np.isnan(ref)) and (out[1][~fin & ~np.isnan(ref)] == ref[~fin & ~np.isnan(ref)]).all()
    assert np.max(np.abs(out[1][fin] - ref[fin]) / np.maximum(np.abs(ref[fin]), 1e-300)) < (3e-15 if precision == "f64" else 2e-6)


LANES_SRC = """
#include "lib/rng.h"
#include "model/scene.h"
kernel void f(uint n, global const scalar_t *t, global const scalar_t *c, global scalar_t *cs, global scalar_t *sn,
              global int *bin, global scalar_t *u)
{
    size_t i = get_global_id(0);
    real_t cc;
    LANES_REAL(i, sn) = sincos_turn(LANES_REAL(i, t), &cc);
    LANES_REAL(i, cs) = cc;
    LANES_INDEX(i, bin) = alpha_bin(LANES_REAL(i, c));
    /* one step per block of 16 chains, in both widths; the step's high word set */
    ulong step = (ulong)(i * LRT_WIDTH / 16) * 977u + ((ulong)3 << 32);
    real_t u0, u1;
    rng_uniform2(12345u, STREAM_CHAIN, i, step, 5, &u0, &u1);
    LANES_REAL(i, u) = u0;
    LANES_REAL(i, u + n) = u1;
}
"""


@pytest.mark.parametrize("precision, dtype", [("f64", np.float64), ("f32", np.float32)])
@pytest.mark.parametrize("bins", [180, 7, 200000])
def test_vector_forms_are_the_scalar_forms(queue, precision, dtype, bins):
    """The width-16 forms of the walk kernel's helpers (kernels/entry/walk.cl) give the
    scalar forms' bits: sincos_turn, the Philox uniforms on uint vectors, and
    alpha_bin -- the estimate-and-fix-up bin (and the per-lane search beyond
    1e5 bins) against the binary search, at every edge, next to it, at +-1 and
    beyond, and at NaN."""
    rng = np.random.default_rng(11)
    edges = Scene(bins=bins).cos_edges.astype(dtype)
    near = np.concatenate([edges, np.nextafter(edges, dtype(2)), np.nextafter(edges, dtype(-2))])
    c = np.concatenate([rng.uniform(-1, 1, 20000), np.cos(rng.uniform(0, np.pi, 20000)),
                        rng.choice(near, 20000), near[:30000],
                        [1.0, -1.0, 0.0, -0.0, 1.0000001, -1.0000001, np.nan, np.inf, -np.inf]]).astype(dtype)
    n = -(-c.size // 16) * 16
    c = np.resize(c, n)
    t = np.concatenate([rng.uniform(0, 1, n - 8), [0.0, 0.25, 0.5, 0.75, 0.125, 0.999999, 1e-300, 0.5 - 1e-9]])
    t = t.astype(dtype)
    out = []
    for width in (1, 16):
        header = scene_header(Scene(bins=bins), precision, {"LRT_WIDTH": width})
        prg = cl.Program(queue.context, header + LANES_SRC).build(options=["-I", kernel_dir()])
        dt_, dc = cla.to_device(queue, t), cla.to_device(queue, c)
        cs, sn, u = cla.empty(queue, n, dtype), cla.empty(queue, n, dtype), cla.empty(queue, 2 * n, dtype)
        b = cla.empty(queue, n, np.int32)
        prg.f(queue, (n // width,), None, np.uint32(n), dt_.data, dc.data, cs.data, sn.data, b.data, u.data)
        out.append([a.get() for a in (cs, sn, b, u)])
    for scalar, vector in zip(*out):
        np.testing.assert_array_equal(vector, scalar)
    bins_found = out[0][2]
    assert bins_found.min() == 0 and bins_found.max() == bins - 1
    assert 0 < out[0][3].min() and out[0][3].max() < 1 and len(np.unique(out[0][3])) > 1.9 * n


EXP_SRC = """
#include "lib/fastmath.h"
kernel void f(global const scalar_t *x, global scalar_t *out)
{
    size_t i = get_global_id(0);
    LANES_REAL(i, out) = fast_exp(LANES_REAL(i, x));
}
"""


@pytest.mark.parametrize("precision, dtype, rtol, lo, hi", [("f64", np.float64, 2.3e-16, -708.0, 709.0),
                                                            ("f32", np.float32, 1.2e-7, -87.0, 88.0)])
def test_fast_exp_against_numpy(queue, precision, dtype, rtol, lo, hi):
    """fast_exp within 2 ulp of numpy's exp over the normal range, in scalar and 16-lane code
    (the same values), and exp's limits: 0 far below, inf far above, NaN for NaN."""
    rng = np.random.default_rng(9)
    x = np.concatenate([rng.uniform(lo, hi, 40000), rng.uniform(-1, 1, 20000), np.zeros(1),
                        [-1e4, -np.inf, 1e4, np.inf, np.nan, lo, hi]])
    x = np.resize(x, -(-x.size // 16) * 16).astype(dtype)
    out = scalar_and_lanes(queue, precision, EXP_SRC, x)
    np.testing.assert_array_equal(out[1], out[0])
    got = out[0].astype(np.float64)
    with np.errstate(over="ignore"):
        ref = np.exp(x.astype(np.float64))
    normal = np.isfinite(x) & (x >= lo) & (x <= hi)
    assert np.max(np.abs(got[normal] - ref[normal]) / ref[normal]) < 2 * rtol * (1 + (precision == "f32"))
    special = ~normal
    np.testing.assert_array_equal(got[special & (x < lo)], 0.0)
    assert np.all(np.isinf(got[special & (x > hi)])) and np.all(np.isnan(got[np.isnan(x)]))
