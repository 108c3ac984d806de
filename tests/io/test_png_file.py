"""Issue 13: the PNG writer (Sub filter, ISA-L deflate) against Pillow and GDAL as readers."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import rasterio
from PIL import Image
from rasterio.errors import NotGeoreferencedWarning

from hazardmap.io import png_file
from hazardmap.io.png_file import SIGNATURE, png_bytes, sub_filtered, write_png


def _pixels(rows: int = 37, cols: int = 53, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rgba = rng.integers(0, 256, (rows, cols, 4), dtype=np.uint8)
    rgba[5:20, 10:40] = (250, 10, 0, 255)  # runs, as in maps
    return rgba


def _chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    out, pos = [], len(SIGNATURE)
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert crc == zlib.crc32(kind + body)
        out.append((kind, body))
        pos += 12 + length
    return out


def test_pillow_and_gdal_decode_the_same_pixels(tmp_path: Path) -> None:
    rgba = _pixels()
    path = tmp_path / "a.png"
    write_png(path, rgba, 130.0, {"Title": "hs40", "Description": "τ* 480 Pa", "Gone": None})
    with Image.open(path) as im:
        assert (im.mode, im.size) == ("RGBA", (53, 37))
        np.testing.assert_array_equal(np.asarray(im), rgba)
        assert im.text == {"Title": "hs40", "Description": "τ* 480 Pa"}  # type: ignore[attr-defined]
        assert im.info["dpi"] == pytest.approx((130.0, 130.0), abs=0.01)
    with pytest.warns(NotGeoreferencedWarning), rasterio.open(path) as src:
        assert src.driver == "PNG"
        np.testing.assert_array_equal(np.moveaxis(src.read(), 0, -1), rgba)


def test_file_structure() -> None:
    data = png_bytes(_pixels(4, 3), 72.0, {"Software": "hazardmap"})
    assert data.startswith(SIGNATURE)
    kinds = [k for k, _ in _chunks(data)]
    assert kinds == [b"IHDR", b"pHYs", b"tEXt", b"IDAT", b"IEND"]
    ihdr = dict(_chunks(data))[b"IHDR"]
    assert struct.unpack(">IIBBBBB", ihdr) == (3, 4, 8, 6, 0, 0, 0)


def test_long_image_data_in_several_idat_chunks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(png_file, "IDAT_BYTES", 1000)
    rgba = _pixels(60, 70)
    data = png_bytes(rgba, 96.0)
    assert [k for k, _ in _chunks(data)].count(b"IDAT") > 2
    (tmp_path / "b.png").write_bytes(data)
    with Image.open(tmp_path / "b.png") as im:
        np.testing.assert_array_equal(np.asarray(im), rgba)


def test_sub_filter_inverts_to_the_pixels() -> None:
    rgba = _pixels(6, 9)
    rows = sub_filtered(rgba)
    assert (rows[:, 0] == 1).all()
    back = np.cumsum(rows[:, 1:].reshape(6, 9, 4).astype(np.int64), axis=1) % 256
    np.testing.assert_array_equal(back, rgba)


def test_refuses_other_pixels() -> None:
    with pytest.raises(ValueError, match="uint8"):
        png_bytes(np.zeros((2, 2, 3), np.uint8), 72.0)
    with pytest.raises(ValueError, match="uint8"):
        png_bytes(np.zeros((2, 2, 4), np.float32), 72.0)
