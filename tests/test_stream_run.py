"""The streamed in-memory run (issue 13) against the in-memory run: the same files.

A DEM of 1300 × 700 cells (two strips, the second partial; partial 512² NetCDF chunks) with
nodata, two scenarios (or three, with compared pairs and their change layers): every NetCDF
variable's stored values, dtype, chunks, filters and attributes, every GeoTIFF's values,
tags, colours, overviews and sidecars, summary.json — equal; the GeoTIFFs stay valid COGs
and the QGIS project is written.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import netCDF4
import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin
from rio_cogeo.cogeo import cog_validate

from hazardmap import stream_run
from hazardmap.pipeline import run_workflow
from hazardmap.workflow import load_workflow

WORKFLOW = """
[dem]
path = "{dem}"
attribution = "test data"

[[scenario]]
name = "hs45"
depth_m = 0.45

[[scenario]]
name = "{second}"
{second_depth}
{extra}
[compare]
{pairs}

[output]
dir = "{out}"
formats = {formats}
"""


def _dem(path: Path, ny: int = 1300, nx: int = 700) -> Path:
    yy, xx = np.mgrid[0:ny, 0:nx].astype(np.float64)
    z = 1800 + 300 * np.sin(xx / 90.0) * np.cos(yy / 130.0) + 2.0 * yy + 6 * np.sin(xx / 7.0)
    z = z.astype(np.float32)
    z[400:410, 100:160] = -9999.0  # nodata
    profile = dict(driver="GTiff", width=nx, height=ny, count=1, dtype="float32")
    profile.update(nodata=-9999.0, crs="EPSG:32632", transform=from_origin(6e5, 5.2e6, 5, 5))
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z, 1)
    return path


def _depth_raster(dem: Path, path: Path) -> Path:
    with rasterio.open(dem) as src:
        profile, ny, nx = src.profile, src.height, src.width
    yy, xx = np.mgrid[0:ny, 0:nx]
    depth = (0.3 + 0.5 * (xx / nx) + 0.1 * np.sin(yy / 20.0)).astype(np.float32)
    depth[900:950, 300:400] = 0.0  # snow-free: W differs from the valid cells
    with rasterio.open(path, "w", **{**profile, "nodata": None}) as dst:
        dst.write(depth, 1)
    return path


#: The third scenario and the pairs of the compared run (session 15: streamed too).
THIRD = '\n[[scenario]]\nname = "hs_c"\ndepth_m = 0.6\n'
PAIRS = 'pairs = [["hs45", "hs_uniform"], ["hs_uniform", "hs_c"], ["hs_c", "hs45"]]'


def _run(
    tmp: Path,
    name: str,
    stream: bool,
    formats: str,
    second: str,
    compared: bool = False,
) -> Path:
    calls = len(STREAMED)
    dem = tmp / "dem.tif"
    if not dem.exists():
        _dem(dem)
    if second == "raster":
        second_depth = f'depth_raster = "{_depth_raster(dem, tmp / "depth.tif")}"'
    else:
        second_depth = "depth_m = 0.8"
    out = tmp / name
    text = WORKFLOW.format(
        dem=dem,
        out=out,
        formats=formats,
        second=f"hs_{second}",
        second_depth=second_depth,
        extra=THIRD if compared else "",
        pairs=PAIRS if compared else "pairs = []",
    )
    (tmp / f"{name}.toml").write_text(text)
    run_workflow(load_workflow(tmp / f"{name}.toml"), stream=stream)
    assert len(STREAMED) == calls + stream  # the path asked for was taken
    return out


STREAMED: list[Path] = []
#: Differ between the two runs' workflows by their output directory and file name only.
SKIP = ("history", "workflow")


@pytest.fixture(autouse=True)
def _spy(monkeypatch: pytest.MonkeyPatch) -> None:
    real = stream_run._stream

    def spy(*args: Any, **kwargs: Any) -> Any:
        STREAMED.append(args[-1])
        return real(*args, **kwargs)

    monkeypatch.setattr(stream_run, "_stream", spy)


def _netcdf(path: Path) -> dict[str, Any]:
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_maskandscale(False)
        glob = {k: nc.getncattr(k) for k in nc.ncattrs() if k not in SKIP}
        out: dict[str, Any] = {"attrs": glob, "dims": {k: len(d) for k, d in nc.dimensions.items()}}
        for name, var in nc.variables.items():
            out[name] = (
                var.dtype,
                var.dimensions,
                var.chunking(),
                var.filters(),
                {k: str(var.getncattr(k)) for k in var.ncattrs()},
                np.asarray(var[...]),
            )
    return out


def _assert_same_netcdf(a: Path, b: Path) -> None:
    x, y = _netcdf(a), _netcdf(b)
    assert list(x) == list(y)
    assert x["attrs"] == y["attrs"] and x["dims"] == y["dims"]
    for name in (k for k in x if k not in ("attrs", "dims")):
        *meta_x, vx = x[name]
        *meta_y, vy = y[name]
        assert meta_x == meta_y, name
        if vx.dtype.kind == "f":
            np.testing.assert_array_equal(vx, vy, err_msg=name)  # NaN where NaN
        else:
            assert np.array_equal(vx, vy), name


def _assert_same_tif(a: Path, b: Path) -> None:
    with rasterio.open(a) as x, rasterio.open(b) as y:
        assert x.profile == y.profile, a.name
        assert x.tags() == y.tags() and x.tags(1) == y.tags(1), a.name
        assert x.descriptions == y.descriptions and x.units == y.units
        assert x.overviews(1) == y.overviews(1) and len(x.overviews(1)) >= 2
        np.testing.assert_array_equal(x.read(1), y.read(1), err_msg=str(a))
        if x.dtypes[0] == "uint8":
            assert x.colormap(1) == y.colormap(1)
        levels = len(x.overviews(1))
    for level in range(levels):  # every overview, cell for cell
        with (
            rasterio.open(a, overview_level=level) as x,
            rasterio.open(b, overview_level=level) as y,
        ):
            np.testing.assert_array_equal(x.read(1), y.read(1), err_msg=f"{a} overview {level}")
    assert cog_validate(str(b))[0], b


def _files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def _summary(path: Path) -> dict[str, Any]:
    doc = json.loads((path / "summary.json").read_text())
    for key in ("seconds", *SKIP):
        doc.pop(key, None)
    for s in doc["scenarios"].values():  # float32 mean (in memory) vs float64 strip sums
        s["depth_mean_m"] = pytest.approx(s["depth_mean_m"], rel=1e-6)
    return doc


@pytest.mark.parametrize(
    ("second", "compared"), [("uniform", False), ("raster", False), ("uniform", True)]
)
def test_streamed_run_writes_the_in_memory_files(
    tmp_path: Path, second: str, compared: bool
) -> None:
    """With ``compared``: three scenarios and three pairs (each scenario in two): the
    change layers (NetCDF, changes/*.tif) and summary.json's change counts too."""
    formats = '["netcdf", "geotiff"]'
    ref = _run(tmp_path, "memory", False, formats, second, compared)
    new = _run(tmp_path, "stream", True, formats, second, compared)
    assert _files(ref) == _files(new)
    if compared:
        assert len(list((new / "changes").glob("*.tif"))) == 3
        assert len(_summary(new)["changes"]) == 3
    for text in ("hazardmap.qgs", *(f"hazard_bands/{v.name}" for v in ref.glob("hazard_bands/*"))):
        assert (ref / text).read_text() == (new / text).read_text(), text  # relative paths
    _assert_same_netcdf(ref / "hazard.nc", new / "hazard.nc")
    for tif in sorted(ref.rglob("*.tif")):
        _assert_same_tif(tif, new / tif.relative_to(ref))
    for side in sorted(ref.rglob("*.aux.xml")):
        assert side.read_text() == (new / side.relative_to(ref)).read_text()
    assert _summary(ref) == _summary(new)
    assert (ref / "comparison.csv").read_text() == (new / "comparison.csv").read_text()


@pytest.mark.parametrize("worker", [True, False])
def test_streamed_run_draws_the_in_memory_pictures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, worker: bool
) -> None:
    """Session 15: with PNGs the run is streamed too; its maps are drawn from the same
    cells (every k-th, gathered by strip): the same PNG bytes, quicklooks, τ/τ* maps and
    comparison plots. The DEM is 2 × 2 decimated (2600 rows > 2048). ``worker``: each
    scenario's maps handed to the picture worker as the run goes on; else (one core) all
    drawn in the run's process at its end."""
    if not worker:
        monkeypatch.setattr("hazardmap.pipeline.start_pictures", lambda formats: None)
    dem = _dem(tmp_path / "dem.tif", 2600, 700)
    assert dem.exists()
    formats = '["netcdf", "geotiff", "png"]'
    ref = _run(tmp_path, "memory", False, formats, "uniform", True)
    new = _run(tmp_path, "stream", True, formats, "uniform", True)
    assert _files(ref) == _files(new)
    pngs = sorted(ref.rglob("*.png"))
    assert len(pngs) == 3 * 2 + 2  # quicklook and τ/τ* per scenario, 2 comparisons
    for png in pngs:
        assert png.read_bytes() == (new / png.relative_to(ref)).read_bytes(), png.name
    _assert_same_netcdf(ref / "hazard.nc", new / "hazard.nc")
    assert _summary(ref) == _summary(new)


@pytest.mark.parametrize("compared", [False, True])
def test_streamed_netcdf_only_run(tmp_path: Path, compared: bool) -> None:
    ref = _run(tmp_path, "memory", False, '["netcdf"]', "uniform", compared)
    new = _run(tmp_path, "stream", True, '["netcdf"]', "uniform", compared)
    assert _files(ref) == _files(new)  # band views (the change layer's too), no GeoTIFF
    _assert_same_netcdf(ref / "hazard.nc", new / "hazard.nc")
    assert _summary(ref) == _summary(new)


def test_streamable_refuses_what_needs_whole_arrays(tmp_path: Path) -> None:
    dem = _dem(tmp_path / "dem.tif", 64, 64)
    text = WORKFLOW.format(
        dem=dem,
        out=tmp_path / "o",
        formats='["netcdf", "gpkg"]',
        second="b",
        second_depth="depth_m = 1",
        extra="",
        pairs="",
    )
    (tmp_path / "wf.toml").write_text(text)
    wf = load_workflow(tmp_path / "wf.toml")
    assert not stream_run.streamable(wf)  # the zones' polygons need whole layers
    for ok in ('"geotiff"', '"png"'):  # PNG maps: every k-th cell, gathered by strip
        (tmp_path / "wf.toml").write_text(text.replace('"gpkg"', ok))
        assert stream_run.streamable(load_workflow(tmp_path / "wf.toml"))


@pytest.mark.parametrize("formats", ['["netcdf", "geotiff"]', '["netcdf", "png"]'])
def test_a_failing_strip_write_leaves_no_output(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, formats: str
) -> None:
    """Also with PNGs: the picture worker, fed as the run goes, is told there is no more
    (the run does not wait for it) and stopped; no picture is left."""
    from hazardmap.io import strips

    real = strips.NetcdfRows.write

    def failing(self: strips.NetcdfRows, name: str, values: Any, r0: int, index: Any) -> None:
        if r0 >= 1024:
            raise OSError("disk full (test)")
        real(self, name, values, r0, index)

    monkeypatch.setattr(strips.NetcdfRows, "write", failing)
    with pytest.raises(OSError, match="disk full"):
        _run(tmp_path, "stream", True, formats, "uniform")
    assert not (tmp_path / "stream").exists()  # atomic: nothing, not half a run
    assert not list(tmp_path.rglob("*.strips.tif"))
    assert not list(tmp_path.rglob("*.png"))
