"""hazardmap: physics-based slab-avalanche triggering hazard layers.

Pipeline: DEM → Horn slope → eq. 13 weak-layer shear stress → comparison with the critical
stress τ* of the weak-layer fluid–solid transition model (Louchet) → remote-trigger
connectivity → NetCDF / GeoTIFF layers for GIS.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hazardmap")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0+unknown"

__all__ = ["__version__"]
