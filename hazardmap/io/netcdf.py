"""The NetCDF writer (CF-1.8) and reader of results (:func:`open_result`).

NetCDF is CF-1.8 with no error from the IOOS compliance checker (``cf:1.8``): categorical
layers are stored as ``short`` (CF-1.8 has no unsigned types) with ``_FillValue = 255``,
coordinates without ``_FillValue``, the grid mapping as ``int``, and a ``history``
attribute. The scenario (and comparison pair) names stay string coordinate variables, so
``xr.open_dataset(...).sel(scenario="hs40")`` works on the file (CF purists would make
them label variables, CF §6.1; the checker only skips its monotonicity test on them).
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Sequence
from contextlib import nullcontext
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import dask.array as dsa
import h5py
import netCDF4
import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.backend import compute_in_groups, is_lazy
from hazardmap.fields.layers import FLAG_NODATA
from hazardmap.io import hdf5_chunks
from hazardmap.io.encoding import filled
from hazardmap.io.geotiff import FLOAT_NODATA
from hazardmap.io.staging import start_writeback
from hazardmap.io.styles import is_categorical
from hazardmap.version import __version__

#: NetCDF compression (zlib + shuffle; level chosen for speed, see benchmarks/).
NETCDF_COMPRESSION = {"zlib": True, "complevel": 1, "shuffle": True}

#: NetCDF codecs (``[output] netcdf_compression``), measured on a 4096² float32 layer:
#: zlib level 1 + shuffle 1.04 s (readable by every netCDF/GDAL/QGIS; the default);
#: zstd level 1 + shuffle 0.17 s, 45 % larger, but only readers with HDF5's zstd filter
#: plugin can open it (system GDAL 3.6 / QGIS usually cannot); none: fastest, largest.
NETCDF_CODECS: dict[str, dict[str, Any]] = {
    "zlib": NETCDF_COMPRESSION,
    "zstd": {"compression": "zstd", "complevel": 1, "shuffle": True},
    "none": {},
}


# --------------------------------------------------------------------------- NetCDF


def _encoding(da: xr.DataArray, codec: str = "zlib") -> dict[str, Any]:
    enc: dict[str, Any] = dict(NETCDF_CODECS[codec])
    if is_categorical(da):
        enc.update(dtype="int16", _FillValue=np.int16(FLAG_NODATA))
    elif np.issubdtype(da.dtype, np.floating):
        enc.update(dtype="float32", _FillValue=np.float32(FLOAT_NODATA))
    elif da.dtype == np.bool_:
        enc.update(dtype="int8")
    elif np.issubdtype(da.dtype, np.integer) and da.dtype not in (np.int8, np.int16, np.int32):
        enc.update(dtype="int32")
    if da.ndim >= 2:
        chunks = [1] * (da.ndim - 2) + [min(da.shape[-2], 512), min(da.shape[-1], 512)]
        enc["chunksizes"] = tuple(chunks)
    return enc


def cf_dataset(ds: xr.Dataset, codec: str = "zlib") -> tuple[xr.Dataset, dict[str, dict[str, Any]]]:
    """The Dataset as written to NetCDF (a shallow copy) and its encoding, CF-1.8 clean.

    - categorical layers: ``short`` with ``_FillValue`` 255 and ``flag_values`` of the same
      type (CF §2.2 has no unsigned types in CF-1.8; §3.5 flag type = variable type);
    - coordinates ``x``/``y`` without ``_FillValue`` (CF §2.5.1), grid mapping as ``int``;
    - string coordinates (``scenario``, ``pair``) as NetCDF-4 strings;
    - ``history`` records the writer and time (CF §2.6.2), unless already given.
    """
    out = ds.copy()
    for name, da in out.data_vars.items():
        if is_categorical(da):
            out[name].attrs["flag_values"] = np.asarray(da.attrs["flag_values"], dtype=np.int16)
    out.attrs.setdefault(
        "history",
        f"{datetime.now(UTC).strftime('%Y-%m-%dT%H:%M:%SZ')} written by hazardmap {__version__}",
    )
    encoding = {str(n): _encoding(da, codec) for n, da in out.data_vars.items()}
    for name, coord in out.coords.items():
        if name in ("x", "y"):
            encoding[str(name)] = {"_FillValue": None}
        elif coord.dtype.kind in "OUS":
            encoding[str(name)] = {"dtype": str}
    if "spatial_ref" in out.coords:
        encoding["spatial_ref"] = {"dtype": "int32"}
    return _time_axis(out, encoding)


# --- issue 17: a time-series run's ``time`` coordinate becomes the file's dimension --------
#: Units and calendar of CF time variables written by hazardmap.
TIME_UNITS = "hours since 1970-01-01"
TIME_CALENDAR = "proleptic_gregorian"


def _time_axis(
    out: xr.Dataset, encoding: dict[str, dict[str, Any]]
) -> tuple[xr.Dataset, dict[str, dict[str, Any]]]:
    """A ``time`` coordinate on ``scenario`` (a series run) becomes the dimension of the file
    (xarray, GDAL and QGIS's temporal controller see a time axis; ``scenario`` stays an
    auxiliary coordinate on it); time variables get CF units and calendar."""
    if "time" in out.coords and out["time"].dims == ("scenario",):
        out = out.swap_dims({"scenario": "time"})
        encoding["time"] = {"units": TIME_UNITS, "calendar": TIME_CALENDAR, "_FillValue": None}
        encoding["time"]["dtype"] = "float64"
    for name, da in out.data_vars.items():
        if da.dtype.kind == "M":  # e.g. first_triggerable: NaT written as the fill value
            encoding[str(name)] = {
                **{k: v for k, v in encoding[str(name)].items() if k != "dtype"},
                "units": TIME_UNITS,
                "calendar": TIME_CALENDAR,
                "dtype": "float64",
                "_FillValue": np.float64(FLOAT_NODATA),
            }
    return out, encoding


def _scenario_axis(ds: xr.Dataset) -> xr.Dataset:
    """Back to the in-memory layout: the ``scenario`` dimension, ``time`` a coordinate on it."""
    if "time" in ds.dims and "scenario" in ds.coords and ds["scenario"].dims == ("time",):
        swapped = ds.swap_dims({"time": "scenario"})
        swapped.set_close(ds.close)  # closing the result closes the file
        return swapped
    return ds


# --- end issue 17 ----------------------------------------------------------------------------


def write_netcdf(ds: xr.Dataset, path: Path, codec: str = "zlib") -> None:
    """Write the hazard Dataset as CF-1.8 NetCDF-4 (GDAL/QGIS georeference every variable).

    The file's structure (dimensions, coordinates, attributes, CF encoding, chunks and
    filters) is created by xarray + netCDF4; with the default codec the grids are then
    stored by :mod:`hazardmap.io.hdf5_chunks` (shuffle + deflate of each 512² chunk in a
    thread pool, HDF5 direct chunk writes: the same standard filters, the same values, ~10×
    faster than HDF5's one-thread deflate). A dask-backed Dataset is written block by block.

    Args:
        ds: the hazard Dataset.
        path: the ``.nc`` to write.
        codec: ``"zlib"`` (default, every reader), ``"zstd"`` or ``"none"``; see
            :data:`NETCDF_CODECS`.
    """
    out, encoding = cf_dataset(ds, codec)
    # datetimes (season onsets) are CF-encoded by xarray: loaded and written with the structure
    encoded = [str(n) for n, v in out.data_vars.items() if v.ndim >= 2 and v.dtype.kind in "mM"]
    for name in encoded:
        out[name] = out[name].load()
    grids = [str(n) for n, v in out.data_vars.items() if v.ndim >= 2 and str(n) not in encoded]
    lazy = [n for n in grids if is_lazy(out[n])]
    if codec != "zlib" and not lazy:  # other filters: HDF5 (and its plugins) encode
        out.to_netcdf(path, engine="netcdf4", format="NETCDF4", encoding=encoding)
        return
    write_structure(out, encoding, path, grids if codec == "zlib" else lazy)
    with h5py.File(path, "r+") if codec == "zlib" else nullcontext() as f:
        for name in (n for n in grids if n not in lazy and f is not None):
            _write_eager(f, name, out[name])
            start_writeback(path)  # to disk while the rest is written (session 10)
    if lazy:  # a time series (issue 17): one step at a time
        _write_netcdf_blocks(out, path, lazy, direct=codec == "zlib", by_step="time" in out.dims)


def placeholder(shape: tuple[int, ...], dtype: Any, chunks: tuple[int, ...]) -> dsa.Array:
    """A lazy array standing for data written later, never computed (:func:`write_structure`).
    Issue 13: named, so dask does not hash its arguments (tokenize: ~0.5 ms a call, more for
    a process's first, whose cloudpickle scans the loaded modules)."""
    name = f"placeholder-{uuid.uuid4().hex}"
    empty: dsa.Array = dsa.empty(shape, dtype=dtype, chunks=chunks, name=name)
    return empty


def write_structure(
    out: xr.Dataset, encoding: dict[str, dict[str, Any]], path: Path, deferred: Sequence[str] = ()
) -> None:
    """The whole file but the ``deferred`` variables' data and any lazy variable's (lazy
    placeholders, never computed): dimensions, coordinates, attributes, chunks, filters."""
    shell = out.copy()
    for name in deferred:
        da = out[name]
        if not is_lazy(da):
            shell[name] = da.copy(data=placeholder(da.shape, da.dtype, da.shape))
    # xarray's own steps of to_netcdf: the numpy variables are written, the placeholders'
    # writes are kept by a writer never synced (never computed); then the file is closed
    # (session 11: to_netcdf(compute=False) kept it open in a reference cycle, which took a
    # full gc.collect, 0.1-0.2 s holding the GIL, to close)
    opener: Any = xr.backends.NetCDF4DataStore.open  # untyped in xarray
    store = opener(path, mode="w", format="NETCDF4")
    try:
        shell.dump_to_store(store, encoding=encoding)
    finally:
        store.close()


def _stored(
    block: npt.NDArray[Any], dtype: np.dtype[Any], categorical: bool, finite: bool = False
) -> Any:
    """A block as stored: NaN (``finite``: any non-finite value) → the float ``_FillValue``,
    as xarray's CF encoding (netCDF4's masking) stores it; classes as int16 (255 stays the
    fill value); booleans as int8."""
    if not categorical and block.dtype.kind == "f":
        return filled(block, dtype, FLOAT_NODATA, nonfinite=finite)
    return block.astype(dtype, copy=False)


def _write_eager(f: h5py.File, name: str, da: xr.DataArray) -> None:
    """An in-memory variable, a band of chunk rows at a time (bounded temporaries)."""
    dset = f[name]
    values, categorical = np.asarray(da.values), is_categorical(da)
    rows = int(dset.chunks[-2]) * max(1, (os.cpu_count() or 1))
    lead = list(np.ndindex(*values.shape[:-2]))
    for idx in lead:
        for r0 in range(0, values.shape[-2], rows):
            band = values[(*idx, slice(r0, r0 + rows))]
            stored = _stored(band[(None,) * len(idx)], dset.dtype, categorical)
            hdf5_chunks.write_block(dset, stored, (*idx, r0, 0))


def _write_netcdf_blocks(
    out: xr.Dataset, path: Path, lazy: list[str], direct: bool, by_step: bool = False
) -> None:
    """Write a dask-backed Dataset block by block: memory bounded by a few blocks.

    Each group of blocks (one per core) is computed once for all variables (one dask graph
    for the whole file would let shared intermediates — terrain blocks feeding every layer —
    pile up in memory) and stored by :func:`hazardmap.io.hdf5_chunks.write_block` (blocks on
    the 512² chunk grid; others by an ordinary HDF5 write), or with netCDF4 unless
    ``direct`` (other codecs than zlib: their HDF5 filter plugins come with netCDF4).
    ``by_step`` (a time series, issue 17): a group's blocks are computed one step (index of
    the leading dimensions) at a time, so memory is bounded by one step's blocks, whatever
    the number of steps; without it every scenario of a block is computed at once (the
    scenarios share the block's terrain intermediates).
    """
    rows = np.cumsum((0, *out.chunks["y"]))
    cols = np.cumsum((0, *out.chunks["x"]))
    blocks = [
        (slice(int(rows[i]), int(rows[i + 1])), slice(int(cols[j]), int(cols[j + 1])))
        for i in range(len(rows) - 1)
        for j in range(len(cols) - 1)
    ]
    group = max(1, os.cpu_count() or 1)
    units = _step_units(out, lazy) if by_step else [[(n, _all_leading(out[n])) for n in lazy]]
    with h5py.File(path, "r+") if direct else netCDF4.Dataset(path, "a") as f:
        for k in range(0, len(blocks), group):
            part = blocks[k : k + group]
            for unit in units:
                tasks = [out[n].data[(*lead, rs, cs)] for rs, cs in part for n, lead in unit]
                values = compute_in_groups(tasks, group=len(tasks))  # one compute per group
                for b, (rs, cs) in enumerate(part):
                    for v, (name, lead) in enumerate(unit):
                        block = np.asarray(values[b * len(unit) + v])
                        categorical = is_categorical(out[name])
                        if direct:
                            _write_block(f[name], block, rs, cs, categorical, lead)
                        else:
                            f[name][(*lead, rs, cs)] = _netcdf_values(block, categorical)


def _netcdf_values(block: npt.NDArray[Any], categorical: bool) -> Any:
    """A block as netCDF4 writes it (auto-masking on): classes as int16 (255 stays the fill
    value), floats masked where not finite (written as the variable's _FillValue)."""
    if categorical:
        return block.astype(np.int16)
    return np.ma.masked_invalid(block.astype(np.float32))


def _write_block(
    dset: h5py.Dataset,
    block: npt.NDArray[Any],
    rs: slice,
    cs: slice,
    categorical: bool,
    lead: tuple[slice, ...] = (),
) -> None:
    stored = _stored(block, dset.dtype, categorical, finite=True)
    starts = [int(s.start or 0) for s in lead] + [0] * (block.ndim - 2 - len(lead))
    offset = (*starts, int(rs.start), int(cs.start))
    try:
        hdf5_chunks.write_block(dset, stored, offset)
    except ValueError:  # not on the chunk grid: HDF5 filters it (one thread)
        dset[(*lead, ..., rs, cs)] = stored


# --- issue 17: a time series written one step at a time ---------------------------------------
Lead = tuple[slice, ...]


def _all_leading(da: xr.DataArray) -> Lead:
    """Every index of the leading (non-spatial) dimensions."""
    return (slice(None),) * (da.ndim - 2)


def _step_units(out: xr.Dataset, lazy: list[str]) -> list[list[tuple[str, Lead]]]:
    """The lazy variables by step: for each index of the leading dimensions (``time``,
    ``pair``: step ``k`` of every variable together), each variable's one-step slice; the
    (y, x) variables with the first step."""
    units: dict[tuple[int, ...], list[tuple[str, Lead]]] = {}
    for name in lazy:
        shape = out[name].shape[:-2]
        for idx in np.ndindex(*shape):  # one empty index for a (y, x) variable
            one_step = tuple(slice(i, i + 1) for i in idx)
            units.setdefault(idx if shape else (0,), []).append((name, one_step))
    return list(units.values())


#: Chunk cache (bytes) per variable of a NetCDF read chunk after chunk, each chunk once.
READ_ONCE_CACHE_BYTES = 2**20


def open_read_once(path: Path, chunks: dict[str, int] | None, **kwargs: Any) -> xr.Dataset:
    """Open a NetCDF lazily for reading each chunk about once (a series' steps, streamed).

    netCDF-C keeps up to 64 MiB of decoded chunks per variable (its default chunk cache):
    read once, a series' chunks would stay there, ~one step of every variable per step, up
    to 64 MiB each. Here each variable's cache is :data:`READ_ONCE_CACHE_BYTES`.
    """
    opener: Any = xr.backends.NetCDF4DataStore.open  # untyped in xarray
    store = opener(path)
    for var in store.ds.variables.values():
        var.set_var_chunk_cache(size=READ_ONCE_CACHE_BYTES)
    return xr.open_dataset(store, chunks=chunks, **kwargs)


# --- end issue 17 ------------------------------------------------------------------------------


def open_result(path: Path, chunks: dict[str, int] | None = None) -> xr.Dataset:
    """Open a ``hazard.nc`` (lazily with ``chunks``) with its CRS from the grid mapping;
    each chunk is meant to be read about once (:func:`open_read_once`: a small chunk cache)."""
    ds = open_read_once(path, chunks, decode_coords="all")
    for name in ds.data_vars:
        if "flag_values" in ds[name].attrs and ds[name].dtype != np.uint8:
            ds[name] = ds[name].fillna(FLAG_NODATA).astype(np.uint8)
    return _scenario_axis(ds)  # issue 17
