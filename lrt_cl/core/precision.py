"""The two working precisions of the kernels.

A precision is resolved once, where a name enters (an argument of the API, a command-line
option, a record read from a file: Precision.of), and passed inward as a Precision.  It is a
str as well (its value, "f64" or "f32"), so that records, cache keys and JSON hold the name."""
from __future__ import annotations

import enum

import numpy as np

from lrt_cl.core.errors import UsageError


class Precision(str, enum.Enum):
    F64 = "f64"
    F32 = "f32"

    def __str__(self) -> str:
        return self.value

    @classmethod
    def of(cls, value) -> Precision:
        """The precision named `value` ("f64", "f32" or a Precision); UsageError for any other."""
        try:
            return cls(value)
        except ValueError:
            raise UsageError(f"precision must be one of {PRECISIONS}, got {value!r}") from None

    @property
    def dtype(self):
        """The numpy type of a real of this precision."""
        return np.float64 if self is Precision.F64 else np.float32


#: the precisions' names (command-line choices)
PRECISIONS = tuple(p.value for p in Precision)


def real_dtype(precision):
    return Precision.of(precision).dtype
