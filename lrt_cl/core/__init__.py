"""The lowest layer: the scene, the variants, the step parameters, the buffer layouts and build
switches, the estimators, statistics, errors, result files, caches and progress -- plain values
and numpy, no OpenCL."""
