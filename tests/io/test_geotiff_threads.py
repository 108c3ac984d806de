"""Issue 13: small layers are compressed in one thread; the file is the same bytes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
from rasterio.io import MemoryFile
from rasterio.transform import from_origin

from hazardmap.io import geotiff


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
