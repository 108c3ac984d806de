"""Scenario statistics: areas per class, by aspect octant and elevation band; comparison.csv."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hazardmap.fields.grid import cell_sizes
from hazardmap.statistics import (
    ELEVATION_BAND_M,
    OCTANTS,
    all_statistics,
    change_counts,
    scenario_statistics,
    trigger_sums,
    write_comparison_csv,
)
from hazardmap.synthetic import synthetic_dem

CELL_M = 10.0
AREA = CELL_M * CELL_M


def _dataset() -> xr.Dataset:
    """4 x 6 cells of 10 m: elevation 1000..1230 m by row, aspect by column, two scenarios."""
    dem = synthetic_dem("plane", shape=(4, 6), cell_size_m=CELL_M)
    elevation = dem.copy(data=np.repeat([[1000.0], [1050.0], [1120.0], [1230.0]], 6, axis=1))
    aspect = dem.copy(data=np.tile([0.0, 44.0, 90.0, 180.0, 337.6, np.nan], (4, 1)))
    a = np.full((4, 6), 1, dtype=np.uint8)  # stable everywhere
    a[0, :] = 255  # nodata row
    b = a.copy()
    b[1:, :3] = 3  # triggerable: 9 cells, octants N, NE, E; rows 1050, 1120, 1230 m
    b[3, 3] = 2  # one remote-trigger cell
    hz = xr.DataArray(np.stack([a, b]), dims=("scenario", "y", "x"), coords=dem.coords)
    hz = hz.assign_coords(scenario=["a", "b"])
    return xr.Dataset({"elevation": elevation, "aspect": aspect, "hazard_class": hz})


def test_trigger_sums__octant_boundaries_and_nodata() -> None:
    aspect = np.array([[0.0, 22.4, 22.5, 44.0, 180.0, 337.4, 337.6, np.nan]])
    area = np.arange(1.0, 9.0).reshape(1, 8)  # cell k has area k + 1
    got = trigger_sums(np.ones((1, 8), bool), aspect, np.full((1, 8), 1234.0), area)
    octants = dict.fromkeys(OCTANTS, 0.0) | {"N": 1.0 + 2.0 + 7.0, "NE": 3.0 + 4.0, "S": 5.0}
    assert got["aspect"] == octants | {"NW": 6.0}
    assert got["band"] == {"1200-1300": float(area.sum())}  # flat cells count by elevation


def test_scenario_statistics__known_areas() -> None:
    ds = _dataset()
    st = scenario_statistics(ds, "b", cell_sizes(ds))
    assert st["valid_area_m2"] == pytest.approx(18 * AREA)
    assert st["cells"] == {
        "no_collapse_domain": 0,
        "stable_whumpf_only": 8,
        "remote_trigger_zone": 1,
        "triggerable": 9,
    }
    assert st["area_percent"]["triggerable"] == pytest.approx(50.0)
    by_aspect = st["triggerable_area_by_aspect_m2"]
    assert by_aspect["N"] == pytest.approx(3 * AREA) and by_aspect["NE"] == pytest.approx(3 * AREA)
    assert by_aspect["E"] == pytest.approx(3 * AREA) and by_aspect["S"] == 0.0
    assert st["triggerable_area_by_elevation_m2"] == pytest.approx(
        {"1000-1100": 3 * AREA, "1100-1200": 3 * AREA, "1200-1300": 3 * AREA}
    )
    assert list(st["triggerable_area_by_elevation_m2"]) == ["1000-1100", "1100-1200", "1200-1300"]


def test_all_statistics__chunked_equals_in_memory() -> None:
    ds = _dataset()
    lazy = ds.chunk({"y": 2, "x": 4})
    assert all_statistics(lazy) == all_statistics(ds)
    assert all_statistics(ds)["a"]["area_m2"]["triggerable"] == 0.0


def test_change_counts__block_by_block() -> None:
    change = xr.DataArray(np.array([[0, 1, 1], [2, 255, 0]], dtype=np.uint8), dims=("y", "x"))
    counts = change_counts(change)
    assert counts["unchanged"] == 2 and counts["newly_triggerable"] == 2
    assert counts["no_longer_triggerable"] == 1
    assert change_counts(change.chunk({"x": 1})) == counts


def test_write_comparison_csv__rows_read_back(tmp_path: Path) -> None:
    stats = all_statistics(_dataset())
    write_comparison_csv(stats, tmp_path / "comparison.csv")
    rows = list(csv.DictReader((tmp_path / "comparison.csv").read_text().splitlines()))
    trig = [r for r in rows if r["scenario"] == "b" and r["key"] == "triggerable"]
    assert trig == [
        {
            "scenario": "b",
            "group": "hazard_class",
            "key": "triggerable",
            "area_m2": f"{9 * AREA:.2f}",
            "percent_of_valid_area": "50.0000",
        }
    ]
    north = [r for r in rows if r["group"] == "triggerable_area_by_aspect" and r["key"] == "N"]
    assert [float(r["area_m2"]) for r in north] == [0.0, 3 * AREA]


def _reference_trigger_sums(
    trig: np.ndarray, aspect: np.ndarray, elev: np.ndarray, area: np.ndarray
) -> dict[str, dict[str, float]]:
    """trigger_sums as numpy did it before issue 13's compiled pass (``%`` wrap, masks,
    gathers, weighted bincounts): the oracle of the kernel."""
    trig, area = trig.ravel(), np.broadcast_to(area, aspect.shape).ravel()[trig.ravel()]
    with np.errstate(invalid="ignore"):
        idx = np.floor(((aspect.ravel()[trig] + 22.5) % 360.0) / 45.0)
    octant = np.where(np.isfinite(idx), idx, -1).astype(np.int8)
    has = octant >= 0
    by_octant = np.bincount(octant[has], weights=area[has], minlength=8)
    out: dict[str, dict[str, float]] = {"aspect": {}, "band": {}}
    out["aspect"] = {o: float(by_octant[i]) for i, o in enumerate(OCTANTS)}
    t_elev = elev.ravel()[trig]
    ok = np.isfinite(t_elev)
    band = np.floor(t_elev[ok] / ELEVATION_BAND_M).astype(np.int64)
    if band.size:
        sums = np.bincount(band - band.min(), weights=area[ok])
        for i in np.flatnonzero(sums):
            lo = int((band.min() + i) * ELEVATION_BAND_M)
            out["band"][f"{lo}-{lo + int(ELEVATION_BAND_M)}"] = float(sums[i])
    return out


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("areas", ["uniform", "rows"])
def test_trigger_sums__compiled_pass_as_numpy_bit_for_bit(dtype: type, areas: str) -> None:
    """The compiled pass against the numpy oracle: random aspects with the octant edges,
    −0, values out of [0, 360) and NaN, elevations with NaN; one area for every cell (a
    projected grid) or one per row (geographic): the same sums, float for float."""
    rng = np.random.default_rng(3)
    shape = (300, 211)
    aspect = rng.uniform(0, 360, shape).astype(dtype)
    edges = [0, 22.5, 337.5, 337.49997, 359.99997, 45, 67.5, -0.0, -10.0, 400.0, 800.0, np.nan]
    aspect.ravel()[: len(edges)] = edges
    elev = rng.uniform(-50.0, 3500.0, shape).astype(dtype)
    elev[rng.random(shape) < 0.05] = np.nan
    trig = rng.random(shape) < 0.7
    area = np.full(shape, 25.0) if areas == "uniform" else rng.uniform(20, 30, (shape[0], 1))
    area = np.broadcast_to(area, shape)
    got = trigger_sums(trig, aspect, elev, area)
    ref = _reference_trigger_sums(trig, aspect, elev, area)
    assert got == ref and list(got["band"]) == list(ref["band"])
    assert all(v > 0 for v in got["aspect"].values())
    empty = trigger_sums(np.zeros(shape, bool), aspect, elev, area)
    assert empty == _reference_trigger_sums(np.zeros(shape, bool), aspect, elev, area)


def test_exact_multiples__counts_times_w_are_the_weighted_bincount() -> None:
    """class_sums' shortcut: with w = p·2^e and p·n < 2⁵³ the counts × w are the weighted
    sums, bit for bit; otherwise the weighted pass is taken."""
    from hazardmap.statistics import _exact_multiples

    rng = np.random.default_rng(4)
    idx = rng.integers(0, 8, 300_000)
    for w in (25.0, 0.5, 30.0):
        assert _exact_multiples(w, idx.size)
        weighted = np.bincount(idx, weights=np.full(idx.size, w), minlength=8)
        np.testing.assert_array_equal(np.bincount(idx, minlength=8) * w, weighted)
    assert not _exact_multiples(1 / 3, idx.size) and not _exact_multiples(24.99999, idx.size)
    assert not _exact_multiples(2.0**40 + 1, 2**20)  # p·n over 2^53: the weighted pass
