"""Hand-off to AvaFrame com1DFA: an avalanche directory with DEM and release areas.

:func:`write_avaframe` writes, for one scenario, the folder layout AvaFrame's dense-flow
kernel com1DFA reads (``runCom1DFA.py`` with ``avalancheDir`` set to it)::

    <out_dir>/README.md             what was written, resampled, skipped (write_avaframe_all)
    <out_dir>/<scenario>/
        Inputs/
            dem.asc, dem.prj        the DEM, ESRI ASCII grid (nodata -9999), round cell size
            REL/rel<name>.shp/...   release areas: triggerable zones, attribute ``thickness``
              or REL/rel<name>.asc  release-thickness raster (``release="raster"``)
              (``release_files="per_zone"``: one file ``rel<name>z<id>`` per zone)
            CFGs/com1DFACfg.ini     override: rho, meshCellSize, relThFromFile
            RES/ ENT/ SECREL/ POINTS/ LINES/   empty, as runInitializeProject creates them
        Outputs/  Work/

A scenario with no release zone left (nothing triggerable inside the valid DEM, or only
zones under ``min_zone_area_m2``) gets no folder: AvaFrame crashes on an empty release file
(``IndexError`` in ``deriveParameterSet.getThicknessValue``); the README and the log say so.

What was verified against AvaFrame 2.1 (PyPI; ``tests/io/test_avaframe_com1dfa.py`` runs
com1DFA on a hand-off) and its sources:

- ``in1Data/getInput.py`` (``getDEMPath``): the DEM is the *only* ``*.tif`` or ``*.asc``
  directly in ``Inputs/`` (more than one raises); so nothing else raster-like is written there.
- same file, ``getInputDataCom1DFA``: release scenarios are all ``*.shp`` **or** all
  ``*.tif``/``*.asc`` files in ``Inputs/REL`` ("use either .shp or .asc/.tif files"); a
  raster release is the release-thickness field. Hence *either* shapefiles or rasters.
- same file, ``initializeRelTh``: a release-thickness raster must have the DEM's rows and
  columns and no NaN: the raster is the slab thickness on release cells, 0 elsewhere.
- ``in2Trans/shpConversion.py`` (``readThickness``, ``SHP2Array``): each feature's thickness
  is its attribute ``thickness``, used with ``relThFromFile = True`` (the 2.1 name of the
  older ``relThFromShp``; the default). Release names must not contain ``_``: the scenario
  name is reduced to letters and digits.
- same file, ``readLine``: every vertex must lie inside the box of cell *centres* and the
  cell at its lower left must not be nodata ("This shape file exceeds dem extent"): release
  cells are kept one cell inside the valid DEM (edges and nodata holes), see
  :mod:`hazardmap.io.avaframe_release`.
- ``docs/glossary.rst``: release thickness is *normal to the surface*: h = h_∥ cos α
  (``slab_thickness``), not the vertical depth.
- ``in3Utils/geoTrans.polygon2Raster``: one ring per feature, holes are not honoured: zones
  with holes are cut into hole-free pieces, each keeping its zone's mean thickness.
- ``com1DFA/com1DFACfg.ini``: ``rho = 200`` kg/m³ by default, ``meshCellSize = 5`` m, DEMs
  off ``meshCellSize`` by more than ``meshCellSizeThreshold`` (0.001 m) are remeshed, and
  the raster release path fails when it remeshes. So the DEM is written at a round cell
  size (resampled bilinearly when needed; the README says so) and ``Inputs/CFGs/
  com1DFACfg.ini`` -- the expert override ``cfgUtils.getModuleConfig`` merges with the
  defaults -- sets ``meshCellSize`` to it and ``rho`` to the scenario's slab density (300
  kg/m³ by default, the density our stresses were computed with).
- The DEM must be a projected grid in metres with square cells (ESRI grid has one
  ``cellsize``); other grids are refused here with a clear error.
"""

from __future__ import annotations

import logging
import re
import shutil
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pyogrio
import rasterio
import rasterio.shutil
import rasterio.warp
import shapely
import xarray as xr
from affine import Affine
from rasterio.io import MemoryFile

from hazardmap.exceptions import OutputError
from hazardmap.fields.grid import grid_crs
from hazardmap.io.avaframe_options import AvaframeOptions, ReleaseFormat
from hazardmap.io.avaframe_release import (
    MESH_THRESHOLD_M,
    hole_free_polygons,
    mesh_cell_size,
    mesh_grid,
    release_zones,
    resample,
)
from hazardmap.io.geotiff import single_band_profile
from hazardmap.kernels.classification import HazardClass

log = logging.getLogger(__name__)

#: Sub-folders of ``Inputs/`` that AvaFrame's ``runInitializeProject`` creates.
INPUT_FOLDERS = ("REL", "RES", "ENT", "SECREL", "POINTS", "LINES")

#: Nodata of the DEM in the ESRI ASCII grid (m).
ASC_NODATA = -9999.0

#: Decimal places written to ESRI ASCII grids (1 mm).
ASC_DECIMALS = 3

#: AvaFrame's default slab density (kg/m³, ``com1DFACfg.ini`` ``rho``), overridden per scenario.
AVAFRAME_DEFAULT_RHO = 200.0


@dataclass(frozen=True)
class HandOffGrid:
    """The scenario's DEM and release thickness on the hand-off's round-cell grid."""

    elevation: npt.NDArray[np.float32]
    thickness: npt.NDArray[np.float32]
    transform: Affine
    cell_m: float
    source_cell_m: float

    @property
    def resampled(self) -> bool:
        """True when the DEM was resampled to reach the round cell size."""
        return bool(abs(self.cell_m - self.source_cell_m) > MESH_THRESHOLD_M)


def release_name(scenario: str) -> str:
    """AvaFrame release-scenario name: ``rel`` + the scenario's letters and digits."""
    return "rel" + re.sub(r"[^A-Za-z0-9]", "", scenario)


def release_thickness(one: xr.Dataset) -> npt.NDArray[np.float32]:
    """Release thickness (m): slope-normal slab thickness on triggerable cells, 0 elsewhere."""
    trig = np.asarray(one["hazard_class"].values) == HazardClass.TRIGGERABLE
    h = np.asarray(one["slab_thickness"].values, dtype=np.float32)
    return np.where(trig & np.isfinite(h), h, np.float32(0.0)).astype(np.float32)


@dataclass
class HandOffDem:
    """The hand-off DEM at the round cell size: the same for every scenario of a run, so
    it is resampled once and its ``dem.asc`` written once, then copied (issue 13)."""

    elevation: npt.NDArray[np.float32]
    transform: Affine
    cell_m: float
    source_cell_m: float
    asc: Path | None = None  #: the first ``dem.asc`` written from it (``.prj`` beside it)


def hand_off_dem(ds: xr.Dataset, mesh_m: float | None) -> HandOffDem:
    """The run's DEM (bilinear) at the round cell size of :func:`mesh_cell_size`."""
    transform = check_grid(ds)
    elev = np.asarray(ds["elevation"].values, dtype=np.float32)
    src_cell = abs(transform.a)
    cell = mesh_cell_size(src_cell, mesh_m)
    shape, dst = mesh_grid(elev.shape, transform, cell)
    if dst == transform:
        return HandOffDem(elev, transform, src_cell, src_cell)
    bilinear = rasterio.warp.Resampling.bilinear
    return HandOffDem(
        resample(elev, (transform, grid_crs(ds)), (shape, dst), bilinear), dst, cell, src_cell
    )


def hand_off_grid(
    ds: xr.Dataset, one: xr.Dataset, mesh_m: float | None, dem: HandOffDem | None = None
) -> HandOffGrid:
    """DEM (bilinear; ``dem`` if given) and release thickness (nearest) at the round cell
    size."""
    dem = dem or hand_off_dem(ds, mesh_m)
    thickness = release_thickness(one)
    transform = check_grid(ds)
    if dem.transform == transform:
        return HandOffGrid(dem.elevation, thickness, transform, dem.cell_m, dem.source_cell_m)
    src, dst = (transform, grid_crs(ds)), (dem.elevation.shape, dem.transform)
    near = rasterio.warp.Resampling.nearest
    return HandOffGrid(
        dem.elevation,
        np.nan_to_num(resample(thickness, src, dst, near), nan=0.0),
        dem.transform,
        dem.cell_m,
        dem.source_cell_m,
    )


def write_dem_asc(dem: HandOffDem, crs: str, path: Path) -> None:
    """``dem.asc`` + ``dem.prj`` of the hand-off DEM: written the first time, then copied
    byte for byte (the same file in every scenario's folder)."""
    if dem.asc is not None and dem.asc.is_file():
        shutil.copyfile(dem.asc, path)
        shutil.copyfile(dem.asc.with_suffix(".prj"), path.with_suffix(".prj"))
        return
    values = np.where(np.isfinite(dem.elevation), dem.elevation, ASC_NODATA)
    write_asc(values, dem.transform, crs, path)
    dem.asc = path


def write_avaframe(
    ds: xr.Dataset,
    scenario: str,
    out_dir: Path,
    release: ReleaseFormat | None = None,
    options: AvaframeOptions | None = None,
    dem: HandOffDem | None = None,
) -> Path | None:
    """Write an AvaFrame com1DFA avalanche directory for one scenario.

    Args:
        ds: the hazard Dataset (``elevation``; ``hazard_class``, ``slab_thickness`` per
            scenario) on a projected grid with square cells in metres.
        scenario: the scenario whose triggerable zones become the release areas.
        out_dir: parent folder; the avalanche directory is ``out_dir/<scenario>``.
        release: ``"shapefile"`` (polygons with the zone's mean thickness, m) or
            ``"raster"`` (cell thickness, m, an ESRI ASCII grid on the DEM grid); overrides
            ``options.release``.
        options: the ``[output.avaframe]`` options (defaults: :class:`AvaframeOptions`).
        dem: the run's :func:`hand_off_dem` (shared by the scenarios; default: made here).

    Returns:
        The avalanche directory, or None when the scenario has no release zone (skipped,
        logged: AvaFrame cannot run an empty release file).

    Raises:
        OutputError: geographic CRS, non-square or non-metric cells, unknown scenario.
    """
    opts = options or AvaframeOptions()
    if release is not None:
        opts = replace(opts, release=release)
    names = [str(s) for s in np.atleast_1d(ds["scenario"].values)]
    if scenario not in names:
        raise OutputError(f"AvaFrame hand-off: no scenario {scenario!r}; the run has {names}")
    one = ds.sel(scenario=scenario) if "scenario" in ds.dims else ds
    grid = hand_off_grid(ds, one, opts.mesh_cell_size_m, dem)
    labels, n = release_zones(grid.thickness, grid.elevation, grid.cell_m**2, opts.min_zone_area_m2)
    if n == 0:
        log.warning("AvaFrame hand-off: scenario %s skipped: %s", scenario, skip_reason(opts))
        return None
    ava = make_avalanche_dir(Path(out_dir) / scenario)
    inputs = ava / "Inputs"
    crs = grid_crs(ds).to_wkt()
    dem = dem or HandOffDem(grid.elevation, grid.transform, grid.cell_m, grid.source_cell_m)
    write_dem_asc(dem, crs, inputs / "dem.asc")
    rho = float(one["density_kg_m3"].values) if "density_kg_m3" in one.coords else None
    write_cfg_override(inputs / "CFGs" / "com1DFACfg.ini", grid.cell_m, rho)
    thickness = np.where(labels > 0, grid.thickness, np.float32(0.0)).astype(np.float32)
    rel = inputs / "REL" / release_name(scenario)
    count = write_release(thickness, labels, grid.transform, crs, rel, opts)
    log.info(
        "AvaFrame avalanche directory %s: %d zones, %d %s features, %g m cells%s",
        ava,
        n,
        count,
        opts.release,
        grid.cell_m,
        f" (resampled from {grid.source_cell_m:.6g} m)" if grid.resampled else "",
    )
    return ava


def make_avalanche_dir(ava: Path) -> Path:
    """The empty folder layout of an avalanche directory (``runInitializeProject``'s + CFGs)."""
    for sub in (*INPUT_FOLDERS, "CFGs"):
        (ava / "Inputs" / sub).mkdir(parents=True, exist_ok=True)
    (ava / "Outputs").mkdir(exist_ok=True)
    (ava / "Work").mkdir(exist_ok=True)
    return ava


def skip_reason(opts: AvaframeOptions) -> str:
    """Why a scenario gets no avalanche directory."""
    return (
        "nothing triggerable one cell inside the valid DEM in zones of at least "
        f"{opts.min_zone_area_m2:g} m² (AvaFrame cannot run an empty release file)"
    )


def write_cfg_override(path: Path, cell_m: float, rho: float | None) -> None:
    """com1DFA's expert override ``Inputs/CFGs/com1DFACfg.ini`` (merged with its defaults)."""
    rho_line = (
        f"rho = {rho:g}"
        if rho is not None
        else f"# rho = {AVAFRAME_DEFAULT_RHO:g} (AvaFrame's default; the run had no density)"
    )
    path.write_text(
        "# Written by hazardmap (issue 14). AvaFrame >= 2.1 merges this file with\n"
        "# com1DFACfg.ini (cfgUtils.getModuleConfig: Inputs/CFGs/<module>Cfg.ini).\n"
        "[GENERAL]\n"
        "# slab density of the scenario (kg/m3), the density hazardmap's stresses used\n"
        f"{rho_line}\n"
        "# the DEM is written at this cell size, so com1DFA does not remesh\n"
        f"meshCellSize = {cell_m:g}\n"
        "# thickness from the release file (shapefile attribute or raster)\n"
        "relThFromFile = True\n",
        encoding="utf-8",
    )


def write_release(
    thickness: npt.NDArray[np.float32],
    labels: npt.NDArray[np.int32],
    transform: Affine,
    crs: str,
    base: Path,
    opts: AvaframeOptions,
) -> int:
    """Write the release file(s) ``base[z<id>].shp|.asc``; returns the feature/file count."""
    n = int(labels.max(initial=0))
    if opts.release == "raster":
        if opts.release_files == "per_scenario":
            write_asc(thickness, transform, crs, base.with_suffix(".asc"))
            return 1
        for z in range(1, n + 1):
            one = np.where(labels == z, thickness, np.float32(0.0))
            write_asc(one, transform, crs, base.parent / f"{base.name}z{z}.asc")
        return n
    if opts.release_files == "per_scenario":
        return write_release_shapefile(thickness, transform, crs, base.with_suffix(".shp"), labels)
    count = 0
    for z in range(1, n + 1):
        one = np.where(labels == z, labels, 0).astype(np.int32)
        shp = base.parent / f"{base.name}z{z}.shp"
        count += write_release_shapefile(thickness, transform, crs, shp, one)
    return count


def check_grid(ds: xr.Dataset | xr.DataArray) -> Affine:
    """The grid AvaFrame needs (projected, square metric cells), checked before any work.

    Raises:
        OutputError: a geographic CRS, or cells that are not square metres.
    """
    crs = grid_crs(ds)
    transform: Affine = ds.rio.transform()
    if crs.is_geographic:
        raise OutputError(
            f"AvaFrame needs a projected grid in metres, the DEM is in {crs.name} (degrees); "
            "warp it first, e.g. `gdalwarp -t_srs EPSG:<UTM zone> -tr 5 5 dem.tif dem_utm.tif`"
        )
    unit = crs.axis_info[0].unit_conversion_factor
    if unit != 1.0 or not np.isclose(abs(transform.a), abs(transform.e), rtol=1e-9):
        raise OutputError(
            f"AvaFrame needs square cells in metres; the grid has cells "
            f"{abs(transform.a)} × {abs(transform.e)} ({crs.axis_info[0].unit_name}); "
            "resample it first, e.g. `gdalwarp -tr 5 5 -r bilinear dem.tif dem_5m.tif`"
        )
    return transform


def write_asc(values: npt.NDArray[np.floating], transform: Affine, crs: str, path: Path) -> None:
    """Write a float grid as ESRI ASCII (``.asc`` + ``.prj``), nodata -9999, 1 mm precision."""
    profile = single_band_profile(values.shape, "float32", ASC_NODATA, crs, transform)
    with MemoryFile() as mem:
        with mem.open(**profile) as src:
            src.write(values.astype(np.float32), 1)
        with mem.open() as src:
            rasterio.shutil.copy(src, str(path), driver="AAIGrid", decimal_precision=ASC_DECIMALS)
    Path(f"{path}.aux.xml").unlink(missing_ok=True)


def write_release_shapefile(
    thickness: npt.NDArray[np.float32],
    transform: Affine,
    crs: str,
    path: Path,
    labels: npt.NDArray[np.int32] | None = None,
) -> int:
    """Release polygons (hole-free pieces of the zones) with their zone's mean thickness (m).

    ``labels``: the zones (default: 4-connected zones of thickness > 0). Fields: ``name``
    (zone id, ``z<id>``), ``thickness`` (mean
    slope-normal thickness of the zone's cells, m), ``area_m2`` (planimetric, m²).
    Returns the feature count.
    """
    if labels is None:
        labels = _label_all(thickness)
    sums = np.bincount(labels.ravel(), weights=thickness.ravel().astype(np.float64))
    counts = np.bincount(labels.ravel())
    mean_h = sums / np.maximum(counts, 1)
    pieces, zone_of = hole_free_polygons(labels, transform)
    polygons = np.asarray(pieces, dtype=object)
    zones = np.asarray(zone_of, dtype=np.int64)
    names = [f"z{z}" for z in zones]
    pyogrio.raw.write(
        str(path),
        geometry=np.asarray(shapely.to_wkb(polygons), dtype=object),
        field_data=[
            np.array(names, dtype=object),
            np.round(mean_h[zones], 4),
            np.asarray(shapely.area(polygons), dtype=np.float64),
        ],
        fields=["name", "thickness", "area_m2"],
        driver="ESRI Shapefile",
        geometry_type="Polygon",
        crs=crs,
    )
    return len(polygons)


def _label_all(thickness: npt.NDArray[np.float32]) -> npt.NDArray[np.int32]:
    from scipy import ndimage

    labels, _ = ndimage.label(thickness > 0, structure=ndimage.generate_binary_structure(2, 1))
    return np.asarray(labels, dtype=np.int32)


def write_avaframe_all(
    ds: xr.Dataset, out_dir: Path, options: AvaframeOptions | None = None
) -> dict[str, str]:
    """Write every scenario's avalanche directory and ``out_dir/README.md``.

    Returns one line per scenario: what was written, or why it was skipped.
    """
    opts = options or AvaframeOptions()
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    status: dict[str, str] = {}
    dem = hand_off_dem(ds, opts.mesh_cell_size_m)  # once for every scenario (issue 13)
    for scen in (str(s) for s in np.atleast_1d(ds["scenario"].values)):
        ava = write_avaframe(ds, scen, out_dir, options=opts, dem=dem)
        if ava is None:
            status[scen] = "skipped: " + skip_reason(opts)
        else:
            files = sorted(
                p.name for p in (ava / "Inputs" / "REL").glob("*.*") if p.suffix in (".shp", ".asc")
            )
            status[scen] = f"{len(files)} release file(s): {', '.join(files[:5])}" + (
                " ..." if len(files) > 5 else ""
            )
    transform = check_grid(ds)
    write_readme(Path(out_dir) / "README.md", status, abs(transform.a), opts)
    return status


def write_readme(
    path: Path, status: dict[str, str], source_cell_m: float, opts: AvaframeOptions
) -> None:
    """The folder's README: how to run it, the grid, each scenario's release or skip."""
    cell = mesh_cell_size(source_cell_m, opts.mesh_cell_size_m)
    grid = f"{cell:g} m cells" + (
        f" (resampled bilinearly from the DEM's {source_cell_m:.6g} m: AvaFrame would remesh)"
        if abs(cell - source_cell_m) > MESH_THRESHOLD_M
        else " (the DEM's own cell size)"
    )
    lines = [
        "# AvaFrame com1DFA hand-off (written by hazardmap)",
        "",
        "Each folder is an AvaFrame avalanche directory: run com1DFA on it, e.g.",
        "`python -m avaframe.runCom1DFA <folder>` or `runCom1DFA.py` with `avalancheDir`",
        "set to it. Inputs/CFGs/com1DFACfg.ini sets rho (the slab density), meshCellSize",
        "and relThFromFile; AvaFrame merges it with its defaults.",
        "",
        f"DEM: {grid}.",
        f"Release: {opts.release}, {opts.release_files.replace('_', ' ')}; zones of at least",
        f"{opts.min_zone_area_m2:g} m², one cell inside the valid DEM and its nodata holes.",
        "",
        "## Scenarios",
        "",
        *(f"- {scen}: {text}" for scen, text in status.items()),
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
