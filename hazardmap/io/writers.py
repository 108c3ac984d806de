"""Writers: CF-1.8 NetCDF, Cloud-Optimized GeoTIFF per layer, summary JSON.

Every output carries its georeferencing (CRS, transform), units, long names and, for
categorical layers, the meaning of each value (CF ``flag_values``/``flag_meanings`` in
NetCDF; a colour table, category names and ``CATEGORY_<n>`` tags in GeoTIFF, plus a QGIS
``.qml`` style). Float nodata is written as :data:`FLOAT_NODATA`, categorical nodata as 255.

GeoTIFFs are Cloud-Optimized (GDAL's COG driver): 256 × 256 tiles, internal overviews
(``MODE`` resampling for classes, ``NEAREST`` for circular angles, ``AVERAGE`` otherwise),
ZSTD with a predictor. The layer is first built in memory (``/vsimem``) with every tag,
then copied once with the COG driver, so the header stays COG-valid. GDAL has no TIFF tag
for category names; they go to the PAM sidecar ``<name>.tif.aux.xml`` (``<CategoryNames>``),
which GDAL/QGIS read with the file (``gdalinfo`` lists them under "Categories").

NetCDF is CF-1.8 with no error from the IOOS compliance checker (``cf:1.8``): categorical
layers are stored as ``short`` (CF-1.8 has no unsigned types) with ``_FillValue = 255``,
coordinates without ``_FillValue``, the grid mapping as ``int``, and a ``history``
attribute. The scenario (and comparison pair) names stay string coordinate variables, so
``xr.open_dataset(...).sel(scenario="hs40")`` works on the file (CF purists would make
them label variables, CF §6.1; the checker only skips its monotonicity test on them).
"""

from __future__ import annotations

import gc
import json
import logging
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import dask
import dask.array as dsa
import netCDF4
import numpy as np
import numpy.typing as npt
import rasterio
import rasterio.shutil
import xarray as xr
from rasterio.io import MemoryFile
from rasterio.windows import Window

from hazardmap import __version__
from hazardmap.fields.grid import grid_crs
from hazardmap.fields.hazard import FLAG_NODATA
from hazardmap.io.styles import class_colours, class_meanings, is_categorical, write_qml

log = logging.getLogger(__name__)

#: Nodata of float layers in NetCDF and GeoTIFF (also the DEM's nodata in the sample data).
FLOAT_NODATA = -9999.0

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

#: COG creation options (GDAL COG driver): tiles, ZSTD with a predictor (2 for integer,
#: 3 for float layers, chosen by ``PREDICTOR=YES``), overviews down to one tile.
COG_OPTIONS: dict[str, Any] = {
    "blocksize": 256,
    "compress": "ZSTD",
    "level": 3,
    "predictor": "YES",
    "bigtiff": "IF_SAFER",
    "overviews": "AUTO",
}

#: Layers holding angles on a circle (degrees): overviews pick, never average, them.
CIRCULAR_LAYERS = frozenset({"aspect"})

__all__ = [
    "CIRCULAR_LAYERS",
    "COG_OPTIONS",
    "FLOAT_NODATA",
    "geotiff_layers",
    "is_categorical",
    "overview_resampling",
    "write_geotiff",
    "write_json",
    "write_netcdf",
]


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
    return out, encoding


def write_netcdf(ds: xr.Dataset, path: Path, codec: str = "zlib") -> None:
    """Write the hazard Dataset as CF-1.8 NetCDF-4 (GDAL/QGIS georeference every variable).

    Args:
        ds: the hazard Dataset.
        path: the ``.nc`` to write.
        codec: ``"zlib"`` (default, every reader), ``"zstd"`` or ``"none"``; see
            :data:`NETCDF_CODECS`.
    """
    out, encoding = cf_dataset(ds, codec)
    lazy = [n for n, v in out.data_vars.items() if isinstance(v.data, dsa.Array)]
    if not lazy:
        out.to_netcdf(path, engine="netcdf4", format="NETCDF4", encoding=encoding)
        return
    _write_netcdf_blocks(out, encoding, path, [str(n) for n in lazy])


def _write_netcdf_blocks(
    out: xr.Dataset, encoding: dict[str, dict[str, Any]], path: Path, lazy: list[str]
) -> None:
    """Write a dask-backed Dataset block by block: memory bounded by a few blocks.

    xarray creates the file (dimensions, coordinates, attributes, CF encoding) without
    computing the data; then each group of blocks (one per core) is computed once for all
    variables and written into place with netCDF4. One dask graph for the whole file would
    let shared intermediates (terrain blocks feeding every layer) pile up in memory.
    """
    structure = out.to_netcdf(
        path, engine="netcdf4", format="NETCDF4", encoding=encoding, compute=False
    )
    del structure  # the file is complete but for the lazy data, written below
    gc.collect()  # closes xarray's handle on the file
    rows = np.cumsum((0, *out.chunks["y"]))
    cols = np.cumsum((0, *out.chunks["x"]))
    blocks = [
        (slice(int(rows[i]), int(rows[i + 1])), slice(int(cols[j]), int(cols[j + 1])))
        for i in range(len(rows) - 1)
        for j in range(len(cols) - 1)
    ]
    group = max(1, os.cpu_count() or 1)
    with netCDF4.Dataset(path, "a") as nc:
        for k in range(0, len(blocks), group):
            part = blocks[k : k + group]
            values = dask.compute(*[out[n].data[..., rs, cs] for rs, cs in part for n in lazy])
            for b, (rs, cs) in enumerate(part):
                for v, name in enumerate(lazy):
                    block = np.asarray(values[b * len(lazy) + v])
                    nc[name][..., rs, cs] = _netcdf_values(block, is_categorical(out[name]))


def _netcdf_values(block: npt.NDArray[Any], categorical: bool) -> Any:
    """A block as netCDF4 writes it (auto-masking on): classes as int16 (255 stays the fill
    value), floats masked where not finite (written as the variable's _FillValue)."""
    if categorical:
        return block.astype(np.int16)
    return np.ma.masked_invalid(block.astype(np.float32))


# --------------------------------------------------------------------------- GeoTIFF


def overview_resampling(da: xr.DataArray) -> str:
    """Overview resampling of a layer: MODE (classes), NEAREST (angles), AVERAGE (rest)."""
    if is_categorical(da):
        return "MODE"
    if da.name in CIRCULAR_LAYERS:
        return "NEAREST"
    return "AVERAGE"


def band_statistics(values: npt.NDArray[np.floating]) -> dict[str, str]:
    """GDAL ``STATISTICS_*`` band tags of the finite cells (none if there are none)."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {}
    stats = {
        "STATISTICS_MINIMUM": float(finite.min()),
        "STATISTICS_MAXIMUM": float(finite.max()),
        "STATISTICS_MEAN": float(finite.mean(dtype=np.float64)),
        "STATISTICS_STDDEV": float(finite.std(dtype=np.float64)),
        "STATISTICS_VALID_PERCENT": 100.0 * finite.size / values.size,
    }
    return {k: repr(v) for k, v in stats.items()}


def write_geotiff(da: xr.DataArray, path: Path, tags: Mapping[str, str] | None = None) -> None:
    """Write one (y, x) layer as a Cloud-Optimized GeoTIFF with nodata, units and legend.

    Categorical layers (CF flags): uint8, nodata 255, colour table, ``CATEGORY_<n>`` tags,
    category names in ``<path>.aux.xml`` and a QGIS style ``<name>.qml``. Float layers:
    float32, nodata :data:`FLOAT_NODATA`, unit, ``STATISTICS_*`` tags (and a ``.qml`` for
    ``stress_ratio``). Both: band description = ``long_name``, dataset ``tags``.

    A dask-backed layer is written block by block (bounded memory): into a tiled temporary
    GeoTIFF beside ``path``, then copied once with the COG driver.

    Args:
        da: the layer, (y, x), with CRS and transform (rioxarray) and CF attributes.
        path: the ``.tif`` to write.
        tags: dataset tags (e.g. ``hazardmap_version``, ``data_attribution``).
    """
    categorical = is_categorical(da)
    ny, nx = da.shape
    profile = {
        "driver": "GTiff",
        "width": nx,
        "height": ny,
        "count": 1,
        "dtype": "uint8" if categorical else "float32",
        "nodata": float(FLAG_NODATA) if categorical else FLOAT_NODATA,
        "crs": grid_crs(da).to_wkt(),
        "transform": da.rio.transform(),
    }
    band_tags = {k: str(v) for k, v in da.attrs.items() if k in ("units", "long_name")}
    if categorical:
        band_tags.update(_category_tags(da))
    if isinstance(da.data, dsa.Array):
        _write_geotiff_blocks(da, path, profile, band_tags, dict(tags or {}))
    else:
        values = np.asarray(da.values)
        if not categorical:
            band_tags.update(band_statistics(values.astype(np.float32)))
        with MemoryFile() as mem:
            with mem.open(**profile) as src:
                src.write(_encode(values, categorical), 1)
                _band_metadata(src, da, band_tags, dict(tags or {}))
            with mem.open() as src:
                _copy_cog(src, path, da)
    if categorical:
        write_category_names(path, _category_names(da))
    write_qml(da, path)


def _encode(values: npt.NDArray[Any], categorical: bool) -> npt.NDArray[Any]:
    """A block as written: uint8 classes, or float32 with nodata for non-finite values."""
    if categorical:
        return values.astype(np.uint8)
    return np.where(np.isfinite(values), values, FLOAT_NODATA).astype(np.float32)


def _band_metadata(
    dst: Any, da: xr.DataArray, band_tags: dict[str, str], tags: dict[str, str]
) -> None:
    dst.set_band_description(1, str(da.attrs.get("long_name", da.name)))
    if "units" in da.attrs:
        dst.set_band_unit(1, str(da.attrs["units"]))
    if is_categorical(da):
        dst.write_colormap(1, _colour_table(da))
    dst.update_tags(1, **band_tags)
    dst.update_tags(**tags)


def _copy_cog(src: Any, path: Path, da: xr.DataArray) -> None:
    rasterio.shutil.copy(
        src, str(path), driver="COG", overview_resampling=overview_resampling(da), **COG_OPTIONS
    )


def _write_geotiff_blocks(
    da: xr.DataArray,
    path: Path,
    profile: dict[str, Any],
    band_tags: dict[str, str],
    tags: dict[str, str],
) -> None:
    """Windowed write of a dask-backed layer, with statistics accumulated per block."""
    categorical = is_categorical(da)
    tmp = path.with_name(f".{path.name}.blocks.tif")
    data = da.data
    rows = np.cumsum((0, *data.chunks[0]))
    cols = np.cumsum((0, *data.chunks[1]))
    count, total, total_sq = 0, 0.0, 0.0
    lo, hi = np.inf, -np.inf
    try:
        with rasterio.open(
            tmp,
            "w",
            tiled=True,
            blockxsize=512,
            blockysize=512,
            compress="zstd",
            zstd_level=1,
            bigtiff="if_safer",
            **profile,
        ) as dst:
            for i, j in np.ndindex(*data.numblocks):
                block = np.asarray(data.blocks[i, j].compute())
                window = Window(int(cols[j]), int(rows[i]), block.shape[1], block.shape[0])
                dst.write(_encode(block, categorical), 1, window=window)
                if not categorical:
                    finite = block[np.isfinite(block)].astype(np.float64)
                    if finite.size:
                        count += finite.size
                        total += float(finite.sum())
                        total_sq += float((finite * finite).sum())
                        lo, hi = min(lo, float(finite.min())), max(hi, float(finite.max()))
            if count:
                mean = total / count
                band_tags.update(
                    {
                        "STATISTICS_MINIMUM": repr(lo),
                        "STATISTICS_MAXIMUM": repr(hi),
                        "STATISTICS_MEAN": repr(mean),
                        "STATISTICS_STDDEV": repr(
                            float(np.sqrt(max(total_sq / count - mean**2, 0)))
                        ),
                        "STATISTICS_VALID_PERCENT": repr(
                            100.0 * count / (data.shape[0] * data.shape[1])
                        ),
                    }
                )
            _band_metadata(dst, da, band_tags, tags)
        with rasterio.open(tmp) as src:
            _copy_cog(src, path, da)
    finally:
        tmp.unlink(missing_ok=True)


def _category_tags(da: xr.DataArray) -> dict[str, str]:
    meanings = class_meanings(da)
    tags = {f"CATEGORY_{v}": m for v, m in meanings.items()}
    tags["flag_values"] = " ".join(map(str, meanings))
    tags["flag_meanings"] = " ".join(meanings.values())
    return tags


def _category_names(da: xr.DataArray) -> list[str]:
    """GDAL category names: entry i names value i (empty for values without a class)."""
    meanings = class_meanings(da)
    return [meanings.get(i, "") for i in range(max(meanings) + 1)]


def _colour_table(da: xr.DataArray) -> dict[int, tuple[int, int, int, int]]:
    colours = class_colours(da)
    colours.setdefault(FLAG_NODATA, (0, 0, 0, 0))
    return {int(k): v for k, v in colours.items()}


def aux_xml_path(path: Path) -> Path:
    """GDAL's PAM sidecar of a raster: ``<name>.tif.aux.xml``."""
    return Path(f"{path}.aux.xml")


def write_category_names(path: Path, names: list[str], band: int = 1) -> Path:
    """Add GDAL category names of ``band`` to the raster's PAM sidecar (merging if present).

    rasterio has no ``SetCategoryNames``; GDAL keeps GeoTIFF category names in the PAM
    ``.aux.xml`` anyway, so writing it directly is what GDAL itself would do.
    """
    aux = aux_xml_path(path)
    root = ET.parse(aux).getroot() if aux.exists() else ET.Element("PAMDataset")
    el = next(
        (b for b in root.iter("PAMRasterBand") if b.get("band") == str(band)),
        None,
    )
    if el is None:
        el = ET.SubElement(root, "PAMRasterBand", band=str(band))
    for old in el.findall("CategoryNames"):
        el.remove(old)
    cats = ET.SubElement(el, "CategoryNames")
    for name in names:
        ET.SubElement(cats, "Category").text = name
    tree = ET.ElementTree(root)
    ET.indent(tree)
    tree.write(aux, encoding="utf-8", xml_declaration=False)
    return aux


def write_json(obj: Any, path: Path) -> None:
    """Write JSON (UTF-8, indented)."""
    path.write_text(json.dumps(obj, indent=2, ensure_ascii=False, default=_json_default) + "\n")


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def geotiff_layers(ds: xr.Dataset, names: Iterable[str]) -> list[str]:
    """The layers among ``names`` present in ``ds``."""
    return [n for n in names if n in ds.data_vars]
