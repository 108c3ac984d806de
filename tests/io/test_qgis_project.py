"""The QGIS project: every output layer, styled as its .qml, grouped, hillshade beneath."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import rasterio
import xarray as xr

from hazardmap.fields.change import change_layers
from hazardmap.fields.layers import CLASS_ALPHA, LAYERS
from hazardmap.fields.terrain import hillshade
from hazardmap.io import vector
from hazardmap.io.qgis_project import write_qgis_project, write_run_project
from hazardmap.mapping import map_hazard
from hazardmap.outputs import write_geotiffs
from hazardmap.synthetic import synthetic_dem

HAS_QGIS = importlib.util.find_spec("qgis") is not None


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[xr.Dataset, Path]:
    """A two-scenario run folder: GeoTIFFs (+ .qml), a hillshade and zones.gpkg."""
    dem = synthetic_dem("valley", shape=(60, 90), slope_deg=35.0)
    yy, xx = np.mgrid[0:60, 0:90]
    dem = dem + (2.5 * np.sin(xx / 4.0) * np.cos(yy / 5.0)).astype(np.float32)
    ds = map_hazard(dem, {"hs40": 0.40, "hs60": 0.60})
    ds = ds.assign(change=change_layers(ds, [("hs40", "hs60")]))
    out = tmp_path_factory.mktemp("run")
    write_geotiffs(ds, out)
    shade = hillshade(ds["elevation"])
    profile = {
        "driver": "GTiff",
        "width": shade.shape[1],
        "height": shade.shape[0],
        "count": 1,
        "dtype": "float32",
        "crs": ds.rio.crs,
        "transform": ds.rio.transform(),
        "nodata": np.nan,
    }
    with rasterio.open(out / "terrain" / "hillshade.tif", "w", **profile) as dst:
        dst.write(shade.astype(np.float32), 1)
    vector.write_zones_gpkg(ds, out / "zones.gpkg")
    return ds, out


def _project(run: tuple[xr.Dataset, Path]) -> tuple[Path, ET.Element]:
    ds, out = run
    path = write_run_project(ds, out)
    return path, ET.parse(path).getroot()


def test_project_is_wellformed_qgis_xml_with_the_grid_crs(run: tuple[xr.Dataset, Path]) -> None:
    path, root = _project(run)
    assert path == run[1] / "hazardmap.qgs"
    assert root.tag == "qgis" and root.get("version", "").startswith("3.22")
    assert path.read_text(encoding="utf-8").startswith("<!DOCTYPE qgis")
    authid = root.findtext("projectCrs/spatialrefsys/authid")
    assert authid == run[0].rio.crs.to_string()
    assert root.findtext("properties/Paths/Absolute") == "false"


def test_every_datasource_exists_relative_to_the_project(run: tuple[xr.Dataset, Path]) -> None:
    path, root = _project(run)
    sources = [str(m.findtext("datasource")) for m in root.iter("maplayer")]
    tifs = sorted(run[1].rglob("*.tif"))
    assert len([s for s in sources if s.endswith(".tif")]) == len(tifs)  # every GeoTIFF
    for source in sources:
        file = source.split("|")[0]
        assert file.startswith("./"), source  # relative
        assert (path.parent / file).is_file(), source
    vectors = [s for s in sources if ".gpkg" in s]
    assert vectors == ["./zones.gpkg|layername=hs40", "./zones.gpkg|layername=hs60"]


def test_every_layer_has_a_renderer_and_the_qml_style(run: tuple[xr.Dataset, Path]) -> None:
    path, root = _project(run)
    for m in root.iter("maplayer"):
        source = str(m.findtext("datasource"))
        if m.get("type") == "vector":
            assert m.find("renderer-v2[@type='categorizedSymbol']") is not None
            assert m.findtext("provider") == "ogr"
            continue
        assert m.findtext("provider") == "gdal"
        assert m.find("srs/spatialrefsys/wkt") is not None
        renderer = m.find("pipe/rasterrenderer")
        assert renderer is not None, source
        qml = (path.parent / source).with_suffix(".qml")
        if qml.exists():  # the project embeds the same renderer as the .qml
            styled = ET.parse(qml).getroot().find("pipe/rasterrenderer")
            assert styled is not None and styled.get("type") == renderer.get("type")
            if renderer.get("type") == "paletted":
                got = [e.attrib for e in renderer.iter("paletteEntry")]
                assert got == [e.attrib for e in styled.iter("paletteEntry")]
                assert float(renderer.get("opacity", "nan")) == pytest.approx(CLASS_ALPHA)
        else:
            assert renderer.get("type") == "singlebandgray", source


def test_groups_in_scenario_order_hillshade_beneath(run: tuple[xr.Dataset, Path]) -> None:
    _, root = _project(run)
    tree = root.find("layer-tree-group")
    assert tree is not None
    groups = [g.get("name") for g in tree.findall("layer-tree-group")]
    assert groups == ["hs40", "hs60", "changes", "terrain"]
    assert [g.get("checked") for g in tree.findall("layer-tree-group")][:2] == [
        "Qt::Checked",
        "Qt::Unchecked",
    ]
    last = list(tree)[-1]
    assert last.tag == "layer-tree-layer" and last.get("name") == "hillshade"
    hs40 = tree.find("layer-tree-group[@name='hs40']")
    assert hs40 is not None
    names = [layer.get("name") for layer in hs40.findall("layer-tree-layer")]
    assert names[:2] == ["zones hs40", "hazard_class"]  # zones over the classes
    ids = {str(m.findtext("id")) for m in root.iter("maplayer")}
    assert {str(t.get("id")) for t in tree.iter("layer-tree-layer")} == ids
    assert len(ids) == len(list(root.iter("maplayer")))  # unique


def test_stress_ratio_ramp_is_fitted_in_the_project(run: tuple[xr.Dataset, Path]) -> None:
    _, root = _project(run)
    (layer,) = [
        m for m in root.iter("maplayer") if m.findtext("datasource") == "./hs40/stress_ratio.tif"
    ]
    shader = layer.find(".//colorrampshader")
    assert shader is not None
    with rasterio.open(run[1] / "hs40" / "stress_ratio.tif") as src:
        top = float(np.nanpercentile(src.read(1, masked=True).filled(np.nan), 98))
    assert float(shader.get("maximumValue", "nan")) == pytest.approx(top, rel=0.05)
    assert [i.get("value") for i in shader.findall("item")][2] == "1"


def test_explicit_layers_and_no_extras(tmp_path: Path, run: tuple[xr.Dataset, Path]) -> None:
    from hazardmap.io.qgis_project import raster_layer

    ds, out = run
    layer = raster_layer(ds["slope"], out / "terrain" / "slope.tif", visible=True)
    path = write_qgis_project(tmp_path / "p.qgs", [], {"g": [layer]}, ds.rio.crs.to_wkt())
    root = ET.parse(path).getroot()
    (source,) = [m.findtext("datasource") for m in root.iter("maplayer")]
    assert source is not None and (tmp_path / source).resolve() == (out / "terrain" / "slope.tif")
    assert source.startswith("../")


@pytest.mark.skipif(not HAS_QGIS, reason="PyQGIS (python3-qgis) not installed")
def test_pyqgis_reads_every_layer_valid_and_styled(run: tuple[xr.Dataset, Path]) -> None:
    from qgis.core import QgsApplication, QgsProject, QgsRasterLayer, QgsVectorLayer

    path, root = _project(run)
    app = QgsApplication([], False)
    app.initQgis()
    try:
        project = QgsProject.instance()
        assert project.read(str(path))
        layers = project.mapLayers()
        hazard = sorted(LAYERS["hazard_class"].colours().items())
        assert project.backgroundColor().name() == "#d9d9d9"  # outside the DEM: light grey
        assert len(layers) == len(list(root.iter("maplayer")))
        for layer in layers.values():
            assert layer.isValid(), layer.source()
            if isinstance(layer, QgsRasterLayer):
                assert layer.renderer() is not None
                if layer.name() == "hazard_class":
                    assert layer.renderer().type() == "paletted"
                    got = [(int(c.value), c.color.name()) for c in layer.renderer().classes()]
                    assert got == [(v, "#{:02x}{:02x}{:02x}".format(*c[:3])) for v, c in hazard]
                if layer.name() == "stress_ratio":
                    assert layer.renderer().type() == "singlebandpseudocolor"
            elif isinstance(layer, QgsVectorLayer):
                assert layer.renderer().type() == "categorizedSymbol"
    finally:
        QgsProject.instance().clear()
        app.exitQgis()


def test_file_range__read_once_per_version_of_the_file(tmp_path: Path) -> None:
    """Issue 13, session 12: the writer threads read each range as its GeoTIFF is written
    (prefetch_range); the project takes it from the cache, and a rewritten file is read
    again."""
    from hazardmap.io.qgis_project import _range, file_range, prefetch_range

    path = tmp_path / "layer.tif"
    profile = {"driver": "GTiff", "width": 8, "height": 8, "count": 1, "dtype": "float32"}

    def write(values: np.ndarray) -> None:
        with rasterio.open(path, "w", **profile) as dst:
            dst.write(values.astype(np.float32), 1)

    write(np.arange(64.0).reshape(8, 8))
    da = xr.DataArray(np.zeros((8, 8), np.float32), dims=("y", "x"), name="slope_deg")
    _range.cache_clear()
    prefetch_range(da, path)  # a layer the project stretches: read now
    assert _range.cache_info().currsize == 1
    assert file_range(path) == (0.0, 63.0)
    assert _range.cache_info().hits == 1  # the project's read came from the cache
    write(np.full((8, 8), 5.0) + np.eye(8))  # rewritten: another version
    assert file_range(path) == (5.0, 6.0)
    prefetch_range(xr.DataArray(da.values, dims=da.dims, name="hazard_class"), path)
    assert _range.cache_info().currsize == 2  # a class layer has no stretch to read
