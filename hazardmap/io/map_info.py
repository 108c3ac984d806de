"""What a map says about itself (issue 13: without matplotlib, so that a run can gather
its pictures' inputs in the main process and draw them in another): the scenario's
parameters, the CRS name and the data attribution, for subtitles, footers and PNG metadata.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import xarray as xr


@dataclass(frozen=True)
class MapInfo:
    """What a map says about itself: the scenario's parameters, the CRS, the attribution."""

    depth: str = ""  #: depth or depth source, e.g. "uniform 0.40 m"
    density_kg_m3: float | None = None  #: slab density ρ
    tau_star_pa: float | None = None  #: critical shear stress τ* (mean if a raster)
    wind_from_deg: float | None = None  #: wind direction (from); None: no wind
    crs_name: str = ""  #: e.g. "WGS 84 / UTM zone 32N"
    attribution: str = ""  #: data attribution (CC BY 4.0 requires it on the map)
    geographic: bool = False  #: the grid is in degrees (longitude, latitude)

    def subtitle(self) -> str:
        """The scenario's parameters on one line ("" when none is known)."""
        parts = [f"depth {self.depth}"] if self.depth else []
        if self.density_kg_m3 is not None:
            parts.append(f"ρ = {self.density_kg_m3:g} kg/m³")
        if self.tau_star_pa is not None:
            parts.append(f"τ* = {self.tau_star_pa:g} Pa")
        if self.wind_from_deg is not None:
            parts.append(f"wind from {self.wind_from_deg:g}°")
        elif parts:
            parts.append("no wind")
        return " · ".join(parts)

    def footer(self) -> str:
        """CRS and attribution on one line ("" when neither is known)."""
        parts = [f"CRS: {self.crs_name}"] if self.crs_name else []
        if self.attribution:
            parts.append(self.attribution)
        return " · ".join(parts)

    def png_metadata(self, title: str) -> dict[str, str]:
        """PNG text chunks: Title, Description, Source, Copyright, Software."""
        from hazardmap.version import __version__

        description = "; ".join(t for t in (self.subtitle(), self.footer()) if t)
        meta = {"Title": title, "Software": f"hazardmap {__version__}"}
        if description:
            meta["Description"] = description
        if self.attribution:
            meta["Source"] = self.attribution
            meta["Copyright"] = self.attribution
        return meta


def _coord(ds: xr.Dataset, name: str, scenario: str) -> float | None:
    if name not in ds.coords and name not in ds:
        return None
    value = float(ds[name].sel(scenario=scenario).values)
    return value if math.isfinite(value) else None


def _crs_name(wkt: str) -> str:
    from pyproj import CRS

    return str(CRS.from_wkt(wkt).name)


def map_info(ds: xr.Dataset, scenario: str) -> MapInfo:
    """The :class:`MapInfo` of a scenario of a run's dataset.

    Reads the scenario's auxiliary coordinates (``depth_source``, ``density_kg_m3``,
    ``tau_star_pa``, ``wind_from_deg``), the ``data_attribution`` attribute and the CRS
    (rioxarray); what is missing stays empty.
    """
    depth = ""
    if "depth_source" in ds.coords or "depth_source" in ds:
        depth = str(ds["depth_source"].sel(scenario=scenario).values)
    crs = ds.rio.crs
    return MapInfo(
        depth=depth,
        density_kg_m3=_coord(ds, "density_kg_m3", scenario),
        tau_star_pa=_coord(ds, "tau_star_pa", scenario),
        wind_from_deg=_coord(ds, "wind_from_deg", scenario),
        crs_name=_crs_name(crs.to_wkt()) if crs is not None else "",
        attribution=str(ds.attrs.get("data_attribution", "")),
        geographic=bool(crs is not None and crs.is_geographic),
    )
