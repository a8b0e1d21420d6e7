"""The two working precisions of the kernels, and the numpy type of each."""
from __future__ import annotations

import numpy as np

from lrt_cl.core.errors import UsageError

PRECISIONS = ("f64", "f32")


def check_precision(precision: str) -> None:
    if precision not in PRECISIONS:
        raise UsageError(f"precision must be one of {PRECISIONS}, got {precision!r}")


def real_dtype(precision: str):
    check_precision(precision)
    return np.float64 if precision == "f64" else np.float32
