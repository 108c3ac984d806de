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
  writer's copy);
- :class:`StripWriters`: a streamed run's NetCDF and GeoTIFFs (terrain, scenarios and the
  change layers of its compared pairs), fed strips in worker threads.

Strips must start on a multiple of :data:`STRIP_ALIGN` rows (NetCDF chunks, statistics).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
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
from hazardmap.fields.layers import FLAG_NODATA, STANDARD_LAYERS, geotiff_standard
from hazardmap.io import geotiff, hdf5_chunks
from hazardmap.io import netcdf as nc_writer
from hazardmap.io.band_stats import STRIP_ROWS, BandStats
from hazardmap.io.netcdf import _stored
from hazardmap.io.overviews import Pyramid
from hazardmap.io.staging import fsync_path, start_writeback
from hazardmap.io.styles import is_categorical

Arr = npt.NDArray[Any]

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


class StripWriters:
    """A streamed run's NetCDF (if asked) and GeoTIFF writers (:mod:`hazardmap.stream_run`),
    fed strips in worker threads: the NetCDF rows (and the strip's sums) in one, the GeoTIFF
    rows in another, side jobs (the hillshade) in a third, COG copies two at a time.

    ``ds``: the run's structure (``stream_run.template``: placeholders, never read)."""

    def __init__(self, ds: xr.Dataset, stage: Path, formats: tuple[str, ...]) -> None:
        tags = geotiff.run_tags(ds)
        self.nc: NetcdfRows | None = None
        self.tifs: dict[tuple[str, int | None], GeotiffRows] = {}
        if "geotiff" in formats:
            self._open_tifs(ds, stage, tags)
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="strip-writer")
        self.tif_pool = ThreadPoolExecutor(1, thread_name_prefix="strip-tif")  # session 7
        self.cog_pool = ThreadPoolExecutor(2, thread_name_prefix="cog-copy")
        self.side_pool = ThreadPoolExecutor(1, thread_name_prefix="strip-side")
        self.pending: list[Future[None]] = []
        if "netcdf" in formats:  # the NetCDF writer's first job, while the first strip is mapped
            self.pending.append(self.pool.submit(self._open_netcdf, ds, stage / "hazard.nc"))
        self.side_jobs: list[Future[None]] = []
        self.buffers: dict[tuple[str, int], Arr] = {}
        self.submitted = 0

    def _open_tifs(self, ds: xr.Dataset, stage: Path, tags: dict[str, str]) -> None:
        (stage / "terrain").mkdir(exist_ok=True)
        for name in (n for n in geotiff_standard("terrain") if n in ds.data_vars):
            self.tifs[name, None] = GeotiffRows(ds[name], stage / "terrain" / f"{name}.tif", tags)
        shade = ds["elevation"].rename("hillshade").copy(deep=False)  # not the template's attrs
        shade.attrs = {"long_name": "hillshade (sun from NW, 45°)", "units": "1"}
        self.tifs["hillshade", None] = GeotiffRows(shade, stage / "terrain" / "hillshade.tif", tags)
        for k, scen in enumerate(str(s) for s in ds["scenario"].values):
            (stage / scen).mkdir(exist_ok=True)
            for name in (n for n in STANDARD_LAYERS if n in geotiff_standard("scenario")):
                da = ds[name].isel(scenario=k)
                self.tifs[name, k] = GeotiffRows(da, stage / scen / f"{name}.tif", tags)
        if "change" in ds:  # changes/<base>_vs_<other>.tif, as the in-memory run writes them
            (stage / "changes").mkdir(exist_ok=True)
            for j, pair in enumerate(str(p) for p in ds["pair"].values):
                da = ds["change"].isel(pair=j)
                self.tifs["change", j] = GeotiffRows(da, stage / "changes" / f"{pair}.tif", tags)

    def submit(
        self, r0: int, layers: list[tuple[str, int | None, Arr]], after: Callable[[], None]
    ) -> None:
        """Write ``layers`` (name, scenario index, rows from ``r0``) while the caller computes
        the next strip: the NetCDF rows and ``after`` (sums of the strip) in one worker, the
        GeoTIFF rows in another (each in strip order: the statistics' digits)."""
        self.wait()
        self.pending = [
            self.pool.submit(self._write_nc, r0, layers, after),
            self.tif_pool.submit(self._write_tifs, r0, layers),
        ]
        self.submitted += 1

    def _open_netcdf(self, ds: xr.Dataset, path: Path) -> None:
        """``hazard.nc`` but for the grids' data (session 10: off the run's serial start)."""
        nc_writer.write_structure(*nc_writer.cf_dataset(ds), path)
        self.nc = NetcdfRows(path)

    def _write_nc(
        self, r0: int, layers: list[tuple[str, int | None, Arr]], after: Callable[[], None]
    ) -> None:
        for name, index, values in layers:
            if self.nc is not None and name != "hillshade":
                self.nc.write(name, values, r0, index)
        after()

    def _write_tifs(self, r0: int, layers: list[tuple[str, int | None, Arr]]) -> None:
        for name, index, values in layers:
            tif = self.tifs.get((name, index))
            if tif is not None:
                tif.write(values, r0)

    def buffer(self, name: str, rows: int, cols: int, dtype: type[np.generic]) -> Arr:
        """A strip's work array, reused every other strip (the worker has the other one):
        fresh arrays cost page faults, a quarter of a streamed run's CPU."""
        key = (name, self.submitted % 2)
        buf = self.buffers.get(key)
        if buf is None or buf.shape[0] < rows or buf.shape[1] != cols or buf.dtype != dtype:
            buf = self.buffers[key] = np.empty((rows, cols), dtype)
        return buf[:rows]

    def side(self, job: Callable[[], None]) -> None:
        """Run ``job`` in a second worker thread, jobs in order (the hillshade strips)."""
        self.side_jobs.append(self.side_pool.submit(job))

    def wait(self) -> None:
        pending, self.pending = self.pending, []
        errors = [e for job in pending if (e := job.exception()) is not None]  # both finished
        if errors:  # before an error is raised: no writer left running
            raise errors[0]

    def finish(self, names: tuple[str, ...]) -> list[Future[None]]:
        """COG copies of the layers ``names`` (all scenarios), two at a time."""
        self.wait()
        for job in self.side_jobs:
            job.result()
        self.side_jobs.clear()
        done = [t for (n, _), t in self.tifs.items() if n in names]
        for key in [k for k in self.tifs if k[0] in names]:
            del self.tifs[key]
        return [self.cog_pool.submit(t.finish) for t in done]

    def close_netcdf(self, coords: Mapping[str, Arr]) -> None:
        """Close the NetCDF (setting ``coords``) and flush it to disk, once every strip is in."""
        nc, self.nc = self.nc, None
        if nc is not None:
            nc.close(coords, flush=True)

    def close(self, coords: Mapping[str, Arr] | None = None) -> None:
        """Wait for the writers, remove unfinished temporaries, close the NetCDF (setting
        ``coords``); also after a failure (a writer's error is raised after the clean-up)."""
        try:
            self.wait()
        finally:
            for pool in (self.side_pool, self.cog_pool, self.tif_pool, self.pool):
                pool.shutdown()
            for t in self.tifs.values():
                t.abort()
            if self.nc is not None:
                self.nc.close(coords)
