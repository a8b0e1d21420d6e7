"""The argument types and option groups that several commands share."""
from __future__ import annotations

import argparse
import math

from lrt_cl.core.checks import check_seed
from lrt_cl.core.errors import UsageError
from lrt_cl.core.estimators import ESTIMATORS
from lrt_cl.core.precision import PRECISIONS, Precision
from lrt_cl.core.variants import get_variant
from lrt_cl.references.methods import METHODS
from lrt_cl.study.sweep_params import DEFAULT_REFERENCE_SAMPLES


def number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return v


def count(text: str) -> int:
    v = number(text)
    if v != int(v) or v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer: {text!r}")
    return int(v)


def positive_number(text: str) -> float:
    v = number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive: {text!r}")
    return v


def positive_numbers(text: str) -> list[float]:
    """A comma-separated list of positive numbers."""
    values = [positive_number(t.strip()) for t in text.split(",") if t.strip()]
    if not values:
        raise argparse.ArgumentTypeError(f"give at least one number: {text!r}")
    return values


def seed(text: str) -> int:
    try:
        return check_seed(number(text))
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def variant(text: str):
    """--variant: a variant's name or number, resolved here once."""
    try:
        return get_variant(text.strip())
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def variants(text: str) -> list:
    """--variants: comma-separated names or numbers ('' is none)."""
    return [variant(v) for v in text.split(",") if v.strip()]


def add_common(p, defaults: bool = True):
    """--device, --precision, --seed, --quiet; defaults=False leaves --precision and --seed
    None when not given (a resumed sweep checks what was given against its manifest)."""
    p.add_argument("--device", default=None, help="OpenCL device: P:D or a name substring (see `lrt-cl devices`)")
    p.add_argument("--precision", choices=PRECISIONS, default="f64" if defaults else None,
                   help="default: f64")
    p.add_argument("--seed", type=seed, default=0 if defaults else None, help="default: 0")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_estimator(p):
    p.add_argument("--estimator", choices=ESTIMATORS, default=None,
                   help="the histogram the stop rule, plots and plans use: current (the preprint's: the chains' "
                        "states) or expected (Veach's expected values: each proposal weighted by its acceptance "
                        "probability); default: the variant's (lrt_cl.core.estimators); the record holds both")


def add_reference_choice(p, samples_flag: str) -> None:
    """The reference options of sweep and demo: the method, and its error target or samples."""
    p.add_argument("--reference-method", choices=METHODS, default=None,
                   help="the references: quadrature (the default) or mc (independent importance sampling; "
                        f"the default when {samples_flag} is given)")
    p.add_argument(samples_flag, type=count, default=None, dest=samples_flag.lstrip("-").replace("-", "_"),
                   help=f"mc: reference samples per cell (default {DEFAULT_REFERENCE_SAMPLES:g})")
    p.add_argument("--reference-eps", type=number, default=None,
                   help="the quadrature's error target (default 1e-10), or mc grown until its eps_est is at most this")


def floats(name, text):
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--{name} must be comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"--{name} must be comma-separated finite numbers, got {text!r}")
    return vals


def print_flushed(message: str) -> None:
    """The log of the long commands (sweep, demo): a line at a time, as it happens."""
    print(message, flush=True)


def precision_list(text: str) -> list:
    """--precisions: comma-separated names, each resolved to a Precision here."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    for p in names:
        if p not in PRECISIONS:
            raise UsageError(f"unknown precision {p!r}; use f64 and/or f32")
    return [Precision.of(p) for p in names]
