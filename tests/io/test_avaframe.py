"""AvaFrame com1DFA hand-off: folder layout, release geometry AvaFrame 2.1 accepts, options.

The checks that mirror AvaFrame's own (``shpConversion.readLine``, ``polygon2Raster``) are
re-implemented here on the files read back; ``test_avaframe_com1dfa.py`` runs com1DFA itself.
"""

from __future__ import annotations

import configparser
import time
from pathlib import Path

import numpy as np
import pyogrio
import pytest
import rasterio
import shapely
import xarray as xr

from hazardmap.exceptions import OutputError
from hazardmap.io import avaframe
from hazardmap.io.avaframe_options import AvaframeOptions
from hazardmap.io.avaframe_release import hole_free_polygons, release_zones, valid_core
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem


def _valley(cell_m: float = 5.0, nodata: bool = False) -> xr.DataArray:
    """A valley (flat floor beside a 35° slope) with bumps; optionally with nodata."""
    dem = synthetic_dem("valley", shape=(60, 90), slope_deg=35.0, cell_size_m=cell_m)
    yy, xx = np.mgrid[0:60, 0:90]
    dem = dem + (2.5 * np.sin(xx / 4.0) * np.cos(yy / 5.0)).astype(np.float32)
    if nodata:
        values = dem.values.copy()
        values[:, -4:] = np.nan  # a nodata strip along the east edge
        values[20:26, 30:37] = np.nan  # a nodata hole inside the triggerable slope
        dem = dem.copy(data=values)
    return dem


def _patches() -> np.ndarray:
    """0.6 m of snow on square patches of 1 to 6 cells a side on the slope, none elsewhere."""
    depth = np.zeros((60, 90), dtype=np.float32)
    for i, size in enumerate((1, 2, 3, 4, 5, 6)):
        depth[10 : 10 + size, 35 + 8 * i : 35 + 8 * i + size] = 0.6
        depth[30 : 30 + size, 35 + 8 * i : 35 + 8 * i + size] = 0.6
    return depth


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    dem = _valley()
    patchy = dem.copy(data=_patches())
    return map_hazard(dem, {"hs40": 0.40, "hs60": 0.60, "hs0": 0.0, "patchy": patchy})


@pytest.fixture(scope="module")
def holey() -> xr.Dataset:
    return map_hazard(_valley(nodata=True), {"hs60": 0.60})


def _read(path: Path) -> dict[str, np.ndarray]:
    meta, _, geometry, values = pyogrio.raw.read(path)
    out = dict(zip(meta["fields"], values, strict=True))
    out["geometry"] = shapely.from_wkb(geometry)
    return out


def _dem(ava: Path) -> tuple[np.ndarray, rasterio.Affine]:
    with rasterio.open(ava / "Inputs" / "dem.asc") as src:
        return src.read(1, masked=True).filled(np.nan), src.transform


def _cells_inside(
    polygons: np.ndarray, shape: tuple[int, int], transform: rasterio.Affine
) -> np.ndarray:
    """Cells whose centre lies in any polygon (AvaFrame's polygon2Raster, one ring each)."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]]
    x, y = rasterio.transform.xy(transform, rows.ravel(), cols.ravel())
    inside = np.zeros(rows.size, dtype=bool)
    for p in polygons:
        inside |= shapely.contains_xy(shapely.Polygon(p.exterior), np.asarray(x), np.asarray(y))
    return inside.reshape(shape)


def _avaframe_extent_errors(shp: Path, ava: Path) -> list[str]:
    """AvaFrame 2.1 shpConversion.readLine, on every vertex of every release feature."""
    dem, transform = _dem(ava)
    up = dem[::-1]  # AvaFrame's rasterData: row 0 is the southern row
    nrows, ncols = dem.shape
    xllc, yllc, cs = (
        transform.c + transform.a / 2,
        transform.f + transform.e * (nrows - 0.5),
        transform.a,
    )
    errors = []
    for g in _read(shp)["geometry"]:
        for x, y in np.asarray(g.exterior.coords):
            lx, ly = (x - xllc) / cs, (y - yllc) / cs
            if ly < 0 or ly > nrows - 1 or lx < 0 or lx > ncols - 1:
                errors.append(f"exceeds dem extent at {x}, {y}")
            elif np.isnan(up[int(np.floor(ly)), int(np.floor(lx))]):
                errors.append(f"partially outside of dem extent at {x}, {y}")
    return errors


def test_folder_layout_shapefile_release_and_cfg(ds: xr.Dataset, tmp_path: Path) -> None:
    ava = avaframe.write_avaframe(ds, "hs40", tmp_path)
    assert ava == tmp_path / "hs40"
    for sub in ("Inputs/REL", "Inputs/RES", "Inputs/ENT", "Inputs/CFGs", "Outputs", "Work"):
        assert (ava / sub).is_dir()
    rasters = list((ava / "Inputs").glob("*.asc")) + list((ava / "Inputs").glob("*.tif"))
    assert rasters == [ava / "Inputs" / "dem.asc"]  # AvaFrame wants exactly one DEM there
    dem, transform = _dem(ava)
    assert dem.shape == (60, 90) and transform.almost_equals(ds.rio.transform())
    np.testing.assert_allclose(dem, ds["elevation"].values, atol=5e-4)
    rel = ava / "Inputs" / "REL"
    assert {p.suffix for p in rel.iterdir()} >= {".shp", ".shx", ".dbf", ".prj"}
    assert not list(rel.glob("*.asc")) and not list(rel.glob("*.tif"))  # never mixed
    z = _read(rel / "relhs40.shp")
    assert all(len(g.interiors) == 0 for g in z["geometry"])  # AvaFrame ignores holes
    one = ds.sel(scenario="hs40")
    trig = one["hazard_class"].values == 3
    h = np.where(trig, one["slab_thickness"].values, 0).astype(np.float32)
    labels, _ = release_zones(h, ds["elevation"].values, 25.0, 100.0)
    inside = _cells_inside(z["geometry"], (60, 90), transform)
    np.testing.assert_array_equal(
        inside, labels > 0
    )  # exactly the kept cells, as AvaFrame sees them
    assert trig[0].any() and not inside[0].any()  # the outer row is triggerable, not released
    assert z["area_m2"].sum() == pytest.approx((labels > 0).sum() * 25.0, rel=1e-3)
    # the area-weighted mean thickness of the features is the mean over released cells
    weighted = float(np.sum(z["area_m2"] * z["thickness"]) / np.sum(z["area_m2"]))
    assert weighted == pytest.approx(h[labels > 0].mean(), abs=1e-3)
    cfg = configparser.ConfigParser()
    cfg.read(ava / "Inputs" / "CFGs" / "com1DFACfg.ini")
    assert cfg["GENERAL"]["rho"] == "300" and cfg["GENERAL"]["meshCellSize"] == "5"
    assert cfg["GENERAL"].getboolean("relThFromFile")


def test_release_stays_one_cell_inside_the_valid_dem_and_nodata_holes(
    holey: xr.Dataset, tmp_path: Path
) -> None:
    """Regression (issue 14): vertices on the DEM's edge or by nodata broke AvaFrame 2.1."""
    for mesh in (None, 10.0):
        opts = AvaframeOptions(mesh_cell_size_m=mesh)
        ava = avaframe.write_avaframe(holey, "hs60", tmp_path / str(mesh), options=opts)
        assert ava is not None
        shp = ava / "Inputs" / "REL" / "relhs60.shp"
        assert _avaframe_extent_errors(shp, ava) == []
        dem, transform = _dem(ava)
        inside = _cells_inside(_read(shp)["geometry"], dem.shape, transform)
        assert inside.sum() > 20 and not (inside & ~valid_core(dem)).any()
    one = holey.sel(scenario="hs60")  # the triggerable slope does reach the nodata
    near_nodata = ~valid_core(holey["elevation"].values) & np.isfinite(holey["elevation"].values)
    assert ((one["hazard_class"].values == 3) & near_nodata).sum() > 50


def test_raster_release_is_slab_thickness_on_released_cells(ds: xr.Dataset, tmp_path: Path) -> None:
    ava = avaframe.write_avaframe(ds, "hs60", tmp_path, release="raster")
    assert ava is not None
    rel = ava / "Inputs" / "REL"
    assert not list(rel.glob("*.shp"))
    one = ds.sel(scenario="hs60")
    trig = one["hazard_class"].values == 3
    with rasterio.open(rel / "relhs60.asc") as src:
        th = src.read(1)
        assert src.crs == ds.rio.crs and th.shape == trig.shape
    assert np.isfinite(th).all() and (th[~trig] == 0).all()
    released = th > 0
    assert released.sum() > 0.8 * trig.sum() and not released[[0, -1]].any()
    np.testing.assert_allclose(th[released], one["slab_thickness"].values[released], atol=5e-4)


def test_nothing_triggerable_is_skipped_not_an_empty_file(ds: xr.Dataset, tmp_path: Path) -> None:
    """Regression (issue 14): an empty REL shapefile crashed com1DFA (IndexError)."""
    assert (ds.sel(scenario="hs0")["hazard_class"].values != 3).all()
    assert avaframe.write_avaframe(ds, "hs0", tmp_path / "one") is None
    assert not (tmp_path / "one" / "hs0").exists()
    status = avaframe.write_avaframe_all(ds, tmp_path / "all")
    assert status["hs0"].startswith("skipped: nothing triggerable")
    assert status["hs40"] == "1 release file(s): relhs40.shp"
    assert status["patchy"] == "1 release file(s): relpatchy.shp"
    readme = (tmp_path / "all" / "README.md").read_text()
    assert "- hs0: skipped: nothing triggerable" in readme and "the DEM's own cell size" in readme
    written = sorted(p.name for p in (tmp_path / "all").iterdir())
    assert written == ["README.md", "hs40", "hs60", "patchy"]


def test_min_zone_area_drops_small_zones(ds: xr.Dataset, tmp_path: Path) -> None:
    def zone_cells(min_m2: float) -> np.ndarray:
        opts = AvaframeOptions(min_zone_area_m2=min_m2, release="raster")
        ava = avaframe.write_avaframe(ds, "patchy", tmp_path / f"{min_m2:g}", options=opts)
        if ava is None:
            return np.zeros(0)
        with rasterio.open(ava / "Inputs" / "REL" / "relpatchy.asc") as src:
            released = src.read(1) > 0
        labels, _ = release_zones(released.astype(np.float32), np.zeros((60, 90)), 1.0, 0.0)
        return np.bincount(labels.ravel())[1:] * 25.0

    every = zone_cells(0.0)
    assert sorted(every) == [25.0 * n * n for n in (1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6)]
    assert (zone_cells(100.0) >= 100.0).all() and len(zone_cells(100.0)) < len(every)  # ... dropped
    assert len(zone_cells(1e9)) == 0  # nothing left: skipped


def test_per_zone_files_cover_the_per_scenario_release(ds: xr.Dataset, tmp_path: Path) -> None:
    whole = avaframe.write_avaframe(ds, "patchy", tmp_path / "s")
    opts = AvaframeOptions(release_files="per_zone")
    per_zone = avaframe.write_avaframe(ds, "patchy", tmp_path / "z", options=opts)
    assert whole is not None and per_zone is not None
    one = _read(whole / "Inputs" / "REL" / "relpatchy.shp")
    files = sorted((per_zone / "Inputs" / "REL").glob("*.shp"))
    assert len(files) == len(set(one["name"])) >= 2
    dem, transform = _dem(whole)
    union = np.zeros(dem.shape, dtype=bool)
    for f in files:
        z = _read(f)
        assert len(set(z["name"])) == 1 and f.stem == f"relpatchy{z['name'][0]}"
        cells = _cells_inside(z["geometry"], dem.shape, transform)
        assert not (union & cells).any()
        union |= cells
    np.testing.assert_array_equal(union, _cells_inside(one["geometry"], dem.shape, transform))
    raster = avaframe.write_avaframe(
        ds,
        "patchy",
        tmp_path / "r",
        options=AvaframeOptions(release_files="per_zone", release="raster"),
    )
    assert raster is not None and len(list((raster / "Inputs" / "REL").glob("*.asc"))) == len(files)


def test_dem_written_at_a_round_cell_size(tmp_path: Path) -> None:
    """Regression (issue 14): the bundled 4.9977 m DEM made AvaFrame remesh (raster path fails)."""
    odd = map_hazard(_valley(cell_m=4.9977), {"hs60": 0.60})
    ava = avaframe.write_avaframe(odd, "hs60", tmp_path, release="raster")
    assert ava is not None
    dem, transform = _dem(ava)
    assert transform.a == 5.0 and transform.e == -5.0 and dem.shape == (59, 89)
    assert (transform.c, transform.f) == (odd.rio.transform().c, odd.rio.transform().f)
    with rasterio.open(ava / "Inputs" / "REL" / "relhs60.asc") as src:
        assert src.transform == transform and src.shape == dem.shape
    # bilinear resampling of a smooth surface: within the bumps' curvature of the original
    assert np.nanmax(dem) <= float(odd["elevation"].max()) + 1e-3
    cfg = configparser.ConfigParser()
    cfg.read(ava / "Inputs" / "CFGs" / "com1DFACfg.ini")
    assert cfg["GENERAL"]["meshCellSize"] == "5"
    status = avaframe.write_avaframe_all(odd, tmp_path / "all")
    readme = (tmp_path / "all" / "README.md").read_text()
    assert "5 m cells (resampled bilinearly from the DEM's 4.9977 m" in readme and status
    coarse = avaframe.write_avaframe(
        odd, "hs60", tmp_path / "c", options=AvaframeOptions(mesh_cell_size_m=10.0)
    )
    assert coarse is not None and _dem(coarse)[1].a == 10.0


def test_cfg_override_carries_the_scenario_density(tmp_path: Path) -> None:
    light = map_hazard(_valley(), {"hs60": 0.60}, density_kg_m3=250.0)
    ava = avaframe.write_avaframe(light, "hs60", tmp_path)
    assert ava is not None
    cfg = configparser.ConfigParser()
    cfg.read(ava / "Inputs" / "CFGs" / "com1DFACfg.ini")
    assert cfg["GENERAL"]["rho"] == "250"


def test_hole_free_polygons_cover_exactly_the_zone_cells() -> None:
    rng = np.random.default_rng(3)
    transform = rasterio.Affine(5.0, 0, 1000.0, 0, -5.0, 2000.0)
    for _ in range(20):
        mask = rng.random((40, 50)) < 0.75
        labels, _ = release_zones(mask.astype(np.float32), np.zeros((40, 50)), 1.0, 0.0)
        polygons, zone_of = hole_free_polygons(labels, transform)
        assert all(not p.interiors and p.is_valid for p in polygons)
        inside = _cells_inside(np.asarray(polygons, dtype=object), labels.shape, transform)
        np.testing.assert_array_equal(inside, labels > 0)
        assert set(zone_of) == set(range(1, int(labels.max()) + 1))


def test_hole_free_polygons_are_fast_on_many_holes() -> None:
    """The shapely split used before took ~4.5 s on the demo (627 holes in one zone).

    ~1 s of CPU here (5476 holes; slits of one column are merged before the union).
    """
    mask = np.ones((300, 300), dtype=bool)
    mask[2:-2:4, 2:-2:4] = False  # 5000 one-cell holes
    labels, _ = release_zones(mask.astype(np.float32), np.zeros(mask.shape), 1.0, 0.0)
    start = time.process_time()  # CPU time: robust to other processes on the machine
    polygons, _ = hole_free_polygons(labels, rasterio.Affine(5.0, 0, 0.0, 0, -5.0, 0.0))
    assert time.process_time() - start < 5.0
    assert all(not p.interiors for p in polygons) and len(polygons) <= 10


def test_refuses_geographic_grids_and_unknown_scenarios(ds: xr.Dataset, tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="no scenario 'hs99'"):
        avaframe.write_avaframe(ds, "hs99", tmp_path)
    geo = ds.rio.write_crs("EPSG:4326")
    with pytest.raises(OutputError, match="projected grid in metres"):
        avaframe.write_avaframe(geo, "hs40", tmp_path)
    assert avaframe.release_name("hs30_nw") == "relhs30nw"


@pytest.mark.parametrize("cell_m", [5.0, 4.99768])  # the demo's DEM is resampled to 5 m
def test_all__one_dem_for_every_scenario__the_bytes_of_a_single_hand_off(
    cell_m: float, tmp_path: Path
) -> None:
    """Issue 13: write_avaframe_all resamples the DEM and writes dem.asc once, then copies
    it; every folder holds what write_avaframe alone writes for its scenario."""
    dem = _valley(cell_m)
    ds = map_hazard(dem, {"hs40": 0.40, "hs60": 0.60})
    avaframe.write_avaframe_all(ds, tmp_path / "all")
    for scen in ("hs40", "hs60"):
        alone = avaframe.write_avaframe(ds, scen, tmp_path / f"alone_{scen}")
        assert alone is not None
        files = sorted(p.relative_to(alone) for p in alone.rglob("*") if p.is_file())
        assert Path("Inputs/dem.asc") in files and Path("Inputs/dem.prj") in files
        for rel in files:
            got = (tmp_path / "all" / scen / rel).read_bytes()
            assert got == (alone / rel).read_bytes(), (scen, rel)
    with rasterio.open(tmp_path / "all" / "hs60" / "Inputs" / "dem.asc") as src:
        assert src.res == (5.0, 5.0)  # resampled to the round cell size when needed
