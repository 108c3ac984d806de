"""PNG files from 8-bit RGBA pixels (issue 13): one filter on every row, ISA-L's deflate.

matplotlib's ``savefig`` hands its pixels to Pillow. Pillow, like libpng, tries the five
PNG filters on every row, keeps the one with the smallest sum, and deflates with zlib: a
910 × 1212 quicklook took ~64 ms at level 1 (libpng through imagecodecs: ~23-40 ms). The
same pixels with the Sub filter on every row and ISA-L's deflate (``isal``, the NetCDF
writer's codec) take ~6 ms, for ~2 % more bytes. The file is a plain PNG (8-bit RGBA) with
Pillow's text and pHYs chunks: every reader decodes the same pixels.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt
from isal import isal_zlib

SIGNATURE = b"\x89PNG\r\n\x1a\n"
RGBA = 6  #: IHDR colour type of 8-bit RGBA
SUB = 1  #: filter type: each byte minus the byte of the pixel to its left
DEFLATE_LEVEL = 1  #: ISA-L level (0-3): ~6 ms a quicklook, ~2 % more bytes than Pillow's 1
METRES_PER_INCH = 0.0254
#: Largest IDAT chunk written (a chunk's length must stay below 2³¹ bytes): longer image
#: data goes into consecutive IDAT chunks, as the PNG standard allows.
IDAT_BYTES = 2**30


def chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data, CRC-32 of type and data."""
    crc = zlib.crc32(data, zlib.crc32(kind))  # of type and data, without joining them
    return b"".join((struct.pack(">I", len(data)), kind, data, struct.pack(">I", crc)))


def text_chunk(key: str, value: str) -> bytes:
    """A tEXt chunk, or iTXt (UTF-8) where the value is not Latin-1, as Pillow writes them."""
    name = key.encode("latin-1")
    try:
        return chunk(b"tEXt", name + b"\0" + value.encode("latin-1"))
    except UnicodeEncodeError:
        return chunk(b"iTXt", name + b"\0\0\0\0\0" + value.encode("utf-8"))


def sub_filtered(rgba: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """The image data before deflate: per row the filter byte, then the Sub-filtered bytes."""
    height, width, depth = rgba.shape
    rows = rgba.reshape(height, width * depth)
    out = np.empty((height, 1 + width * depth), np.uint8)
    out[:, 0] = SUB
    out[:, 1 : 1 + depth] = rows[:, :depth]
    np.subtract(rows[:, depth:], rows[:, :-depth], out=out[:, 1 + depth :])  # modulo 256
    return out


Text = Mapping[str, str | None]


def png_bytes(rgba: npt.NDArray[np.uint8], dpi: float, text: Text | None = None) -> bytes:
    """A PNG of ``rgba`` ((rows, columns, 4) uint8), its resolution ``dpi`` and ``text``
    chunks (a None value is left out, as matplotlib leaves it out)."""
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise ValueError(f"expected (rows, columns, 4) uint8 pixels, got {rgba.dtype} {rgba.shape}")
    height, width = rgba.shape[:2]
    per_metre = int(dpi / METRES_PER_INCH + 0.5)  # Pillow's rounding
    data = isal_zlib.compress(sub_filtered(rgba).data, DEFLATE_LEVEL)
    parts = [
        SIGNATURE,
        chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, RGBA, 0, 0, 0)),
        chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
        *(text_chunk(k, v) for k, v in (text or {}).items() if v is not None),
        *(chunk(b"IDAT", data[i : i + IDAT_BYTES]) for i in range(0, len(data), IDAT_BYTES)),
        chunk(b"IEND", b""),
    ]
    return b"".join(parts)


def write_png(
    path: Path, rgba: npt.NDArray[np.uint8], dpi: float, text: Text | None = None
) -> None:
    """Write :func:`png_bytes` to ``path``."""
    Path(path).write_bytes(png_bytes(rgba, dpi, text))
