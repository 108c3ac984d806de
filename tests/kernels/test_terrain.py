"""Horn slope/aspect: closed forms, GDAL's gdaldem, nodata, invariants."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import rasterio
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hazardmap.kernels import terrain
from hazardmap.synthetic import plane_surface
from tests.conftest import BUNDLED_DEM, HAS_GDALDEM, TEST_DATA


def _read(path: Path) -> tuple[np.ndarray, float]:
    with rasterio.open(path) as ds:
        return ds.read(1, masked=True).astype("float32").filled(np.nan), ds.transform.a


@pytest.mark.parametrize(("slope_deg", "aspect_deg"), [(35.0, 0.0), (20.0, 135.0), (45.0, 270.0)])
def test_slope__tilted_plane_matches_angle(slope_deg: float, aspect_deg: float) -> None:
    z = plane_surface((30, 40), 5.0, slope_deg, aspect_deg)
    s = terrain.slope(z, 5.0, 5.0)
    a = terrain.aspect(z, 5.0, 5.0)
    # The rim too: odd reflection is exact on a plane. Only the four corners differ, where
    # gdaldem -compute_edges replicates the edge column (tested against gdaldem below).
    not_corner = np.ones_like(s, dtype=bool)
    not_corner[[0, 0, -1, -1], [0, -1, 0, -1]] = False
    np.testing.assert_allclose(s[not_corner], slope_deg, atol=2e-3)
    np.testing.assert_allclose(a[not_corner], aspect_deg, atol=2e-3)


def test_aspect__flat_cells_are_nan_and_range_is_0_360() -> None:
    z = np.zeros((10, 10), np.float32)
    assert np.isnan(terrain.aspect(z, 5.0, 5.0)).all()
    np.testing.assert_array_equal(terrain.slope(z, 5.0, 5.0), 0.0)
    north = plane_surface((10, 10), 5.0, 30.0, 359.9)
    a = terrain.aspect(north, 5.0, 5.0)
    assert ((a >= 0) & (a < 360)).all()


def test_slope__nan_spreads_only_to_the_3x3_neighbourhood() -> None:
    z = plane_surface((20, 20), 5.0, 30.0, 45.0)
    z[8, 11] = np.nan
    s = terrain.slope(z, 5.0, 5.0)
    expected = np.zeros_like(s, dtype=bool)
    expected[7:10, 10:13] = True
    np.testing.assert_array_equal(np.isnan(s), expected)


def _compare_to_gdal(ours: np.ndarray, ref: np.ndarray, angular: bool = False) -> float:
    both = np.isfinite(ours) & np.isfinite(ref)
    interior = np.zeros_like(both)
    interior[1:-1, 1:-1] = True
    diff = ours - ref
    if angular:
        diff = (diff + 180.0) % 360.0 - 180.0
    assert (both & interior).sum() > 10_000
    return float(np.abs(diff[both & interior]).max())


def test_slope__matches_committed_gdaldem_reference_on_real_dem() -> None:
    z, cell = _read(TEST_DATA / "alr_crop_dem.tif")
    ref, _ = _read(TEST_DATA / "alr_crop_slope_gdaldem.tif")
    assert np.isnan(z).sum() > 1000  # the crop includes part of the nodata outline
    assert _compare_to_gdal(terrain.slope(z, cell, cell), ref) < 0.01


def test_aspect__matches_committed_gdaldem_reference_where_not_flat() -> None:
    z, cell = _read(TEST_DATA / "alr_crop_dem.tif")
    ref, _ = _read(TEST_DATA / "alr_crop_aspect_gdaldem.tif")
    s = terrain.slope(z, cell, cell)
    ours = np.where(s > 2.0, terrain.aspect(z, cell, cell), np.nan)  # aspect is ill-posed when flat
    assert _compare_to_gdal(ours, ref, angular=True) < 0.05


def test_slope__edges_and_corners_match_gdaldem_compute_edges() -> None:
    z, cell = _read(TEST_DATA / "alr_crop_dem.tif")
    ref, _ = _read(TEST_DATA / "alr_crop_slope_gdaldem.tif")
    ours = terrain.slope(z, cell, cell)
    rim = np.ones_like(ours, dtype=bool)
    rim[1:-1, 1:-1] = False
    both = rim & np.isfinite(ours) & np.isfinite(ref)
    assert both.sum() > 100
    assert np.abs(ours - ref)[both].max() < 0.01


@pytest.mark.skipif(not HAS_GDALDEM, reason="gdaldem not installed")
def test_slope__matches_live_gdaldem_on_bundled_dem(tmp_path: Path) -> None:
    out = tmp_path / "slope.tif"
    subprocess.run(
        ["gdaldem", "slope", "-q", "-compute_edges", str(BUNDLED_DEM), str(out)], check=True
    )
    z, cell = _read(BUNDLED_DEM)
    ref, _ = _read(out)
    assert _compare_to_gdal(terrain.slope(z, cell, cell), ref) < 0.01


def test_slope__per_row_spacing_equals_constant_spacing_when_equal() -> None:
    z = plane_surface((12, 9), 3.0, 25.0, 200.0)
    a = terrain.slope(z, 3.0, 3.0)
    b = terrain.slope(z, np.full(12, 3.0), np.full(12, 3.0))
    np.testing.assert_array_equal(a, b)


def test_horn_gradient__rejects_bad_spacing() -> None:
    z = np.zeros((5, 5), np.float32)
    with pytest.raises(ValueError, match="one value per row"):
        terrain.slope(z, np.ones(4), 1.0)
    with pytest.raises(ValueError, match="positive"):
        terrain.slope(z, -1.0, 1.0)


elevations = arrays(
    np.float32,
    st.tuples(st.integers(3, 12), st.integers(3, 12)),
    elements=st.floats(1000, 1100, width=32),
)


@settings(max_examples=50, deadline=None)
@given(z=elevations, offset=st.floats(-500, 500))
def test_slope__unchanged_by_adding_a_constant(z: np.ndarray, offset: float) -> None:
    a = terrain.slope(z.astype(np.float64), 5.0, 5.0)
    b = terrain.slope(z.astype(np.float64) + offset, 5.0, 5.0)
    np.testing.assert_allclose(a, b, atol=0.05)


@settings(max_examples=50, deadline=None)
@given(z=elevations)
def test_slope__rotates_with_a_90_degree_rotation_of_the_grid(z: np.ndarray) -> None:
    a = np.rot90(terrain.slope(z, 5.0, 5.0))
    b = terrain.slope(np.rot90(z).copy(), 5.0, 5.0)
    # gdaldem's corner windows (replicated column, extrapolated row) are not symmetric under
    # rotation, so the four corners are left out; every other cell must rotate exactly.
    a[[0, 0, -1, -1], [0, -1, 0, -1]] = b[[0, 0, -1, -1], [0, -1, 0, -1]]
    np.testing.assert_allclose(a, b, atol=1e-3)
