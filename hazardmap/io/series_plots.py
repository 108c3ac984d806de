"""The time-series plot of a series run (issue 17): area per hazard class against time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hazardmap.fields.layers import CLASS_COLOURS, HAZARD_CLASS_LABELS
from hazardmap.io.quicklook import save_png
from hazardmap.kernels.classification import FLAG_MEANINGS, HazardClass

#: Classes drawn (the summary's ``area_m2`` keys), stacked from the most dangerous down.
SERIES_CLASSES = (HazardClass.TRIGGERABLE, HazardClass.REMOTE_TRIGGER, HazardClass.STABLE)


def _rgb(k: int) -> tuple[float, float, float]:
    c = CLASS_COLOURS[k]
    return (c[0] / 255, c[1] / 255, c[2] / 255)


def class_areas_ha(
    stats: dict[str, dict[str, Any]], names: list[str]
) -> dict[HazardClass, npt.NDArray[np.float64]]:
    """Area (ha) per drawn class and step, from the summary's per-scenario ``area_m2``."""
    out: dict[HazardClass, npt.NDArray[np.float64]] = {}
    for k in SERIES_CLASSES:
        key = FLAG_MEANINGS[k]
        out[k] = np.array([stats[n]["area_m2"][key] / 1e4 for n in names], dtype=np.float64)
    return out


def series_area_plot(
    times: npt.NDArray[np.datetime64],
    stats: dict[str, dict[str, Any]],
    names: list[str],
    path: Path,
) -> None:
    """Stacked area (ha) of the triggerable, remote-trigger and whumpf-only classes in time."""
    areas = class_areas_ha(stats, names)
    t = pd.DatetimeIndex(times).to_pydatetime()
    fig = Figure(figsize=(8.0, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.stackplot(
        t,
        *[areas[k] for k in SERIES_CLASSES],
        labels=[HAZARD_CLASS_LABELS[k] for k in SERIES_CLASSES],
        colors=[_rgb(k) for k in SERIES_CLASSES],
        alpha=0.85,
    )
    ax.set_xlabel("time")
    ax.set_ylabel("area (ha)")
    ax.set_title("Area per hazard class through the series")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.autofmt_xdate()
    save_png(fig, path)
