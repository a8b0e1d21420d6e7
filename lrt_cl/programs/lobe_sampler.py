"""The lobe sampler's host side (kernels/entry/reference.cl): independent paths drawn by importance
sampling with MIS -- v1 from a mixture of the uniform sphere and a polar-uniform density about
-e_x, omega2 from a one-sample mixture of the cos^g lobe and hole-point aiming -- with their
weights I/p, binned on the device; or their states and log-weights (the exact start)."""
from __future__ import annotations

import math

import numpy as np
import pyopencl.array as cla

from lrt_cl.core.build_switches import WIDTHS
from lrt_cl.core.errors import UsageError
from lrt_cl.core.precision import Precision, real_dtype
from lrt_cl.core.scene import Scene
from lrt_cl.opencl.devices import local_size_for
from lrt_cl.opencl.kernel_build import Launch, build_program, cell_buffer, kernel
from lrt_cl.opencl.probe import Program, width_for

#: Probability of the hole-aiming strategy for omega2 (MIS, balance heuristic).
DEFAULT_HOLE_FRACTION = 0.5


#: Probability of the polar-uniform strategy for v1.
DEFAULT_THETA_FRACTION = 0.8


#: Samples per kernel launch (device memory: 12 bytes each in float64).
LAUNCH_SIZE = 1 << 22


#: Batches are whole multiples of this many samples (the sampler's widest lanes).
SAMPLE_BLOCK = max(WIDTHS)


#: Samples per work-item of the device binning (one partial histogram each).
BIN_RUN = 1 << 12


def _check_fraction(name, x) -> float:
    x = float(x)
    if not 0.0 <= x < 1.0 or not math.isfinite(x):
        raise UsageError(f"{name} must lie in [0, 1), got {x}")
    return x


class ReferenceSampler:
    """The device sampler: weights and bins, or states and log-weights."""

    def __init__(self, queue, scene: Scene, precision: str = "f64",
                 hole_fraction: float = DEFAULT_HOLE_FRACTION, theta_fraction: float = DEFAULT_THETA_FRACTION,
                 lanes: int | None = None, local_size: int | None = None):
        precision = Precision.of(precision)
        self.queue, self.scene, self.precision = queue, scene, precision
        self.dtype = real_dtype(precision)
        self.hole_fraction = _check_fraction("hole_fraction", hole_fraction)
        self.theta_fraction = _check_fraction("theta_fraction", theta_fraction)
        self.acc_dtype = np.float64 if queue.device.double_fp_config else np.float32
        self._acc = {"LRT_ACC_DOUBLE": int(self.acc_dtype == np.float64)}
        # the sampler's work-items hold `lanes` samples (vector code where the device builds it
        # right: lrt_cl/opencl/probe.py), chosen and built on the first draw
        self._lanes = lanes
        self.local_size = local_size    # of every launch where it divides it (None: local_size_for)
        self._weights: Launch | None = None
        self._bin_sums: Launch | None = None
        self._cell = cell_buffer(queue, scene, precision)
        scalar = build_program(queue.context, scene, precision, "entry/reference.cl", {**self._acc, "LRT_WIDTH": 1})
        self._states_at = kernel(scalar, "reference_states_at")

    @property
    def lanes(self) -> int:
        """Samples per work-item of the weights kernel (the width probe's choice unless given)."""
        if self._lanes is None:
            self._lanes = width_for(self.queue.device, Program("reference", self.precision))
        return self._lanes

    def _wide(self):
        if self._weights is None:
            program = build_program(self.queue.context, self.scene, self.precision, "entry/reference.cl",
                                    {**self._acc, "LRT_WIDTH": self.lanes})
            self._weights = kernel(program, "reference_weights")
            self._bin_sums = kernel(program, "reference_bin_sums")
        return self._weights, self._bin_sums

    def _args(self, seed, offset):
        return (np.uint32(seed), np.uint64(offset), self.dtype(self.hole_fraction), self.dtype(self.theta_fraction))

    def _local(self, n: int):
        return local_size_for(self.queue.device, (n,), self.local_size)

    def _draw(self, seed: int, offset: int, n: int):
        if offset % self.lanes or n % self.lanes:
            raise UsageError(f"offset and n must be multiples of {self.lanes}, got {offset}, {n}")
        w = cla.empty(self.queue, n, self.dtype)
        b = cla.empty(self.queue, n, np.int32)
        blocks = n // self.lanes
        self._wide()[0](self.queue, (blocks,), self._local(blocks), self._cell, *self._args(seed, offset), w.data,
                        b.data)
        return w, b

    def weights(self, seed: int, offset: int, n: int):
        """Weights (float64) and bins of samples offset .. offset + n - 1, on the host."""
        w, b = self._draw(seed, offset, n)
        return w.get().astype(np.float64), b.get()

    def bin_sums(self, seed: int, offset: int, n: int):
        """The sums of the weights of samples offset .. offset + n - 1 by bin, and how
        many are valid, binned on the device (acc_dtype sums of BIN_RUN samples each,
        added in float64 here)."""
        w, b = self._draw(seed, offset, n)
        items = -(-n // BIN_RUN)
        partial = cla.empty(self.queue, items * self.scene.bins, self.acc_dtype)
        valid = cla.empty(self.queue, items, np.uint32)
        self._wide()[1](self.queue, (items,), self._local(items), w.data, b.data, np.int32(n), np.int32(BIN_RUN),
                        partial.data, valid.data)
        sums = partial.get().reshape(items, self.scene.bins).astype(np.float64).sum(axis=0)
        return sums, int(valid.get().astype(np.int64).sum())

    def states(self, seed: int, offset: int, n: int):
        """States and log-weights of samples offset .. offset + n - 1."""
        return self.states_at(seed, np.arange(offset, offset + n, dtype=np.uint64))

    def states_at(self, seed: int, index) -> tuple:
        """States and log-weights of the given sample indices."""
        index = np.ascontiguousarray(index, dtype=np.uint64)
        n = len(index)
        if n == 0:
            return np.zeros((0, 6)), np.zeros(0)
        d_index = cla.to_device(self.queue, index)
        s = cla.empty(self.queue, 6 * n, self.dtype)
        lw = cla.empty(self.queue, n, self.dtype)
        self._states_at(self.queue, (n,), self._local(n), self._cell, np.uint32(seed), d_index.data,
                        self.dtype(self.hole_fraction), self.dtype(self.theta_fraction), s.data, lw.data)
        return s.get().reshape(n, 6).astype(np.float64), lw.get().astype(np.float64)
