"""The layouts of the chains' device buffers and the counts the kernels are built with:
the one place each is written.  kernel_build.scene_header generates them into the
header of every build as #defines (F_*, P_*, C_*, S_*, N_*), and the host indexes the
buffers with the same tables.

Every buffer is a structure of arrays over the n chains: field f of chain i is at
[f * n + i]."""
from __future__ import annotations

import numpy as np

#: the chain state: X = (v1, w) and the quantities cached for X (kernels/chain/state.h)
STATE_FIELDS = (("V1", 3), ("W", 3), ("LOGI", 1),
                ("L", 10),        # Cholesky factor of M, packed by rows (linalg4.h TRI)
                ("B", 4), ("DT", 1),
                ("GRAD_W", 1),    # |L^T b_grad|
                ("DIV_W", 1))     # |L^T b_div|
#: the split step's proposal, from propose_step to accept_step (kernels/entry/step_split.cl)
PROPOSAL_FIELDS = (("V1", 3), ("W", 3), ("U", 4), ("LOGI", 1),
                   ("BIN", 1),    # histogram bin of X' (exact in a real)
                   ("VALID", 1), ("UACC", 1))
#: per-chain counters (uint) and statistics (real)
COUNTERS = ("ACCEPTED", "INVALID", "NAN")
STATISTICS = ("SUM_DT", "MIN_DT", "MAX_GRAD", "MAX_DIV")

#: chart-stencil points per state (kernels/chain/stencil.h): +-h e_j for G and grad ln I, and with
#: the divergence term the same 8 around each of the 8 points +-h2 e_k
STENCIL_POINTS = 8
DIVERGENCE_STENCIL_POINTS = STENCIL_POINTS + 8 * STENCIL_POINTS
#: stencil points per work-item of the stencil kernel: one block of the 8 points around one
#: centre (kernels/chain/stencil_kernels.h takes block 0 for G and grad ln I)
STENCIL_BLOCK = STENCIL_POINTS
#: the divergence term's shares, one per chart direction k (its centres -h2 e_k and +h2 e_k:
#: kernels/chain/stencil.h stencil_div_share), which the float64 program of a float32 step computes
#: one per work-item (kernels/chain/stencil_kernels.h)
DIV_SHARES = 4

#: the expected-value histogram's fixed point (kernels/chain/state.h): a step adds 2^16 units per chain,
#: a * 2^16 rounded to nearest at the bin of X' and the rest at the bin of X; each step's pair (the
#: other bin, its weight 0 .. 2^16) packed in one int as bin << EV_BIN_SHIFT | weight
EXPECTED_WEIGHT_BITS = 16
EV_UNIT = 1 << EXPECTED_WEIGHT_BITS
EV_BIN_SHIFT = EXPECTED_WEIGHT_BITS + 1


def _offsets(fields) -> dict:
    out, at = {}, 0
    for name, size in fields:
        out[name] = at
        at += size
    return out


STATE = _offsets(STATE_FIELDS)
N_FIELDS = sum(size for _, size in STATE_FIELDS)
PROPOSAL = _offsets(PROPOSAL_FIELDS)
N_PROPOSAL_FIELDS = sum(size for _, size in PROPOSAL_FIELDS)


def constraint_count(scalar_constraints: bool = False) -> int:
    """Constraints of a path (method.md 6): the vector form's 7 components, or the
    preprint's 4 scalar lobe angles and hole offsets."""
    return 4 if scalar_constraints else 7


def stencil_points(div: bool) -> int:
    """Stencil paths per state of the split step (of a variant that has a stencil)."""
    return DIVERGENCE_STENCIL_POINTS if div else STENCIL_POINTS


def pair_fields(scalar_constraints: bool = False) -> int:
    """Reals per pair of stencil points in the stencil scratch: the differences of the
    constraints and of ln I (kernels/chain/stencil.h N_SFIELDS)."""
    return constraint_count(scalar_constraints) + 1


def stencil_fields(div: bool, scalar_constraints: bool = False) -> int:
    """Reals per chain of the stencil scratch (kernels/chain/stencil.h), which every step and
    init_chains write where the variant has a stencil."""
    return stencil_points(div) // 2 * pair_fields(scalar_constraints)


def ensemble_buffers(n: int, groups: int, bins: int, real, proposal: bool = False, stencil: int = 0,
                     bin_rows: int = 0) -> dict:
    """The device buffers of an ensemble of n chains, name -> (elements, dtype): the state,
    the current bins, each chain's last expected-value pair (ev), the counters, the
    statistics, the group histograms (hist; hist_expected: the expected-value sums PLUS and
    MINUS, a (low, high) uint pair per bin each, kernels/entry/hist.cl), the stencil
    scratch (`stencil` reals per chain, stencil_fields; one element where there is none),
    the split step's proposal (with a stencil also its compaction, kernels/chain/compact.h: the
    chains of the valid proposals in order, their count, and their preconditioners) and the walk
    kernel's `bin_rows` rows of bins and of expected-value pairs.  Chains allocates them and
    chains.check_resources sizes them from this one table."""
    if bins >= 1 << (31 - EV_BIN_SHIFT):
        raise ValueError(f"{bins} bins do not fit the expected-value pair's {31 - EV_BIN_SHIFT} bits")
    b = dict(state=(N_FIELDS * n, real), bins=(n, np.int32), ev=(n, np.int32),
             counters=(len(COUNTERS) * n, np.uint32), stats=(len(STATISTICS) * n, real),
             hist=(groups * bins, np.uint32), hist_expected=(4 * groups * bins, np.uint32),
             sten=(max(1, stencil * n), real))
    if proposal:
        b["prop"] = (N_PROPOSAL_FIELDS * n, real)
        if stencil:
            b.update(order=(n, np.int32), valid_count=(1, np.uint32))
    if bin_rows:
        b["bin_rows"] = (bin_rows * n, np.int32)
        b["ev_rows"] = (bin_rows * n, np.int32)
    return b


#: the buffers of ensemble_buffers that the kernels write before they read them, left
#: unwritten by the host (so that a kernel reading one first is a bug Oclgrind reports)
SCRATCH_BUFFERS = ("sten", "prop", "order", "valid_count", "bin_rows", "ev", "ev_rows")


def device_bytes(buffers: dict) -> tuple[int, int]:
    """(largest single buffer, total) bytes of ensemble_buffers."""
    sizes = [count * np.dtype(dtype).itemsize for count, dtype in buffers.values()]
    return max(sizes), sum(sizes)


def header_defines(options: dict) -> dict:
    """The #defines of a build's header, for its options (LRT_DIV, LRT_SCALAR_CONSTRAINTS)."""
    d = {f"F_{k}": v for k, v in STATE.items()}
    d["N_FIELDS"] = N_FIELDS
    d.update({f"P_{k}": v for k, v in PROPOSAL.items()})
    d["N_PROPOSAL_FIELDS"] = N_PROPOSAL_FIELDS
    d.update({f"C_{k}": i for i, k in enumerate(COUNTERS)})
    d["N_COUNTERS"] = len(COUNTERS)
    d.update({f"S_{k}": i for i, k in enumerate(STATISTICS)})
    d["N_STATISTICS"] = len(STATISTICS)
    scalar = bool(int(options.get("LRT_SCALAR_CONSTRAINTS", 0)))
    d["N_CONSTRAINTS"] = constraint_count(scalar)
    d["N_SFIELDS"] = pair_fields(scalar)
    d["N_STENCIL"] = stencil_points(bool(int(options.get("LRT_DIV", 0))))
    d["STENCIL_BLOCK"] = STENCIL_BLOCK
    d["EV_UNIT"] = EV_UNIT
    d["EV_BIN_SHIFT"] = EV_BIN_SHIFT
    return d


def prepare_states(states, dtype) -> np.ndarray:
    """States (n x 6) as the chains hold them: v1 and w normalised in float64,
    then rounded to the working precision (start.py checks validity on exactly
    these values, so a start state cannot cross an edge by rounding)."""
    s = np.asarray(states, dtype=np.float64).copy()
    s[:, :3] /= np.linalg.norm(s[:, :3], axis=1, keepdims=True)
    s[:, 3:] /= np.linalg.norm(s[:, 3:], axis=1, keepdims=True)
    return s.astype(dtype)
