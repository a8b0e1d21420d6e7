"""The 4x4 symmetric positive-definite algebra of kernels/lib/linalg4.h against
numpy: the Cholesky factor, its refusal of matrices that are not positive
definite, and its solve (the preconditioner and the divergence term's
columns of M^-1)."""
import numpy as np
import pyopencl as cl
import pyopencl.array as cla
import pytest

from lrt_cl.core.scene import Scene
from lrt_cl.opencl.kernel_build import scene_header
from lrt_cl.opencl.kernel_sources import kernel_dir

SRC = """
#include "lib/linalg4.h"
kernel void f(global const real_t *m, global real_t *chol_col, global int *ok_chol)
{
    size_t i = get_global_id(0);
    real_t M[10], L[10], inv[4];
    for (int k = 0; k < 10; ++k) M[k] = m[10 * i + k];
    ok_chol[i] = cholesky4(M, L, inv);
    for (int k = 0; k < 4; ++k) {
        real_t e[4] = {0, 0, 0, 0}, x[4];
        e[k] = 1;
        solve_spd4(L, inv, e, x);
        for (int j = 0; j < 4; ++j) chol_col[16 * i + 4 * k + j] = x[j];
    }
}
"""


@pytest.mark.parametrize("precision, dtype, rtol", [("f64", np.float64, 1e-9), ("f32", np.float32, 2e-2)])
def test_cholesky_solve_agrees_with_numpy(queue, precision, dtype, rtol):
    rng = np.random.default_rng(4)
    n = 4000
    a = rng.normal(size=(n, 4, 4)) * np.exp(rng.uniform(-3, 3, (n, 1, 4)))   # column scales 1e-1.3 .. 1e1.3
    m = a @ a.transpose(0, 2, 1) + 4.0 * np.eye(4)          # + reg I, as the metric
    m[-100:] -= 2 * np.linalg.eigvalsh(m[-100:])[:, -1:, None] * np.eye(4)   # indefinite: refused
    tri = np.array([[i, j] for i in range(4) for j in range(i + 1)])
    packed = m[:, tri[:, 0], tri[:, 1]].astype(dtype)
    prg = cl.Program(queue.context, scene_header(Scene(), precision) + SRC).build(options=["-I", kernel_dir()])
    d = cla.to_device(queue, packed.ravel())
    chol, ok = cla.empty(queue, 16 * n, dtype), cla.empty(queue, n, np.int32)
    prg.f(queue, (n,), None, d.data, chol.data, ok.data)
    chol = chol.get().reshape(n, 4, 4).astype(np.float64)   # [i, k] = column k of M^-1
    ok = ok.get().astype(bool)
    assert ok[:-100].all() and not ok[-100:].any()
    ref = np.linalg.inv(m[:-100]).transpose(0, 2, 1)
    scale = np.abs(ref).max(axis=(1, 2), keepdims=True)
    assert (np.abs(chol[:-100] - ref) / scale).max() < rtol
