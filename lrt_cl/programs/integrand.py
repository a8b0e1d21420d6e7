"""The arrival integrand on the device (kernels/entry/quadrature.cl): ln F at points of the hole, and
sums of F over rows of quadrature nodes, for the deterministic reference
(lrt_cl.references.quadrature)."""
from __future__ import annotations

import numpy as np
import pyopencl.array as cla

from lrt_cl.core.scene import Scene
from lrt_cl.opencl.devices import local_size_for
from lrt_cl.opencl.kernel_build import build_program, cell_buffer, kernel
from lrt_cl.opencl.probe import Program, width_for


def gauss_legendre_unit(n: int):
    """Nodes and weights of n-point Gauss-Legendre on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1.0) / 2.0, w / 2.0


class ArrivalIntegrand:
    """The kernels of quadrature.cl for one scene: ln F at points, and sums of F over
    the z nodes of (alpha node, theta node) rows.  Their work-items hold `lanes`
    points of one alpha node (the width probe's choice: lrt_cl/opencl/probe.py)."""

    def __init__(self, queue, scene: Scene, lanes: int | None = None, local_size: int | None = None):
        self.queue, self.scene = queue, scene
        self.local_size = local_size    # of every launch where it divides it (None: local_size_for)
        if lanes is None:
            lanes = width_for(queue.device, Program("quadrature", "f64"))
        self.lanes = lanes
        self._cell = cell_buffer(queue, scene, "f64")
        program = build_program(queue.context, scene, "f64", "entry/quadrature.cl", {"LRT_WIDTH": self.lanes})
        self._points = kernel(program, "arrival_log_integrand_at")
        self._nodes = kernel(program, "quadrature_nodes")
        self._row_sums = kernel(program, "quadrature_row_sums")

    def _padded(self, a: np.ndarray) -> np.ndarray:
        """The last axis padded to whole lanes with copies of its last element."""
        pad = -a.shape[-1] % self.lanes
        return np.concatenate([a, np.repeat(a[..., -1:], pad, axis=-1)], axis=-1) if pad else a

    def log_f(self, geometry: np.ndarray, yy, yz) -> np.ndarray:
        """ln F at the points (0, yy[k], yz[k]) of alpha node k (yy, yz: alpha nodes x points);
        -inf where a lobe cosine is <= 0."""
        yy, yz = np.broadcast_arrays(np.asarray(yy, np.float64), np.asarray(yz, np.float64))
        n_alpha, m = yy.shape
        if yy.size == 0:
            return np.zeros(yy.shape)
        yy, yz = self._padded(yy), self._padded(yz)
        q = self.queue
        d_geom, d_y, d_z = (cla.to_device(q, np.ascontiguousarray(v, dtype=np.float64)) for v in (geometry, yy, yz))
        out = cla.empty(q, yy.size, np.float64)
        blocks = yy.size // self.lanes
        self._points(q, (blocks,), local_size_for(q.device, (blocks,), self.local_size), self._cell, d_geom.data,
                     np.int32(yy.shape[1]), d_y.data, d_z.data, out.data)
        return out.get().reshape(yy.shape)[:, :m]

    def rows(self, geometry, theta, w_theta, z_breaks, n_z: int):
        """Per alpha node: the sum over theta nodes of w_theta r_a cos(theta) times the
        integral over z (both halves of the disc), and the nodes outside the lobes."""
        q = self.queue
        ra = self.scene.ra
        n_alpha, m = theta.shape
        theta = self._padded(theta)
        w_theta = np.where(np.arange(theta.shape[1]) < m, self._padded(w_theta), 0.0)   # the padding weighs 0
        n_theta = theta.shape[1]
        z_panels = z_breaks.shape[1] - 1
        gl_x, gl_w = gauss_legendre_unit(n_z)
        d_geom = cla.to_device(q, np.ascontiguousarray(geometry))
        d_y = cla.to_device(q, np.ascontiguousarray(ra * np.sin(theta)))
        d_z_max = cla.to_device(q, np.ascontiguousarray(ra * np.cos(theta)))
        d_z = cla.to_device(q, np.ascontiguousarray(z_breaks))
        d_x, d_w = cla.to_device(q, gl_x), cla.to_device(q, gl_w)
        blocks, per_row = n_alpha * n_theta // self.lanes, z_panels * n_z
        value = cla.empty(q, blocks * self.lanes * per_row, np.float64)
        outside = cla.empty(q, value.size, np.float64)
        self._nodes(q, (blocks, per_row), local_size_for(q.device, (blocks, per_row), self.local_size), self._cell,
                    d_geom.data, np.int32(n_theta), d_y.data, d_z_max.data, d_z.data, np.int32(z_panels), d_x.data,
                    d_w.data, np.int32(n_z), value.data, outside.data)
        sums = cla.empty(q, blocks * self.lanes, np.float64)
        row_outside = cla.empty(q, sums.size, np.float64)
        self._row_sums(q, (blocks,), local_size_for(q.device, (blocks,), self.local_size), value.data, outside.data,
                       np.int32(per_row), sums.data, row_outside.data)
        # both halves of the disc; the padding cut off before the sums (numpy's pairwise sums round
        # by the length, so the sums are the same at every width)
        rows = 2.0 * sums.get().reshape(n_alpha, n_theta)[:, :m]
        outside_nodes = int(row_outside.get().reshape(n_alpha, n_theta)[:, :m].sum())
        return np.sum(rows * w_theta[:, :m] * ra * np.cos(theta[:, :m]), axis=1), outside_nodes
