"""The two estimators of the arrival-angle density that every run holds (method.md 4): the
histogram of the chains' current states after each step ("current", the preprint's) and
Veach's expected values ("expected": per step a at the proposal's bin and 1 - a at the
current state's, a the acceptance probability; kernels/chain/state.h), and which of them a run's
stop rule, plots and plans use.  Both estimate the same density; for the unadjusted
variants (a is 0 or 1) they are the same histogram."""
from __future__ import annotations

import json

from lrt_cl.core.errors import UsageError
from lrt_cl.core.variants import VARIANTS, Variant

ESTIMATORS = ("current", "expected")

#: the estimator a run uses unless told, per variant (docs/results.md §8, "Expected values",
#: experiments/expected_values.py): for every Hastings variant on every grid cell the paired
#: MCSE^2 ratio expected / current is 0.88-1.00 (4 seeds of 1.6e7 steps), never above 1, and
#: every run pays for both histograms; the unadjusted variants' two histograms are the same
DEFAULT_ESTIMATOR = {v.name: "expected" if v.hastings else "current" for v in VARIANTS}

#: the record's keys of each estimator: its histograms by group, its final error against the
#: reference and reference-free error, and their series at the record points
RECORD_KEYS = {
    "current": dict(by_group="counts_by_group", eps="eps", eps_mcse="eps_mcse", err_eps="err_eps",
                    err_mcse="err_mcse"),
    "expected": dict(by_group="expected_by_group", eps="eps_expected", eps_mcse="eps_mcse_expected",
                     err_eps="err_eps_expected", err_mcse="err_mcse_expected"),
}


def check_estimator(name) -> str:
    if name not in ESTIMATORS:
        raise UsageError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {name!r}")
    return name


def default_estimator(variant: Variant) -> str:
    return DEFAULT_ESTIMATOR[variant.name]


def record_estimator(rec) -> str:
    """The estimator a run record used (records from before the expected-value histogram: current)."""
    config = rec["config"]
    config = json.loads(str(config)) if not isinstance(config, dict) else config
    return config.get("estimator", "current")


def estimator_series(rec, estimator: str | None = None) -> dict:
    """The error series of a run record for `estimator` (default: the one the run used):
    err_steps, err_seconds, err_eps, err_mcse (None in records from before the MCSE series)."""
    estimator = check_estimator(record_estimator(rec) if estimator is None else estimator)
    keys = RECORD_KEYS[estimator]
    if keys["err_eps"] not in rec:
        raise UsageError(f"this run record holds no {estimator} estimator (written before it was counted)")
    return dict(err_steps=rec["err_steps"], err_seconds=rec["err_seconds"], err_eps=rec[keys["err_eps"]],
                err_mcse=rec[keys["err_mcse"]] if keys["err_mcse"] in rec else None)
