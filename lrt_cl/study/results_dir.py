"""A sweep's results directory on disk: its manifest, the files it names (each checked against
its sha256), the runs' checkpoints and their pointers (the layout: lrt_cl.study.sweeper)."""
from __future__ import annotations

import glob
import hashlib
import json
import os

from lrt_cl.core.errors import SweepError
from lrt_cl.core.results_io import load_npz, save_npz_atomic, write_text_atomic
from lrt_cl.mcmc.run import RunSession

FORMAT = "lrt_cl-sweep/1"


MANIFEST = "manifest.json"


def sha256_file(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def cell_name(g: float, ra: float) -> str:
    return f"g{g:g}_ra{ra:g}"


def _run_id(g, ra, variant) -> str:
    return f"{cell_name(g, ra)}_{variant}"


# -- manifest ------------------------------------------------------------------
def _write_manifest(out: str, manifest: dict) -> None:
    write_text_atomic(os.path.join(out, MANIFEST), json.dumps(manifest, indent=1, sort_keys=True))


def read_manifest(out: str) -> dict:
    path = os.path.join(out, MANIFEST)
    if not os.path.isfile(path):
        raise SweepError(f"{out} is not a sweep results directory ({MANIFEST} missing)")
    try:
        with open(path) as fh:
            m = json.load(fh)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise SweepError(f"{path} is corrupted: {e}") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        found = m.get("format") if isinstance(m, dict) else None
        raise SweepError(f"{path} is not an lrt_cl sweep manifest (format {found!r})")
    for key in ("params", "runs", "references"):
        if key not in m:
            raise SweepError(f"{path} is corrupted: field {key!r} missing")
    return m


def _verify(out: str, rel: str, sha: str, what: str) -> str:
    path = os.path.join(out, rel)
    if not os.path.isfile(path):
        raise SweepError(f"{what} {rel} is listed in the manifest but missing")
    if sha256_file(path) != sha:
        raise SweepError(f"{what} {rel} does not match its recorded sha256: corrupted or replaced "
                         f"(refusing to use or overwrite it)")
    return path


# -- checkpoints ---------------------------------------------------------------
def _pointer_path(out, run_id):
    return os.path.join(out, "checkpoints", run_id + ".json")


def save_checkpoint(out: str, run_id: str, session: RunSession) -> None:
    rel = os.path.join("checkpoints", f"{run_id}.{session.done}.npz")
    path = os.path.join(out, rel)
    save_npz_atomic(path, **session.snapshot())
    ptr = _pointer_path(out, run_id)
    old = None
    if os.path.isfile(ptr):
        try:
            with open(ptr) as fh:
                old = json.load(fh).get("file")
        except (json.JSONDecodeError, OSError):
            old = None
    write_text_atomic(ptr, json.dumps(dict(file=rel, sha256=sha256_file(path), done=session.done)))
    if old and old != rel and os.path.isfile(os.path.join(out, old)):
        os.unlink(os.path.join(out, old))


def load_checkpoint(out: str, run_id: str) -> dict | None:
    ptr = _pointer_path(out, run_id)
    if not os.path.isfile(ptr):
        return None
    try:
        with open(ptr) as fh:
            p = json.load(fh)
        rel, sha = p["file"], p["sha256"]
    except (json.JSONDecodeError, KeyError, OSError) as e:
        raise SweepError(f"checkpoint pointer {ptr} is corrupted: {e}") from None
    path = _verify(out, rel, sha, "checkpoint")
    return load_npz(path, {"config": (0,), "ckpt_state": (1,), "ckpt_done": (0,)}, "checkpoint")


def _clear_checkpoints(out, run_id):
    for f in glob.glob(os.path.join(out, "checkpoints", run_id + ".*")):
        os.unlink(f)
