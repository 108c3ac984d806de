"""A QGIS project (``hazardmap.qgs``, plain XML) that opens every output layer styled.

Structure of a QGIS 3.22+ project: ``<qgis version=...>`` with ``<projectCrs>``, the layer
tree (``<layer-tree-group>``: one group per scenario, in the scenarios' order, the first one
checked; then the change layers, the terrain layers and the hillshade at the bottom, so it
is drawn beneath everything), the ``<mapcanvas>`` extent, ``<projectlayers>`` with one
``<maplayer>`` per layer (``<datasource>`` relative to the project, ``<provider>gdal</provider>``
or ``ogr``, ``<srs>``, and in ``<pipe>`` the same ``<rasterrenderer>`` that
:mod:`hazardmap.io.styles` writes into the ``.qml`` beside each GeoTIFF), and
``<properties>`` (relative paths, the canvas colour: the maps' light grey for "outside the
DEM"). Class layers are drawn at :data:`~hazardmap.fields.layers.CLASS_ALPHA` over the
hillshade, as in the PNG quicklooks; the zones of ``zones.gpkg`` (one layer per scenario)
are filled in the class colours (:func:`~hazardmap.io.styles.zones_renderer`).

:func:`write_qgis_project` takes the layers explicitly; :func:`write_run_project` collects
them from a run's output directory and its dataset.
"""

from __future__ import annotations

import copy
import functools
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import rasterio
import xarray as xr
from pyproj import CRS

from hazardmap.fields.layers import CLASS_ALPHA, OUTSIDE_COLOUR, stress_ratio_range
from hazardmap.io.netcdf_bands import write_band_views
from hazardmap.io.styles import QML_DOCTYPE, layer_renderer, raster_pipe, zones_renderer
from hazardmap.io.vector import EXPOSURE_ZONE_CLASSES, exposure_layer_name

#: The QGIS version the project claims (3.22 LTR structure; newer QGIS reads it).
QGIS_PROJECT_VERSION = "3.22.0-Białowieża"
PROJECT_NAME = "hazardmap.qgs"
#: Largest side (cells) read to fit a grey stretch or a stress-ratio ramp.
_SAMPLE_CELLS = 512

Bounds = tuple[float, float, float, float]  #: (xmin, ymin, xmax, ymax)


@dataclass(frozen=True)
class ProjectLayer:
    """A raster layer of the project."""

    path: Path  #: the GeoTIFF
    renderer: (
        ET.Element
    )  #: its ``<rasterrenderer>`` (e.g. :func:`~hazardmap.io.styles.layer_renderer`)
    name: str = ""  #: layer name (default: the file stem)
    visible: bool = False
    opacity: float = 1.0

    @property
    def title(self) -> str:
        return self.name or Path(self.path).stem


def gray_renderer(lo: float, hi: float, opacity: float = 1.0) -> ET.Element:
    """A ``singlebandgray`` renderer stretched from ``lo`` (black) to ``hi`` (white)."""
    el = ET.Element(
        "rasterrenderer",
        type="singlebandgray",
        band="1",
        grayBand="1",
        gradient="BlackToWhite",
        opacity=f"{opacity:g}",
        alphaBand="-1",
        nodataColor="",
    )
    ET.SubElement(el, "rasterTransparency")
    mmo = ET.SubElement(el, "minMaxOrigin")
    for tag, text in (("limits", "None"), ("extent", "WholeRaster"), ("statAccuracy", "Exact")):
        ET.SubElement(mmo, tag).text = text
    ce = ET.SubElement(el, "contrastEnhancement")
    ET.SubElement(ce, "minValue").text = f"{lo:.6g}"
    ET.SubElement(ce, "maxValue").text = f"{hi:.6g}"
    ET.SubElement(ce, "algorithm").text = "StretchToMinimumMaximum"
    return el


def _sample(path: Path) -> npt.NDArray[np.float64]:
    """Up to :data:`_SAMPLE_CELLS` a side of band 1 (NaN where nodata)."""
    with rasterio.open(path) as src:
        step = max(1, -(-max(src.height, src.width) // _SAMPLE_CELLS))
        shape = (max(1, src.height // step), max(1, src.width // step))
        band = src.read(1, out_shape=shape, masked=True).astype(np.float64)
    return np.asarray(band.filled(np.nan))


Range = tuple[float, float]


def _stamp(path: Path) -> tuple[int, int, int]:
    st = os.stat(path)
    return (st.st_ino, st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=4096)
def _range(path: str, stamp: tuple[int, int, int], ramp: bool) -> Range:
    """:func:`data_range`, or with ``ramp`` the stress-ratio ramp's range, of one file as
    it is now (``stamp``: its inode, size and modification time: a rewritten file is read
    again)."""
    values = _sample(Path(path))
    return stress_ratio_range(values) if ramp else _finite_range(values)


def file_range(path: Path, ramp: bool = False) -> Range:
    """:func:`_range` of ``path`` (read once per version of the file)."""
    return _range(str(path), _stamp(path), ramp)


def prefetch_range(da: xr.DataArray, path: Path) -> None:
    """Read the range the project will take from a GeoTIFF just written, if it takes one
    (issue 13, session 12: in the writer threads as each file is done, not all in the
    run's serial end). ``da``: the layer written."""
    if da.name == "stress_ratio" or layer_renderer(da) is None:
        file_range(path, ramp=da.name == "stress_ratio")


def data_range(path: Path) -> Range:
    """(min, max) of a raster's finite values (from a decimated read); (0, 1) if none."""
    return file_range(path)


def _finite_range(values: npt.NDArray[np.float64]) -> Range:
    finite = values[np.isfinite(values)]
    if finite.size == 0 or finite.min() == finite.max():
        return (0.0, 1.0) if finite.size == 0 else (float(finite.min()), float(finite.min()) + 1)
    return (float(finite.min()), float(finite.max()))


def raster_layer(
    da: xr.DataArray,
    path: Path,
    *,
    visible: bool = False,
    ramp_range: tuple[float, float] | None = None,
) -> ProjectLayer:
    """The project layer of a written GeoTIFF: its ``.qml`` renderer, else a grey stretch.

    Class layers are drawn at :data:`CLASS_ALPHA`, ramps at 0.75, grey stretches opaque.
    """
    renderer = layer_renderer(da, ramp_range)
    if renderer is None:
        return ProjectLayer(Path(path), gray_renderer(*data_range(path)), str(da.name), visible)
    opacity = CLASS_ALPHA if renderer.get("type") == "paletted" else 0.75
    return ProjectLayer(Path(path), renderer, str(da.name), visible, opacity)


def _layer_id(group: str, name: str, taken: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_]", "_", f"{group}_{name}".strip("_")) or "layer"
    ident, i = base, 1
    while ident in taken:
        i += 1
        ident = f"{base}_{i}"
    taken.add(ident)
    return ident


def _relative(path: Path, project_dir: Path) -> str:
    rel = Path(os.path.relpath(Path(path).resolve(), project_dir.resolve())).as_posix()
    return rel if rel.startswith("../") else f"./{rel}"


def _spatialrefsys(crs_wkt: str) -> ET.Element:
    crs = CRS.from_wkt(crs_wkt)
    srs = ET.Element("spatialrefsys", nativeFormat="Wkt")
    auth = crs.to_authority()
    for tag, text in (
        ("wkt", crs.to_wkt()),
        ("proj4", ""),  # QGIS reads the WKT first; PROJ strings lose information
        ("authid", f"{auth[0]}:{auth[1]}" if auth else ""),
        ("description", crs.name),
        ("projectionacronym", ""),
        ("ellipsoidacronym", ""),
        ("geographicflag", "true" if crs.is_geographic else "false"),
    ):
        ET.SubElement(srs, tag).text = text
    return srs


def _pipe(renderer: ET.Element, opacity: float) -> ET.Element:
    styled = copy.deepcopy(renderer)
    styled.set("opacity", f"{opacity:g}")
    return raster_pipe(styled)


def _extent(parent: ET.Element, bounds: Bounds, tag: str = "extent") -> None:
    ext = ET.SubElement(parent, tag)
    for name, value in zip(("xmin", "ymin", "xmax", "ymax"), bounds, strict=True):
        ET.SubElement(ext, name).text = repr(float(value))


def _maplayer(ident: str, name: str, source: str, srs: ET.Element, kind: str) -> ET.Element:
    attrs = {
        "type": kind,
        "hasScaleBasedVisibilityFlag": "0",
        "styleCategories": "AllStyleCategories",
    }
    if kind == "vector":
        attrs.update(geometry="Polygon", wkbType="Polygon")
    el = ET.Element("maplayer", attrs)
    ET.SubElement(el, "id").text = ident
    ET.SubElement(el, "datasource").text = source
    ET.SubElement(el, "layername").text = name
    ET.SubElement(el, "srs").append(copy.deepcopy(srs))
    provider = ET.SubElement(el, "provider")
    provider.text = "gdal" if kind == "raster" else "ogr"
    if kind == "vector":
        provider.set("encoding", "UTF-8")
    return el


def _tree_layer(
    group: ET.Element, ident: str, name: str, source: str, visible: bool, provider: str
) -> None:
    ET.SubElement(
        group,
        "layer-tree-layer",
        id=ident,
        name=name,
        source=source,
        providerKey=provider,
        checked="Qt::Checked" if visible else "Qt::Unchecked",
        expanded="0",
    ).append(ET.Element("customproperties"))


def _tree_group(parent: ET.Element, name: str, checked: bool) -> ET.Element:
    group = ET.SubElement(
        parent,
        "layer-tree-group",
        name=name,
        checked="Qt::Checked" if checked else "Qt::Unchecked",
        expanded="1" if checked else "0",
    )
    ET.SubElement(group, "customproperties")
    return group


@dataclass
class _Builder:
    """Collects the layer tree and ``<projectlayers>`` while the groups are added."""

    project_dir: Path
    srs: ET.Element
    tree: ET.Element
    layers: ET.Element
    order: list[str]
    taken: set[str]

    def raster(self, group: ET.Element, group_name: str, layer: ProjectLayer) -> None:
        ident = _layer_id(group_name, layer.title, self.taken)
        source = _relative(layer.path, self.project_dir)
        el = _maplayer(ident, layer.title, source, self.srs, "raster")
        el.append(_pipe(layer.renderer, layer.opacity))
        ET.SubElement(el, "blendMode").text = "0"
        self.layers.append(el)
        _tree_layer(group, ident, layer.title, source, layer.visible, "gdal")
        self.order.append(ident)

    def zones(
        self,
        group: ET.Element,
        group_name: str,
        gpkg: Path,
        layer_name: str,
        renderer: ET.Element | None = None,
    ) -> None:
        ident = _layer_id(group_name, f"zones_{layer_name}", self.taken)
        source = f"{_relative(gpkg, self.project_dir)}|layername={layer_name}"
        el = _maplayer(ident, f"zones {layer_name}", source, self.srs, "vector")
        el.append(zones_renderer() if renderer is None else renderer)
        ET.SubElement(el, "blendMode").text = "0"
        ET.SubElement(el, "layerOpacity").text = "1"
        self.layers.append(el)
        _tree_layer(group, ident, f"zones {layer_name}", source, False, "ogr")
        self.order.append(ident)


def _bounds(path: Path) -> Bounds:
    with rasterio.open(path) as src:
        b = src.bounds
    return (b.left, b.bottom, b.right, b.top)


def _properties(root: ET.Element) -> None:
    props = ET.SubElement(root, "properties")
    paths = ET.SubElement(props, "Paths")
    ET.SubElement(paths, "Absolute", type="bool").text = "false"
    gui = ET.SubElement(props, "Gui")
    for part, value in zip(("Red", "Green", "Blue"), OUTSIDE_COLOUR[:3], strict=True):
        ET.SubElement(gui, f"CanvasColor{part}Part", type="int").text = str(value)


def _canvas(root: ET.Element, srs: ET.Element, bounds: Bounds, geographic: bool) -> None:
    canvas = ET.SubElement(root, "mapcanvas", name="theMapCanvas", annotationsVisible="1")
    ET.SubElement(canvas, "units").text = "degrees" if geographic else "meters"
    _extent(canvas, bounds)
    ET.SubElement(canvas, "rotation").text = "0"
    ET.SubElement(canvas, "destinationsrs").append(copy.deepcopy(srs))
    ET.SubElement(canvas, "rendermaptile").text = "0"


def _zone_layer_names(zones: Path) -> list[str]:
    import pyogrio

    return [str(name) for name, _ in pyogrio.list_layers(zones)]


def write_qgis_project(
    path: Path,
    layers: Sequence[ProjectLayer],
    groups: Mapping[str, Sequence[ProjectLayer]],
    crs_wkt: str,
    *,
    hillshade: Path | None = None,
    zones: Path | None = None,
    zone_layers: Mapping[str, str] | None = None,
    title: str = "hazardmap",
) -> Path:
    """Write a QGIS project that opens the given layers, styled and grouped.

    Args:
        path: the ``.qgs`` to write; layer paths are stored relative to its folder.
        layers: ungrouped layers (e.g. terrain), listed under "terrain" below the groups.
        groups: group name → layers, in drawing order from the top (e.g. one group per
            scenario, then "changes"); the first group is checked.
        crs_wkt: the project CRS (the grid's).
        hillshade: a hillshade GeoTIFF drawn beneath everything, grey stretched.
        zones: a zones GeoPackage; its layers are added on top of their groups (a
            scenario's ``<scenario>_exposure`` layer too, styled by exposure class).
        zone_layers: group name → GeoPackage layer (default: layers named like a group).
        title: the project title.

    Returns:
        ``path``.
    """
    path = Path(path)
    srs = _spatialrefsys(crs_wkt)
    root = ET.Element("qgis", projectname=title, version=QGIS_PROJECT_VERSION)
    ET.SubElement(root, "homePath", path="")
    ET.SubElement(root, "title").text = title
    ET.SubElement(root, "projectCrs").append(srs)
    tree = ET.SubElement(root, "layer-tree-group")
    ET.SubElement(tree, "customproperties")
    b = _Builder(path.parent, srs, tree, ET.Element("projectlayers"), [], set())
    known = set(_zone_layer_names(zones)) if zones is not None else set()
    if zones is not None and zone_layers is None:
        zone_layers = {g: g for g in groups if g in known}
    _add_groups(b, groups, zones, zone_layers or {}, known)
    if layers:
        terrain = _tree_group(tree, "terrain", checked=True)
        for layer in layers:
            b.raster(terrain, "terrain", layer)
    if hillshade is not None:
        grey = gray_renderer(*data_range(hillshade))
        b.raster(tree, "terrain", ProjectLayer(Path(hillshade), grey, "hillshade", True))
    everything = [*layers, *(m for g in groups.values() for m in g)]
    first = hillshade or next((layer.path for layer in everything), None)
    if first is not None:
        _canvas(root, srs, _bounds(first), CRS.from_wkt(crs_wkt).is_geographic)
    root.append(b.layers)
    order = ET.SubElement(root, "layerorder")
    for ident in b.order:
        ET.SubElement(order, "layer", id=ident)
    _properties(root)
    ET.indent(root)
    path.write_text(f"{QML_DOCTYPE}\n{ET.tostring(root, encoding='unicode')}\n", encoding="utf-8")
    return path


def _add_groups(
    b: _Builder,
    groups: Mapping[str, Sequence[ProjectLayer]],
    zones: Path | None,
    zone_layers: Mapping[str, str],
    known: set[str],
) -> None:
    for i, (name, members) in enumerate(groups.items()):
        group = _tree_group(b.tree, name, checked=i == 0)
        if zones is not None and name in zone_layers:
            b.zones(group, name, zones, zone_layers[name])
        if zones is not None and exposure_layer_name(name) in known:  # issue 16
            exposure = zones_renderer(layer="exposure_class", classes=EXPOSURE_ZONE_CLASSES)
            b.zones(group, name, zones, exposure_layer_name(name), exposure)
        for layer in members:
            b.raster(group, name, layer)


def _scenario_layers(ds: xr.Dataset, out_dir: Path, scenario: str) -> list[ProjectLayer]:
    """The GeoTIFFs of one scenario folder, ``hazard_class`` first and visible."""
    found = sorted(
        (out_dir / scenario).glob("*.tif"), key=lambda p: (p.stem != "hazard_class", p.stem)
    )
    result = []
    for tif in found:
        if tif.stem not in ds:
            continue
        da = (
            ds[tif.stem].sel(scenario=scenario) if "scenario" in ds[tif.stem].dims else ds[tif.stem]
        )
        ramp = file_range(tif, ramp=True) if tif.stem == "stress_ratio" else None
        result.append(raster_layer(da, tif, visible=tif.stem == "hazard_class", ramp_range=ramp))
    return result


def write_run_project(
    ds: xr.Dataset,
    out_dir: Path,
    *,
    hillshade: Path | None = None,
    zones: Path | None = None,
    band_views: bool = True,
) -> Path:
    """Write ``<out_dir>/hazardmap.qgs`` for a run's GeoTIFFs (as :func:`write_qgis_project`).

    Groups: one per scenario (in the dataset's order) with the scenario folder's GeoTIFFs
    (``hazard_class`` visible; ``stress_ratio`` with its ramp fitted to the data), then
    "changes"; the ``terrain/`` GeoTIFFs listed below them. ``hillshade`` defaults to
    ``terrain/hillshade.tif`` and ``zones`` to ``zones.gpkg`` when they exist. Beside a
    ``hazard.nc``, the band views ``hazard_bands/<layer>.vrt`` of the layers written as
    GeoTIFFs (bands named by scenario, :mod:`hazardmap.io.netcdf_bands`) are written too,
    unless ``band_views`` is False (a run whose NetCDF writer wrote them).
    """
    out_dir = Path(out_dir)
    scenarios = [str(s) for s in ds["scenario"].values] if "scenario" in ds.dims else []
    groups = {s: _scenario_layers(ds, out_dir, s) for s in scenarios}
    groups = {name: members for name, members in groups.items() if members}
    changes = sorted((out_dir / "changes").glob("*.tif"))
    if band_views and (out_dir / "hazard.nc").exists():  # issue 14: QGIS names its bands
        published = {t.stem for s in scenarios for t in (out_dir / s).glob("*.tif")}
        write_band_views(out_dir / "hazard.nc", published | ({"change"} if changes else set()))
    if changes and "change" in ds:
        groups["changes"] = [
            ProjectLayer(
                tif,
                raster_layer(ds["change"].sel(pair=tif.stem), tif).renderer,
                tif.stem,
                False,
                CLASS_ALPHA,
            )
            for tif in changes
        ]
    shade = hillshade or out_dir / "terrain" / "hillshade.tif"
    terrain = [
        raster_layer(ds[t.stem], t)
        for t in sorted((out_dir / "terrain").glob("*.tif"))
        if t.stem in ds and t != shade
    ]
    gpkg = zones or out_dir / "zones.gpkg"
    return write_qgis_project(
        out_dir / PROJECT_NAME,
        terrain,
        groups,
        ds.rio.crs.to_wkt(),
        hillshade=shade if shade.exists() else None,
        zones=gpkg if gpkg.exists() else None,
    )
