"""Scale-out of a sweep's independent runs on a Dask distributed cluster
(optional extra: pip install lrt_cl[distributed]).

Each task is one run, executed by `lrt_cl.sweeper.execute_run` in the worker
process with its own OpenCL context; workers write their run files and
checkpoints into the shared results directory, and only the client updates
the manifest.  Runs are deterministic, so results equal a local sweep's."""
from __future__ import annotations

from .errors import UsageError


def _task(out, entry, params, checkpoint_interval):
    from lrt_cl.sweeper import execute_run
    return execute_run(out, entry, params, progress=False, checkpoint_interval=checkpoint_interval)


def run_on_dask(address, out, tasks, params, checkpoint_interval):
    """Yield (run id, result) as the cluster finishes the runs."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise UsageError("--dask needs the optional extra: pip install 'lrt_cl[distributed]'") from None
    try:
        client = address if hasattr(address, "submit") else Client(address)
    except (ValueError, OSError) as e:           # an address that is not a scheduler's: the user's
        raise UsageError(f"--dask {address}: no Dask scheduler there ({e})") from None
    try:
        futures = {client.submit(_task, out, t, params, checkpoint_interval, key=f"lrt-run-{t['id']}",
                                 pure=False): t["id"] for t in tasks}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        if not hasattr(address, "submit"):
            client.close()
