"""Issue 16: ``compare`` reports the exposure classes of the pair and their change."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.image import imread

from hazardmap.pipeline import run_workflow
from hazardmap.results import compare_result, load_exposure
from hazardmap.workflow import load_workflow

WF = """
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
dir = "run"
formats = ["netcdf"]
"""


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = {}
    for name, extra in (("plain", ""), ("runout", "\n[runout]\nalpha_deg = 30.0\n")):
        d = tmp_path_factory.mktemp(name)
        (d / "wf.toml").write_text(WF + extra)
        out[name] = run_workflow(load_workflow(d / "wf.toml")).out_dir / "hazard.nc"
    return out


def test_compare__exposure_areas_changes_csv_and_plot(
    results: dict[str, Path], tmp_path: Path
) -> None:
    out = compare_result(results["runout"], "hs40", "hs60", tmp_path / "c", overwrite=False)
    got = json.loads((out / "comparison.json").read_text())["exposure"]
    with xr.open_dataset(results["runout"]) as ds:
        a = ds["exposure_class"].sel(scenario="hs40").values
        b = ds["exposure_class"].sel(scenario="hs60").values
    cell = 100.0  # m²
    for name, ex in (("hs40", a), ("hs60", b)):
        assert got["area_m2"][name]["trap"] == pytest.approx((ex == 2).sum() * cell)
        assert got["area_m2"][name]["release_zone"] == pytest.approx((ex == 3).sum() * cell)
    assert (b == 2).sum() > 0 and (a == 3).sum() > 0
    d_release = ((b == 3).sum() - (a == 3).sum()) * cell
    assert got["change_m2"]["release_zone"] == pytest.approx(d_release)
    newly = (np.isin(b, (1, 2, 3)) & (a == 0)).sum() * cell
    assert got["transitions_m2"]["newly_exposed"] == pytest.approx(newly)
    rows = list(csv.DictReader((out / "comparison.csv").read_text().splitlines()))
    groups = {r["group"] for r in rows}
    assert {"hazard_class", "exposure_class", "exposure_change", "exposure_transition"} <= groups
    trap40 = [r for r in rows if r["group"] == "exposure_class" and r["scenario"] == "hs40"]
    assert {r["key"] for r in trap40} == {"not_reached", "runout_zone", "trap", "release_zone"}
    png = imread(out / "comparison_exposure.png")
    assert png.shape[0] > 100 and png[..., :3].std() > 0.05  # a real picture, not blank


def test_compare__without_runout_no_exposure(results: dict[str, Path], tmp_path: Path) -> None:
    assert load_exposure(results["plain"], ["hs40", "hs60"]) is None
    out = compare_result(results["plain"], "hs40", "hs60", tmp_path / "c", overwrite=False)
    assert "exposure" not in json.loads((out / "comparison.json").read_text())
    assert not (out / "comparison_exposure.png").exists()
    groups = {r["group"] for r in csv.DictReader((out / "comparison.csv").read_text().splitlines())}
    assert not any(g.startswith("exposure") for g in groups)
