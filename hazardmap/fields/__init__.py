"""xarray wrappers over the kernels: grid, CRS and units from the data; CF metadata on results."""
