"""The one GeoTIFF writer: Cloud-Optimized GeoTIFF per layer, and per-tile cuts of them.

Every GeoTIFF carries its georeferencing (CRS, transform), unit, long name and, for
categorical layers, the meaning of each value (a colour table, category names and
``CATEGORY_<n>`` tags, plus a QGIS ``.qml`` style). Float nodata is :data:`FLOAT_NODATA`,
categorical nodata 255.

GeoTIFFs are Cloud-Optimized (GDAL's COG driver): 256 × 256 tiles, internal overviews
(``MODE`` resampling for classes, ``NEAREST`` for circular angles, ``AVERAGE`` otherwise),
ZSTD with a predictor. The layer is first built in memory (``/vsimem``) with every tag,
then copied once with the COG driver (:func:`copy_cog`), so the header stays COG-valid; its
overviews are made while it is built (:mod:`hazardmap.io.overviews`: GDAL's own file).
GDAL has no TIFF tag for category names; they go to the PAM sidecar ``<name>.tif.aux.xml``
(``<CategoryNames>``), which GDAL/QGIS read with the file.

Output tiling: :func:`tile_windows` and :func:`cut_to_tiles` cut an output on the mosaic
grid (:mod:`hazardmap.io.tiles`) back into one GeoTIFF per input tile, on each tile's own
grid, with the same statistics (:func:`band_statistics`) and COG copy (:func:`copy_cog`).
"""

from __future__ import annotations

import logging
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rasterio
import rasterio.errors
import rasterio.shutil
import xarray as xr
from affine import Affine
from rasterio._err import CPLE_BaseError
from rasterio.io import MemoryFile
from rasterio.windows import Window

from hazardmap.exceptions import GridError, OutputError
from hazardmap.fields.backend import is_lazy
from hazardmap.fields.layers import FLAG_NODATA, LAYERS
from hazardmap.io.atomic import atomic_file
from hazardmap.io.band_stats import BandStats, band_statistics
from hazardmap.io.encoding import filled
from hazardmap.io.geotiff_run import RunGrid, layer_statistics, run_grid
from hazardmap.io.overviews import Pyramid
from hazardmap.io.staging import start_writeback
from hazardmap.io.styles import (
    class_colours,
    class_meanings,
    is_categorical,
    write_category_names,
    write_qml,
)
from hazardmap.io.tiles import tile_names, tile_windows
from hazardmap.version import __version__

log = logging.getLogger(__name__)

#: Nodata of float layers in NetCDF and GeoTIFF (also the DEM's nodata in the sample data).
FLOAT_NODATA = -9999.0

#: COG creation options (GDAL COG driver): tiles, ZSTD with a predictor (2 for integer,
#: 3 for float layers, chosen by ``PREDICTOR=YES``), overviews down to one tile, tiles
#: compressed on every core. ZSTD level 1, not 3 (issue 13): faster (a 2048² float layer
#: 0.8–1.1 s instead of 1.0–1.8 s on 2 loaded cores) for ~3 % more bytes
#: (``benchmarks/bench_scale.py``, row ``tif_bytes``: against level 3).
COG_OPTIONS: dict[str, Any] = {
    "blocksize": 256,
    "compress": "ZSTD",
    "level": 1,
    "predictor": "YES",
    "bigtiff": "IF_SAFER",
    "overviews": "AUTO",
    "num_threads": "ALL_CPUS",
}

#: Issue 13, session 8: the COG driver computes the overviews into a temporary GeoTIFF beside
#: the output, then copies them into it; by default that temporary is ZSTD-compressed, i.e.
#: encoded once and decoded once more. Uncompressed (GDAL's ``COG_TMP_COMPRESSION``) the COG
#: is byte for byte the same file: an 8192² float layer 3.1-3.9 s of CPU before, 2.5-2.8 s.
COG_TEMPORARY = {"COG_TMP_COMPRESSION": "NONE"}

#: Issue 13: layers up to this size are compressed in one thread (2 loaded cores: 555×490
#: 27 ms vs 41 ms on ALL_CPUS, 2048² 0.34 vs 0.53 s); rows per strip put into /vsimem.
SMALL_COG_CELLS, ENCODE_ROWS = 2048 * 2048, 1024
#: Layers holding angles on a circle (degrees, catalogue): overviews pick, never average.
CIRCULAR_LAYERS = frozenset(name for name, lay in LAYERS.items() if lay.circular)

# --------------------------------------------------------------------------- GeoTIFF


def resampling_rule(name: str, categorical: bool, integer: bool = False) -> str:
    """The one overview-resampling rule of every GeoTIFF written (layers and cuts).

    MODE for classes, NEAREST for circular angles (:data:`CIRCULAR_LAYERS`) and other
    integers, AVERAGE for the rest.
    """
    if categorical:
        return "MODE"
    if integer or name in CIRCULAR_LAYERS:
        return "NEAREST"
    return "AVERAGE"


def overview_resampling(da: xr.DataArray) -> str:
    """Overview resampling of a layer (:func:`resampling_rule`; written as float32 or
    uint8 classes, so only classes are integers)."""
    return resampling_rule(str(da.name), is_categorical(da))


def single_band_profile(
    shape: tuple[int, ...], dtype: str, nodata: float, crs: str, transform: Affine
) -> dict[str, Any]:
    """The rasterio profile of a one-band GeoTIFF of ``shape`` (rows, columns)."""
    return {
        "driver": "GTiff",
        "width": int(shape[1]),
        "height": int(shape[0]),
        "count": 1,
        "dtype": dtype,
        "nodata": nodata,
        "crs": crs,
        "transform": transform,
    }


def write_geotiff(
    da: xr.DataArray,
    path: Path,
    tags: Mapping[str, str] | None = None,
    grid: RunGrid | None = None,
    statistics: Mapping[str, str] | None = None,
) -> None:
    """Write one (y, x) layer as a Cloud-Optimized GeoTIFF with nodata, units and legend.

    Categorical layers (CF flags): uint8, nodata 255, colour table, ``CATEGORY_<n>`` tags,
    category names in ``<path>.aux.xml`` and a QGIS style ``<name>.qml``. Float layers:
    float32, nodata :data:`FLOAT_NODATA`, unit, ``STATISTICS_*`` tags (and a ``.qml`` for
    ``stress_ratio``). Both: band description = ``long_name``, dataset ``tags``.

    A dask-backed layer is written block by block (bounded memory): into a tiled temporary
    GeoTIFF beside ``path``, then copied once with the COG driver.

    Args:
        da: the layer, (y, x), with CRS and transform (rioxarray) and CF attributes.
        path: the ``.tif`` to write.
        tags: dataset tags (e.g. ``hazardmap_version``, ``data_attribution``).
        grid: the run's CRS and transform (:func:`~hazardmap.io.geotiff_run.run_grid`,
            found once per run); default: read from ``da``.
        statistics: the layer's ``STATISTICS_*`` tags if already computed (issue 13:
            :func:`~hazardmap.io.geotiff_run.layer_statistics`); default: computed here.
    """
    categorical = is_categorical(da)
    grid = grid or run_grid(da)
    profile = single_band_profile(
        da.shape,
        "uint8" if categorical else "float32",
        float(FLAG_NODATA) if categorical else FLOAT_NODATA,
        grid.crs_wkt,
        grid.transform,
    )
    band_tags = layer_band_tags(da)
    if is_lazy(da):
        _write_geotiff_blocks(da, path, profile, band_tags, dict(tags or {}))
    else:
        values, nx = np.asarray(da.values), da.shape[1]
        if not categorical:  # no float32 copy of a float32 layer (issue 13: peak RSS)
            band_tags.update(statistics or layer_statistics(da))
        resampling = overview_resampling(da)
        pyramid = Pyramid(profile, resampling, None, ENCODE_ROWS, path.name)
        with MemoryFile() as mem, closing(pyramid):
            with mem.open(**profile) as src:
                for r0 in range(0, values.shape[0], ENCODE_ROWS):  # bounded temporaries
                    stored = _encode(values[r0 : r0 + ENCODE_ROWS], categorical)
                    src.write(stored, 1, window=Window(0, r0, nx, len(stored)))
                    pyramid.add(stored, r0)
                _band_metadata(src, da, band_tags, dict(tags or {}))
            with mem.open() as src, pyramid.source(src) as cog_source:
                copy_cog(cog_source, path, resampling)
    finish_layer(da, path)


def layer_band_tags(da: xr.DataArray) -> dict[str, str]:
    """A layer's band tags but its statistics: unit, long name and, for classes, the
    meaning of each value (both writers: in memory and by strips)."""
    tags = {k: str(v) for k, v in da.attrs.items() if k in ("units", "long_name")}
    if is_categorical(da):
        tags.update(_category_tags(da))
    return tags


def finish_layer(da: xr.DataArray, path: Path) -> None:
    """After a layer's COG is written: its category names (PAM ``.aux.xml``), its QGIS
    style, and its writeback to disk started (the commit's flush then waits less)."""
    if is_categorical(da):
        write_category_names(path, _category_names(da))
    write_qml(da, path)
    start_writeback(path)


def _encode(values: npt.NDArray[Any], categorical: bool) -> npt.NDArray[Any]:
    """A block as written: uint8 classes, or float32 with nodata for non-finite values."""
    if categorical:
        return values.astype(np.uint8)
    return filled(values, np.float32, FLOAT_NODATA, nonfinite=True)


def _band_metadata(
    dst: Any, da: xr.DataArray, band_tags: dict[str, str], tags: dict[str, str]
) -> None:
    dst.set_band_description(1, str(da.attrs.get("long_name", da.name)))
    if "units" in da.attrs:
        dst.set_band_unit(1, str(da.attrs["units"]))
    if is_categorical(da):
        dst.write_colormap(1, _colour_table(da))
    dst.update_tags(1, **band_tags)
    dst.update_tags(**tags)


def copy_cog(
    src: Any, path: Path, resampling: str, options: Mapping[str, Any] | None = None
) -> None:
    """The one COG copy of every GeoTIFF written (layers and per-tile cuts).

    ``src`` (an open dataset, usually in memory) is copied once with GDAL's COG driver, so
    the header and overviews stay COG-valid; ``options`` are COG creation options (default
    :data:`COG_OPTIONS`, read at call time).
    """
    opts = COG_OPTIONS if options is None else options
    if src.width * src.height <= SMALL_COG_CELLS:  # threads cost more than they save
        opts = {k: v for k, v in opts.items() if k != "num_threads"}
    with rasterio.Env(**COG_TEMPORARY):
        rasterio.shutil.copy(src, str(path), driver="COG", overview_resampling=resampling, **opts)


def _write_geotiff_blocks(
    da: xr.DataArray,
    path: Path,
    profile: dict[str, Any],
    band_tags: dict[str, str],
    tags: dict[str, str],
) -> None:
    """Windowed write of a dask-backed layer, with statistics accumulated per block."""
    categorical = is_categorical(da)
    tmp = path.with_name(f".{path.name}.blocks.tif")
    data = da.data
    rows = np.cumsum((0, *data.chunks[0]))
    cols = np.cumsum((0, *data.chunks[1]))
    stats = BandStats()
    try:
        with rasterio.open(
            tmp,
            "w",
            tiled=True,
            blockxsize=512,
            blockysize=512,
            compress="zstd",
            zstd_level=1,
            bigtiff="if_safer",
            **profile,
        ) as dst:
            for i, j in np.ndindex(*data.numblocks):
                block = np.asarray(data.blocks[i, j].compute())
                window = Window(int(cols[j]), int(rows[i]), block.shape[1], block.shape[0])
                dst.write(_encode(block, categorical), 1, window=window)
                if not categorical:
                    stats.add(block)
            band_tags.update(stats.tags())
            _band_metadata(dst, da, band_tags, tags)
        with rasterio.open(tmp) as src:
            copy_cog(src, path, overview_resampling(da))
    finally:
        tmp.unlink(missing_ok=True)


def _category_tags(da: xr.DataArray) -> dict[str, str]:
    meanings = class_meanings(da)
    tags = {f"CATEGORY_{v}": m for v, m in meanings.items()}
    tags["flag_values"] = " ".join(map(str, meanings))
    tags["flag_meanings"] = " ".join(meanings.values())
    return tags


def _category_names(da: xr.DataArray) -> list[str]:
    """GDAL category names: entry i names value i (empty for values without a class)."""
    meanings = class_meanings(da)
    return [meanings.get(i, "") for i in range(max(meanings) + 1)]


def _colour_table(da: xr.DataArray) -> dict[int, tuple[int, int, int, int]]:
    colours = class_colours(da)
    colours.setdefault(FLAG_NODATA, (0, 0, 0, 0))
    return {int(k): v for k, v in colours.items()}


def geotiff_layers(ds: xr.Dataset, names: Iterable[str]) -> list[str]:
    """The layers among ``names`` present in ``ds``."""
    return [n for n in names if n in ds.data_vars]


def run_tags(ds: xr.Dataset) -> dict[str, str]:
    """Dataset tags of every GeoTIFF of a run: the version, the data attribution."""
    tags = {"hazardmap_version": __version__}
    if ds.attrs.get("data_attribution"):
        tags["data_attribution"] = str(ds.attrs["data_attribution"])
    return tags


# --------------------------------------------------------------------------- per-tile cuts


def cut_run_to_tiles(stage: Path, tiles: list[Path]) -> None:
    """Cut every GeoTIFF of a run back to the input tiles: ``tiles/<dir>/<layer>/<tile>.tif``."""
    for tif in sorted(p for p in stage.rglob("*.tif") if "tiles" not in p.relative_to(stage).parts):
        rel = tif.relative_to(stage).with_suffix("")
        cut_to_tiles(tif, tiles, stage / "tiles" / rel)


def cut_to_tiles(
    src_tif: Path, tiles: Sequence[Path], out_dir: Path, *, overwrite: bool = False
) -> list[Path]:
    """Cut a GeoTIFF on the mosaic grid into one GeoTIFF per input tile.

    Each output has its tile's grid (transform, width, height) and the source's profile:
    data type, nodata, compression and predictor, block size, dataset and band tags (GDAL
    ``STATISTICS_*`` recomputed for the tile), band description and unit, scale/offset,
    colour table and category names (PAM ``.aux.xml``), and a copy of a QGIS ``.qml``
    style; a Cloud-Optimized source gives Cloud-Optimized tiles. Parts of a tile outside the
    source read as nodata. Files are named ``<tile stem>.tif`` (see :func:`tile_names`).

    Args:
        src_tif: an output layer on the mosaic grid (any band count).
        tiles: the input tiles of the mosaic.
        out_dir: directory of the outputs (created if missing).
        overwrite: replace existing outputs; otherwise an existing one is an error.

    Returns:
        The written paths, in the order of ``tiles``.

    Raises:
        GridError: a tile is not on the source's grid, or does not overlap it.
        OutputError: an output exists (without ``overwrite``) or cannot be written.
    """
    src_tif, out_dir = Path(src_tif), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    targets = [out_dir / f"{name}.tif" for name in tile_names(tiles)]
    if not overwrite:
        for target in targets:
            if target.exists():
                raise OutputError(f"{target} exists; remove it or ask to overwrite (--overwrite)")
    with rasterio.open(src_tif) as src:
        windows = tile_windows(tiles, src.transform)
        for (tile, window), target in zip(windows.items(), targets, strict=True):
            _check_overlap(window, src, tile, src_tif)
            _write_cut(src, src_tif, window, target)
    return targets


def _check_overlap(window: Window, src: Any, tile: str, src_tif: Path) -> None:
    right, bottom = window.col_off + window.width, window.row_off + window.height
    if window.col_off >= src.width or window.row_off >= src.height or right <= 0 or bottom <= 0:
        raise GridError(
            f"DEM tile {tile}: lies outside {src_tif} (window {window}); it is not a tile of "
            "this output's mosaic"
        )


def _overview_resampling(src: Any, src_tif: Path) -> str:
    """Overview resampling of a cut COG (:func:`resampling_rule` from the source's facts:
    colour table, integer type, layer name from the file name or band description)."""
    description = src.descriptions[0] or ""
    name = next((c for c in CIRCULAR_LAYERS if c in description), src_tif.stem)
    integer = np.dtype(src.dtypes[0]).kind in "iu"
    return resampling_rule(name, _colormap(src) is not None, integer)


def _colormap(src: Any) -> dict[int, tuple[int, ...]] | None:
    try:
        return dict(src.colormap(1))
    except ValueError:  # rasterio: "NULL color table"
        return None


def _profile(src: Any, window: Window) -> dict[str, Any]:
    profile = dict(src.profile)
    profile.update(
        driver="GTiff",
        width=int(window.width),
        height=int(window.height),
        transform=src.window_transform(window),
    )
    predictor = src.tags(ns="IMAGE_STRUCTURE").get("PREDICTOR")
    if predictor and profile.get("compress"):
        profile["predictor"] = int(predictor)
    return profile


def _write_cut(src: Any, src_tif: Path, window: Window, target: Path) -> None:
    inside = (
        window.col_off >= 0
        and window.row_off >= 0
        and window.col_off + window.width <= src.width
        and window.row_off + window.height <= src.height
    )
    fill = src.nodata if src.nodata is not None else 0
    data = src.read(window=window, boundless=not inside, fill_value=fill)
    profile = _profile(src, window)
    structure = src.tags(ns="IMAGE_STRUCTURE")
    try:
        with atomic_file(target) as tmp, MemoryFile() as mem:
            with mem.open(**profile) as dst:
                dst.write(data)
                _copy_metadata(src, dst, data)
            with mem.open() as filled:
                if structure.get("LAYOUT") == "COG":
                    copy_cog(
                        filled,
                        tmp,
                        _overview_resampling(src, src_tif),
                        _cut_cog_options(profile, structure),
                    )
                else:
                    rasterio.shutil.copy(filled, str(tmp), driver="GTiff", **_creation(profile))
        _copy_sidecars(src_tif, target)
    except (OSError, rasterio.errors.RasterioError, CPLE_BaseError) as exc:
        raise OutputError(f"cannot write the tile {target}: {exc}") from exc


def _creation(profile: dict[str, Any]) -> dict[str, Any]:
    keys = ("tiled", "blockxsize", "blockysize", "compress", "predictor", "interleave")
    opts = {k: profile[k] for k in keys if k in profile}
    opts["bigtiff"] = "IF_SAFER"
    return opts


def _cut_cog_options(profile: dict[str, Any], structure: dict[str, str]) -> dict[str, Any]:
    """COG options of a per-tile cut: the source's block size, compression and predictor."""
    opts: dict[str, Any] = {
        "blocksize": profile.get("blockxsize", 512),
        "bigtiff": "IF_SAFER",
        "overviews": "AUTO",
    }
    if profile.get("compress"):
        opts["compress"] = str(profile["compress"]).upper()
        if structure.get("PREDICTOR"):
            opts["predictor"] = "YES" if structure["PREDICTOR"] in ("2", "3") else "NO"
    return opts


def _copy_metadata(src: Any, dst: Any, data: npt.NDArray[Any]) -> None:
    dst.update_tags(**src.tags())
    for b in range(1, src.count + 1):
        tags = {k: v for k, v in src.tags(b).items() if not k.startswith("STATISTICS_")}
        if any(k.startswith("STATISTICS_") for k in src.tags(b)):
            tags.update(band_statistics(data[b - 1], src.nodata))
        dst.update_tags(b, **tags)
        if src.descriptions[b - 1]:
            dst.set_band_description(b, src.descriptions[b - 1])
        if src.units[b - 1]:
            dst.set_band_unit(b, src.units[b - 1])
    if any(s != 1.0 for s in src.scales) or any(o != 0.0 for o in src.offsets):
        dst.scales, dst.offsets = src.scales, src.offsets
    colormap = _colormap(src)
    if colormap is not None:
        dst.write_colormap(1, colormap)


def _copy_sidecars(src_tif: Path, target: Path) -> None:
    """Category names from the source's PAM ``.aux.xml``; the QGIS ``.qml`` style."""
    aux = Path(f"{src_tif}.aux.xml")
    if aux.is_file():
        root = ET.parse(aux).getroot()
        out = ET.Element("PAMDataset")
        for band in root.iter("PAMRasterBand"):
            cats = band.find("CategoryNames")
            if cats is not None:
                el = ET.SubElement(out, "PAMRasterBand", band=band.get("band", "1"))
                el.append(cats)
        if len(out):
            tree = ET.ElementTree(out)
            ET.indent(tree)
            tree.write(f"{target}.aux.xml", encoding="utf-8", xml_declaration=False)
    qml = src_tif.with_suffix(".qml")
    if qml.is_file():
        shutil.copyfile(qml, target.with_suffix(".qml"))
