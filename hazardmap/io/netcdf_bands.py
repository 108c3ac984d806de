"""Band views of ``hazard.nc`` for GDAL and QGIS: ``hazard_bands/<variable>.vrt``.

GDAL's netCDF driver (3.6, and still so in its current source: ``netCDFRasterBand::
CreateMetadataFromOtherVars``) labels each band of a variable on an extra dimension with
``NETCDF_DIM_<dim>=<value>`` read from the dimension's 1-D coordinate variable, for numeric
types only: a string (``NC_STRING``) or 2-D ``char`` label variable gives an empty value or
the band's index, and the driver never sets a band description. QGIS names a NetCDF band
from that metadata alone (``Band 1: scenario=``). A PAM sidecar ``hazard.nc.aux.xml``
with band descriptions is read by GDAL but rewritten without them the first time GDAL
saves statistics (the netCDF band serialises only statistics and histograms). So the names
go into a small GDAL VRT per variable (in a run: per layer also written as GeoTIFFs),
beside the NetCDF in ``hazard_bands/``, that reads its bands from
``NETCDF:"../hazard.nc":<variable>`` (relative: the output folder can be moved) and gives
each band

- the scenario name (or comparison pair) as its description, and ``scenario=<name>`` and
  the scenario's parameters (the auxiliary coordinates on that dimension) as metadata;
- nodata, units and, for class layers, ``Byte`` values with the colour table and category
  names of the GeoTIFFs (QGIS opens it paletted, not as a 3-band RGB).

``hazard.nc`` itself is unchanged (xarray still sees the ``scenario`` coordinate of names).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Collection
from pathlib import Path

import numpy as np
import xarray as xr

from hazardmap.fields.layers import FLAG_NODATA
from hazardmap.io.atomic import atomic_file
from hazardmap.io.styles import class_colours, class_meanings, is_categorical

#: The folder of the band views, beside ``hazard.nc``.
BANDS_DIR = "hazard_bands"

#: numpy dtype kind+size of a stored NetCDF variable → GDAL data type name.
_GDAL_TYPES = {
    "i1": "Int8",
    "u1": "Byte",
    "i2": "Int16",
    "u2": "UInt16",
    "i4": "Int32",
    "u4": "UInt32",
    "f4": "Float32",
    "f8": "Float64",
}


def band_labels(ds: xr.Dataset, dim: str) -> list[str] | None:
    """The names of the bands along ``dim`` as stored: its own string coordinate
    (``scenario``, ``pair``), else the ``scenario`` names on it (a series' ``time`` axis)."""
    for name in (dim, "scenario"):
        if name in ds.variables and ds[name].dims == (dim,) and ds[name].dtype.kind in "OUS":
            return [str(v) for v in ds[name].values]
    return None


def _band_metadata(ds: xr.Dataset, dim: str, index: int) -> dict[str, str]:
    """The auxiliary coordinates on ``dim`` at ``index`` (a scenario's parameters)."""
    meta: dict[str, str] = {}
    for name, coord in ds.coords.items():
        if coord.dims == (dim,):
            value = coord.values[index]
            if isinstance(value, float | np.floating) and not np.isfinite(value):
                continue
            meta[str(name)] = _text(value)
    return meta


def _text(value: object) -> str:
    """A coordinate value as band metadata (floats to 6 significant digits)."""
    if isinstance(value, float | np.floating):
        return f"{float(value):.6g}"
    if isinstance(value, np.datetime64):
        return str(np.datetime_as_string(value, unit="s"))
    return str(value.item() if isinstance(value, np.generic) else value)


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrs: str) -> ET.Element:
    el = ET.SubElement(parent, tag, attrs)
    if text is not None:
        el.text = text
    return el


def _metadata(parent: ET.Element, items: dict[str, str]) -> None:
    if items:
        md = _sub(parent, "Metadata")
        for key, value in items.items():
            _sub(md, "MDI", value, key=key)


def _geotransform(ds: xr.Dataset) -> str:
    """GDAL's geotransform: the grid mapping's ``GeoTransform``, else from the cell centres."""
    if "spatial_ref" in ds.variables and "GeoTransform" in ds["spatial_ref"].attrs:
        return ", ".join(str(ds["spatial_ref"].attrs["GeoTransform"]).split())
    x, y = np.asarray(ds["x"].values), np.asarray(ds["y"].values)
    dx = float(x[1] - x[0]) if x.size > 1 else 1.0
    dy = float(y[1] - y[0]) if y.size > 1 else -1.0
    return ", ".join(map(repr, (float(x[0]) - dx / 2, dx, 0.0, float(y[0]) - dy / 2, 0.0, dy)))


def _class_band(band: ET.Element, da: xr.DataArray) -> None:
    """Colour table (nodata transparent) and category names, as in the GeoTIFFs."""
    colours = class_colours(da)  # entries past the last class (and nodata 255): transparent
    table = _sub(band, "ColorTable")
    for value in range(max(colours) + 1):
        r, g, b, a = colours.get(value, (0, 0, 0, 0))
        _sub(table, "Entry", c1=str(r), c2=str(g), c3=str(b), c4=str(a))
    meanings = class_meanings(da)
    names = _sub(band, "CategoryNames")
    for value in range(max(meanings) + 1):
        _sub(names, "Category", meanings.get(value, ""))


def _band_type(da: xr.DataArray) -> tuple[str, str | None]:
    """The VRT band's GDAL type and nodata: classes as Byte with 255, others as stored."""
    if is_categorical(da):
        return "Byte", str(FLAG_NODATA)
    stored = np.dtype(da.encoding.get("dtype", da.dtype))
    fill = da.encoding.get("_FillValue", da.attrs.get("_FillValue"))
    nodata = None if fill is None or stored.kind not in "iuf" else repr(float(fill))
    return _GDAL_TYPES.get(f"{stored.kind}{stored.itemsize}", "Float64"), nodata


def variable_vrt(ds: xr.Dataset, name: str, source: str) -> ET.Element:
    """The VRT of variable ``name`` (dims (d, y, x)) with one described band per ``d``."""
    da = ds[name]
    dim = str(da.dims[0])
    labels = band_labels(ds, dim) or [str(i + 1) for i in range(da.shape[0])]
    root = ET.Element("VRTDataset", rasterXSize=str(da.shape[-1]), rasterYSize=str(da.shape[-2]))
    if "spatial_ref" in ds.variables and "crs_wkt" in ds["spatial_ref"].attrs:
        _sub(root, "SRS", str(ds["spatial_ref"].attrs["crs_wkt"]), dataAxisToSRSAxisMapping="1,2")
    _sub(root, "GeoTransform", _geotransform(ds))
    _metadata(root, {k: str(da.attrs[k]) for k in ("long_name", "units") if k in da.attrs})
    dtype, nodata = _band_type(da)
    for i, label in enumerate(labels):
        band = _sub(root, "VRTRasterBand", dataType=dtype, band=str(i + 1))
        _sub(band, "Description", label)
        _metadata(band, {dim: label, **_band_metadata(ds, dim, i)})
        if nodata is not None:
            _sub(band, "NoDataValue", nodata)
        if "units" in da.attrs:
            _sub(band, "UnitType", str(da.attrs["units"]))
        if is_categorical(da):
            _class_band(band, da)
        src = _sub(band, "SimpleSource")
        _sub(src, "SourceFilename", source, relativeToVRT="1")
        _sub(src, "SourceBand", str(i + 1))
    return root


def banded_variables(ds: xr.Dataset) -> list[str]:
    """The variables GDAL shows as several bands: (d, y, x) with d not a spatial axis."""
    return [
        str(n)
        for n, v in ds.data_vars.items()
        if v.ndim == 3 and v.dims[1:] == ("y", "x") and v.dtype.kind not in "mMOSU"
    ]


def write_band_views(nc_path: Path, layers: Collection[str] | None = None) -> list[Path]:
    """Write ``<nc_path's folder>/hazard_bands/<variable>.vrt`` for every banded variable
    of the NetCDF ``nc_path`` (as stored: read back from the file), or only for those in
    ``layers`` (a run: the layers it writes as GeoTIFFs); returns the paths written."""
    nc_path = Path(nc_path)
    out_dir = nc_path.parent / BANDS_DIR
    written: list[Path] = []
    with xr.open_dataset(nc_path, engine="netcdf4", mask_and_scale=False) as ds:
        names = [n for n in banded_variables(ds) if layers is None or n in layers]
        if names:
            out_dir.mkdir(exist_ok=True)
        for name in names:
            root = variable_vrt(ds, name, f'NETCDF:"../{nc_path.name}":{name}')
            ET.indent(root)
            path = out_dir / f"{name}.vrt"
            with atomic_file(path) as tmp:
                ET.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=False)
            written.append(path)
    return written
