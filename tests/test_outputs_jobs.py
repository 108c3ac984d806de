"""Issue 13: a run's writers as jobs for two threads; the files do not depend on the order."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import xarray as xr

from hazardmap import outputs
from hazardmap.fields.change import with_changes
from hazardmap.fields.layers import ALL_LAYERS
from hazardmap.kernels.cores import usable_threads
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem
from hazardmap.workflow import OutputConfig


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    dem = synthetic_dem("valley", shape=(40, 50), slope_deg=35.0)
    mapped = map_hazard(dem, {"hs40": 0.40, "hs60": 0.60, "hs80": 0.80}, layers=ALL_LAYERS)
    return with_changes(mapped, [("hs40", "hs60")])


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_geotiff_jobs_in_any_order__the_files_of_write_geotiffs(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    """Scenario jobs run in reverse (as two threads may take them): the same files, byte
    for byte, as the jobs in order; a layer equal in every scenario (critical_depth) is
    written once and copied, and reads back as the writer's file."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    outputs.write_geotiffs(ds, tmp_path / "a", "all")
    for job in reversed(outputs.geotiff_jobs(ds, tmp_path / "b", "all")):
        job()
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert a.keys() == b.keys() and a == b
    for scen in ("hs40", "hs60", "hs80"):
        assert f"{scen}/critical_depth.tif" in a and f"{scen}/hazard_class.tif.aux.xml" in a
    assert a["hs40/critical_depth.tif"] == a["hs80/critical_depth.tif"]
    assert a["hs40/shear_stress.tif"] != a["hs80/shear_stress.tif"]
    assert "changes/hs40_vs_hs60.tif" in a and "terrain/slope.tif" in a


def test_write_all__avaframe_status_in_the_summary(ds: xr.Dataset, tmp_path: Path) -> None:
    out = OutputConfig(formats=("geotiff", "gpkg", "avaframe"))
    summary = outputs.summarise(ds, None, 1.0)
    outputs.write_all(ds, out, tmp_path, summary)
    for scen in ("hs40", "hs60", "hs80"):
        assert "release file(s)" in summary["scenarios"][scen]["avaframe"]
    assert (tmp_path / "zones.gpkg").is_file() and (tmp_path / "hazardmap.qgs").is_file()
    assert (tmp_path / "avaframe" / "hs60" / "Inputs" / "dem.asc").is_file()


def test_start_pictures__a_worker_only_when_pngs_are_asked_for() -> None:
    assert outputs.start_pictures(("netcdf", "geotiff")) is None
    worker = outputs.start_pictures(("netcdf", "png"))
    try:
        if usable_threads() < 2:
            assert worker is None
        else:
            assert worker is not None
    finally:
        if worker is not None:
            worker.stop()


def test_start_pictures__none_when_no_worker_can_start(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without an interpreter to start (sys.executable empty or missing), the run draws its
    PNGs in its own process instead of failing."""
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    assert outputs.start_pictures(("png",)) is None


def test_write_all__pictures_by_the_worker_are_those_drawn_here(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    """The worker process draws the same PNGs, byte for byte, as write_pngs in this process
    (one matplotlib, one PNG encoder), and the run's other files do not change."""
    if usable_threads() < 2:
        pytest.skip("the picture worker runs on two cores or more")
    out = OutputConfig(formats=("geotiff", "png"))
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir(), there.mkdir()
    summary = outputs.summarise(ds, None, 1.0)
    outputs.write_all(ds, out, here, summary)
    worker = outputs.start_pictures(out.formats)
    assert worker is not None
    outputs.write_all(ds, out, there, summary, worker)
    a, b = _files(here), _files(there)
    pngs = [name for name in a if name.endswith(".png")]
    assert len(pngs) == 3 * 2 + 2  # quicklook and stress ratio per scenario, comparisons
    assert a.keys() == b.keys()
    for name in a:
        assert a[name] == b[name], name


def test_queue_geotiffs__large_layers_one_at_a_time(
    ds: xr.Dataset, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Above SMALL_COG_CELLS a layer's uncompressed copy is big: the GeoTIFFs are written
    by one job (one layer at a time, as before issue 13's jobs), the same files."""
    from concurrent.futures import ThreadPoolExecutor

    out = OutputConfig(formats=("geotiff",), geotiff_layers="all")
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with ThreadPoolExecutor(max_workers=2) as pool:
        small = outputs._queue_geotiffs(pool, ds, tmp_path / "a", out)
        for future in small:
            future.result()
    # session 12: one job per layer (terrain, changes, then each scenario's)
    assert len(small) == len(list((tmp_path / "a").rglob("*.tif"))) > 4
    monkeypatch.setattr(outputs.geotiff, "SMALL_COG_CELLS", 10)
    with ThreadPoolExecutor(max_workers=2) as pool:
        large = outputs._queue_geotiffs(pool, ds, tmp_path / "b", out)
        assert len(large) == 1
        large[0].result()
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
