"""Plain-numpy kernels: one function per physical quantity, no xarray, no I/O."""
