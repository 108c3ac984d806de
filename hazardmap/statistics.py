"""Scenario statistics: class areas, triggerable area by aspect and elevation, comparison.csv.

Works on the hazard Dataset (from :func:`hazardmap.pipeline.map_hazard` or read back from
``hazard.nc``), so ``hazardmap run`` and ``hazardmap compare`` share one implementation.
Sums are taken block by block, so a chunked (dask) result is never loaded whole. The change
layers themselves are computed in :mod:`hazardmap.fields.change`.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.grid import CellSizes, cell_sizes, grid_crs
from hazardmap.fields.layers import layer
from hazardmap.kernels.classification import CHANGE_MEANINGS, FLAG_MEANINGS, HazardClass
from hazardmap.kernels.fused import compilable
from hazardmap.kernels.fused_nb import trigger_bins
from hazardmap.version import __version__
from hazardmap.workflow import Workflow, resolved_workflow, scenario_parameters

OCTANTS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
ELEVATION_BAND_M = 100.0


def _uniform(area: npt.NDArray[np.float64]) -> float | None:
    """The one value of ``area`` if every cell has it, else None (a :func:`strip_area`
    view: its rows' values only)."""
    flat = area[:, 0] if area.ndim == 2 and area.shape[1] and area.strides[1] == 0 else area
    flat = flat.ravel()
    return float(flat[0]) if flat.size and bool(np.all(flat == flat[0])) else None


def _exact_multiples(w: float, n: int) -> bool:
    """Whether k·w is a float64 for every k ≤ n (w = p·2^e with p odd and p·n < 2⁵³)."""
    if not np.isfinite(w) or w <= 0:
        return False
    p, _ = w.as_integer_ratio()
    while p % 2 == 0:
        p //= 2
    return p * n < 2**53


def class_sums(
    hz: npt.NDArray[np.uint8], area: npt.NDArray[np.float64]
) -> dict[str, dict[str, float]]:
    """Partial sums of one block: cells and area (m²) per hazard class."""
    out: dict[str, dict[str, float]] = {"cells": {}, "area": {}}
    flat_hz = hz.ravel()
    w = _uniform(area)
    if w is not None and _exact_multiples(w, flat_hz.size):  # counts × w: the same sums
        for k, m in FLAG_MEANINGS.items():
            n = np.count_nonzero(flat_hz == k)
            out["cells"][m], out["area"][m] = float(n), float(n * w)
        return out
    cells = np.bincount(flat_hz, minlength=256)
    areas = np.bincount(flat_hz, weights=area.ravel(), minlength=256)
    for k, m in FLAG_MEANINGS.items():
        out["cells"][m] = float(cells[k])
        out["area"][m] = float(areas[k])
    return out


def trigger_sums(
    trig: npt.NDArray[np.bool_],
    aspect: npt.NDArray[np.floating[Any]],
    elev: npt.NDArray[np.floating[Any]],
    area: npt.NDArray[np.float64],
) -> dict[str, dict[str, float]]:
    """Partial sums of one block: triggerable area (m²) per aspect octant and 100 m band
    (``trig``: the triggerable cells, hazard class 3 = triggerable flag 1).

    One compiled pass (:func:`hazardmap.kernels.fused_nb.trigger_bins`, issue 13 session 9;
    numpy's masks, gathers and bincounts took ~1.8 s of CPU per 8192² scenario): octant
    ⌊((aspect + 22.5) mod 360) / 45⌋ (N = 0 … NW = 7; none where flat or nodata), band
    ⌊elevation / 100 m⌋, in the layers' float type (other types as float64), each bin the
    sum of its cells' areas in row order."""
    aspect, elev = (compilable(np.asarray(x), np.float64) for x in (aspect, elev))
    consts = (
        *(aspect.dtype.type(c) for c in (22.5, 360.0, 45.0)),
        elev.dtype.type(ELEVATION_BAND_M),
    )
    trig = np.asarray(trig, dtype=bool)
    cells = np.broadcast_to(np.asarray(area, dtype=np.float64), trig.shape)
    if trig.ndim != 2:
        trig, aspect, elev, cells = (np.reshape(x, (1, -1)) for x in (trig, aspect, elev, cells))
    octants, bands, first = trigger_bins(trig, aspect, elev, cells, consts)
    out: dict[str, dict[str, float]] = {"aspect": {}, "band": {}}
    out["aspect"] = {o: float(octants[i]) for i, o in enumerate(OCTANTS)}
    for i in np.flatnonzero(bands):
        lo = int((first + i) * ELEVATION_BAND_M)
        out["band"][f"{lo}-{lo + int(ELEVATION_BAND_M)}"] = float(bands[i])
    return out


def _block_sums(
    hz: npt.NDArray[np.uint8],
    aspect: npt.NDArray[np.floating[Any]],
    elev: npt.NDArray[np.floating[Any]],
    area: npt.NDArray[np.float64],
) -> dict[str, dict[str, float]]:
    """Partial sums of one block: cells and area per class, triggerable area per octant/band."""
    out = class_sums(hz, area)
    out.update(trigger_sums(hz == HazardClass.TRIGGERABLE, aspect, elev, area))
    return out


def add_sums(total: dict[str, dict[str, float]], part: dict[str, dict[str, float]]) -> None:
    for group, values in part.items():
        g = total.setdefault(group, {})
        for k, v in values.items():
            g[k] = g.get(k, 0.0) + v


#: Rows per strip when statistics are summed over an in-memory grid (the streamed run's
#: strips, :data:`hazardmap.stream_run.STREAM_ROWS`: the same partial sums).
STRIP_ROWS = 512


def _blocks(da: xr.DataArray) -> list[tuple[slice, slice]]:
    """(row, column) slices of a DataArray's dask blocks, or full-width strips of
    :data:`STRIP_ROWS` rows in memory (bounded float64 temporaries: a whole-grid pass cost
    38 B/cell at the run's peak)."""
    chunks = da.chunks
    if chunks is None:
        n = int(da.shape[-2])
        return [(slice(r, min(r + STRIP_ROWS, n)), slice(None)) for r in range(0, n, STRIP_ROWS)]
    rows = np.cumsum((0, *chunks[-2]))
    cols = np.cumsum((0, *chunks[-1]))
    return [
        (slice(int(rows[i]), int(rows[i + 1])), slice(int(cols[j]), int(cols[j + 1])))
        for i in range(len(rows) - 1)
        for j in range(len(cols) - 1)
    ]


def scenario_statistics(ds: xr.Dataset, name: str, sizes: CellSizes) -> dict[str, Any]:
    """Areas of one scenario: per class (m², %), triggerable by aspect octant and 100 m band.

    Summed block by block, so a chunked (dask) result is never loaded whole.
    """
    hz_da = ds["hazard_class"].sel(scenario=name)
    total: dict[str, dict[str, float]] = {}
    for rs, cs in _blocks(hz_da):
        area = strip_area(sizes, rs, hz_da[rs, cs].shape)
        add_sums(
            total,
            _block_sums(
                np.asarray(hz_da[rs, cs].values),
                np.asarray(ds["aspect"][rs, cs].values),
                np.asarray(ds["elevation"][rs, cs].values),
                area,
            ),
        )
    stats = finish_statistics(total)
    return {**stats, **_extent_share(ds, name, sizes, stats["valid_area_m2"])}  # issue 15


def strip_area(sizes: CellSizes, rs: slice, shape: tuple[int, ...]) -> npt.NDArray[np.float64]:
    """Cell areas (m², float64) of the rows ``rs`` of a block of ``shape``: a read-only
    view of the rows' areas (a float64 copy per block faulted in ~0.5 GB of fresh pages per
    8192² scenario; session 6)."""
    rows = np.asarray(sizes.area_m2[rs], dtype=np.float64).reshape(-1, 1)
    return np.broadcast_to(rows, shape)


def finish_statistics(total: dict[str, dict[str, float]]) -> dict[str, Any]:
    """A scenario's statistics from its summed partial sums (:func:`class_sums`,
    :func:`trigger_sums`, added up by :func:`add_sums` block after block)."""
    classes = {m: total["area"].get(m, 0.0) for m in FLAG_MEANINGS.values()}
    valid_area = sum(classes.values())
    bands = dict(sorted(total.get("band", {}).items(), key=lambda kv: int(kv[0].split("-")[0])))
    return {
        "valid_area_m2": valid_area,
        "cells": {m: int(total["cells"].get(m, 0)) for m in FLAG_MEANINGS.values()},
        "area_m2": classes,
        "area_percent": {
            k: 100.0 * v / valid_area if valid_area else 0.0 for k, v in classes.items()
        },
        "triggerable_area_by_aspect_m2": {o: total["aspect"].get(o, 0.0) for o in OCTANTS},
        "triggerable_area_by_elevation_m2": bands,
    }


def _extent_share(
    ds: xr.Dataset, name: str, sizes: CellSizes, valid_area: float
) -> dict[str, float]:
    """issue 15: area (m²) and share (% of the valid area) inside the weak-layer extent."""
    if "weak_layer_extent" not in ds:
        return {}
    ext = ds["weak_layer_extent"].sel(scenario=name)
    area = 0.0
    for rs, cs in _blocks(ext):
        inside = np.asarray(ext[rs, cs].values) == 1
        area += float((inside * sizes.area_m2[rs].reshape(-1, 1)).sum())
    pct = 100.0 * area / valid_area if valid_area else 0.0
    return {"weak_layer_extent_area_m2": area, "weak_layer_extent_percent": pct}


def all_statistics(ds: xr.Dataset) -> dict[str, dict[str, Any]]:
    """:func:`scenario_statistics` of every scenario in a hazard Dataset."""
    sizes = cell_sizes(ds)
    return {str(n): scenario_statistics(ds, str(n), sizes) for n in ds["scenario"].values}


def change_counts(change: xr.DataArray) -> dict[str, int]:
    """Cells per change class (summed block by block)."""
    counts = zero_change_counts()
    for rs, cs in _blocks(change):
        add_change_counts(counts, np.asarray(change[rs, cs].values))
    return counts


def zero_change_counts() -> dict[str, int]:
    """Cells per change class, none counted yet (change meaning → 0, in class order)."""
    return dict.fromkeys(CHANGE_MEANINGS.values(), 0)


def add_change_counts(counts: dict[str, int], block: npt.NDArray[np.uint8]) -> None:
    """Add the cells per change class of ``block`` (a part of a change layer) to ``counts``
    (change meaning → cells; a streamed run sums its strips with it)."""
    for k, m in CHANGE_MEANINGS.items():
        counts[m] += int(np.count_nonzero(block == k))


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
            if "weak_layer_extent_area_m2" in s:  # issue 15
                area, pct = s["weak_layer_extent_area_m2"], s["weak_layer_extent_percent"]
                w.writerow([name, "weak_layer_extent", "weak_layer", f"{area:.2f}", f"{pct:.4f}"])


# --- issue 16: exposure classes (runout of the triggerable zones, traps) ---
#: ``exposure_class`` values → names, from the layer catalogue (0 not reached … 3 release).
EXPOSURE_MEANINGS = layer("exposure_class").meanings()
#: Exposure transitions between two scenarios: name → (cells of base, cells of other).
EXPOSURE_TRANSITIONS = {
    "newly_exposed": ((0,), (1, 2, 3)),
    "no_longer_exposed": ((1, 2, 3), (0,)),
    "newly_trap": ((0, 1, 3), (2,)),
    "no_longer_trap": ((2,), (0, 1, 3)),
}


def exposure_statistics(ds: xr.Dataset, name: str, sizes: CellSizes) -> dict[str, float]:
    """Area (m²) per ``exposure_class`` of one scenario, summed block by block (lazy-safe)."""
    ex = ds["exposure_class"].sel(scenario=name)
    out = dict.fromkeys(EXPOSURE_MEANINGS.values(), 0.0)
    for rs, cs in _blocks(ex):
        block = np.asarray(ex[rs, cs].values)
        sums = np.bincount(
            block.ravel(),
            weights=np.broadcast_to(sizes.area_m2[rs].reshape(-1, 1), block.shape).ravel(),
            minlength=256,
        )
        for k, m in EXPOSURE_MEANINGS.items():
            out[m] += float(sums[k])
    return out


def exposure_change(ds: xr.Dataset, base: str, other: str, sizes: CellSizes) -> dict[str, Any]:
    """Exposure of two scenarios: area per class in each and its change (other − base), and
    the areas (m²) of the transitions :data:`EXPOSURE_TRANSITIONS` (nodata cells ignored)."""
    a_stats = exposure_statistics(ds, base, sizes)
    b_stats = exposure_statistics(ds, other, sizes)
    a_ex, b_ex = ds["exposure_class"].sel(scenario=base), ds["exposure_class"].sel(scenario=other)
    moves = dict.fromkeys(EXPOSURE_TRANSITIONS, 0.0)
    for rs, cs in _blocks(a_ex):
        a, b = np.asarray(a_ex[rs, cs].values), np.asarray(b_ex[rs, cs].values)
        area = np.broadcast_to(sizes.area_m2[rs].reshape(-1, 1), a.shape)
        for key, (src, dst) in EXPOSURE_TRANSITIONS.items():
            moves[key] += float(area[np.isin(a, src) & np.isin(b, dst)].sum())
    return {
        "area_m2": {base: a_stats, other: b_stats},
        "change_m2": {k: b_stats[k] - a_stats[k] for k in EXPOSURE_MEANINGS.values()},
        "transitions_m2": moves,
    }


def write_exposure_rows(
    exposure: dict[str, dict[str, float]], valid_m2: dict[str, float], path: Path
) -> None:
    """Append rows of group ``exposure_class`` to comparison.csv: per scenario and class the
    area (m²) and its percentage of the scenario's valid area (``valid_m2``)."""
    with path.open("a", newline="") as fh:
        w = csv.writer(fh)
        for name, areas in exposure.items():
            valid = valid_m2.get(name) or 0.0
            for key, value in areas.items():
                pct = 100.0 * value / valid if valid else 0.0
                w.writerow([name, "exposure_class", key, f"{value:.2f}", f"{pct:.4f}"])


def write_exposure_change_rows(change: dict[str, Any], pair: str, path: Path) -> None:
    """Append the change rows of one pair to comparison.csv: group ``exposure_change``
    (other − base per class) and ``exposure_transition`` (areas that changed class), with the
    pair name (``<base>_vs_<other>``) as the scenario; the percent column is empty."""
    with path.open("a", newline="") as fh:
        w = csv.writer(fh)
        for key, value in change["change_m2"].items():
            w.writerow([pair, "exposure_change", key, f"{value:.2f}", ""])
        for key, value in change["transitions_m2"].items():
            w.writerow([pair, "exposure_transition", key, f"{value:.2f}", ""])


# --- issue 13: summary.json and the tables of a run (in memory, chunked or streamed) ---
def summary_dict(
    ds: xr.Dataset,
    wf: Workflow | None,
    seconds: float,
    stats: dict[str, dict[str, Any]],
    depth_means: dict[str, float],
    valid_cells: int,
    changes: dict[str, dict[str, int]] | None = None,
) -> dict[str, Any]:
    """summary.json content from a run's statistics (:func:`summarise`, or summed strip by
    strip by a streamed run): ``ds`` gives the grid, attributes and layers present;
    ``changes``: the cells per change class of each compared pair, if already counted
    (a streamed run's ``ds`` holds no values), else counted from ``ds``."""
    sizes = cell_sizes(ds)
    by_name = {s.name: s for s in wf.scenarios} if wf else {}
    scenarios: dict[str, Any] = {}
    for name, st in stats.items():
        mean = depth_means[name]
        scenarios[name] = {
            "parameters": scenario_parameters(by_name[name]) if name in by_name else {},
            "depth_mean_m": mean if np.isfinite(mean) else None,
            **st,
        }
        if "exposure_class" in ds:  # issue 16
            scenarios[name]["exposure_area_m2"] = exposure_statistics(ds, name, sizes)
    summary: dict[str, Any] = {
        "hazardmap_version": __version__,
        "workflow": resolved_workflow(wf) if wf else None,
        "dem": {
            "crs": grid_crs(ds).to_string(),
            "shape": [int(ds.sizes["y"]), int(ds.sizes["x"])],
            "valid_cells": valid_cells,
            "cell_size_m": [float(sizes.dx_m.mean()), float(sizes.dy_m.mean())],
        },
        "sigma_star": ds.attrs.get("sigma_star"),
        "scenarios": scenarios,
        "attribution": ds.attrs.get("data_attribution"),
        "seconds": round(seconds, 3),
    }
    if changes is not None:
        summary["changes"] = changes
    elif "change" in ds:
        summary["changes"] = {
            str(p): change_counts(ds["change"].sel(pair=p)) for p in ds["pair"].values
        }
    return summary


def write_tables(summary: dict[str, Any], stage: Path, n_scenarios: int) -> None:
    """comparison.csv of a run's ``summary`` (with ≥ 2 scenarios)."""
    if n_scenarios >= 2:
        write_comparison_csv(summary["scenarios"], stage / "comparison.csv")
        exposure = {
            n: s["exposure_area_m2"]
            for n, s in summary["scenarios"].items()
            if "exposure_area_m2" in s
        }
        valid = {n: s.get("valid_area_m2") or 0.0 for n, s in summary["scenarios"].items()}
        write_exposure_rows(exposure, valid, stage / "comparison.csv")  # issue 16
