"""NetCDF codecs: zlib (default, every reader), zstd (fast, needs HDF5's zstd plugin), none."""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np
import pytest

from hazardmap.fields.backend import is_lazy
from hazardmap.io.netcdf import open_result, write_netcdf
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem


@pytest.mark.parametrize(("codec", "flag"), [("zlib", "zlib"), ("zstd", "zstd"), ("none", None)])
def test_netcdf_codec__written_as_asked_and_values_kept(
    codec: str, flag: str | None, tmp_path: Path
) -> None:
    ds = map_hazard(synthetic_dem("valley", shape=(40, 60)), {"a": 0.5})
    path = tmp_path / f"{codec}.nc"
    write_netcdf(ds, path, codec)
    with netCDF4.Dataset(path) as nc:
        filters = nc["slope"].filters()
        active = [k for k in ("zlib", "zstd") if filters.get(k)]
        assert active == ([flag] if flag else [])
        np.testing.assert_array_equal(np.ma.filled(nc["slope"][:], np.nan), ds["slope"].values)


@pytest.mark.parametrize("chunks", [None, {"y": 512, "x": 512}], ids=["memory", "lazy"])
def test_open_result__classes_uint8_crs_and_values_back(
    tmp_path: Path, chunks: dict[str, int] | None
) -> None:
    """write_netcdf then open_result gives the Dataset back: classes uint8 (255 nodata)."""
    ds = map_hazard(synthetic_dem("valley", shape=(40, 60)), {"a": 0.5})
    write_netcdf(ds, tmp_path / "hazard.nc")
    back = open_result(tmp_path / "hazard.nc", chunks)
    assert is_lazy(back) == (chunks is not None)
    assert back["hazard_class"].dtype == np.uint8
    np.testing.assert_array_equal(back["hazard_class"].values, ds["hazard_class"].values)
    np.testing.assert_array_equal(back["slope"].values, ds["slope"].values)
    assert back.rio.crs == ds.rio.crs


def test_placeholder__named_without_hashing(monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 13: a structure placeholder is a named lazy array; dask does not tokenize it."""
    import dask.array.wrap

    from hazardmap.io.netcdf import placeholder

    def no_tokenize(*args: object, **kwargs: object) -> str:
        raise AssertionError("tokenized")

    monkeypatch.setattr(dask.array.wrap, "tokenize", no_tokenize)
    a, b = placeholder((2, 3), np.float32, (2, 3)), placeholder((2, 3), np.float32, (1, 3))
    assert a.name.startswith("placeholder-") and a.name != b.name
    assert (a.shape, a.dtype, b.chunks) == ((2, 3), np.float32, ((1, 1), (3,)))
