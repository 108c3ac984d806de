"""Issue 16: exposure-class areas per scenario and their change between two scenarios."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hazardmap.fields.grid import cell_sizes
from hazardmap.statistics import (
    exposure_change,
    exposure_statistics,
    write_exposure_change_rows,
    write_exposure_rows,
)
from hazardmap.synthetic import synthetic_dem

AREA = 10.0 * 10.0


def _dataset() -> xr.Dataset:
    """4 x 6 cells of 10 m, two scenarios of known exposure classes (255 = nodata)."""
    dem = synthetic_dem("plane", shape=(4, 6), cell_size_m=10.0)
    a = np.zeros((4, 6), dtype=np.uint8)
    a[0, :] = 255
    a[1, :2] = 3  # 2 release cells
    a[1, 2:4] = 1  # 2 runout cells
    a[2, 0] = 2  # 1 trap
    b = a.copy()
    b[2, 0] = 1  # the trap is a runout cell in b
    b[3, :3] = 2  # 3 new traps (were not reached)
    b[1, 3] = 0  # 1 runout cell no longer reached
    ex = xr.DataArray(np.stack([a, b]), dims=("scenario", "y", "x"), coords=dem.coords)
    return xr.Dataset({"exposure_class": ex.assign_coords(scenario=["a", "b"])})


def test_exposure_statistics__known_areas_and_chunked_equal() -> None:
    ds = _dataset()
    sizes = cell_sizes(ds)
    got = exposure_statistics(ds, "a", sizes)
    assert got == pytest.approx(
        {"not_reached": 13 * AREA, "runout_zone": 2 * AREA, "trap": AREA, "release_zone": 2 * AREA}
    )
    assert exposure_statistics(ds.chunk({"y": 3, "x": 4}), "a", sizes) == got


def test_exposure_change__class_changes_and_transitions() -> None:
    ds = _dataset()
    ch = exposure_change(ds, "a", "b", cell_sizes(ds))
    assert ch["change_m2"] == pytest.approx(
        {"not_reached": -2 * AREA, "runout_zone": 0.0, "trap": 2 * AREA, "release_zone": 0.0}
    )
    assert ch["transitions_m2"] == pytest.approx(
        {
            "newly_exposed": 3 * AREA,
            "no_longer_exposed": AREA,
            "newly_trap": 3 * AREA,
            "no_longer_trap": AREA,
        }
    )
    assert ch["area_m2"]["b"]["trap"] == pytest.approx(3 * AREA)


def test_exposure_rows__appended_to_comparison_csv(tmp_path: Path) -> None:
    ds = _dataset()
    ch = exposure_change(ds, "a", "b", cell_sizes(ds))
    path = tmp_path / "comparison.csv"
    path.write_text("scenario,group,key,area_m2,percent_of_valid_area\n")
    write_exposure_rows(ch["area_m2"], {"a": 20 * AREA, "b": 20 * AREA}, path)
    write_exposure_change_rows(ch, "a_vs_b", path)
    rows = list(csv.DictReader(path.read_text().splitlines()))
    trap_b = [r for r in rows if r["scenario"] == "b" and r["key"] == "trap"]
    assert trap_b[0]["group"] == "exposure_class" and float(trap_b[0]["area_m2"]) == 3 * AREA
    assert float(trap_b[0]["percent_of_valid_area"]) == pytest.approx(15.0)
    moved = {r["key"]: float(r["area_m2"]) for r in rows if r["group"] == "exposure_transition"}
    assert moved["newly_trap"] == 3 * AREA and moved["no_longer_exposed"] == AREA
    assert len(rows) == 2 * 4 + 4 + 4
