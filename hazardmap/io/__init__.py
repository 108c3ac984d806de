"""Readers and writers: DEM and depth rasters in; NetCDF, GeoTIFF, PNG, JSON out."""
