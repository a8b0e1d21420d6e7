"""opencl layer."""
