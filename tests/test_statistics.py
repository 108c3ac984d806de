"""Scenario statistics: areas per class, by aspect octant and elevation band; comparison.csv."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hazardmap.fields.grid import cell_sizes
from hazardmap.statistics import (
    all_statistics,
    aspect_octant,
    change_counts,
    scenario_statistics,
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


def test_aspect_octant__boundaries_and_nodata() -> None:
    got = aspect_octant(np.array([0.0, 22.4, 22.5, 44.0, 180.0, 337.4, 337.6, np.nan]))
    np.testing.assert_array_equal(got, [0, 0, 1, 1, 4, 7, 0, -1])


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


def _reference_octant(aspect: np.ndarray) -> np.ndarray:
    """aspect_octant before issue 13's fast wrap (``%`` on every value)."""
    with np.errstate(invalid="ignore"):
        idx = np.floor(((np.asarray(aspect) + 22.5) % 360.0) / 45.0)
    return np.where(np.isfinite(idx), idx, -1).astype(np.int8)


def test_aspect_octant_fast_wrap_gives_the_same_octants() -> None:
    from hazardmap.statistics import aspect_octant

    rng = np.random.default_rng(3)
    edges = [0, 22.5, 337.5, 337.49997, 359.99997, 45, 67.5, -0.0, np.nan]
    a = np.concatenate([rng.uniform(0, 360, 20000), edges]).astype(np.float32)
    for values in (a, a.astype(np.float64), np.array([-10.0, 400.0, 800.0], np.float32)):
        np.testing.assert_array_equal(aspect_octant(values), _reference_octant(values))
    assert set(aspect_octant(a[:20000]).tolist()) == set(range(8))


def test_bin_sums_equal_weights_are_the_weighted_bincount_bit_for_bit() -> None:
    from hazardmap.statistics import _exact_multiples, bin_sums

    rng = np.random.default_rng(4)
    idx = rng.integers(0, 8, 300_000)
    for w in (25.0, 0.5, 30.0, 24.99999, 1 / 3):  # exact multiples or not: both paths
        weights = np.full(idx.size, w)
        np.testing.assert_array_equal(
            bin_sums(idx, weights, 8), np.bincount(idx, weights=weights, minlength=8)
        )
    assert _exact_multiples(25.0, idx.size) and not _exact_multiples(1 / 3, idx.size)
    assert not _exact_multiples(2.0**40 + 1, 2**20)  # p·n over 2^53: the weighted pass
    weights = rng.uniform(20, 30, idx.size)
    np.testing.assert_array_equal(
        bin_sums(idx, weights, 8), np.bincount(idx, weights=weights, minlength=8)
    )
