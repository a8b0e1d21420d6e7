"""Safe, atomic result files: npz written through a temporary file and
os.replace (never half-written), loaded with allow_pickle=False and checked
against the fields a format requires."""
from __future__ import annotations

import fcntl
import json
import os
import tempfile
import zipfile

import numpy as np

from lrt_cl.core.errors import ResultFileError


def check_writable(path: str) -> None:
    """Fail early (before any computation) if path cannot be written."""
    d = os.path.dirname(os.path.abspath(path)) or "."
    if os.path.isdir(path):
        raise ResultFileError(f"output path {path} is a directory")
    if not os.path.isdir(d):
        raise ResultFileError(f"output directory {d} does not exist")
    if not os.access(d, os.W_OK):
        raise ResultFileError(f"output directory {d} is not writable")


def save_npz_atomic(path: str, **arrays) -> None:
    check_writable(path)
    d = os.path.dirname(os.path.abspath(path)) or "."
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=d)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)          # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str, text: str) -> None:
    write_bytes_atomic(path, text.encode())


def write_bytes_atomic(path: str, data: bytes) -> None:
    d = os.path.dirname(os.path.abspath(path)) or "."
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=d)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load_npz(path: str, required: dict[str, tuple], kind: str) -> dict:
    """Load an npz (no pickles) and check that every required field exists
    with the given number of dimensions; returns plain numpy arrays."""
    if not os.path.isfile(path):
        raise ResultFileError(f"{kind} file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise ResultFileError(f"{path} is not a readable {kind} file (truncated or foreign?): {e}") from None
    for name, ndim in required.items():
        if name not in data:
            raise ResultFileError(f"{path} is not a {kind} file: field {name!r} is missing")
        if data[name].ndim not in ndim:
            raise ResultFileError(f"{path}: field {name!r} has {data[name].ndim} dimensions, expected {ndim}")
    return data


def json_field(data: dict, name: str, path: str) -> dict:
    try:
        return json.loads(str(data[name]))
    except (KeyError, json.JSONDecodeError) as e:
        raise ResultFileError(f"{path}: field {name!r} is not valid JSON: {e}") from None


LOCK_FILE = ".lock"


class DirectoryLock:
    """One writer per results directory: an exclusive, non-blocking flock on DIR/.lock,
    which holds the writer's pid.  The kernel drops the lock when its process ends
    (kill -9 included), so a lock file left behind never blocks a resume; a second
    writer is refused with a ResultFileError naming the holder."""

    def __init__(self, directory: str):
        self.path = os.path.join(directory, LOCK_FILE)
        self._fd: int | None = None

    def __enter__(self):
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise ResultFileError(f"{os.path.dirname(self.path) or '.'} is being written by process {holder} "
                                  f"(lock {self.path}); wait for it to finish or stop it") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def __exit__(self, *exc):
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
