"""Zone statistics of the GeoPackage zones: the same numbers as scipy.ndimage's."""

from __future__ import annotations

import numpy as np
import rasterio.features
import shapely
from affine import Affine
from scipy import ndimage

from hazardmap.io import vector
from hazardmap.io.vector import FOUR_CONNECTED, _label_extremes, zone_polygons


def test_label_extremes__equal_ndimage_minimum_maximum_also_without_finite_values() -> None:
    """Issue 13: per-label min/max by ufunc.at over the zone cells, not ndimage's sort of
    the whole grid; a label with no finite value gets 0, as ndimage gives it."""
    rng = np.random.default_rng(7)
    labels, n = ndimage.label(rng.random((120, 90)) < 0.35, structure=FOUR_CONNECTED)
    values = rng.normal(1500.0, 300.0, labels.shape)
    values[rng.random(labels.shape) < 0.3] = np.nan
    values[labels == 1] = np.nan  # a zone without one finite value
    lo, hi = _label_extremes(values, labels.astype(np.int32), n)
    masked = np.where(np.isfinite(values), labels, 0)
    index = np.arange(1, n + 1)
    want_lo = np.asarray(ndimage.minimum(values, masked, index), dtype=np.float64)
    want_hi = np.asarray(ndimage.maximum(values, masked, index), dtype=np.float64)
    assert n > 100 and lo[0] == hi[0] == 0.0
    assert np.array_equal(lo, want_lo) and np.array_equal(hi, want_hi)
    assert lo.dtype == hi.dtype == np.float64


def test_label_extremes__no_zone() -> None:
    lo, hi = _label_extremes(np.ones((4, 4)), np.zeros((4, 4), np.int32), 0)
    assert lo.size == hi.size == 0


def test_zone_polygons__the_geometries_of_shapely_shape_holes_and_skipped_labels() -> None:
    """Issue 13: the polygons made in one shapely call are GDAL's polygons as
    ``shapely.geometry.shape`` makes them, byte for byte (WKB); a label without cells
    (labels may skip) has no polygon; a label the square cut in two keeps its last piece."""
    rng = np.random.default_rng(3)
    zones = ndimage.binary_opening(rng.random((60, 70)) > 0.45)
    labels, n = ndimage.label(zones, structure=FOUR_CONNECTED)
    labels = np.where(labels == 2, 0, labels).astype(np.int32)  # label 2 skipped
    labels[20:30, 20:30] = n + 1  # a square with a hole holding another zone
    labels[23:27, 23:27] = n + 2
    transform = Affine(5.0, 0.0, 600000.0, 0.0, -5.0, 5200000.0)
    got = zone_polygons(labels, transform)
    want = np.empty(n + 2, dtype=object)
    for geom, value in rasterio.features.shapes(
        labels, mask=labels > 0, connectivity=4, transform=transform
    ):
        want[int(value) - 1] = shapely.geometry.shape(geom)
    assert got[1] is None and want[1] is None
    assert shapely.get_num_interior_rings(got[n]) == 1  # the holed square
    kept = [i for i in range(n + 2) if want[i] is not None]
    assert len(kept) > 20
    assert [shapely.to_wkb(got[i]) for i in kept] == [shapely.to_wkb(want[i]) for i in kept]
    assert all(got[i] is None for i in range(n + 2) if want[i] is None)


def test_unsynced_sqlite__set_inside_restored_after_and_the_users_setting_wins() -> None:
    """Issue 13, session 13: SQLite's flushes off while the GeoPackage is written (it is
    flushed once, complete, before its rename)."""
    import pyogrio

    key = vector.SQLITE_SYNCHRONOUS[0]
    assert pyogrio.get_gdal_config_option(key) is None
    with vector.unsynced_sqlite():
        assert pyogrio.get_gdal_config_option(key) in ("OFF", False)  # (pyogrio: OFF is False)
    assert pyogrio.get_gdal_config_option(key) is None
    pyogrio.set_gdal_config_options({key: "FULL"})
    try:
        with vector.unsynced_sqlite():
            assert pyogrio.get_gdal_config_option(key) == "FULL"
        assert pyogrio.get_gdal_config_option(key) == "FULL"
    finally:
        pyogrio.set_gdal_config_options({key: None})
