"""The command line, one module per command (lrt_cl.cli.main dispatches)."""
