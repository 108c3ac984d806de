"""Writers: CF-1.8 NetCDF, GeoTIFF per layer, summary JSON.

Every output carries its georeferencing (CRS, transform), units, long names and, for
categorical layers, the meaning of each value (CF ``flag_values``/``flag_meanings`` in
NetCDF; a colour table and category tags in GeoTIFF). Float nodata is written as
:data:`FLOAT_NODATA`, categorical nodata as 255.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
import xarray as xr

from hazardmap.fields.grid import grid_crs
from hazardmap.fields.hazard import FLAG_NODATA
from hazardmap.kernels.classification import CLASS_COLOURS

log = logging.getLogger(__name__)

#: Nodata of float layers in NetCDF and GeoTIFF (also the DEM's nodata in the sample data).
FLOAT_NODATA = -9999.0

#: NetCDF compression (zlib + shuffle; level chosen for speed, see benchmarks/).
NETCDF_COMPRESSION = {"zlib": True, "complevel": 4, "shuffle": True}

#: GeoTIFF creation options: tiled, ZSTD-compressed with a predictor.
GEOTIFF_OPTIONS: dict[str, Any] = {
    "driver": "GTiff",
    "tiled": True,
    "blockxsize": 256,
    "blockysize": 256,
    "compress": "zstd",
    "zstd_level": 9,
    "bigtiff": "if_safer",
}

FLAG_COLOURS = {
    0: (255, 255, 255, 0),
    1: (220, 30, 30, 255),
}


def is_categorical(da: xr.DataArray) -> bool:
    """True for uint8 flag layers (CF ``flag_values``)."""
    return "flag_values" in da.attrs


def _encoding(da: xr.DataArray) -> dict[str, Any]:
    enc: dict[str, Any] = dict(NETCDF_COMPRESSION)
    if is_categorical(da):
        enc.update(dtype="uint8", _FillValue=np.uint8(FLAG_NODATA))
    elif np.issubdtype(da.dtype, np.floating):
        enc.update(dtype="float32", _FillValue=np.float32(FLOAT_NODATA))
    if da.ndim >= 2:
        chunks = [1] * (da.ndim - 2) + [min(da.shape[-2], 512), min(da.shape[-1], 512)]
        enc["chunksizes"] = tuple(chunks)
    return enc


def write_netcdf(ds: xr.Dataset, path: Path) -> None:
    """Write the hazard Dataset as CF-1.8 NetCDF-4 (GDAL/QGIS georeference every variable)."""
    encoding = {name: _encoding(da) for name, da in ds.data_vars.items()}
    if "scenario" in ds.coords:
        encoding["scenario"] = {"dtype": str}
    ds.to_netcdf(path, engine="netcdf4", format="NETCDF4", encoding=encoding)


def write_geotiff(da: xr.DataArray, path: Path, tags: dict[str, str] | None = None) -> None:
    """Write one (y, x) layer as a tiled, compressed GeoTIFF with nodata, units and legend."""
    categorical = is_categorical(da)
    values = np.asarray(da.values)
    if categorical:
        data = values.astype(np.uint8)
        nodata: float = FLAG_NODATA
        dtype = "uint8"
        predictor = 2
    else:
        data = np.where(np.isfinite(values), values, FLOAT_NODATA).astype(np.float32)
        nodata, dtype, predictor = FLOAT_NODATA, "float32", 3
    ny, nx = data.shape
    profile = {
        **GEOTIFF_OPTIONS,
        "width": nx,
        "height": ny,
        "count": 1,
        "dtype": dtype,
        "nodata": nodata,
        "crs": grid_crs(da).to_wkt(),
        "transform": da.rio.transform(),
        "predictor": predictor,
    }
    if nx < 256 or ny < 256:
        profile.update(tiled=False)
        profile.pop("blockxsize")
        profile.pop("blockysize")
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(data, 1)
        dst.set_band_description(1, str(da.attrs.get("long_name", da.name)))
        if "units" in da.attrs:
            dst.set_band_unit(1, str(da.attrs["units"]))
        band_tags = {k: str(v) for k, v in da.attrs.items() if k in ("units", "long_name")}
        if categorical:
            band_tags.update(_category_tags(da))
            dst.write_colormap(1, _colour_table(str(da.name)))
        dst.update_tags(1, **band_tags)
        dst.update_tags(**(tags or {}))


def _category_tags(da: xr.DataArray) -> dict[str, str]:
    values = [int(v) for v in np.atleast_1d(da.attrs["flag_values"])]
    meanings = str(da.attrs["flag_meanings"]).split()
    tags = {f"CATEGORY_{v}": m for v, m in zip(values, meanings, strict=True)}
    tags["flag_values"] = " ".join(map(str, values))
    tags["flag_meanings"] = " ".join(meanings)
    return tags


def _colour_table(name: str) -> dict[int, tuple[int, int, int, int]]:
    colours = dict(CLASS_COLOURS) if name == "hazard_class" else dict(FLAG_COLOURS)
    colours.setdefault(FLAG_NODATA, (0, 0, 0, 0))
    return {int(k): v for k, v in colours.items()}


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
