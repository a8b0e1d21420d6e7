"""Checks of the values a user gives, shared by every entry point: each names the value
and raises a UsageError (lrt_cl.core.errors) for a value that cannot be used."""
from __future__ import annotations

import math

from lrt_cl.core.errors import UsageError

#: seeds of the kernels' counter-based generator (kernels/lib/rng.h): 32 bits
SEED_LIMIT = 2 ** 32


def positive(name: str, x, integer: bool = False):
    """x as a positive number (an integer where `integer`)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a number, got {x!r}") from None
    if not math.isfinite(v) or v <= 0 or (integer and v != int(v)):
        raise UsageError(f"{name} must be a positive {'integer' if integer else 'number'}, got {x!r}")
    return int(v) if integer else v


def check_seed(seed) -> int:
    """A seed: an integer in [0, SEED_LIMIT)."""
    try:
        v = float(seed)
    except (TypeError, ValueError):
        raise UsageError(f"seed must be an integer, got {seed!r}") from None
    if not math.isfinite(v) or v != int(v) or not 0 <= v < SEED_LIMIT:
        raise UsageError(f"seed must be an integer in [0, 2**32), got {seed!r}")
    return int(v)
