"""Scenario comparison: class areas, triggerable area by aspect and elevation, change layers.

Works on the hazard Dataset (from :func:`hazardmap.pipeline.map_hazard` or read back from
``hazard.nc``), so ``hazardmap run`` and ``hazardmap compare`` share one implementation.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.exceptions import WorkflowError
from hazardmap.fields.grid import CellSizes, cell_sizes
from hazardmap.kernels.classification import (
    CHANGE_MEANINGS,
    FLAG_MEANINGS,
    HazardClass,
    change_class,
)

OCTANTS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
ELEVATION_BAND_M = 100.0

CHANGE_ATTRS = {
    "long_name": "change of triggering state from the base scenario to the other scenario",
    "flag_values": np.array([int(k) for k in CHANGE_MEANINGS], dtype=np.uint8),
    "flag_meanings": " ".join(CHANGE_MEANINGS.values()),
}


def aspect_octant(aspect_deg: npt.NDArray[np.floating]) -> npt.NDArray[np.int8]:
    """Octant index 0..7 (N, NE, … NW) of an aspect (degrees); -1 where flat or nodata."""
    with np.errstate(invalid="ignore"):
        idx = np.floor(((np.asarray(aspect_deg) + 22.5) % 360.0) / 45.0)
    return np.where(np.isfinite(idx), idx, -1).astype(np.int8)


def _areas(mask: npt.NDArray[np.bool_], area: npt.NDArray[np.float64]) -> float:
    return float((mask * area).sum())


def scenario_statistics(ds: xr.Dataset, name: str, sizes: CellSizes) -> dict[str, Any]:
    """Areas of one scenario: per class (m², %), triggerable by aspect octant and 100 m band."""
    area = np.broadcast_to(sizes.area_m2.reshape(-1, 1), (ds.sizes["y"], ds.sizes["x"]))
    hz = np.asarray(ds["hazard_class"].sel(scenario=name).values)
    valid_area = _areas(hz != HazardClass.NODATA, area)
    classes = {m: _areas(hz == k, area) for k, m in FLAG_MEANINGS.items()}
    trig = hz == HazardClass.TRIGGERABLE
    octant = aspect_octant(np.asarray(ds["aspect"].values))
    by_aspect = {o: _areas(trig & (octant == i), area) for i, o in enumerate(OCTANTS)}
    elev = np.asarray(ds["elevation"].values)
    band = np.floor(elev / ELEVATION_BAND_M)
    by_band: dict[str, float] = {}
    for b in np.unique(band[np.isfinite(band) & trig]):
        lo = int(b * ELEVATION_BAND_M)
        by_band[f"{lo}-{lo + int(ELEVATION_BAND_M)}"] = _areas(trig & (band == b), area)
    return {
        "valid_area_m2": valid_area,
        "area_m2": classes,
        "area_percent": {
            k: 100.0 * v / valid_area if valid_area else 0.0 for k, v in classes.items()
        },
        "triggerable_area_by_aspect_m2": by_aspect,
        "triggerable_area_by_elevation_m2": by_band,
    }


def all_statistics(ds: xr.Dataset) -> dict[str, dict[str, Any]]:
    """:func:`scenario_statistics` of every scenario in a hazard Dataset."""
    sizes = cell_sizes(ds)
    return {str(n): scenario_statistics(ds, str(n), sizes) for n in ds["scenario"].values}


def change_layers(ds: xr.Dataset, pairs: Sequence[tuple[str, str]]) -> xr.DataArray:
    """Change layers (pair, y, x) uint8 between scenario pairs (base, other)."""
    names = [str(n) for n in ds["scenario"].values]
    for a, b in pairs:
        for n in (a, b):
            if n not in names:
                raise WorkflowError(f"no scenario {n!r} to compare; scenarios: {', '.join(names)}")
    layers = [
        change_class(
            np.asarray(ds["hazard_class"].sel(scenario=a).values),
            np.asarray(ds["hazard_class"].sel(scenario=b).values),
        )
        for a, b in pairs
    ]
    da = xr.DataArray(
        np.stack(layers),
        dims=("pair", "y", "x"),
        coords={
            "pair": np.array([pair_name(a, b) for a, b in pairs], dtype=object),
            "y": ds["y"],
            "x": ds["x"],
        },
        name="change",
        attrs=dict(CHANGE_ATTRS),
    )
    da["pair"].attrs = {"long_name": "compared scenarios: <base>_vs_<other>"}
    return da


def pair_name(a: str, b: str) -> str:
    """Name of a compared pair, used as coordinate value and file name."""
    return f"{a}_vs_{b}"


def change_counts(change: npt.NDArray[np.uint8]) -> dict[str, int]:
    """Cells per change class."""
    return {m: int((change == k).sum()) for k, m in CHANGE_MEANINGS.items()}


def write_comparison_csv(stats: dict[str, dict[str, Any]], path: Path) -> None:
    """comparison.csv: one row per scenario and quantity (long format, easy to pivot)."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scenario", "group", "key", "area_m2", "percent_of_valid_area"])
        for name, s in stats.items():
            for key, value in s["area_m2"].items():
                w.writerow(
                    [name, "hazard_class", key, f"{value:.2f}", f"{s['area_percent'][key]:.4f}"]
                )
            for group in ("triggerable_area_by_aspect_m2", "triggerable_area_by_elevation_m2"):
                for key, value in s[group].items():
                    pct = 100.0 * value / s["valid_area_m2"] if s["valid_area_m2"] else 0.0
                    w.writerow([name, group.removesuffix("_m2"), key, f"{value:.2f}", f"{pct:.4f}"])


def default_pairs(names: Iterable[str]) -> list[tuple[str, str]]:
    """Every scenario against the first."""
    names = list(names)
    return [(names[0], n) for n in names[1:]]
