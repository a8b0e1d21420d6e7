"""What the chains compute at given states, for the tests and experiments: the caches that
init_chains fills (the preconditioner, the drift, the time step), the chart's derivatives, and
the proposal's density and Hastings ratio (kernels/entry/probes.cl).  The ensemble does not move."""
from __future__ import annotations

import numpy as np
import pyopencl.array as cla

from lrt_cl.core.buffers import N_FIELDS, STATE, constraint_count, ensemble_buffers, pair_fields
from lrt_cl.core.errors import UsageError
from lrt_cl.opencl.devices import local_size_for
from lrt_cl.opencl.kernel_build import build_program, typed_kernel


class ChainProbes:
    """The probes of one ensemble's step program (its variant, precision and build switches)."""

    def __init__(self, ens):
        self.ens = ens
        self._probes: dict = {}

    def cached_states(self, states) -> tuple:
        """The caches init_chains fills for states (m x 6, normalised as set_states does) in
        buffers of their own: (state buffer of m chains, stencil differences, ok flags)."""
        states = np.asarray(states, dtype=np.float64)
        m = len(states)
        b = ensemble_buffers(m, 1, 1, self.ens.dtype, stencil=self.ens.stencil_fields)
        state, bins, stats, sten = (cla.empty(self.ens.queue, *b[k]) for k in ("state", "bins", "stats", "sten"))
        return state, sten, self.ens._fill_caches(states, state, bins, stats, sten)

    def preconditioners(self, states) -> dict:
        """The cached quantities of states (m x 6) as init_chains computes them (float64 copies):
        log_i, L (m x 10, packed by rows), b (m x 4), dt, grad_w = |L^T b_grad|, div_w =
        |L^T b_div|, and ok (a valid path with a finite preconditioner)."""
        state, _, ok = self.cached_states(states)
        s = state.get().reshape(N_FIELDS, len(ok)).astype(np.float64)
        f = STATE
        return dict(log_i=s[f["LOGI"]], L=s[f["L"]:f["L"] + 10].T, b=s[f["B"]:f["B"] + 4].T, dt=s[f["DT"]],
                    grad_w=s[f["GRAD_W"]], div_w=s[f["DIV_W"]], ok=ok == 1)

    def chart_derivatives(self, states) -> dict:
        """The central differences at u = 0 of each state's chart that its preconditioner is
        built from (init_chains' stencil, kernels/chain/stencil.h): G (m x N_CONSTRAINTS x 4), the
        constraint Jacobian, and grad (m x 4), of ln I_sm -- each difference divided by 2h in the
        working precision, as the kernels divide it."""
        if not self.ens.stencil_fields:
            raise UsageError(f"variant {self.ens.variant.name} has no chart stencil")
        _, sten, ok = self.cached_states(states)
        m, nc = len(ok), constraint_count(self.ens.build.scalar_constraints)
        d = sten.get().reshape(-1, pair_fields(self.ens.build.scalar_constraints), m)[:4]   # pairs +-h e_j, j = 0..3
        d = d * (self.ens.dtype(0.5) / self.ens.kernel_arg["h"])
        return dict(G=d[:, :nc].transpose(2, 1, 0).astype(np.float64), grad=d[:, nc].T.astype(np.float64))

    def _probe_kernels(self) -> dict:
        """The variant's probe kernels (kernels/entry/probes.cl: tests and experiments), built on
        first use: proposal_log_q, proposal_log_ratio."""
        if not self._probes:
            e = self.ens
            prg = build_program(e.queue.context, e.scene, e.precision, "entry/probes.cl", e.options)
            self._probes = {k: typed_kernel(prg, k, e.precision) for k in ("proposal_log_q", "proposal_log_ratio")}
        return self._probes

    def _probe(self, name, *buffers) -> np.ndarray:
        m = buffers[0].shape[0] // N_FIELDS
        out = cla.empty(self.ens.queue, m, self.ens.dtype)
        local = local_size_for(self.ens.queue.device, (m,), self.ens.local_size[0])
        self._probe_kernels()[name](self.ens.queue, (m,), local, np.uint32(m), *(b.data for b in buffers), out.data)
        return out.get().astype(np.float64)

    def proposal_log_q(self, from_states, to_states) -> np.ndarray:
        """ln q(X -> X') of this variant for pairs of states (m x 6 each)."""
        state, _, _ = self.cached_states(from_states)
        to = cla.to_device(self.ens.queue, np.ascontiguousarray(to_states, self.ens.dtype))
        return self._probe("proposal_log_q", state, to)

    def proposal_log_ratio(self, from_states, to_states) -> np.ndarray:
        """ln q(X' -> X) - ln q(X -> X') of this variant for pairs X -> X' (m x 6 each),
        as the Metropolis-Hastings decision computes it (except at metropolis-T1,
        whose decision leaves it out: its proposal is symmetric)."""
        return self._probe("proposal_log_ratio", self.cached_states(from_states)[0], self.cached_states(to_states)[0])
