"""read_masked decodes a window once and masks nodata as GDAL's nodata mask band does
(issue 13, session 7): same data, mask and fill value as rasterio's ``read(masked=True)``."""

from __future__ import annotations

import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
from affine import Affine
from rasterio.windows import Window

from hazardmap.io import masked_read

F32 = np.float32


def _near(x: float, ulps: int, dtype: type[np.floating[Any]] = F32) -> np.floating[Any]:
    """x moved by ``ulps`` units in the last place of ``dtype``."""
    v = dtype(x)
    step = np.inf if ulps > 0 else -np.inf
    with np.errstate(over="ignore"):  # past the largest float: inf, as the file stores it
        for _ in range(abs(ulps)):
            v = np.nextafter(v, dtype(step))
    return v


def _values(dtype: str, nodata: float | None, rng: np.random.Generator) -> np.ndarray:
    shape = (37, 29)
    if dtype.startswith("float"):
        z = rng.normal(1500.0, 400.0, shape).astype(dtype)
        z.flat[:8] = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1e38, -1e38, 3.0e38]
        if nodata is not None and np.isfinite(nodata):
            ft = np.float64 if dtype == "float64" else F32
            for k, ulps in enumerate((-40, -3, -2, -1, 0, 1, 2, 3, 40)):
                z.flat[20 + k] = _near(nodata, ulps, ft)
        return z
    info = np.iinfo(dtype)
    z = rng.integers(info.min, info.max, shape, endpoint=True).astype(dtype)
    if nodata is not None:
        z.flat[10:20] = np.array(int(nodata)).astype(dtype)
        z.flat[20] = info.min
        z.flat[21] = info.max
    return z


CASES = [
    ("float32", -9999.0),
    ("float32", -32768.0),
    ("float32", 0.0),
    ("float32", np.nan),
    ("float32", 3.4028234663852886e38),
    ("float32", -3.4e38),
    ("float32", 1e-40),  # a denormal
    ("float32", 1234.5678),  # not exactly a float32
    ("float64", -9999.0),
    ("float64", np.nan),
    ("float64", 1234.5678),
    ("float64", -1.7976931348623157e308),
    ("int16", -32768.0),
    ("int16", -9999.0),
    ("int16", -9999.7),  # truncated by GDAL's cast
    ("uint16", 0.0),
    ("uint16", 65535.0),
    ("int32", -9999.0),
    ("uint32", 4294967295.0),
    ("uint8", 255.0),
    ("uint8", 0.0),
    ("int8", -128.0),
]


@pytest.mark.parametrize(("dtype", "nodata"), CASES)
def test_read_masked__as_rasterio_masked_read(tmp_path: Path, dtype: str, nodata: float) -> None:
    rng = np.random.default_rng(zlib.crc32(f"{dtype} {nodata}".encode()))
    z = _values(dtype, nodata, rng)
    path = tmp_path / "band.tif"
    profile = dict(
        driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype=dtype,
        crs="EPSG:32632", transform=Affine(5.0, 0, 6e5, 0, -5.0, 5.25e6), nodata=nodata,
        tiled=True, blockxsize=16, blockysize=16, compress="zstd",
    )  # fmt: skip
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z, 1)
    with rasterio.open(path) as ds:
        assert masked_read.fast_nodata(ds, 1) is not None  # this test runs the fast path
        for window in (Window(0, 0, z.shape[1], z.shape[0]), Window(3, 5, 17, 30)):
            ref = ds.read(1, window=window, masked=True)
            got = masked_read.read_masked(ds, 1, window)
            np.testing.assert_array_equal(np.asarray(got.mask), np.asarray(ref.mask))
            assert got.dtype == ref.dtype
            a, b = np.asarray(got.data), np.asarray(ref.data)
            np.testing.assert_array_equal(a.view(f"u{a.itemsize}"), b.view(f"u{b.itemsize}"))
            assert got.fill_value == ref.fill_value or (
                np.isnan(got.fill_value) and np.isnan(ref.fill_value)
            )
        assert np.asarray(ds.read(1, masked=True).mask).any()  # the nodata values were found


def _write(path: Path, count: int = 1, mask: bool = False, **extra: Any) -> None:
    z = np.arange(20 * 30, dtype=np.uint8).reshape(1, 20, 30).repeat(count, axis=0)
    profile = dict(
        driver="GTiff", width=30, height=20, count=count, dtype="uint8", crs="EPSG:32632",
        transform=Affine(5.0, 0, 6e5, 0, -5.0, 5.25e6), **extra,
    )  # fmt: skip
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z)
        if mask:
            dst.write_mask(np.arange(600).reshape(20, 30) % 3 != 0)


@pytest.mark.parametrize(
    "kind", ["no nodata (all valid)", "internal mask", "alpha band", "64-bit integers"]
)
def test_read_masked__other_masks_keep_rasterios_read(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "m.tif"
    if kind == "no nodata (all valid)":
        _write(path)
    elif kind == "internal mask":
        with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True):
            _write(path, mask=True)
    elif kind == "alpha band":
        _write(path, count=2, photometric="MINISBLACK", alpha="YES")
    else:
        z = np.arange(600, dtype=np.int64).reshape(20, 30)
        with rasterio.open(
            path, "w", driver="GTiff", width=30, height=20, count=1, dtype="int64",
            nodata=7, crs="EPSG:32632", transform=Affine(5.0, 0, 6e5, 0, -5.0, 5.25e6),
        ) as dst:  # fmt: skip
            dst.write(z, 1)
    with rasterio.open(path) as ds:
        assert masked_read.fast_nodata(ds, 1) is None
        window = Window(0, 0, 30, 20)
        ref, got = ds.read(1, window=window, masked=True), masked_read.read_masked(ds, 1, window)
        np.testing.assert_array_equal(np.ma.getmaskarray(got), np.ma.getmaskarray(ref))
        np.testing.assert_array_equal(got.data, ref.data)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("nodata", [-9999.0, 0.0, 3.0e38, -3.4028234663852886e38, 1e-30])
def test_nodata_mask__compiled_pass_is_the_numpy_comparison(dtype: str, nodata: float) -> None:
    """The compiled float pass (session 10) against the numpy strips it replaced."""
    values = _values(dtype, nodata, np.random.default_rng(5))
    expected = masked_read._nodata_strip(values, nodata)
    np.testing.assert_array_equal(masked_read.nodata_mask(values, nodata), expected)
    assert masked_read.nodata_mask(values[:, ::2], nodata).tolist() == expected[:, ::2].tolist()
