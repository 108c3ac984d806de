"""Issue 13: small layers compressed in one thread, layers put into memory in strips: the
file is the same bytes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import rasterio.env
import rasterio.shutil
from rasterio.io import MemoryFile
from rasterio.transform import from_origin

from hazardmap.io import geotiff
from hazardmap.synthetic import synthetic_dem


def _copy(path: Path) -> bytes:
    values = np.linspace(0.0, 50.0, 300 * 280, dtype=np.float32).reshape(300, 280)
    values[:20, :30] = geotiff.FLOAT_NODATA
    profile = geotiff.single_band_profile(
        values.shape, "float32", geotiff.FLOAT_NODATA, "EPSG:32632", from_origin(0, 0, 5, 5)
    )
    with MemoryFile() as mem:
        with mem.open(**profile) as src:
            src.write(values, 1)
        with mem.open() as src:
            geotiff.copy_cog(src, path, "AVERAGE")
    return path.read_bytes()


def test_one_thread_for_small_layers_writes_the_same_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    single = _copy(tmp_path / "single.tif")
    monkeypatch.setattr(geotiff, "SMALL_COG_CELLS", 0)  # every layer on ALL_CPUS
    threaded = _copy(tmp_path / "threaded.tif")
    assert single == threaded
    with rasterio.open(tmp_path / "single.tif") as src:
        assert src.overviews(1) == [2]
        assert src.tags(ns="IMAGE_STRUCTURE")["LAYOUT"] == "COG"
        assert src.read(1)[100, 100] == pytest.approx(50.0 * (100 * 280 + 100) / (300 * 280 - 1))


def test_layer_put_into_memory_in_strips_is_the_same_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    dem = synthetic_dem("valley", shape=(50, 40))
    values = dem.values.copy()
    values[10:12, 5:9] = np.nan  # nodata across a strip border
    dem = dem.copy(data=values)
    dem.attrs = {"units": "m", "long_name": "elevation"}
    geotiff.write_geotiff(dem, tmp_path / "whole.tif")
    monkeypatch.setattr(geotiff, "ENCODE_ROWS", 11)  # 50 rows = 4 strips of 11 + 6
    geotiff.write_geotiff(dem, tmp_path / "strips.tif")
    assert (tmp_path / "whole.tif").read_bytes() == (tmp_path / "strips.tif").read_bytes()
    with rasterio.open(tmp_path / "strips.tif") as src:
        got = src.read(1)
    assert (got == geotiff.FLOAT_NODATA).sum() == 8
    np.testing.assert_array_equal(got[np.isfinite(values)], values[np.isfinite(values)])


def test_uncompressed_overview_temporary_writes_the_same_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Session 8: the COG driver's overview temporary left uncompressed (not GDAL's default
    ZSTD): the COG is the same bytes, and the temporary is gone."""
    seen: list[str | None] = []
    real_copy = rasterio.shutil.copy

    def spy(*args: Any, **kwargs: Any) -> Any:
        seen.append(rasterio.env.getenv().get("COG_TMP_COMPRESSION"))
        return real_copy(*args, **kwargs)

    monkeypatch.setattr(rasterio.shutil, "copy", spy)
    ours = _copy(tmp_path / "ours.tif")
    monkeypatch.setattr(geotiff, "COG_TEMPORARY", {})  # GDAL's default temporary
    default = _copy(tmp_path / "default.tif")
    assert seen == ["NONE", None] and ours == default
    assert sorted(p.name for p in tmp_path.iterdir()) == ["default.tif", "ours.tif"]
    with rasterio.open(tmp_path / "ours.tif") as src:
        assert src.tags(ns="IMAGE_STRUCTURE")["LAYOUT"] == "COG" and src.overviews(1) == [2]
