"""Quicklook maps: hillshade with hazard classes, legend, scale bar and north arrow (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from hazardmap.kernels.classification import CLASS_COLOURS, FLAG_MEANINGS

LEGEND_LABELS = {
    0: "no collapse domain (no snow)",
    1: "stable: clots, whumpf only",
    2: "remote-trigger zone",
    3: "triggerable (τ > τ*)",
}


def _rgba(c: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
    return (c[0] / 255, c[1] / 255, c[2] / 255, c[3] / 255)


def _nice_length(total_m: float) -> float:
    """A round scale-bar length near a fifth of the map width (m)."""
    target = total_m / 5.0
    mag = 10 ** np.floor(np.log10(target))
    return float(max(m * mag for m in (1, 2, 5) if m * mag <= target))


def quicklook(
    shade: npt.NDArray[np.floating],
    hazard: npt.NDArray[np.uint8],
    extent: tuple[float, float, float, float],
    width_m: float,
    title: str,
    path: Path,
) -> None:
    """Write a quicklook PNG.

    Args:
        shade: hillshade in [0, 1], (y, x).
        hazard: hazard classes (uint8, 255 nodata), (y, x).
        extent: (left, right, bottom, top) in CRS units.
        width_m: map width in metres (for the scale bar).
        title: figure title.
        path: PNG path.
    """
    ny, nx = hazard.shape
    aspect_ratio = ny / nx
    fig = Figure(figsize=(8.0, max(3.0, min(12.0, 6.2 * aspect_ratio + 1.6))), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.03, 0.2, 0.94, 0.72))
    ax.imshow(
        np.where(np.isfinite(shade), shade, np.nan),
        cmap="gray",
        vmin=0,
        vmax=1,
        extent=extent,
        interpolation="nearest",
    )
    colours = [_rgba(CLASS_COLOURS[k]) for k in (0, 1, 2, 3)]
    cmap = ListedColormap(colours)
    overlay = np.ma.masked_where((hazard == 0) | (hazard == 255), hazard)
    ax.imshow(
        overlay, cmap=cmap, vmin=-0.5, vmax=3.5, alpha=0.6, extent=extent, interpolation="nearest"
    )
    ax.set_title(title, fontsize=11)
    ax.set_xticks([])
    ax.set_yticks([])
    _scale_bar(ax, extent, width_m)
    ax.annotate(
        "N",
        xy=(0.95, 0.93),
        xytext=(0.95, 0.80),
        xycoords="axes fraction",
        ha="center",
        va="center",
        fontsize=12,
        fontweight="bold",
        arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5},
    )
    handles = [
        Patch(facecolor=colours[k][:3], edgecolor="0.3", label=LEGEND_LABELS[k])
        for k in FLAG_MEANINGS
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=9, frameon=False)
    fig.savefig(path, format="png")


def _scale_bar(ax: Axes, extent: tuple[float, float, float, float], width_m: float) -> None:
    left, right, bottom, top = extent
    length_m = _nice_length(width_m)
    frac = length_m / width_m
    x0 = left + 0.05 * (right - left)
    y0 = bottom + 0.05 * (top - bottom)
    x1 = x0 + frac * (right - left)
    ax.plot([x0, x1], [y0, y0], color="black", lw=3, solid_capstyle="butt")
    label = f"{length_m / 1000:g} km" if length_m >= 1000 else f"{length_m:g} m"
    ax.text(
        (x0 + x1) / 2,
        y0 + 0.02 * (top - bottom),
        label,
        ha="center",
        va="bottom",
        fontsize=9,
        bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none"},
    )
