"""OpenCL itself: the devices, the kernel sources and their builds, the built programs kept on
disk, and the width probe's engine."""
