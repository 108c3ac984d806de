"""Season products of a snow-depth time series: onset, duration and peak of the hazard.

A time series is mapped step after step (the terrain once); :class:`SeasonProducts` keeps
three small grids up to date from each step's ``hazard_class`` and ``stress_ratio``, so
memory is one step plus these grids, whatever the number of steps. It accepts a whole grid
or one block of it at a time (chunked runs).

- ``first_triggerable``: time of the first step at which the cell is triggerable
  (``NaT``, written as the NetCDF fill value, where it never is);
- ``triggerable_steps``: number of steps at which it is triggerable;
- ``triggerable_duration``: hours it is triggerable, each step standing for the interval
  until the next step (the last step for the interval before it);
- ``max_stress_ratio``: the largest τ/τ* over the season.

Their metadata (units, long names, GeoTIFF set, QGIS style) is in the layer catalogue
(:mod:`hazardmap.fields.layers`, group ``season``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.layers import cf_attrs, geotiff_standard
from hazardmap.kernels.classification import HazardClass

Window = tuple[slice, slice]

#: ``triggerable_steps`` of nodata cells.
STEPS_NODATA = int(np.iinfo(np.uint16).max)


def step_hours(times: npt.NDArray[np.datetime64]) -> npt.NDArray[np.float64]:
    """Hours each step stands for: the interval to the next step (the last: to the previous).

    One step alone stands for 24 h (a daily map)."""
    t = np.asarray(times, dtype="datetime64[s]").astype(np.int64)
    if t.size < 2:
        return np.full(t.size, 24.0)
    gaps = np.diff(t) / 3600.0
    return np.append(gaps, gaps[-1]).astype(np.float64)


class SeasonProducts:
    """Onset, duration and peak grids, updated one step (and one block) at a time."""

    def __init__(self, shape: tuple[int, int], times: npt.NDArray[np.datetime64]) -> None:
        self.times = np.asarray(times, dtype="datetime64[ns]")
        self.hours = step_hours(self.times)
        self.first = np.full(shape, -1, dtype=np.int32)  # step index, -1: never
        self.steps = np.zeros(shape, dtype=np.uint16)
        self.duration = np.zeros(shape, dtype=np.float32)
        self.peak = np.full(shape, np.nan, dtype=np.float32)

    def add(
        self,
        step: int,
        hazard_class: npt.NDArray[np.uint8],
        stress_ratio: npt.NDArray[np.floating],
        window: Window | None = None,
    ) -> None:
        """Take in step ``step``'s layers over ``window`` (default: the whole grid)."""
        win = window or (slice(None), slice(None))
        trig = np.asarray(hazard_class) == HazardClass.TRIGGERABLE
        first = self.first[win]
        first[trig & (first < 0)] = step
        self.steps[win] += trig.astype(np.uint16)
        self.duration[win] += np.where(trig, np.float32(self.hours[step]), np.float32(0))
        ratio = np.asarray(stress_ratio, dtype=np.float32)
        peak = self.peak[win]
        with np.errstate(invalid="ignore"):
            np.fmax(peak, ratio, out=peak)

    def dataset(self, like: xr.DataArray, valid: npt.NDArray[np.bool_]) -> xr.Dataset:
        """The season layers on ``like``'s (y, x) grid; nodata outside ``valid`` cells."""
        onset = np.full(self.first.shape, np.datetime64("NaT"), dtype="datetime64[ns]")
        seen = self.first >= 0
        onset[seen] = self.times[self.first[seen]]
        steps = np.where(valid, self.steps, np.uint16(STEPS_NODATA))
        layers: dict[str, npt.NDArray[Any]] = {
            "first_triggerable": onset,
            "triggerable_steps": steps.astype(np.uint16),
            "triggerable_duration": np.where(valid, self.duration, np.float32(np.nan)),
            "max_stress_ratio": np.where(valid, self.peak, np.float32(np.nan)),
        }
        ds = xr.Dataset(coords={"y": like["y"], "x": like["x"]})
        for name, values in layers.items():
            ds[name] = (("y", "x"), values, cf_attrs(name))
        return ds


def season_geotiff_layers(ds: xr.Dataset) -> dict[str, xr.DataArray]:
    """The season layers of a result as float GeoTIFF layers (NaN: nodata or never), those
    of the catalogue's GeoTIFF set (``geotiff_standard("season")``), with its attributes.

    ``first_triggerable`` becomes ``first_triggerable_day``: days from the series' first
    step (GeoTIFF has no time type); ``triggerable_steps`` a float with NaN for nodata.
    """
    out: dict[str, xr.DataArray] = {}
    origin = ""
    if "first_triggerable" in ds and "time" in ds.coords:
        start = np.asarray(ds["time"].values).min()
        days = (ds["first_triggerable"] - start) / np.timedelta64(1, "D")
        out["first_triggerable_day"] = days.astype(np.float32)
        origin = str(start)[:19]
    if "triggerable_steps" in ds:
        steps = ds["triggerable_steps"]
        out["triggerable_steps"] = steps.where(steps != STEPS_NODATA).astype(np.float32)
    for name in ("triggerable_duration", "max_stress_ratio"):
        if name in ds:
            out[name] = ds[name].astype(np.float32)
    wanted = geotiff_standard("season")
    for name, da in out.items():
        da.name = name
        da.attrs = cf_attrs(name)
    if origin:  # the first step's time, which the days count from
        attrs = out["first_triggerable_day"].attrs
        attrs["long_name"] = f"{attrs['long_name']} ({origin})"
    return {n: da for n, da in out.items() if n in wanted}
