"""COG overviews computed from the strips we already hold, exactly as GDAL computes them.

GDAL's COG driver builds a layer's overviews (``OVERVIEWS=AUTO``) by reading the whole
layer back and resampling it, level after level: on an 8192² layer 0.6-0.7 s of CPU for a
float layer (``AVERAGE``) and 1.1-1.3 s for a class layer (``MODE``), a fifth of a COG's
cost (issue 13, session 10). Here the levels are computed while the layer is encoded, strip
by strip, by compiled loops that repeat GDAL's rules, and handed to the COG copy as the
source's overviews (a VRT with ``<Overview>`` bands), which the driver then copies as they
are. The COG is the same file byte for byte (``tests/io/test_overviews.py`` compares whole
files against GDAL's own overviews).

GDAL's rules, as measured on the rasterio wheel's GDAL (3.10) and checked by those tests:

- levels: factor 2, 4, 8 ... while the previous level is wider or taller than one block
  (256); level ``k`` is ``(rows // 2**k, cols // 2**k)``, at least one cell a side;
- each level is computed from the one before it; where that one has even rows and columns,
  each cell is one 2 × 2 window: ``AVERAGE`` is the mean of its valid cells summed in float64
  (nodata where none is valid), ``MODE`` the value first to reach the highest count in row
  order (nodata cells skipped), ``NEAREST`` the top-left cell;
- from the first level with an odd side on, GDAL weighs fractional windows: those last
  (small) levels are left to GDAL itself, by a COG copy of the last level computed here
  (:meth:`Pyramid.source`), whose own overviews are the same levels. ``NEAREST`` picks a
  tail's cells from the layer itself, not the level before: such a layer is left to GDAL.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rasterio
import rasterio.shutil
from numba import njit
from rasterio.io import MemoryFile
from rasterio.windows import Window

#: The COG driver's block size, and the size below which it makes no more overview levels.
BLOCK = 256


def overview_shapes(shape: tuple[int, int], block: int = BLOCK) -> list[tuple[int, int]]:
    """The (rows, columns) of each overview level GDAL's COG driver makes (``AUTO``)."""
    rows, cols = shape
    out: list[tuple[int, int]] = []
    factor = 1
    while max(rows // factor, cols // factor) > block:
        factor *= 2
        out.append((max(1, rows // factor), max(1, cols // factor)))
    return out


def exact_levels(shape: tuple[int, int], most: int, block: int = BLOCK) -> int:
    """How many leading overview levels are 2 × 2 windows of the level before (both sides
    of that one even), at most ``most``."""
    n, (rows, cols) = 0, shape
    while n < most and max(rows, cols) > block and rows % 2 == 0 and cols % 2 == 0:
        rows, cols, n = rows // 2, cols // 2, n + 1
    return n


@njit(nogil=True, cache=True)
def _average_into(src: Any, nodata: Any, out: Any) -> None:
    """GDAL ``AVERAGE`` of 2 × 2 windows: float64 sum of the valid cells / their count."""
    rows, cols = out.shape
    for i in range(rows):
        for j in range(cols):
            total, count = 0.0, 0
            for a in range(2):
                for b in range(2):
                    v = src[2 * i + a, 2 * j + b]
                    if v != nodata:
                        total += v
                        count += 1
            out[i, j] = total / count if count else nodata


@njit(nogil=True, cache=True)
def _mode_into(src: Any, nodata: Any, out: Any) -> None:
    """GDAL ``MODE`` of 2 × 2 windows: the valid value first to reach the highest count."""
    rows, cols = out.shape
    seen = np.empty(4, src.dtype)
    for i in range(rows):
        for j in range(cols):
            first = src[2 * i, 2 * j]
            if (
                src[2 * i, 2 * j + 1] == first
                and src[2 * i + 1, 2 * j] == first
                and src[2 * i + 1, 2 * j + 1] == first
            ):  # one value (or nodata) in the window: most cells of a class layer
                out[i, j] = first
                continue
            m = 0
            for a in range(2):
                for b in range(2):
                    v = src[2 * i + a, 2 * j + b]
                    if v != nodata:
                        seen[m] = v
                        m += 1
            best, most = nodata, 0
            for k in range(m):
                count = 0
                for q in range(k + 1):
                    count += seen[q] == seen[k]
                if count > most:
                    best, most = seen[k], count
            out[i, j] = best


@njit(nogil=True, cache=True)
def _nearest_into(src: Any, nodata: Any, out: Any) -> None:
    """GDAL ``NEAREST`` of 2 × 2 windows: the top-left cell."""
    rows, cols = out.shape
    for i in range(rows):
        for j in range(cols):
            out[i, j] = src[2 * i, 2 * j]


Kernel = Callable[[Any, Any, Any], None]
#: The resampling rules done here, and the stored types each takes.
KERNELS: dict[str, tuple[Kernel, tuple[str, ...]]] = {
    "AVERAGE": (_average_into, ("float32",)),
    "MODE": (_mode_into, ("uint8",)),
    "NEAREST": (_nearest_into, ("uint8", "float32")),
}


def halve(values: npt.NDArray[Any], resampling: str, nodata: float) -> npt.NDArray[Any]:
    """One overview level of ``values`` (even rows and columns) by GDAL's 2 × 2 rule."""
    kernel, _ = KERNELS[resampling]
    out = np.empty((values.shape[0] // 2, values.shape[1] // 2), values.dtype)
    kernel(np.ascontiguousarray(values), values.dtype.type(nodata), out)
    return out


_AGREES: dict[str, bool] = {}


def gdal_agrees(resampling: str) -> bool:
    """Whether :func:`halve` and :func:`overview_shapes` give this GDAL's COG levels for
    ``resampling`` (checked once per process on a small probe with nodata; a GDAL that
    resamples otherwise keeps computing its own)."""
    if resampling not in _AGREES:
        _AGREES[resampling] = _probe(resampling)
    return _AGREES[resampling]


def _probe(resampling: str) -> bool:
    rng = np.random.default_rng(7)
    if resampling == "MODE":
        values: npt.NDArray[Any] = rng.choice(np.array([1, 2, 3, 255], np.uint8), (512, 768))
        nodata = 255.0
    else:
        values = rng.standard_normal((512, 768)).astype(np.float32)
        nodata = -9999.0
        values[rng.random(values.shape) < 0.2] = nodata
    profile = {"driver": "GTiff", "width": 768, "height": 512, "count": 1, "nodata": nodata}
    profile.update(crs="EPSG:32632", transform=rasterio.Affine(10.0, 0, 0, 0, -10.0, 0))
    with MemoryFile() as mem, MemoryFile(ext=".tif") as cog:
        with mem.open(**profile, dtype=values.dtype.name) as dst:
            dst.write(values, 1)
        with mem.open() as src:
            _gdal_cog(src, cog.name, resampling)
        level = values
        for k, shape in enumerate(overview_shapes(values.shape)):
            level = halve(level, resampling, nodata)
            with rasterio.open(cog.name, overview_level=k) as ovr:
                if level.shape != shape or not np.array_equal(ovr.read(1), level):
                    return False
        with rasterio.open(cog.name) as f:
            return len(f.overviews(1)) == len(overview_shapes(values.shape))


class Pyramid:
    """The overview levels of one GeoTIFF layer, fed the layer's stored strips in order.

    ``profile``: the layer's rasterio profile (one band, its stored dtype and nodata);
    ``where``: directory of the temporary level files (hidden, removed by :meth:`close`),
    or None to keep them in memory (``/vsimem``); ``align``: every strip but the last
    starts and ends on a multiple of this many rows, which bounds the levels done here.
    """

    def __init__(
        self, profile: dict[str, Any], resampling: str, where: Path | None, align: int, stem: str
    ) -> None:
        shape = (int(profile["height"]), int(profile["width"]))
        self.resampling, self.nodata = resampling, float(profile["nodata"])
        self.shapes = overview_shapes(shape)
        rule = KERNELS.get(resampling)
        done = rule is not None and str(profile["dtype"]) in rule[1]
        most = (align & -align).bit_length() - 1 if done else 0  # align's factors of 2
        self.levels = exact_levels(shape, most)
        if self.levels and not gdal_agrees(resampling):
            self.levels = 0  # this GDAL resamples otherwise: its own levels, as before
        if resampling == "NEAREST" and self.levels < len(self.shapes):
            self.levels = 0  # GDAL picks a tail's cells from the layer, not the level before
        self.where, self.stem = where, stem
        self._files: list[Any] = []
        self._memory: list[MemoryFile] = []
        try:
            for k in range(self.levels):
                rows, cols = self.shapes[k]
                self._files.append(self._open(dict(profile, height=rows, width=cols), k))
        except BaseException:
            self.close()
            raise

    def _open(self, profile: dict[str, Any], k: int) -> Any:
        opts = dict(profile, driver="GTiff", tiled=True, blockxsize=BLOCK, blockysize=BLOCK)
        if self.where is None:
            mem = MemoryFile()
            self._memory.append(mem)
            return mem.open(**opts)
        return rasterio.open(self._level_path(k), "w", **opts)

    def _level_path(self, k: int) -> Path:
        assert self.where is not None
        return self.where / f".{self.stem}.ovr{k + 1}.tif"

    def _names(self) -> list[str]:
        if self.where is None:
            return [m.name for m in self._memory]
        return [str(self._level_path(k).resolve()) for k in range(self.levels)]

    def add(self, stored: npt.NDArray[Any], r0: int) -> None:
        """Rows ``r0 ..`` of the layer as stored (uint8 classes or float32 with nodata)."""
        level = stored
        for dst in self._files:
            if r0 % 2 or level.shape[0] % 2:
                raise ValueError(f"{self.stem}: overview strip at row {r0} is not aligned")
            level, r0 = halve(level, self.resampling, self.nodata), r0 // 2
            dst.write(level, 1, window=Window(0, r0, level.shape[1], level.shape[0]))

    @contextmanager
    def source(self, base: Any) -> Iterator[Any]:
        """The dataset to copy to a COG: ``base`` (open) with these levels as its overviews
        (and GDAL's own for the levels past them); ``base`` itself if none is done here."""
        for f in self._files:
            f.close()
        if not self.levels:
            yield base
            return
        with ExitStack() as stack:
            names = self._names() + stack.enter_context(self._tail())
            plain = stack.enter_context(MemoryFile(ext=".vrt"))
            rasterio.shutil.copy(base, plain.name, driver="VRT")
            plain.seek(0)
            xml = _with_overviews(plain.read().decode(), names)
            doc = stack.enter_context(MemoryFile(xml.encode(), ext=".vrt"))
            yield stack.enter_context(doc.open())

    @contextmanager
    def _tail(self) -> Iterator[list[str]]:
        """GDAL's levels past the last one done here: the overviews of its own COG of that
        level (uncompressed, in memory or beside the level files)."""
        if self.levels == len(self.shapes):
            yield []
            return
        with ExitStack() as stack:
            if self.where is None:
                name = stack.enter_context(MemoryFile(ext=".tif")).name
            else:
                path = (self.where / f".{self.stem}.tail.tif").resolve()
                stack.callback(path.unlink, missing_ok=True)
                name = str(path)
            with rasterio.open(self._names()[-1]) as src:
                _gdal_cog(src, name, self.resampling)
            yield [f"GTIFF_DIR:{k}:{name}" for k in range(2, 2 + len(self.shapes) - self.levels)]

    def close(self) -> None:
        """Close and remove the level files."""
        for f in self._files:
            f.close()
        for mem in self._memory:
            mem.close()
        if self.where is not None:
            for k in range(self.levels):
                self._level_path(k).unlink(missing_ok=True)


def _gdal_cog(src: Any, name: str, resampling: str) -> None:
    """An uncompressed COG of ``src`` at ``name`` with GDAL's own overview levels."""
    with rasterio.Env(COG_TMP_COMPRESSION="NONE"):
        rasterio.shutil.copy(
            src, name, driver="COG", blocksize=BLOCK, compress="NONE", overviews="AUTO",
            overview_resampling=resampling,
        )  # fmt: skip


def _with_overviews(xml: str, names: list[str]) -> str:
    """The VRT ``xml`` with band 1 given the overview datasets ``names`` (in level order)."""
    root = ET.fromstring(xml)
    band = root.find("VRTRasterBand")
    if band is None:
        raise ValueError("a VRT without a band")
    for name in names:
        ov = ET.SubElement(band, "Overview")
        ET.SubElement(ov, "SourceFilename", relativeToVRT="0").text = name
        ET.SubElement(ov, "SourceBand").text = "1"
    return ET.tostring(root, encoding="unicode")
