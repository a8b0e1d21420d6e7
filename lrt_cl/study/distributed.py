"""Scale-out of a sweep's independent runs on a Dask distributed cluster
(optional extra: pip install lrt_cl[distributed]).

Each task is one run, executed by the task function the sweep gives
(lrt_cl.study.sweeper.execute_run, bound to the sweep) in the worker process with its own OpenCL
context; workers write their run files and
checkpoints into the shared results directory, and only the client updates
the manifest.  Runs are deterministic, so results equal a local sweep's."""
from __future__ import annotations

from lrt_cl.core.errors import UsageError


def run_on_dask(address, task, entries):
    """Yield (run id, task(entry)) as the cluster finishes the runs; `task` is pickled to the
    workers (a module-level function, or a functools.partial of one)."""
    try:         # the optional extra, imported where --dask asks for it
        from distributed import Client, as_completed
    except ImportError:
        raise UsageError("--dask needs the optional extra: pip install 'lrt_cl[distributed]'") from None
    try:
        client = address if hasattr(address, "submit") else Client(address)
    except (ValueError, OSError) as e:           # an address that is not a scheduler's: the user's
        raise UsageError(f"--dask {address}: no Dask scheduler there ({e})") from None
    try:
        futures = {client.submit(task, t, key=f"lrt-run-{t['id']}",
                                 pure=False): t["id"] for t in entries}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        if not hasattr(address, "submit"):
            client.close()
