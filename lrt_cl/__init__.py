"""lrt_cl: Langevin Monte Carlo ray tracing on OpenCL."""
__version__ = "0.1.0"
