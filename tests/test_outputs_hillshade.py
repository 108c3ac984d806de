"""Issue 13: the run's hillshade GeoTIFF is computed in strips, with the same values."""

from __future__ import annotations

import numpy as np
import pytest

from hazardmap import outputs
from hazardmap.fields import terrain as ft
from hazardmap.fields.grid import CellSizes, cell_sizes
from hazardmap.kernels import fused as kfused
from hazardmap.synthetic import synthetic_dem


@pytest.mark.parametrize("geographic", [False, True])
def test_hillshade_in_strips_equals_the_whole_grid(
    monkeypatch: pytest.MonkeyPatch, geographic: bool
) -> None:
    dem = synthetic_dem("valley", shape=(50, 40), slope_deg=38.0)
    values = dem.values.copy()
    values[20:23, 10:14] = np.nan  # a nodata hole across a strip border (rows 20 | 21)
    values[49, :5] = np.nan  # and in the one-row last strip
    dem = dem.copy(data=values)
    sizes = cell_sizes(dem)
    if geographic:  # one metric width per row, as on a latitude/longitude grid
        sizes = CellSizes(
            sizes.dx_m * np.linspace(0.8, 1.2, 50).reshape(sizes.dx_m.shape), sizes.dy_m
        )
    monkeypatch.setattr(kfused, "STRIP_CELLS", 7 * 40)  # strips of 7 rows: 50 = 7 × 7 + 1
    strips = outputs.hillshade_strips(dem, sizes)
    whole = ft.hillshade(dem, sizes)
    assert strips.dtype == np.float32
    np.testing.assert_array_equal(strips, whole)
    assert np.isfinite(whole).sum() > 1500 and np.ptp(whole[np.isfinite(whole)]) > 0.1
