"""Starting states of the chains (method.md 12).

exact: sampling-importance-resampling from the reference sampler, so every
       chain starts from an independent draw of the target and the histogram
       is unbiased from the first step (the default);
preprint: each chain starts at a plain allowed path found by ray tracing
       (lobe sampling), as the preprint's one chain did: needs burn-in.
given states (an n x 6 array of v1, w, or a states file written by
       `save_states`, e.g. `lrt-cl run --save-states`): the chains continue
       from where another run left them, so a start bias of the SIR draw can
       be told from a defect of a variant (docs/results.md 8).
"""
from __future__ import annotations

import hashlib
import json

import numpy as np

from lrt_cl.core.buffers import prepare_states
from lrt_cl.core.errors import ResultFileError, UsageError
from lrt_cl.core.precision import real_dtype
from lrt_cl.core.results_io import json_field, load_npz, save_npz_atomic
from lrt_cl.programs.lobe_sampler import LAUNCH_SIZE, ReferenceSampler
from lrt_cl.programs.paths import evaluate_paths

START_MODES = ("exact", "preprint")
#: [decision] the resampling pool holds at least this many valid candidates per chain.
POOL_PER_CHAIN = 100


def _pool_seed(seed: int, salt: int) -> int:
    # decorrelate the start pool from a reference computed with the same seed
    return (seed * 2654435761 + salt) % 2 ** 32


def exact_start(queue, scene, n: int, seed: int, precision: str = "f64",
                pool_per_chain: int = POOL_PER_CHAIN) -> tuple[np.ndarray, dict]:
    """n states drawn (approximately, SIR) from the target; returns (states, info)."""
    sampler = ReferenceSampler(queue, scene, precision)
    pseed = _pool_seed(seed, 0x5EED)
    need = pool_per_chain * n
    log_w, n_valid, offset = [], 0, 0
    while n_valid < need:
        m = min(LAUNCH_SIZE, max(4096, 2 * (need - n_valid)))
        _, lw = sampler.states(pseed, offset, m)
        log_w.append(lw)
        n_valid += int(np.count_nonzero(np.isfinite(lw)))
        offset += m
    lw = np.concatenate(log_w)
    w = np.exp(lw - lw[np.isfinite(lw)].max())
    w[~np.isfinite(lw)] = 0.0
    rng = np.random.default_rng([seed, 0x5EED])
    idx = rng.choice(len(w), size=n, p=w / w.sum())
    states, lw_sel = sampler.states_at(pseed, idx)
    if not np.all(np.isfinite(lw_sel)):
        raise RuntimeError("resampled start state with zero weight (sampler not deterministic?)")
    # a state valid for the sampler may cross an edge when rounded as the chains
    # hold it (float32, tiny holes): redraw those and count them
    replaced = 0
    for _ in range(100):
        bad = np.flatnonzero(~_valid_as_held(queue, scene, states, precision))
        if not len(bad):
            break
        replaced += len(bad)
        idx[bad] = rng.choice(len(w), size=len(bad), p=w / w.sum())
        states[bad], _ = sampler.states_at(pseed, idx[bad])
    else:
        raise RuntimeError("could not find start states that stay valid in this precision")
    ess = w.sum() ** 2 / np.sum(w ** 2)
    info = dict(mode="exact", pool=int(len(w)), pool_valid=n_valid, pool_ess=float(ess),
                duplicates=int(n - len(np.unique(idx))), replaced_by_rounding=int(replaced))
    return states, info


def _valid_as_held(queue, scene, states, precision) -> np.ndarray:
    return evaluate_paths(queue, scene, prepare_states(states, real_dtype(precision)), precision)["valid"]


def preprint_start(queue, scene, n: int, seed: int, precision: str = "f64") -> tuple[np.ndarray, dict]:
    """Each chain gets the next allowed path of plain lobe sampling (unweighted)."""
    sampler = ReferenceSampler(queue, scene, precision, hole_fraction=0.0, theta_fraction=0.0)
    pseed = _pool_seed(seed, 0xA11)
    got, offset = [], 0
    total = 0
    while total < n:
        s, lw = sampler.states(pseed, offset, LAUNCH_SIZE)
        ok = s[np.isfinite(lw)]
        ok = ok[_valid_as_held(queue, scene, ok, precision)]
        got.append(ok[: n - total])
        total += len(got[-1])
        offset += LAUNCH_SIZE
    return np.concatenate(got), dict(mode="preprint", candidates=offset)


STATES_FORMAT = "lrt_cl-states/1"


def save_states(path: str, states, source: dict) -> None:
    """Write chain states (n x 6: v1, w) with a description of the run that left them there."""
    states = np.asarray(states, np.float64)
    if states.ndim != 2 or states.shape[1] != 6:
        raise UsageError(f"states must have shape (n, 6), got {states.shape}")
    save_npz_atomic(path, states=states, format=np.str_(STATES_FORMAT),
                    source=np.str_(json.dumps(source, sort_keys=True)))


def load_states(path: str) -> tuple[np.ndarray, dict]:
    """(states, source) of a states file written by save_states."""
    data = load_npz(path, {"states": (2,), "format": (0,), "source": (0,)}, "states")
    if str(data["format"]) != STATES_FORMAT:
        raise ResultFileError(f"{path}: not a states file ({STATES_FORMAT}), format {str(data['format'])!r}")
    states = np.asarray(data["states"], np.float64)
    if states.shape[1] != 6 or not np.all(np.isfinite(states)):
        raise ResultFileError(f"{path}: states must be finite, shape (n, 6), got {states.shape}")
    return states, json_field(data, "source", path)


def resolve_start(start):
    """A start argument as (mode, states or None, source): a mode name, an (n, 6) array or a
    states file.  Checked before any computation."""
    if isinstance(start, str) and start in START_MODES:
        return start, None, None
    if isinstance(start, str):
        if not start.endswith(".npz"):
            raise UsageError(f"start must be one of {START_MODES} or a states file (.npz), got {start!r}")
        states, source = load_states(start)
        return "states", states, dict(source, file=start)
    states = np.asarray(start, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != 6 or not np.all(np.isfinite(states)):
        raise UsageError(f"start states must be a finite (n, 6) array of v1, w, got shape {states.shape}")
    return "states", states, {"file": None}


def given_start(queue, scene, states, precision, source) -> tuple[np.ndarray, dict]:
    bad = np.flatnonzero(~_valid_as_held(queue, scene, states, precision))
    if len(bad):
        raise UsageError(f"{len(bad)} of the {len(states)} given start states are not valid paths of "
                         f"{scene.label()} in {precision} (first: chain {bad[0]})")
    digest = hashlib.sha256(np.ascontiguousarray(states).tobytes()).hexdigest()
    return states.copy(), dict(mode="states", sha256=digest, source=source)


def start_states(queue, scene, n, seed, precision="f64", mode="exact"):
    if mode == "exact":
        return exact_start(queue, scene, n, seed, precision)
    if mode == "preprint":
        return preprint_start(queue, scene, n, seed, precision)
    raise UsageError(f"start must be one of {START_MODES}, got {mode!r}")
