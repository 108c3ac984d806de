"""Synthetic terrain with known answers, for tests, demos and users.

Every generator returns a float32 (y, x) DEM DataArray (elevation in m) on a north-up
projected grid (default EPSG:32632, UTM 32N, placed in Tyrol) with CRS and transform set,
so it can be mapped or written like a real DEM (``hazardmap synth KIND OUT.tif``).

Kinds:
- ``plane``: inclined plane of ``slope_deg`` facing ``aspect_deg``;
- ``cone``: a cone (mountain) whose flanks have ``slope_deg``;
- ``bowl``: an inverted cone (a cirque-like bowl) with flanks of ``slope_deg``;
- ``valley``: a flat valley floor (west third) beside a uniform slope of ``slope_deg``
  rising to the east;
- ``ridge``: a north–south ridge with flanks of ``slope_deg`` facing east and west.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
import numpy.typing as npt
import xarray as xr
from affine import Affine

from hazardmap.exceptions import WorkflowError
from hazardmap.fields.grid import make_grid_array

SyntheticKind = Literal["plane", "cone", "bowl", "valley", "ridge"]
KINDS: tuple[str, ...] = get_args(SyntheticKind)

#: Default CRS and upper-left corner of synthetic grids (UTM 32N, in Tyrol).
DEFAULT_CRS = "EPSG:32632"
ORIGIN_XY = (650_000.0, 5_230_000.0)
BASE_ELEVATION_M = 1500.0


def _grid(shape: tuple[int, int], cell_size_m: float) -> tuple[np.ndarray, np.ndarray]:
    """East and north coordinates (m) of cell centres relative to the grid's south-west."""
    ny, nx = shape
    east = (np.arange(nx) + 0.5) * cell_size_m
    north = (ny - np.arange(ny) - 0.5) * cell_size_m
    return np.meshgrid(east, north)


def plane_surface(
    shape: tuple[int, int], cell_size_m: float, slope_deg: float, aspect_deg: float
) -> npt.NDArray[np.float32]:
    """Plane facing ``aspect_deg`` (clockwise from north) with slope ``slope_deg`` (m)."""
    e, n = _grid(shape, cell_size_m)
    az = np.radians(aspect_deg)
    # Downslope unit vector (sin az, cos az); elevation decreases along it.
    dist = e * np.sin(az) + n * np.cos(az)
    return (BASE_ELEVATION_M - np.tan(np.radians(slope_deg)) * dist).astype(np.float32)


def _radial(shape: tuple[int, int], cell_size_m: float) -> np.ndarray:
    e, n = _grid(shape, cell_size_m)
    ny, nx = shape
    return np.hypot(e - nx * cell_size_m / 2.0, n - ny * cell_size_m / 2.0)


def surface(
    kind: SyntheticKind,
    shape: tuple[int, int] = (200, 200),
    cell_size_m: float = 5.0,
    slope_deg: float = 35.0,
    aspect_deg: float = 0.0,
) -> npt.NDArray[np.float32]:
    """Elevation array (m) of a synthetic terrain ``kind`` (see module docstring)."""
    tan = np.tan(np.radians(slope_deg))
    nx = shape[1]
    if kind == "plane":
        return plane_surface(shape, cell_size_m, slope_deg, aspect_deg)
    if kind == "cone":
        return (
            BASE_ELEVATION_M
            + tan * (_radial(shape, cell_size_m).max() - _radial(shape, cell_size_m))
        ).astype(np.float32)
    if kind == "bowl":
        return (BASE_ELEVATION_M + tan * _radial(shape, cell_size_m)).astype(np.float32)
    e, _ = _grid(shape, cell_size_m)
    if kind == "valley":
        floor_east = nx * cell_size_m / 3.0
        return (BASE_ELEVATION_M + tan * np.clip(e - floor_east, 0.0, None)).astype(np.float32)
    if kind == "ridge":
        crest = nx * cell_size_m / 2.0
        return (BASE_ELEVATION_M + tan * (crest - np.abs(e - crest))).astype(np.float32)
    raise WorkflowError(f"unknown synthetic terrain {kind!r}; choose one of {', '.join(KINDS)}")


def synthetic_dem(
    kind: SyntheticKind,
    shape: tuple[int, int] = (200, 200),
    cell_size_m: float = 5.0,
    slope_deg: float = 35.0,
    aspect_deg: float = 0.0,
    crs: str = DEFAULT_CRS,
) -> xr.DataArray:
    """A synthetic DEM DataArray (m) with CRS and transform; see :func:`surface`."""
    if kind not in KINDS:
        raise WorkflowError(f"unknown synthetic terrain {kind!r}; choose one of {', '.join(KINDS)}")
    if min(shape) < 3 or cell_size_m <= 0:
        raise WorkflowError("synthetic DEM needs at least 3x3 cells and a positive cell size")
    z = surface(kind, shape, cell_size_m, slope_deg, aspect_deg)
    transform = Affine(cell_size_m, 0.0, ORIGIN_XY[0], 0.0, -cell_size_m, ORIGIN_XY[1])
    attrs = {"units": "m", "source": f"hazardmap synthetic {kind}, slope {slope_deg} deg"}
    return make_grid_array(z, transform, crs, "elevation", attrs)
