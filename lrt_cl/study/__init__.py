"""What the studies run on the runs: the sweep and its results directory, the planner, the bench
and its peers, the device check, Dask."""
