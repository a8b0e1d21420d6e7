"""OpenCL C sources of lrt_cl (shipped inside the package as lrt_cl.kernels)."""
