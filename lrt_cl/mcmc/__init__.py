"""Runs of the chains: their start, the pilot tuning, the run and its configuration, the
stationarity test, and the probe's workloads."""
