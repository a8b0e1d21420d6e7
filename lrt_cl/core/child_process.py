"""The package's child processes (the width probe's, the device check's, the JAX peer's):
the command that runs one of its modules in a fresh interpreter, and the one-line reason a
child that failed gives."""
from __future__ import annotations

import signal
import sys


def module_command(module: str, *args) -> list[str]:
    """The command that runs `module` as a script (python -m) with `args`, in this interpreter."""
    return [sys.executable, "-m", module, *(str(a) for a in args)]


def exit_reason(returncode: int, detail: str = "") -> str:
    """Why a child ended as it did, in one line: the signal that killed it, or its exit status,
    with `detail` (its own last words)."""
    if returncode < 0:
        return f"killed by {signal.Signals(-returncode).name}" + (f" ({detail})" if detail else "")
    return f"exit {returncode}: {detail or 'no output'}"
