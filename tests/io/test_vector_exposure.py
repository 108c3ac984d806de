"""Issue 16: exposure zones (runout zone, trap, release zone) in zones.gpkg, read back."""

from __future__ import annotations

import sqlite3
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pyogrio
import pytest
import shapely
import xarray as xr

from hazardmap.fields.runout import ExposureClass, RunoutParams
from hazardmap.io import vector
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem

CELL_M = 10.0


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    """The synthetic valley (flat floor west of a 35° slope), two depths, with the runout."""
    dem = synthetic_dem("valley", (20, 60), CELL_M, 35.0)
    return map_hazard(dem, {"hs40": 0.40, "hs60": 0.60}, runout=RunoutParams(alpha_deg=32.0))


def _read(path: Path, layer: str) -> dict[str, np.ndarray]:
    meta, _, geometry, values = pyogrio.raw.read(path, layer=layer)
    out = dict(zip(meta["fields"], values, strict=True))
    out["geometry"] = shapely.from_wkb(geometry)
    return out


def test_exposure_zones__layers_areas_and_attributes_read_back(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    gpkg = tmp_path / "zones.gpkg"
    vector.write_zones_gpkg(ds, gpkg)
    layers = [str(r[0]) for r in pyogrio.list_layers(gpkg)]
    assert sorted(layers) == ["hs40", "hs40_exposure", "hs60", "hs60_exposure", "layer_styles"]
    for scen in ("hs40", "hs60"):
        one = ds.sel(scenario=scen)
        ex = one["exposure_class"].values
        got = _read(gpkg, vector.exposure_layer_name(scen))
        assert set(got["scenario"]) == {scen}
        present = {int(v) for v in np.unique(ex)} & {1, 2, 3}
        assert {2, 3} <= present  # the valley's floor below the slope: traps; the slope
        assert set(got["class"]) == present
        for cls in present:
            sel = got["class"] == cls
            cells = int((ex == cls).sum())
            assert got["area_m2"][sel].sum() == pytest.approx(cells * CELL_M**2, rel=1e-9)
            assert np.allclose(shapely.area(got["geometry"][sel]).sum(), cells * CELL_M**2)
        zd = one["runout_z_delta"].values
        trap = got["class"] == ExposureClass.TRAP
        assert got["max_z_delta_m"][trap].max() == pytest.approx(float(np.nanmax(zd[ex == 2])))
        assert (got["max_z_delta_m"][trap] >= got["mean_z_delta_m"][trap]).all()
        assert set(got["class_name"][trap]) == {"trap"}
        assert np.isfinite(got["max_travel_angle_deg"]).all()
        assert (got["min_elevation_m"] <= got["max_elevation_m"]).all()


def test_exposure_zones__style_stored_for_qgis(ds: xr.Dataset, tmp_path: Path) -> None:
    gpkg = tmp_path / "zones.gpkg"
    vector.write_zones_gpkg(ds, gpkg)
    with sqlite3.connect(gpkg) as db:
        rows = dict(db.execute("SELECT f_table_name, styleQML FROM layer_styles").fetchall())
    assert set(rows) == {"hs40", "hs60", "hs40_exposure", "hs60_exposure"}
    root = ET.fromstring(rows["hs40_exposure"].split("\n", 1)[1])
    cats = {c.get("value"): c.get("label") for c in root.iter("category")}
    assert set(cats) == {"1", "2", "3"} and "trap" in (cats["2"] or "")
    assert root.find("renderer-v2").get("attr") == "class"  # type: ignore[union-attr]
    assert rows["hs40"] != rows["hs40_exposure"]  # hazard zones keep their own style


def test_exposure_zones__absent_without_runout(tmp_path: Path) -> None:
    dem = synthetic_dem("valley", (20, 60), CELL_M, 35.0)
    plain = map_hazard(dem, {"hs40": 0.40})
    vector.write_zones_gpkg(plain, tmp_path / "z.gpkg")
    assert [str(r[0]) for r in pyogrio.list_layers(tmp_path / "z.gpkg")] == [
        "hs40",
        "layer_styles",
    ]


def test_exposure_zones__in_the_qgis_project_styled_by_exposure_class(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    from hazardmap.io.qgis_project import write_qgis_project

    gpkg = tmp_path / "zones.gpkg"
    vector.write_zones_gpkg(ds, gpkg)
    groups: dict[str, list] = {"hs40": [], "hs60": []}
    wkt = ds.rio.crs.to_wkt()
    qgs = write_qgis_project(tmp_path / "p.qgs", [], groups, wkt, zones=gpkg)
    root = ET.parse(qgs).getroot()
    layers = {m.findtext("datasource"): m for m in root.iter("maplayer")}
    for scen in ("hs40", "hs60"):
        exposure = layers[f"./zones.gpkg|layername={scen}_exposure"]
        cats = {c.get("value") for c in exposure.iter("category")}
        assert cats == {"1", "2", "3"}
        hazard = layers[f"./zones.gpkg|layername={scen}"]
        assert {c.get("value") for c in hazard.iter("category")} == {"2", "3"}
    tree = {g.get("name"): g for g in root.iter("layer-tree-group")}
    assert len(list(tree["hs40"].iter("layer-tree-layer"))) == 2  # hazard and exposure zones
