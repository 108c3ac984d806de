"""Snow-depth fields: depth sources on the DEM grid and wind loading (xarray level).

Depth is vertical (h_∥) in metres throughout. Wind exposure Sx (Winstral et al. 2002) is a
terrain field computed once per distinct wind setting and reused by every scenario with it;
the redistribution conserves the snow volume over the valid cells (true cell areas).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.grid import CellSizes
from hazardmap.kernels import wind as kw

SX_ATTRS = {
    "units": "degree",
    "long_name": "wind exposure: maximum upwind slope Sx (Winstral et al. 2002)",
    "comment": "positive sheltered (deposition), negative exposed (scour); wind direction is "
    "where the wind comes FROM, clockwise from north",
}


def elevation_gradient_depth(
    elevation_m: npt.NDArray[np.floating],
    depth_m: float,
    reference_elevation_m: float,
    gradient_m_per_100m: float,
    max_depth_m: float | None = None,
) -> npt.NDArray[np.float32]:
    """Vertical depth (m) varying linearly with elevation, clipped at 0 (and a maximum).

    .. math:: h_∥(z) = \\mathrm{clip}(h_0 + g\\,(z − z_0)/100,\\ 0,\\ h_{max})

    Args:
        elevation_m: elevation z (m).
        depth_m: depth h_0 at the reference elevation (m).
        reference_elevation_m: reference elevation z_0 (m).
        gradient_m_per_100m: depth change g per 100 m of elevation (m).
        max_depth_m: optional upper bound (m).
    """
    h = (
        depth_m
        + gradient_m_per_100m
        * (np.asarray(elevation_m, np.float64) - reference_elevation_m)
        / 100.0
    )
    h = np.clip(h, 0.0, np.inf if max_depth_m is None else max_depth_m)
    return h.astype(np.float32)


def wind_exposure(
    dem: xr.DataArray,
    sizes: CellSizes,
    from_deg: float,
    dmax_m: float,
    sector_deg: float,
    step_deg: float,
) -> xr.DataArray:
    """Maximum upwind slope Sx (degrees) of a DEM for one wind setting (in memory)."""
    sx = kw.upwind_slope_sx(
        np.asarray(dem.values, np.float32),
        sizes.dx_m,
        sizes.dy_m,
        from_deg,
        dmax_m,
        sector_deg,
        step_deg,
    )
    out = dem.copy(data=sx)
    out.name = "wind_exposure_sx"
    out.attrs = dict(
        SX_ATTRS, wind_from_deg=from_deg, dmax_m=dmax_m, sector_deg=sector_deg, step_deg=step_deg
    )
    return out


def wind_loaded_depth(
    depth: xr.DataArray,
    sx: xr.DataArray,
    sizes: CellSizes,
    strength: float,
    max_factor: float | None = None,
    max_depth_m: float | None = None,
) -> xr.DataArray:
    """Mass-conserving wind redistribution of a vertical depth (m), see kernels.wind."""
    hw = kw.redistribute_depth(
        np.asarray(depth.values, np.float64),
        np.asarray(sx.values),
        strength,
        max_factor=max_factor,
        max_depth_m=max_depth_m,
        cell_area_m2=sizes.area_m2,
    )
    out = depth.copy(data=hw.astype(np.float32))
    out.attrs = dict(depth.attrs, comment=f"wind-loaded (strength {strength})")
    return out


def snow_volume_m3(depth: npt.NDArray[np.floating], sizes: CellSizes) -> float:
    """Snow volume (m³) of a vertical depth field over its valid cells."""
    area = sizes.area_m2.reshape(-1, 1)
    return float(np.nansum(np.asarray(depth, np.float64) * area))
