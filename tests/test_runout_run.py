"""A workflow with ``[runout]`` (issue 16): files written and read back; without it, nothing
changes."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import rasterio

from hazardmap.exceptions import WorkflowError
from hazardmap.fields.layers import RUNOUT_LAYERS
from hazardmap.fields.runout import ExposureClass, RunoutParams
from hazardmap.pipeline import run_workflow
from hazardmap.workflow import load_workflow

BASE = """
[dem]
synthetic = "valley"
size = [20, 60]
cell_size_m = 10.0
slope_deg = 35.0

[[scenario]]
name = "hs40"
depth_m = 0.40

[[scenario]]
name = "hs60"
depth_m = 0.60

[output]
dir = "out"
formats = ["netcdf", "geotiff", "png", "gpkg"]
"""
RUNOUT = """
[runout]
alpha_deg = 32.0
max_release_cells = 200
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = {}
    for name, text in (("plain", BASE), ("runout", BASE + RUNOUT)):
        d = tmp_path_factory.mktemp(name)
        (d / "wf.toml").write_text(text)
        run_workflow(load_workflow(d / "wf.toml"))
        out[name] = d / "out"
    return out


def test_run__writes_runout_layers_geotiff_and_areas(runs: dict[str, Path]) -> None:
    out = runs["runout"]
    with netCDF4.Dataset(out / "hazard.nc") as nc:
        for name in RUNOUT_LAYERS:
            assert nc.variables[name].dimensions == ("scenario", "y", "x"), name
        ex = np.asarray(nc.variables["exposure_class"][0])
        assert nc.variables["exposure_class"].flag_meanings == (
            "not_reached runout_zone trap release_zone"
        )
    with rasterio.open(out / "hs40" / "exposure_class.tif") as src:
        tif = src.read(1)
        assert src.dtypes[0] == "uint8" and src.nodata == 255
        assert src.colormap(1)[ExposureClass.TRAP][:3] == (204, 0, 153)
    np.testing.assert_array_equal(tif, ex)
    assert (tif == ExposureClass.TRAP).sum() > 0 and (tif == ExposureClass.NOT_REACHED).sum() > 0
    summary = json.loads((out / "summary.json").read_text())
    areas = summary["scenarios"]["hs40"]["exposure_area_m2"]
    assert areas["trap"] == pytest.approx(100.0 * (ex == ExposureClass.TRAP).sum())
    assert sum(areas.values()) == pytest.approx(100.0 * (ex != 255).sum())
    assert summary["workflow"]["runout"]["alpha_deg"] == 32.0
    with (out / "comparison.csv").open() as fh:
        rows = [r for r in csv.DictReader(fh) if r["group"] == "exposure_class"]
    trap = [r for r in rows if r["scenario"] == "hs40" and r["key"] == "trap"]
    assert len(rows) == 8 and float(trap[0]["area_m2"]) == pytest.approx(areas["trap"])


def test_run__without_runout_nothing_changes(runs: dict[str, Path]) -> None:
    plain, with_runout = runs["plain"], runs["runout"]
    files = {p.relative_to(plain) for p in plain.rglob("*") if p.is_file()}
    extra = {p.relative_to(with_runout) for p in with_runout.rglob("*") if p.is_file()} - files
    # the only new files: the exposure_class GeoTIFF and its companions (as hazard_class's)
    twins = {
        Path(f.parent) / f.name.replace("hazard_class", "exposure_class")
        for f in files
        if f.name.startswith("hazard_class.")
    }
    assert extra == twins and len(twins) >= 2
    with netCDF4.Dataset(plain / "hazard.nc") as a, netCDF4.Dataset(with_runout / "hazard.nc") as b:
        assert not set(RUNOUT_LAYERS) & set(a.variables)
        for name in a.variables:
            if name != "spatial_ref":
                np.testing.assert_array_equal(a.variables[name][:], b.variables[name][:], name)
        assert "runout" not in json.loads(a.getncattr("workflow"))
    for scen in ("hs40", "hs60"):
        with rasterio.open(plain / scen / "hazard_class.tif") as s1:
            with rasterio.open(with_runout / scen / "hazard_class.tif") as s2:
                np.testing.assert_array_equal(s1.read(1), s2.read(1))
    summary = json.loads((plain / "summary.json").read_text())
    assert "runout" not in summary["workflow"]
    assert "exposure_area_m2" not in summary["scenarios"]["hs40"]
    with (plain / "comparison.csv").open() as fh:
        assert "exposure_class" not in fh.read()


def test_workflow__runout_table_parsed_and_checked(write_workflow: Callable[..., Path]) -> None:
    assert load_workflow(write_workflow(BASE)).runout is None
    wf = load_workflow(write_workflow(BASE + "[runout]\n"))
    assert wf.runout == RunoutParams()  # present = on, com4FlowPy's defaults
    assert (wf.runout.alpha_deg, wf.runout.exponent) == (25.0, 8)
    for bad, match in (
        ("exponent = 8.5", "integer Holmgren exponent"),
        ("alpha_deg = 90", "travel angle"),
        ("max_release_cells = 0", "release cells"),
        ("alpha = 25.0", "did you mean 'alpha_deg'"),
    ):
        with pytest.raises(WorkflowError, match=match):
            load_workflow(write_workflow(BASE + "[runout]\n" + bad + "\n"))


def test_run__chunked_equals_in_memory(runs: dict[str, Path], tmp_path: Path) -> None:
    """A chunked (dask) run writes the same runout layers as the in-memory run."""
    (tmp_path / "wf.toml").write_text(BASE + RUNOUT)
    run_workflow(load_workflow(tmp_path / "wf.toml"), out=tmp_path / "chunked", chunks=256)
    with (
        netCDF4.Dataset(runs["runout"] / "hazard.nc") as a,
        netCDF4.Dataset(tmp_path / "chunked" / "hazard.nc") as b,
    ):
        for name in RUNOUT_LAYERS:
            np.testing.assert_array_equal(a.variables[name][:], b.variables[name][:], name)


def test_workflow__dominance_and_threads_keys(write_workflow: Callable[..., Path]) -> None:
    """Issue 16, session 3: ``dominance_flux`` (0 = every cell) and ``threads`` (0 = all)."""
    wf = load_workflow(write_workflow(BASE + "[runout]\ndominance_flux = 0.5\nthreads = 2\n"))
    assert wf.runout is not None
    assert (wf.runout.dominance_flux, wf.runout.threads) == (0.5, 2)
    assert (RunoutParams().dominance_flux, RunoutParams().threads) == (0.0, 1)
    for bad, match in (
        ("dominance_flux = 1.5", r"a flux in \[0, 1\]"),
        ("threads = -1", "number of threads"),
        ("threads = 1.5", "number of threads"),
    ):
        with pytest.raises(WorkflowError, match=match):
            load_workflow(write_workflow(BASE + "[runout]\n" + bad + "\n"))


def test_run__threads_do_not_change_the_layers(tmp_path: Path) -> None:
    """The same workflow on 1 and 2 threads (with the dominance skip) writes equal layers."""
    outs = []
    for t in (1, 2):
        d = tmp_path / f"t{t}"
        d.mkdir()
        extra = f"dominance_flux = 0.3\nthreads = {t}\n"
        (d / "wf.toml").write_text(BASE.replace('"geotiff", "png", "gpkg"', "") + RUNOUT + extra)
        outs.append(run_workflow(load_workflow(d / "wf.toml")).out_dir)
    with (
        netCDF4.Dataset(outs[0] / "hazard.nc") as a,
        netCDF4.Dataset(outs[1] / "hazard.nc") as b,
    ):
        for name in RUNOUT_LAYERS:
            np.testing.assert_array_equal(a.variables[name][:], b.variables[name][:], name)
        assert int((a.variables["exposure_class"][:] == ExposureClass.TRAP).sum()) > 0


def test_run__preview_mode_key_runout_inside_the_full_one(
    tmp_path: Path, write_workflow: Callable[..., Path]
) -> None:
    """Issue 16, session 4: ``[runout] preview_mode = true`` (com4FlowPy's previewMode) is a
    workflow key (default off, booleans only), and a run with it writes a runout inside the
    full one, equal on 1 and 2 threads."""
    wf = load_workflow(write_workflow(BASE + RUNOUT + "preview_mode = true\n", "p.toml"))
    assert wf.runout is not None and wf.runout.preview_mode
    assert RunoutParams().preview_mode is False
    with pytest.raises(WorkflowError, match="true or false"):
        load_workflow(write_workflow(BASE + RUNOUT + 'preview_mode = "yes"\n', "bad.toml"))
    reach = {}
    for name, extra in (("full", ""), ("p1", "preview_mode = true\n"),
                        ("p2", "preview_mode = true\nthreads = 2\n")):  # fmt: skip
        d = tmp_path / name
        d.mkdir()
        (d / "wf.toml").write_text(BASE.replace('"geotiff", "png", "gpkg"', "") + RUNOUT + extra)
        out = run_workflow(load_workflow(d / "wf.toml")).out_dir
        with netCDF4.Dataset(out / "hazard.nc") as ds:
            reach[name] = {k: np.asarray(ds.variables[k][:]) for k in RUNOUT_LAYERS}
    for k in RUNOUT_LAYERS:
        np.testing.assert_array_equal(reach["p1"][k], reach["p2"][k], k)
    full, prev = reach["full"]["runout_reach"] == 1, reach["p1"]["runout_reach"] == 1
    assert prev.sum() > 0 and not (prev & ~full).any()
