"""The sweep: grid cells x variants at a step budget, into a results directory
that survives being killed (method.md 3; issue "the main job").

Layout of DIR:
  manifest.json              format, versions, device, every parameter, per-run status and sha256
  references/<cell>.npz      one reference per cell
  runs/<cell>_<variant>.npz  one run record per (cell, variant), as `lrt-cl run` writes
  checkpoints/<run>.json     pointer to the latest checkpoint of an unfinished run (+ its sha256)
  checkpoints/<run>.<n>.npz  the checkpoint itself (chain states, RNG position, histograms, series)

Only the coordinating process writes manifest.json; every file is written
atomically, and a checkpoint is a new file made current by rewriting its
pointer, so a kill at any moment (kill -9 included) leaves a directory that
`--resume` continues exactly.  Files whose sha256 does not match the manifest
or pointer are reported, never used or overwritten."""
from __future__ import annotations

import datetime
import functools
import os
import platform
import sys
from typing import Any

from lrt_cl.core.errors import OldCheckpointError, SweepError, UsageError
from lrt_cl.core.estimators import record_estimator
from lrt_cl.core.progress import Progress
from lrt_cl.core.results_io import LOCK_FILE, DirectoryLock, save_npz_atomic
from lrt_cl.core.scene import Scene
from lrt_cl.core.version import __version__
from lrt_cl.mcmc.run import CHECKPOINT_INTERVAL_S, RunSession, load_run
from lrt_cl.mcmc.run_config import RunSpec
from lrt_cl.opencl.devices import queue_info
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference as compute_reference
from lrt_cl.references.store import describe_reference, load_reference, reference_record, save_reference
from lrt_cl.study.distributed import run_on_dask
from lrt_cl.study.results_dir import (
    FORMAT,
    MANIFEST,
    _clear_checkpoints,
    _run_id,
    _verify,
    _write_manifest,
    cell_name,
    load_checkpoint,
    read_manifest,
    save_checkpoint,
    sha256_file,
)
from lrt_cl.study.sweep_params import SweepParams


# -- one run (also the Dask task) ----------------------------------------------
def execute_run(out: str, entry: dict, params: SweepParams, device=None, progress=None,
                checkpoint_interval: float = CHECKPOINT_INTERVAL_S, _queue=None) -> dict:
    """Run (or continue) one run of the sweep in this process; writes its run
    file and checkpoints, returns {id, file, sha256, summary}.  The manifest is
    the caller's to update."""
    queue = _queue or get_queue(device)
    ref = load_reference(_verify(out, entry["reference"]["file"], entry["reference"]["sha256"], "reference"))
    run_id = entry["id"]
    run_rel = os.path.join("runs", run_id + ".npz")
    run_path = os.path.join(out, run_rel)
    if os.path.exists(run_path):
        # written by a run that was killed before the manifest said so: adopt it
        # only if it is this run's complete record, never overwrite it
        rec = load_run(run_path)
        c = rec["config"]
        if (c.get("variant"), c.get("seed"), c.get("scene", {}).get("g1"), c.get("scene", {}).get("ra")) != \
                (entry["variant"], params.seed, entry["g"], entry["ra"]):
            raise SweepError(f"{run_rel} exists but belongs to another run: refusing to overwrite it")
        _clear_checkpoints(out, run_id)
        return dict(id=run_id, file=run_rel, sha256=sha256_file(run_path), summary=_summary(rec))
    snap = load_checkpoint(out, run_id)
    session = None
    if snap is not None:
        try:
            session = RunSession.restore(snap, ref, queue)
        except OldCheckpointError as e:
            # from before the expected-value histogram: the run starts again (the same seed, the same chains)
            print(f"lrt-cl: {run_id}: {e}; starting it again", file=sys.stderr)
            _clear_checkpoints(out, run_id)
    if session is not None:
        if session.config.variant.name != entry["variant"]:
            raise SweepError(f"checkpoint of {run_id} belongs to another run")
    else:
        # the manifest's entry, read here: its variant's name is resolved by RunSpec
        spec = RunSpec(entry["variant"], Scene.cell(entry["g"], entry["ra"]), params.steps, seconds=params.seconds,
                       target_mcse=params.target_mcse, chains=params.chains, seed=params.seed,
                       precision=params.precision, estimator=params.estimator)
        session = RunSession.new(spec, reference=ref, queue=queue)
    session.advance(progress=progress, label=run_id, checkpoint_interval=checkpoint_interval,
                    on_checkpoint=lambda s: save_checkpoint(out, run_id, s))
    rec = session.record()
    save_npz_atomic(run_path, **rec)
    _clear_checkpoints(out, run_id)
    return dict(id=run_id, file=run_rel, sha256=sha256_file(run_path), summary=_summary(rec))


def _summary(rec) -> dict:
    out: dict[str, float | str] = {k: float(rec[k]) for k in ("eps", "eps_omega", "eps_mcse", "acceptance",
                                                              "steps_per_s", "seconds")}
    # (a run file from before the expected-value histogram has none of it)
    out.update({k: float(rec[k]) for k in ("eps_expected", "eps_mcse_expected") if k in rec})
    out["stopped"] = str(rec["stopped"]) if "stopped" in rec else "steps"
    out["estimator"] = record_estimator(rec)
    return out


# -- the sweep -----------------------------------------------------------------
def sweep(out: str, params: SweepParams | None = None, *, checkpoint_interval: float = CHECKPOINT_INTERVAL_S,
          device=None, dask: str | None = None, progress: bool | None = None, quiet: bool = False, log=None,
          **fields) -> dict:
    """Run every (cell, variant) of `params` (or of SweepParams(**fields): g, ra, variants,
    steps, seconds, target_mcse, chains, seed, precision, reference_method,
    reference_samples, reference_eps, estimator) into a new results directory `out`; returns the
    manifest.  Each run's summary says what ended it ("stopped")."""
    if params is None:
        params = SweepParams(**fields)
    elif fields:
        raise UsageError(f"give SweepParams or its fields, not both ({', '.join(sorted(fields))})")
    # a lock file alone is what a sweep that failed before its manifest leaves behind
    if os.path.exists(out) and (not os.path.isdir(out) or set(os.listdir(out)) - {LOCK_FILE}):
        if os.path.isfile(os.path.join(out, MANIFEST)):
            raise SweepError(f"{out} already holds a sweep: continue it with --resume {out}")
        raise SweepError(f"{out} exists and is not empty: refusing to write a sweep into it")
    parent = os.path.dirname(os.path.abspath(out))
    while not os.path.exists(parent):                  # the nearest existing ancestor decides
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
        raise SweepError(f"cannot create {out}: {parent} is not a writable directory")
    os.makedirs(out, exist_ok=True)
    with DirectoryLock(out):
        if os.path.isfile(os.path.join(out, MANIFEST)):      # another writer came first
            raise SweepError(f"{out} already holds a sweep: continue it with --resume {out}")
        for sub in ("references", "runs", "checkpoints"):
            os.makedirs(os.path.join(out, sub), exist_ok=True)
        return _new_sweep(out, params, checkpoint_interval, device, dask, progress, quiet, log)


def _new_sweep(out, params: SweepParams, checkpoint_interval, device, dask, progress, quiet, log) -> dict:
    queue = get_queue(device)
    manifest: dict[str, Any] = dict(
        format=FORMAT, version=__version__, created=datetime.datetime.now().isoformat(timespec="seconds"),
        python=sys.version.split()[0], platform=platform.platform(), device=queue_info(queue).label,
        params=params.to_json(), references={}, runs=[])
    for gi in params.g:
        for ri in params.ra:
            for v in params.variants:
                manifest["runs"].append(dict(id=_run_id(gi, ri, v), g=gi, ra=ri, variant=v, seed=params.seed,
                                             file=None, sha256=None, status="pending"))
    _write_manifest(out, manifest)
    return _execute(out, manifest, queue, device, dask, progress, quiet, checkpoint_interval, log)


def resume(out: str, *, device=None, dask: str | None = None, progress: bool | None = None, quiet: bool = False,
           checkpoint_interval: float = CHECKPOINT_INTERVAL_S, log=None, expect: dict | None = None) -> dict:
    """Continue a sweep after an interruption; finished runs are verified, not redone.
    ``expect``: parameters the caller asked for (as in the manifest's params); any that
    differ from the manifest's are refused, named."""
    read_manifest(out)                  # a clear error before any lock file is written into DIR
    with DirectoryLock(out):
        manifest = read_manifest(out)
        check_resume_params(out, manifest["params"], expect or {})
        for r in manifest["runs"]:
            if r["status"] == "done":
                _verify(out, r["file"], r["sha256"], "run file")
        queue = get_queue(device)
        return _execute(out, manifest, queue, device, dask, progress, quiet, checkpoint_interval, log)


def check_resume_params(out: str, params: dict, expect: dict) -> None:
    """Refuse a resume whose asked-for parameters differ from those of the sweep in `out`."""
    params = dict(params)
    params.setdefault("reference_method", "mc")        # sweeps from before the quadrature
    params.setdefault("estimator", "current")          # and before the expected-value histogram
    differ = [f"{k} (asked {expect[k]!r}, the sweep has {params.get(k)!r})" for k in sorted(expect)
              if expect[k] is not None and _param_value(expect[k]) != _param_value(params.get(k))]
    if differ:
        raise SweepError(f"{out} was started with other parameters: " + "; ".join(differ)
                         + ". Resume it with its own parameters, or start a new sweep elsewhere")


def _param_value(v):
    if isinstance(v, (list, tuple)):
        return [_param_value(x) for x in v]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    return v


def _ensure_references(out, manifest, queue, progress, log):
    p = SweepParams.from_json(manifest["params"])
    for gi in p.g:
        for ri in p.ra:
            name = cell_name(gi, ri)
            entry = manifest["references"].get(name)
            if entry is not None:
                _verify(out, entry["file"], entry["sha256"], "reference")
                continue
            rel = os.path.join("references", name + ".npz")
            if os.path.exists(os.path.join(out, rel)):
                os.unlink(os.path.join(out, rel))   # our own unlisted leftover of a killed write: recompute
            method, eps = p.reference_method, p.reference_eps
            assert method is not None                  # SweepParams sets it
            mc: dict[str, Any] = dict(seed=p.seed, precision="f64") if method == "mc" else {}
            samples = p.reference_samples if method == "mc" and eps is None else None
            ref = compute_reference(scene=Scene.cell(gi, ri), method=method, eps=eps, samples=samples, queue=queue,
                                    progress=progress, **mc)
            save_reference(os.path.join(out, rel), ref)
            manifest["references"][name] = dict(file=rel, sha256=sha256_file(os.path.join(out, rel)),
                                                **reference_record(ref))
            _write_manifest(out, manifest)
            log(f"reference {name}: {describe_reference(ref)}")


def _execute(out, manifest, queue, device, dask, progress, quiet, checkpoint_interval, log):
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    bars = False if quiet else progress
    _ensure_references(out, manifest, queue, bars, log)
    pending = [r for r in manifest["runs"] if r["status"] != "done"]
    tasks = {r["id"]: dict(r, reference=manifest["references"][cell_name(r["g"], r["ra"])]) for r in pending}
    params = SweepParams.from_json(manifest["params"])
    overall = Progress(len(manifest["runs"]), "sweep", "runs", enabled=bars)
    overall.update(len(manifest["runs"]) - len(pending))

    def finish(r, res):
        r.update(status="done", file=res["file"], sha256=res["sha256"], summary=res["summary"])
        _write_manifest(out, manifest)
        s = res["summary"]
        overall.update(sum(x["status"] == "done" for x in manifest["runs"]))
        log(f"{r['id']}: eps {s['eps']:.3g} (mcse {s['eps_mcse']:.3g}), acceptance {s['acceptance']:.3f}, "
            f"{s['steps_per_s']:.3g} steps/s, {s['seconds']:.1f} s")

    if dask:
        by_id = {r["id"]: r for r in pending}
        task = functools.partial(execute_run, out, params=params, progress=False,
                                 checkpoint_interval=checkpoint_interval)
        for run_id, res in run_on_dask(dask, task, [tasks[r["id"]] for r in pending]):
            finish(by_id[run_id], res)
    else:
        for r in pending:
            r["status"] = "running"
            _write_manifest(out, manifest)
            res = execute_run(out, tasks[r["id"]], params, progress=bars, checkpoint_interval=checkpoint_interval,
                              _queue=queue)
            finish(r, res)
    overall.close()
    return manifest


def load_results(out: str) -> dict:
    """The manifest, the references and the finished runs of a results
    directory, every file checked against its recorded sha256."""
    m = read_manifest(out)
    refs = {name: load_reference(_verify(out, e["file"], e["sha256"], "reference"))
            for name, e in m["references"].items()}
    runs = {}
    for r in m["runs"]:
        if r["status"] == "done":
            runs[r["id"]] = load_run(_verify(out, r["file"], r["sha256"], "run file"))
    return dict(manifest=m, references=refs, runs=runs)
