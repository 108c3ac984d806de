"""Writers fed row strip after row strip (issue 13: the streamed in-memory run).

A streamed run (:mod:`hazardmap.stream_run`) computes its layers strip by strip and hands
each finished strip here; nothing holds a whole layer:

- :class:`NetcdfRows`: the variables of a ``hazard.nc`` whose structure
  :func:`hazardmap.io.netcdf.write_structure` created, filled a band of 512-row chunk rows at
  a time (:func:`hazardmap.io.hdf5_chunks.write_block`: the stored values of
  ``netcdf._write_eager``, bit for bit);
- :class:`GeotiffRows`: one GeoTIFF layer, written into a tiled uncompressed temporary file
  beside its path with its ``STATISTICS_*`` tags summed as :func:`band_statistics` sums a
  whole layer (strips of 512 rows, in order: the same digits) and its overview levels
  computed strip by strip (:class:`hazardmap.io.overviews.Pyramid`, level files beside it),
  then copied once to a COG by :func:`hazardmap.io.geotiff.copy_cog` (the in-memory
  writer's copy).

Strips must start on a multiple of :data:`STRIP_ALIGN` rows (NetCDF chunks, statistics).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import netCDF4
import numpy as np
import numpy.typing as npt
import rasterio
import xarray as xr
from rasterio.windows import Window

from hazardmap.fields.grid import grid_crs
from hazardmap.fields.layers import FLAG_NODATA
from hazardmap.io import geotiff, hdf5_chunks
from hazardmap.io.band_stats import STRIP_ROWS, BandStats
from hazardmap.io.netcdf import _stored
from hazardmap.io.overviews import Pyramid
from hazardmap.io.staging import fsync_path, start_writeback
from hazardmap.io.styles import is_categorical

#: Row alignment of the strips: the NetCDF chunk (512) and the statistics' strip rows.
STRIP_ALIGN = 512

#: GDAL block cache (bytes) while the temporary GeoTIFFs are written and copied: dirty
#: blocks are flushed early instead of filling GDAL's default (5 % of RAM) cache. 64 MiB,
#: not 128 (session 8): the full 8192² job's peak RSS 24.3-24.7 -> 22.7-23.4 B/cell, wall
#: times within the noise (3 alternating pairs, 128/64 MiB: 19.1/21.4, 20.0/19.9, 18.1/18.9 s).
GDAL_CACHE_BYTES = 64 * 2**20


class NetcdfRows:
    """Fill the grids of a NetCDF file created by ``netcdf.write_structure``, by rows."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.file = h5py.File(path, "r+")

    def write(self, name: str, values: npt.NDArray[Any], r0: int, index: int | None) -> None:
        """Rows ``r0 ..`` of variable ``name`` (``index``: its scenario, None for (y, x))."""
        dset = self.file[name]
        if r0 % int(dset.chunks[-2]):
            raise ValueError(f"{name}: rows from {r0} are not on the chunk grid {dset.chunks}")
        lead = () if index is None else (index,)
        stored = _stored(values[(None,) * len(lead)], dset.dtype, values.dtype == np.uint8)
        hdf5_chunks.write_block(dset, stored, (*lead, r0, 0))
        start_writeback(self.path)  # to disk as the run goes on, not all at its end

    def close(
        self, coords: Mapping[str, npt.NDArray[Any]] | None = None, flush: bool = False
    ) -> None:
        """Close the file, then set the values of small ``coords`` variables (netCDF4);
        ``flush``: then flush it to disk (the staging commit's flush finds it written)."""
        self.file.close()
        if coords:
            with netCDF4.Dataset(self.path, "a") as nc:
                for name, values in coords.items():
                    nc[name][:] = values
        if flush:
            fsync_path(self.path)


class GeotiffRows:
    """One layer's GeoTIFF (as :func:`hazardmap.io.geotiff.write_geotiff` writes it), by rows.

    ``template``: the layer's (y, x) DataArray (attributes, CRS and transform only: its
    values are never read, it may be a lazy placeholder).
    """

    def __init__(self, template: xr.DataArray, path: Path, tags: Mapping[str, str]) -> None:
        self.da, self.path, self.tags = template, path, dict(tags)
        self.categorical = is_categorical(template)
        profile = geotiff.single_band_profile(
            template.shape,
            "uint8" if self.categorical else "float32",
            float(FLAG_NODATA) if self.categorical else geotiff.FLOAT_NODATA,
            grid_crs(template).to_wkt(),
            template.rio.transform(),
        )
        self.tmp = path.with_name(f".{path.name}.strips.tif")
        self.stats = BandStats()
        self.resampling = geotiff.overview_resampling(template)
        self.profile = profile
        self.pyramid: Pyramid | None = None  # made by the first strip, in its thread
        with rasterio.Env(GDAL_CACHEMAX=GDAL_CACHE_BYTES):
            self.dst: Any = rasterio.open(
                self.tmp, "w", tiled=True, blockxsize=256, blockysize=256, **profile
            )

    def write(self, values: npt.NDArray[Any], r0: int) -> None:
        """Rows ``r0 ..`` (``r0`` a multiple of :data:`STRIP_ALIGN`)."""
        if r0 % STRIP_ALIGN:
            raise ValueError(f"{self.path.name}: rows from {r0} are not aligned")
        window = Window(0, r0, values.shape[1], values.shape[0])
        with rasterio.Env(GDAL_CACHEMAX=GDAL_CACHE_BYTES):
            stored = geotiff._encode(values, self.categorical)
            self.dst.write(stored, 1, window=window)
            self._pyramid().add(stored, r0)
        if not self.categorical:
            for r in range(0, values.shape[0], STRIP_ROWS):
                self.stats.add(np.asarray(values[r : r + STRIP_ROWS], np.float32))

    def finish(self) -> None:
        """Tags, the COG copy, category names and the QGIS style; the temporary removed."""
        band_tags = geotiff.layer_band_tags(self.da)
        if not self.categorical:
            band_tags.update(self.stats.tags())
        try:
            with rasterio.Env(GDAL_CACHEMAX=GDAL_CACHE_BYTES):
                geotiff._band_metadata(self.dst, self.da, band_tags, self.tags)
                self.dst.close()
                with rasterio.open(self.tmp) as src, self._pyramid().source(src) as cog_source:
                    geotiff.copy_cog(cog_source, self.path, self.resampling)
        finally:
            self.abort()
        geotiff.finish_layer(self.da, self.path)

    def abort(self) -> None:
        """Close and remove the temporary files (a failed run; after the copy)."""
        self.dst.close()
        if self.pyramid is not None:
            self.pyramid.close()
        self.tmp.unlink(missing_ok=True)

    def _pyramid(self) -> Pyramid:
        if self.pyramid is None:
            self.pyramid = Pyramid(
                self.profile, self.resampling, self.path.parent, STRIP_ALIGN, self.path.name
            )
        return self.pyramid
