"""Comparison plots: areas per scenario and small-multiple class maps.

``comparison_areas.png`` draws grouped bars per scenario, in the scenarios' order, because
scenarios that differ in more than depth (wind, a depth raster, an elevation gradient) have
no order: a line through them would suggest a trend. Only a **depth sweep** (every
scenario a uniform depth, all other parameters equal) is drawn as a line with points
against depth, sorted by depth. ``comparison_maps.png`` draws one class map per scenario
with the quicklooks' colours, background, aspect and scale bar.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from hazardmap.fields.layers import CLASS_COLOURS, HAZARD_CLASS_LABELS, layer
from hazardmap.io.quicklook import (
    Extent,
    class_legend_handles,
    draw_classes,
    finish_map,
    map_aspect,
    save_png,
)
from hazardmap.kernels.classification import HazardClass

#: The hazard classes drawn on maps (nodata excluded), in value order.
MAP_CLASSES = tuple(HAZARD_CLASS_LABELS)
#: Parameters that may differ between the scenarios of a depth sweep.
_SWEEP_FREE = ("name", "depth", "depth_source")
#: (summary key, hazard class) of the areas drawn.
_AREAS = (
    ("triggerable", HazardClass.TRIGGERABLE),
    ("remote_trigger_zone", HazardClass.REMOTE_TRIGGER),
)


def _rgb(k: int) -> tuple[float, float, float]:
    c = CLASS_COLOURS[k]
    return (c[0] / 255, c[1] / 255, c[2] / 255)


def uniform_depth(parameters: Mapping[str, Any]) -> float | None:
    """The uniform depth (m) of a scenario's resolved parameters, else None."""
    depth = parameters.get("depth")
    if not isinstance(depth, Mapping) or depth.get("kind") != "uniform":
        return None
    value = depth.get("depth_m")
    return float(value) if isinstance(value, int | float) else None


def is_depth_sweep(parameters: Sequence[Mapping[str, Any]]) -> bool:
    """True if the scenarios (≥ 2) are uniform depths, all distinct, all else equal."""
    depths = [uniform_depth(p) for p in parameters]
    if len(depths) < 2 or None in depths or len(set(depths)) != len(depths):
        return False
    rest = [{k: v for k, v in p.items() if k not in _SWEEP_FREE} for p in parameters]
    return all(r == rest[0] for r in rest[1:])


def area_plot(
    stats: dict[str, dict[str, Any]],
    depths_m: list[float] | None,
    path: Path,
    *,
    sweep: bool | None = None,
) -> Figure:
    """Triggerable and remote-trigger area (ha) per scenario: bars, or a line for a sweep.

    Args:
        stats: the summary's per-scenario statistics (``area_m2``, ``parameters``).
        depths_m: mean vertical depth per scenario (the x of a sweep), None if unknown.
        path: PNG path.
        sweep: draw against depth; default :func:`is_depth_sweep` of the ``parameters``.

    Returns:
        The figure (already saved).
    """
    names = list(stats)
    if sweep is None:
        sweep = is_depth_sweep([stats[n].get("parameters", {}) for n in names])
    fig = Figure(figsize=(7.0, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if sweep:
        _sweep_lines(ax, stats, _sweep_depths(stats, depths_m))
    else:
        _grouped_bars(ax, stats)
    ax.set_ylabel("area (ha)")
    ax.set_title("Triggerable and remote-trigger area per scenario")
    ax.legend()
    fig.tight_layout()
    save_png(fig, path)
    return fig


def _sweep_depths(stats: dict[str, dict[str, Any]], depths_m: list[float] | None) -> list[float]:
    if depths_m is not None and len(depths_m) == len(stats):
        return [float(d) for d in depths_m]
    return [uniform_depth(s.get("parameters", {})) or math.nan for s in stats.values()]


def _ha(stats: dict[str, dict[str, Any]], names: Sequence[str], key: str) -> list[float]:
    return [float(stats[n]["area_m2"][key]) / 1e4 for n in names]


def _sweep_lines(ax: Axes, stats: dict[str, dict[str, Any]], depths: list[float]) -> None:
    order = sorted(range(len(depths)), key=lambda i: depths[i])
    names = [list(stats)[i] for i in order]
    x = [depths[i] for i in order]
    for (key, cls), style in zip(_AREAS, ("o-", "s--"), strict=True):
        ax.plot(x, _ha(stats, names, key), style, color=_rgb(cls), label=HAZARD_CLASS_LABELS[cls])
    for xi, n, t in zip(x, names, _ha(stats, names, "triggerable"), strict=True):
        ax.annotate(n, (xi, t), textcoords="offset points", xytext=(0, 6), ha="center", fontsize=8)
    ax.set_xlabel("mean vertical snow depth (m)")
    ax.grid(alpha=0.3)


def _grouped_bars(ax: Axes, stats: dict[str, dict[str, Any]]) -> None:
    names = list(stats)
    x = np.arange(len(names), dtype=float)
    width = 0.38
    for i, (key, cls) in enumerate(_AREAS):
        ax.bar(
            x + (i - 0.5) * width,
            _ha(stats, names, key),
            width,
            color=_rgb(cls),
            edgecolor="0.2",
            linewidth=0.5,
            label=HAZARD_CLASS_LABELS[cls],
            gid=f"bars_{key}",
        )
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_xlabel("scenario")
    ax.grid(alpha=0.3, axis="y")
    ax.set_axisbelow(True)


def small_multiples(
    shade: npt.NDArray[np.floating],
    classes: dict[str, npt.NDArray[np.uint8]],
    extent: Extent,
    path: Path,
    *,
    width_m: float | None = None,
    geographic: bool = False,
    footer: str = "",
) -> Figure:
    """One hazard-class map per scenario on a shared legend, each with a scale bar.

    Args:
        shade: hillshade in [0, 1], (y, x).
        classes: hazard classes per scenario (uint8, 255 nodata), (y, x) each.
        extent: (left, right, bottom, top) in CRS units.
        path: PNG path.
        width_m: map width in metres for the scale bar of a projected map (default: the
            extent's width, i.e. CRS units are metres).
        geographic: the grid is in degrees (aspect 1/cos φ, scale bar along the parallel).
        footer: a line under the legend, e.g. the CRS and the data attribution.

    Returns:
        The figure (already saved).
    """
    n = len(classes)
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    ny, nx = shade.shape
    panel_w = 3.2
    panel_h = panel_w * ny / nx * map_aspect(extent, geographic)
    foot = 0.75 + (0.2 if footer else 0.0)  # legend band (+ footer line) at the foot
    height = (panel_h + 0.35) * rows + foot
    fig = Figure(figsize=(panel_w * cols, height), dpi=110)
    FigureCanvasAgg(fig)
    for i, (name, hz) in enumerate(classes.items()):
        ax = fig.add_subplot(rows, cols, i + 1)
        draw_classes(ax, shade, hz, extent)
        finish_map(ax, extent, width_m, geographic)
        ax.set_title(name, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    legend_y = (0.2 if footer else 0.0) / height
    fig.legend(
        handles=class_legend_handles(),
        loc="lower center",
        bbox_to_anchor=(0.5, legend_y),
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    if footer:
        fig.text(0.5, 0.08 / height, footer, ha="center", va="bottom", fontsize=6.5, color="0.3")
    fig.tight_layout(rect=(0, foot / height, 1, 1), h_pad=1.2)
    save_png(fig, path)
    return fig


# --- issue 16: exposure classes of two scenarios (hazardmap compare) ---
#: (name, exposure_class value) of the exposure areas drawn.
EXPOSURE_AREAS = (("runout_zone", 1), ("trap", 2), ("release_zone", 3))


def exposure_plot(area_m2: Mapping[str, Mapping[str, float]], path: Path) -> Figure:
    """Exposure area (ha) per class, one group of bars per class and one bar per scenario
    (in the given order, lighter for later ones), the classes in the ``exposure_class``
    raster's colours; with two scenarios the change (second − first) is written above each
    group. Saved to ``path`` (PNG)."""
    colours = layer("exposure_class").colours()
    names = list(area_m2)
    fig = Figure(figsize=(7.0, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x = np.arange(len(EXPOSURE_AREAS), dtype=float)
    width = 0.8 / max(len(names), 1)
    for i, name in enumerate(names):
        ha = [float(area_m2[name][key]) / 1e4 for key, _ in EXPOSURE_AREAS]
        rgb = [tuple(c / 255 for c in colours[v][:3]) for _, v in EXPOSURE_AREAS]
        ax.bar(x + (i - (len(names) - 1) / 2) * width, ha, width, color=rgb, edgecolor="0.2",
               linewidth=0.5, alpha=1.0 - 0.45 * i / max(len(names) - 1, 1),
               gid=f"bars_{name}")  # fmt: skip
    if len(names) == 2:
        for j, (key, _) in enumerate(EXPOSURE_AREAS):
            d = (area_m2[names[1]][key] - area_m2[names[0]][key]) / 1e4
            top = max(area_m2[n][key] for n in names) / 1e4
            ax.annotate(f"{d:+.2f} ha", (x[j], top), textcoords="offset points",
                        xytext=(0, 4), ha="center", fontsize=8)  # fmt: skip
    ax.set_xticks(x, [key.replace("_", " ") for key, _ in EXPOSURE_AREAS])
    ax.set_ylabel("area (ha)")
    ax.set_title(f"Exposure to the runout: {' vs '.join(names)}")
    handles = [
        Patch(facecolor="0.35", edgecolor="0.2", alpha=1.0 - 0.45 * i / max(len(names) - 1, 1))
        for i in range(len(names))
    ]
    ax.legend(handles, names, title="scenario")
    ax.set_ylim(0.0, ax.get_ylim()[1] * 1.12)  # room for the change labels
    ax.grid(alpha=0.3, axis="y")
    ax.set_axisbelow(True)
    fig.tight_layout()
    save_png(fig, path)
    return fig
