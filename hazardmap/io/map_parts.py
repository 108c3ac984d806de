"""What a run's PNG pictures are drawn from (:mod:`hazardmap.io.pictures`), part by part.

The maps are drawn from every k-th cell of the grid (:func:`png_step`: at most
:data:`PNG_MAX_PIXELS` a side): the elevation (for their hillshade), each scenario's
hazard classes and τ/τ*. An in-memory run decimates its Dataset here; a streamed run
(:mod:`hazardmap.stream_run`) gathers the same cells strip by strip and hands them in
(session 15), so both draw the same pictures.
"""

from __future__ import annotations

import queue
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields import terrain as ft
from hazardmap.fields.grid import cell_sizes, grid_crs
from hazardmap.io.map_info import map_info
from hazardmap.io.pictures import Comparison, MapBase, Part, PictureWorker, ScenarioMaps

#: Largest side (pixels) of the maps drawn in PNGs; bigger grids are decimated.
PNG_MAX_PIXELS = 2048

#: The layers the maps are drawn from.
MAP_LAYERS = ("elevation", "hazard_class", "stress_ratio")


def png_step(shape: tuple[int, int]) -> int:
    """The maps' decimation: every k-th cell so that they stay under
    :data:`PNG_MAX_PIXELS` a side (1: every cell)."""
    return max(1, int(np.ceil(max(shape) / PNG_MAX_PIXELS)))


def decimated_map_layers(small: xr.Dataset) -> xr.Dataset:
    """``small`` (the :data:`MAP_LAYERS` of every k-th cell) with the transform of its own
    cells (the maps' hillshade and extent use it)."""
    result: xr.Dataset = small.rio.write_transform(small.rio.transform(recalc=True))
    return result


def _decimated(ds: xr.Dataset) -> xr.Dataset:
    """The :data:`MAP_LAYERS` of every k-th cell (nearest, :func:`png_step`)."""
    step = png_step((ds.sizes["y"], ds.sizes["x"]))
    if step == 1:
        return ds
    every = slice(None, None, step)
    return decimated_map_layers(ds[[n for n in MAP_LAYERS if n in ds]].isel(y=every, x=every))


def picture_parts(
    ds: xr.Dataset,
    stage: Path,
    stats: dict[str, dict[str, Any]],
    small: xr.Dataset | None = None,
) -> Iterator[Part]:
    """What the run's pictures are drawn from, part by part (:mod:`hazardmap.io.pictures`):
    the maps decimated to :data:`PNG_MAX_PIXELS` and their hillshade, then each scenario's
    classes, τ/τ* and map information, then the summary's ``stats`` for the comparisons.

    ``small``: the decimated map layers if already gathered (a streamed run, session 15:
    its ``ds`` gives the grid, coordinates and attributes; its layers are not read)."""
    small = _decimated(ds) if small is None else small
    yield map_base(ds, stage, small)
    for scen in (str(s) for s in ds["scenario"].values):
        yield scenario_maps(ds, small, scen)
    yield comparison(ds, stats)


def map_base(ds: xr.Dataset, stage: Path, small: xr.Dataset) -> MapBase:
    """The first part: the maps' hillshade (of ``small``'s elevation), extent and scale."""
    shade = np.asarray(ft.hillshade(small["elevation"].load(), cell_sizes(small)))
    b = ds.rio.bounds()
    width_m = float(cell_sizes(ds).dx_m.mean() * ds.sizes["x"])
    geographic = bool(grid_crs(ds).is_geographic)
    return MapBase(stage, shade, (b[0], b[2], b[1], b[3]), width_m, geographic)


def scenario_maps(ds: xr.Dataset, small: xr.Dataset, scenario: str) -> ScenarioMaps:
    """A scenario's part: its classes and τ/τ* on the maps' grid, its map information."""
    classes = np.asarray(small["hazard_class"].sel(scenario=scenario).values)
    ratio = None
    if "stress_ratio" in small:
        ratio = np.asarray(small["stress_ratio"].sel(scenario=scenario).values)
    return ScenarioMaps(scenario, classes, ratio, map_info(ds, scenario))


def comparison(ds: xr.Dataset, stats: dict[str, dict[str, Any]]) -> Comparison:
    """The last part: the summary's ``stats``, the mean depths and a series' times."""
    depths = [float(v) for v in ds["depth_mean_m"].values] if "depth_mean_m" in ds else None
    times = np.asarray(ds["time"].values) if "time" in ds.coords else None
    return Comparison(stats, depths, times)


@dataclass
class MapStrips:
    """The PNG maps' layers of a streamed run (:mod:`hazardmap.stream_run`, session 15):
    every k-th cell (:func:`png_step`) of each scenario's classes and τ/τ*, taken from the
    strips as they pass; the same cells an in-memory run's maps are drawn from."""

    step: int
    layers: dict[str, npt.NDArray[Any]]  #: hazard_class, stress_ratio: (scenario, rows, columns)

    @classmethod
    def of(cls, shape: tuple[int, int], scenarios: int) -> MapStrips:
        step = png_step(shape)
        small = (scenarios, -(-shape[0] // step), -(-shape[1] // step))
        layers = {"hazard_class": np.empty(small, np.uint8)}
        layers["stress_ratio"] = np.empty(small, np.float32)
        return cls(step, layers)

    def take(self, name: str, index: int, strip: npt.NDArray[Any], r0: int) -> None:
        """The cells of ``strip`` (rows from ``r0``) on the maps' grid."""
        first = -r0 % self.step  # the strip's first row on the maps' grid
        rows = strip[first :: self.step, :: self.step]
        at = (r0 + first) // self.step
        self.layers[name][index, at : at + len(rows)] = rows

    def dataset(self, ds: xr.Dataset, z: npt.NDArray[np.float32]) -> xr.Dataset:
        """The maps' layers as :func:`picture_parts` takes them, on the coordinates and CRS
        of the run's grid ``ds`` (DEM ``z``). Its arrays are this object's own, not copies
        (rioxarray copies what it georeferences: the grid is georeferenced first), so it
        can be made before the strips fill them."""
        every = slice(None, None, self.step)
        coords = {c: ds[c].values[every] for c in ("y", "x")} | {"scenario": ds["scenario"].values}
        grid = decimated_map_layers(xr.Dataset(coords=coords).rio.write_crs(grid_crs(ds)))
        layers = {"elevation": (("y", "x"), z[every, every])}
        return grid.assign(
            layers | {n: (("scenario", "y", "x"), v) for n, v in self.layers.items()}
        )


class PictureFeed:
    """A streamed run's picture parts, handed to the picture worker as each is ready
    (session 15): the map base when the run starts, a scenario's maps once its classes are
    done, the comparisons once the summary is; the worker draws while the run goes on.
    ``small``: the maps' layers (:meth:`MapStrips.dataset`), filled as the run goes."""

    def __init__(
        self, worker: PictureWorker, ds: xr.Dataset, stage: Path, small: xr.Dataset
    ) -> None:
        self.ds, self.small, self.worker = ds, small, worker
        self.parts: queue.SimpleQueue[Part | None] = queue.SimpleQueue()
        self.parts.put(map_base(ds, stage, small))  # made before the sender waits on us
        self.closed = False
        worker.draw(iter(self.parts.get, None))

    def scenario(self, name: str) -> None:
        """Scenario ``name``'s maps: its classes and τ/τ* are in ``small``."""
        self.parts.put(scenario_maps(self.ds, self.small, name))

    def finish(self, ds: xr.Dataset, stats: dict[str, dict[str, Any]]) -> None:
        """The comparisons (``ds`` with the mean depths, the summary's ``stats``); the end."""
        self.parts.put(comparison(ds, stats))
        self.close()

    def wait(self) -> float:
        """Wait for the worker (after :meth:`finish`); the seconds it drew for."""
        return self.worker.wait()

    def close(self) -> None:
        """No more parts (also after a failure: the worker's sender then stops waiting)."""
        if not self.closed:
            self.closed = True
            self.parts.put(None)
