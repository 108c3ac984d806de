"""Hazard zones as polygons: triggerable and remote-trigger zones in a GeoPackage.

:func:`write_zones_gpkg` polygonises the ``hazard_class`` layer of every scenario into the
zones of class 3 (triggerable, τ > τ*) and class 2 (remote-trigger zone), one polygon per
4-connected region of one class (GDAL's polygonizer with 4-connectivity, so each polygon is
valid and follows cell edges; two cells touching only at a corner are two polygons).

Layout: **one layer per scenario**, named after the scenario (``hs40``, ...), so QGIS lists
the scenarios as separate layers that do not overlap within a layer; each feature still
carries its ``scenario`` so layers can be merged. A Dataset without a ``scenario``
dimension gives one layer ``hazard_zones``. Fields:

=====================  =====================================================================
``scenario``           scenario name
``class``              hazard class value (2 or 3, see ``HazardClass``)
``class_name``         CF flag meaning of the class (``remote_trigger_zone``, ``triggerable``)
``area_m2``            planimetric area (m²): polygon area × (CRS unit in m)² on projected
                       grids, geodesic area on the ellipsoid (pyproj) on geographic grids
``mean_slope_deg``     mean slope of the zone's cells (degrees)
``mean_stress_ratio``  mean τ/τ* of the zone's cells
``min_elevation_m``    lowest cell elevation (m)
``max_elevation_m``    highest cell elevation (m)
=====================  =====================================================================

Issue 16: with ``[runout]`` (an ``exposure_class`` layer in the Dataset) every scenario also
gets a layer ``<scenario>_exposure`` of the exposure zones (4-connected regions of
``exposure_class`` 1 runout zone, 2 trap, 3 release zone; see :func:`exposure_zones`) with
``scenario``, ``class``, ``class_name``, ``area_m2``, ``max_z_delta_m`` and
``mean_z_delta_m`` (energy-line height, m), ``max_travel_angle_deg``, ``min_elevation_m``,
``max_elevation_m``, styled by class in ``layer_styles`` (:func:`exposure_zones_qml`).

Cell statistics are per zone label (``scipy.ndimage.label`` with 4-connectivity, the same
regions as the polygons, which are traced from the label image itself), aggregated with
``numpy.bincount``/``ndimage.minimum``/``maximum``: no loop over cells.
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyogrio
import rasterio.features
import shapely
import xarray as xr
from affine import Affine
from pyproj import CRS
from scipy import ndimage

from hazardmap.fields.grid import grid_crs
from hazardmap.fields.layers import layer as layer_meta
from hazardmap.io.atomic import atomic_file
from hazardmap.io.staging import fsync_path
from hazardmap.io.styles import zones_qml
from hazardmap.kernels.classification import FLAG_MEANINGS, HazardClass

log = logging.getLogger(__name__)

#: Classes written as zones, in the order of the features.
ZONE_CLASSES = (HazardClass.TRIGGERABLE, HazardClass.REMOTE_TRIGGER)

#: Layer name when the Dataset has no scenario dimension.
DEFAULT_LAYER = "hazard_zones"

#: GDAL's setting of SQLite's ``synchronous`` for the GeoPackages written here (issue 13,
#: session 13). SQLite flushes its journal and the database at every commit, and each layer
#: is written in its own session (open, create, write, close): ~50 -> ~19 ms a layer, with
#: the run's GIL held. The GeoPackage is written under a temporary name, flushed once when
#: complete and then renamed (:func:`write_zones_gpkg`), so a failure still leaves no file.
SQLITE_SYNCHRONOUS = ("OGR_SQLITE_SYNCHRONOUS", "OFF")

FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)


@dataclass(frozen=True)
class Zones:
    """Zones of one scenario: polygons and their attributes (one entry per polygon)."""

    geometry: npt.NDArray[np.object_]  #: shapely Polygons in the grid's CRS
    fields: dict[str, npt.NDArray[Any]]  #: attribute name → values

    def __len__(self) -> int:
        return len(self.geometry)


def zone_labels(
    hazard: npt.NDArray[np.uint8], zone_classes: tuple[int, ...] = ZONE_CLASSES
) -> tuple[npt.NDArray[np.int32], npt.NDArray[Any]]:
    """Label image of the zones (0 elsewhere) and the class of each label (index label − 1).

    Each 4-connected region of one of ``zone_classes`` gets its own label, 1 … n.
    """
    labels = np.zeros(hazard.shape, dtype=np.int32)
    classes: list[npt.NDArray[np.uint8]] = []
    offset = 0
    for cls in zone_classes:
        lab, n = ndimage.label(hazard == cls, structure=FOUR_CONNECTED)
        labels[lab > 0] = lab[lab > 0] + offset
        classes.append(np.full(n, int(cls), dtype=np.uint8))
        offset += n
    return labels, np.concatenate(classes) if classes else np.zeros(0, np.uint8)


def zone_polygons(labels: npt.NDArray[np.int32], transform: Affine) -> npt.NDArray[np.object_]:
    """One shapely Polygon per label (index label − 1), traced along cell edges.

    Issue 13: every ring of GDAL's polygons is made in one ``shapely.linearrings`` call and
    every polygon in one ``shapely.polygons`` call (the same geometries as
    ``shapely.geometry.shape`` of each, which builds them coordinate by coordinate in Python:
    the demo's 10 556 zones 0.43 -> 0.19 s).
    """
    n = int(labels.max(initial=0))
    traced = {  # label - 1 -> rings, shell first (a label in two pieces: the last, as before)
        int(value) - 1: geom["coordinates"]
        for geom, value in rasterio.features.shapes(
            labels, mask=labels > 0, connectivity=4, transform=transform
        )
    }
    polygons = np.empty(n, dtype=object)
    if not traced:
        return polygons
    rings = [ring for of in traced.values() for ring in of]
    owner = [k for k, of in traced.items() for _ in of]
    lengths = np.array([len(r) for r in rings])
    xy = np.array([point for ring in rings for point in ring], dtype=np.float64)
    ring = shapely.linearrings(xy, indices=np.repeat(np.arange(len(rings)), lengths))
    order = np.argsort(owner, kind="stable")  # by polygon, each one's shell still first
    present, index = np.unique(np.asarray(owner)[order], return_inverse=True)
    polygons[present] = shapely.polygons(ring[order], indices=index)  # labels may skip
    return polygons


def polygon_areas_m2(polygons: npt.NDArray[np.object_], crs: CRS) -> npt.NDArray[np.float64]:
    """Planimetric areas (m²): projected → area × unit², geographic → geodesic (pyproj)."""
    if len(polygons) == 0:
        return np.zeros(0)
    if crs.is_geographic:
        geod = crs.get_geod()
        if geod is None:  # pragma: no cover - a geographic CRS always has an ellipsoid
            raise ValueError(f"geographic CRS {crs.name} has no ellipsoid")
        return np.array([abs(geod.geometry_area_perimeter(p)[0]) for p in polygons])
    unit_m = float(crs.axis_info[0].unit_conversion_factor)
    return np.asarray(shapely.area(polygons), dtype=np.float64) * unit_m**2


def _label_means(
    values: npt.NDArray[np.floating], labels: npt.NDArray[np.int32], n: int
) -> npt.NDArray[np.float64]:
    """Mean of finite ``values`` per label 1 … n (NaN for a label without finite values)."""
    ok = (labels > 0) & np.isfinite(values)
    sums = np.bincount(labels[ok], weights=values[ok].astype(np.float64), minlength=n + 1)
    counts = np.bincount(labels[ok], minlength=n + 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (sums / counts)[1:]


def _label_extremes(
    values: npt.NDArray[np.floating], labels: npt.NDArray[np.int32], n: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Minimum and maximum of finite ``values`` per label 1 … n (0 for a label without
    finite values, as ``ndimage.minimum``/``maximum`` give). Reduced over the zone cells
    with ``ufunc.at`` (issue 13: ndimage sorts the whole grid, ~15 ms a call here)."""
    ok = (labels > 0) & np.isfinite(values)
    lab, vals = labels[ok], values[ok].astype(np.float64)
    lo, hi = np.full(n + 1, np.inf), np.full(n + 1, -np.inf)
    np.minimum.at(lo, lab, vals)
    np.maximum.at(hi, lab, vals)
    empty = np.bincount(lab, minlength=n + 1) == 0
    lo[empty] = hi[empty] = 0.0
    return lo[1:], hi[1:]


def scenario_zones(one: xr.Dataset, scenario: str, min_area_m2: float = 0.0) -> Zones:
    """Zones of one scenario's layers (``hazard_class``, ``slope``, ``stress_ratio``,
    ``elevation`` on (y, x)), without those smaller than ``min_area_m2`` (m²)."""
    hazard = np.asarray(one["hazard_class"].values)
    labels, classes = zone_labels(hazard)
    n = len(classes)
    polygons = zone_polygons(labels, one.rio.transform())
    area = polygon_areas_m2(polygons, grid_crs(one))
    elev = np.asarray(one["elevation"].values, dtype=np.float64)
    lo, hi = _label_extremes(elev, labels, n)
    fields: dict[str, npt.NDArray[Any]] = {
        "scenario": np.full(n, scenario, dtype=object),
        "class": classes.astype(np.int32),
        "class_name": np.array([FLAG_MEANINGS[HazardClass(c)] for c in classes], dtype=object),
        "area_m2": area,
        "mean_slope_deg": _label_means(np.asarray(one["slope"].values), labels, n),
        "mean_stress_ratio": _label_means(np.asarray(one["stress_ratio"].values), labels, n),
        "min_elevation_m": lo,
        "max_elevation_m": hi,
    }
    keep = area >= min_area_m2
    return Zones(polygons[keep], {k: v[keep] for k, v in fields.items()})


def write_zones_gpkg(ds: xr.Dataset, path: Path, min_area_m2: float = 0.0) -> int:
    """Write the triggerable and remote-trigger zones of every scenario to a GeoPackage.

    Args:
        ds: the hazard Dataset (``hazard_class``, ``stress_ratio`` per scenario; ``slope``,
            ``elevation``), with CRS and transform.
        path: the ``.gpkg`` to write (replaced if it exists; written to a temporary name
            first, so a failure leaves no half-written file).
        min_area_m2: drop zones smaller than this planimetric area (m²).

    Returns:
        The number of polygons written (all layers).
    """
    path = Path(path)
    crs = grid_crs(ds).to_wkt()
    total = 0
    with atomic_file(path) as tmp, unsynced_sqlite():
        for name, one in _scenarios(ds):
            zones = scenario_zones(one, name, min_area_m2)
            _write_layer(tmp, name, zones, crs)
            total += len(zones)
        write_layer_styles(tmp, [name for name, _ in _scenarios(ds)])
        if "exposure_class" in ds:  # issue 16: exposure zones of the runout
            total += _write_exposure_layers(tmp, ds, crs, min_area_m2)
        fsync_path(tmp)  # the one flush, before the rename
    log.info("%d hazard zones written to %s", total, path)
    return total


# --- issue 16: exposure zones (runout zone, trap, release zone) ---
#: ``exposure_class`` values written as zones, in the order of the features.
EXPOSURE_ZONE_CLASSES = (3, 2, 1)  # release zone, trap, runout zone (ExposureClass)


def exposure_layer_name(scenario: str) -> str:
    """The GeoPackage layer of one scenario's exposure zones."""
    return f"{scenario}_exposure"


def exposure_zones(one: xr.Dataset, scenario: str, min_area_m2: float = 0.0) -> Zones:
    """Exposure zones of one scenario (``exposure_class``, ``runout_z_delta``,
    ``runout_travel_angle``, ``elevation`` on (y, x)), without those below ``min_area_m2``."""
    exposure = np.asarray(one["exposure_class"].values)
    labels, classes = zone_labels(exposure, EXPOSURE_ZONE_CLASSES)
    n = len(classes)
    polygons = zone_polygons(labels, one.rio.transform())
    area = polygon_areas_m2(polygons, grid_crs(one))
    z_delta = np.asarray(one["runout_z_delta"].values, dtype=np.float64)
    angle = np.asarray(one["runout_travel_angle"].values, dtype=np.float64)
    elev = np.asarray(one["elevation"].values, dtype=np.float64)
    lo, hi = _label_extremes(elev, labels, n)
    meanings = layer_meta("exposure_class").meanings()
    fields: dict[str, npt.NDArray[Any]] = {
        "scenario": np.full(n, scenario, dtype=object),
        "class": classes.astype(np.int32),
        "class_name": np.array([meanings[int(c)] for c in classes], dtype=object),
        "area_m2": area,
        "max_z_delta_m": _label_extremes(z_delta, labels, n)[1],
        "mean_z_delta_m": _label_means(z_delta, labels, n),
        "max_travel_angle_deg": _label_extremes(angle, labels, n)[1],
        "min_elevation_m": lo,
        "max_elevation_m": hi,
    }
    keep = area >= min_area_m2
    return Zones(polygons[keep], {k: v[keep] for k, v in fields.items()})


def _write_exposure_layers(path: Path, ds: xr.Dataset, crs: str, min_area_m2: float) -> int:
    total = 0
    names = []
    for name, one in _scenarios(ds):
        zones = exposure_zones(one, name, min_area_m2)
        names.append(exposure_layer_name(name))
        _write_layer(path, names[-1], zones, crs)
        total += len(zones)
    write_layer_styles(path, names, exposure_zones_qml())
    return total


def exposure_zones_qml(field: str = "class") -> str:
    """QGIS style of an exposure zones layer: one fill per class, the colours and legend
    labels of the ``exposure_class`` raster."""
    return zones_qml(field, "exposure_class", EXPOSURE_ZONE_CLASSES)


# --- end issue 16 ---


#: The QGIS ``layer_styles`` table (QGIS loads a layer's default style from it).
_LAYER_STYLES_DDL = """
CREATE TABLE IF NOT EXISTS layer_styles (
  id INTEGER PRIMARY KEY AUTOINCREMENT, f_table_catalog TEXT(256), f_table_schema TEXT(256),
  f_table_name TEXT(256), f_geometry_column TEXT(256), styleName TEXT(30), styleQML TEXT,
  styleSLD TEXT, useAsDefault BOOLEAN, description TEXT, owner TEXT(30), ui TEXT(30),
  update_time DATETIME DEFAULT CURRENT_TIMESTAMP)
"""


@contextmanager
def unsynced_sqlite() -> Iterator[None]:
    """GDAL's SQLite drivers without SQLite's flushes inside this block
    (:data:`SQLITE_SYNCHRONOUS`), unless the user set ``OGR_SQLITE_SYNCHRONOUS``; the caller
    flushes the file once it is complete."""
    key, value = SQLITE_SYNCHRONOUS
    if pyogrio.get_gdal_config_option(key) is not None:  # the user's setting wins
        yield
        return
    pyogrio.set_gdal_config_options({key: value})
    try:
        yield
    finally:
        pyogrio.set_gdal_config_options({key: None})


def write_layer_styles(path: Path, layers: list[str], qml: str | None = None) -> None:
    """Store the zones style (or ``qml``) of every layer in the GeoPackage's ``layer_styles``
    table (registered in ``gpkg_contents`` as an attributes table, as QGIS writes it).
    SQLite does not flush it: the caller does, once the file is complete."""
    qml = zones_qml() if qml is None else qml
    db = sqlite3.connect(path)
    try:
        db.execute("PRAGMA synchronous = OFF")
        with db:  # one transaction, committed at the end of the block
            _insert_styles(db, layers, qml)
    finally:
        db.close()


def _insert_styles(db: sqlite3.Connection, layers: list[str], qml: str) -> None:
    geometry = dict(db.execute("SELECT table_name, column_name FROM gpkg_geometry_columns"))
    db.execute(_LAYER_STYLES_DDL)
    db.execute(
        "INSERT OR IGNORE INTO gpkg_contents (table_name, data_type, identifier) "
        "VALUES ('layer_styles', 'attributes', 'layer_styles')"
    )
    for layer in layers:
        db.execute(
            "INSERT INTO layer_styles (f_table_catalog, f_table_schema, f_table_name, "
            "f_geometry_column, styleName, styleQML, styleSLD, useAsDefault, description, "
            "owner, ui) VALUES ('', '', ?, ?, ?, ?, '', 1, ?, '', '')",
            (layer, geometry.get(layer, "geom"), f"hazardmap {layer}", qml, "hazardmap"),
        )


def _scenarios(ds: xr.Dataset) -> list[tuple[str, xr.Dataset]]:
    if "scenario" not in ds.dims:
        name = str(ds["scenario"].values) if "scenario" in ds.coords else DEFAULT_LAYER
        return [(name, ds)]
    return [(str(s), ds.sel(scenario=s)) for s in ds["scenario"].values]


def _write_layer(path: Path, layer: str, zones: Zones, crs: str) -> None:
    names = list(zones.fields)
    pyogrio.raw.write(
        str(path),
        geometry=np.asarray(shapely.to_wkb(zones.geometry), dtype=object),
        field_data=[zones.fields[k] for k in names],
        fields=names,
        layer=layer,
        driver="GPKG",
        geometry_type="Polygon",
        crs=crs,
        append=path.exists(),
    )
