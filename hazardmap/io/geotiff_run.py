"""What the GeoTIFFs of one run share, found once per run instead of once per layer (issue 13).

- :class:`RunGrid`: the CRS (as WKT) and the transform of every layer of a run. rioxarray
  builds the transform anew on each call and pyproj the WKT (~7 ms a layer, ~100 layers in
  the demo), though every layer of a run lies on the same grid.
- :func:`layer_statistics`: the ``STATISTICS_*`` tags of a run's float layers, computed
  one after another before the files are encoded. numpy's ``dot`` (in
  :mod:`hazardmap.io.band_stats`) runs in OpenBLAS's threads, which spin for a while after
  each call: interleaved with the encoding, one core spun through the whole GeoTIFF write
  (~2 s of CPU in the demo); in one burst it spins once. The same calls, the same bits.
- :class:`SameLayers`: a scenario layer whose values and attributes equal those of a layer
  of the same name already written in this run (``critical_stress`` and ``critical_depth``
  do not depend on the depth; ``wind_exposure_sx`` not on the scenario) is not encoded
  again: the first file and its sidecars (``.tif.aux.xml``, ``.qml``) are copied byte for
  byte. The writer is deterministic, so the copy is the file it would have written.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr
from affine import Affine

from hazardmap.fields.backend import is_lazy
from hazardmap.fields.grid import grid_crs
from hazardmap.io.band_stats import band_statistics
from hazardmap.io.styles import is_categorical


@dataclass(frozen=True)
class RunGrid:
    """The CRS (WKT) and transform shared by every layer of a run."""

    crs_wkt: str
    transform: Affine


def run_grid(obj: xr.Dataset | xr.DataArray) -> RunGrid:
    """The :class:`RunGrid` of a run's Dataset (or of one of its layers)."""
    return RunGrid(grid_crs(obj).to_wkt(), obj.rio.transform())


def layer_statistics(da: xr.DataArray) -> dict[str, str]:
    """The ``STATISTICS_*`` tags :func:`~hazardmap.io.geotiff.write_geotiff` gives an
    in-memory float layer (none for a categorical or lazy one: those are written without,
    or summed block by block by the writer)."""
    if is_categorical(da) or is_lazy(da):
        return {}
    return band_statistics(np.asarray(np.asarray(da.values), np.float32))


def sidecars(path: Path) -> list[Path]:
    """The files written with a GeoTIFF: itself, its PAM ``.aux.xml`` and QGIS ``.qml``."""
    return [path, Path(f"{path}.aux.xml"), path.with_suffix(".qml")]


def copy_geotiff(src: Path, dst: Path) -> None:
    """Copy a written GeoTIFF and whichever of its sidecars exist, byte for byte."""
    for a, b in zip(sidecars(src), sidecars(dst), strict=True):
        if a.is_file():
            shutil.copyfile(a, b)


def same_attrs(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal attribute dicts (array values, e.g. CF ``flag_values``, compared as arrays)."""
    if a.keys() != b.keys():
        return False
    return all(np.array_equal(np.asarray(a[k]), np.asarray(b[k])) for k in a)


@dataclass
class SameLayers:
    """The in-memory layers written so far in a run, by name: their values, attributes
    and file (a lazy layer is never remembered: its values are not at hand)."""

    written: dict[str, tuple[npt.NDArray[Any], dict[str, Any], Path]] = field(default_factory=dict)

    def earlier(self, da: xr.DataArray) -> Path | None:
        """The file of an equal layer of the same name written before, or None."""
        seen = self.written.get(str(da.name))
        if seen is None or is_lazy(da):
            return None
        values, attrs, path = seen
        now = np.asarray(da.values)
        if now.dtype != values.dtype or now.shape != values.shape:
            return None
        if not same_attrs(dict(da.attrs), attrs):
            return None
        equal_nan = now.dtype.kind in "fc"
        return path if np.array_equal(now, values, equal_nan=equal_nan) else None

    def remember(self, da: xr.DataArray, path: Path) -> None:
        """Keep ``da`` (in memory) as the layer of its name, written to ``path``."""
        if not is_lazy(da):
            self.written[str(da.name)] = (np.asarray(da.values), dict(da.attrs), path)
