"""The errors lrt_cl raises, in one hierarchy.

`lrt-cl` maps them to exit codes (docs/usage.md, "Messages and exit codes"): a
`UsageError` (bad input: a parameter, a file, a device that cannot do what was
asked) is exit 2; a `DeviceError` (no device, a driver or compiler that fails)
and anything unexpected are exit 3.  The classes that are also ValueErrors or
RuntimeErrors stay so, for callers that catch the builtin kinds."""
from __future__ import annotations

import numpy as np


class LrtError(Exception):
    """Base of every error lrt_cl raises on purpose."""


class UsageError(LrtError, ValueError):
    """Input that cannot be used as given: the caller's to fix."""


class SceneError(UsageError):
    """A scene parameter outside its allowed range."""


class ResultFileError(UsageError):
    """A results file that is missing, truncated, foreign or corrupted, or an output path
    that cannot be written."""


class SweepError(ResultFileError):
    """A results directory that cannot be used as asked."""


class ResourceError(UsageError):
    """An ensemble that the device cannot hold or launch; names the limit."""


class ChainsError(UsageError):
    """Chains that cannot be placed or advanced as asked (start states that are not valid
    paths, a preconditioner not finite at a start, a checkpoint of another ensemble);
    ``chains`` holds the indices of the offending chains where there are such."""

    def __init__(self, message: str, chains=()):
        super().__init__(message)
        self.chains = np.asarray(chains, dtype=np.int64)


class OldCheckpointError(ChainsError):
    """A checkpoint written before the ensemble kept something it must restore (the
    expected-value histogram): it cannot be continued, only started again."""


class DeviceError(LrtError, RuntimeError):
    """No usable OpenCL device, or a device that cannot do what was asked."""


class DeviceChoiceError(DeviceError, UsageError):
    """A device asked for that does not exist or lacks what was asked of it (float64): the
    caller's choice to change."""


class DeviceFault(DeviceError):
    """A device that fails at what it should do: a program its compiler does not build or
    builds wrong, results that are not finite.  A driver failure, not the user's input
    (`lrt-cl` exits with code 3); nothing computed from it is cached."""


class KernelBuildError(DeviceFault):
    """A kernel program the device's compiler refuses: names the entry file, the compiler's
    own error line (`compiler_line`), the build options and where the generated source was
    saved."""

    def __init__(self, message: str, entry: str = "", options: tuple = (), source_path: str | None = None,
                 compiler_line: str = ""):
        super().__init__(message)
        self.entry, self.options, self.source_path = entry, tuple(options), source_path
        self.compiler_line = compiler_line


class DeviceBuildsNothing(DeviceFault):
    """A device whose compiler builds not even a one-line kernel (kernel_build.canary_error):
    names the device and the compiler's line."""


class ProgramFails(DeviceFault):
    """A wide program that does not run on a device at any width (its width 1 fails)."""
