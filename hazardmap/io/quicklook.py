"""Quicklook maps (PNG): hillshade under hazard classes or the stress ratio τ/τ*.

Both maps share one layout, sized from the map's aspect ratio so there is no empty band:
title and subtitle (the scenario's parameters: depth or depth source, ρ, τ*, wind), the map
(hillshade, overlay, scale bar) with the north arrow beside it in the title band (never over
the data), right under it the legend (:func:`quicklook`) or a horizontal colour bar
(:func:`stress_ratio_map`), and a footer with the CRS and the data attribution. The same
text goes into the PNG metadata (Title, Description, Source, Copyright, Software).

Colours and labels come from the layer catalogue (:mod:`hazardmap.fields.layers`), the same
as the GeoTIFF colour tables and QGIS styles. Cells outside the DEM show the hatched light
grey background (:data:`~hazardmap.fields.layers.OUTSIDE_COLOUR`); "no collapse domain"
cells are white. A geographic grid (degrees) is drawn with the aspect ratio 1/cos(φ) of its
centre latitude φ and a scale bar in metres along the parallel at φ on the WGS 84 ellipsoid.
Figures use ``matplotlib.figure.Figure`` with the Agg canvas (no pyplot).
"""

from __future__ import annotations

import io
import math
import textwrap
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colorbar import Colorbar
from matplotlib.colors import Colormap, LinearSegmentedColormap, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.patches import FancyArrowPatch, Patch, Rectangle
from matplotlib.text import Text

from hazardmap.fields.layers import (
    CLASS_ALPHA,
    CLASS_COLOURS,
    HAZARD_CLASS_LABELS,
    OUTSIDE_COLOUR,
    STRESS_RATIO_RAMP,
    fitted_ramp,
    stress_ratio_range,
)
from hazardmap.io.map_info import MapInfo
from hazardmap.io.png_file import write_png

#: Legend labels of the hazard classes (kept under this name for callers).
LEGEND_LABELS = HAZARD_CLASS_LABELS
#: The hazard classes drawn on maps (nodata excluded), in value order.
MAP_CLASSES = tuple(HAZARD_CLASS_LABELS)
#: Legend label of cells outside the DEM (nodata).
OUTSIDE_LABEL = "outside the DEM (no data)"
#: gids of the scale bar's line and label (drawn over the map image).
SCALE_BAR_GIDS = ("scale_bar", "scale_bar_label")

Extent = tuple[float, float, float, float]

#: Page layout (inches): figure width, margins, title band, subtitle line, legend band,
#: footer line, largest map height.
FIG_WIDTH_IN = 7.0
MARGIN_IN = 0.12
TITLE_IN = 0.42
SUBTITLE_IN = 0.24
LEGEND_IN = 0.62
FOOTER_LINE_IN = 0.15
MAX_MAP_HEIGHT_IN = 8.0
DPI = 130
FOOTER_CHARS = 120  #: footer lines are wrapped at this many characters
RATIO_ALPHA = 0.75  #: opacity of the stress ratio over the hillshade

#: WGS 84 semi-major axis (m) and first eccentricity squared.
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class _Layout:
    fig: Figure
    ax: Axes  #: the map
    foot: tuple[float, float, float, float]  #: legend / colour-bar band (figure fraction)
    title: Text  #: the title line
    subtitle: Text | None  #: the scenario's parameters (None: the layout has no line)


def _rgba(c: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
    return (c[0] / 255, c[1] / 255, c[2] / 255, c[3] / 255)


def _nice_length(total_m: float) -> float:
    """A round scale-bar length near a fifth of the map width (m)."""
    target = total_m / 5.0
    mag = 10 ** np.floor(np.log10(target))
    return float(max(m * mag for m in (1, 2, 5) if m * mag <= target))


def centre_latitude(extent: Extent) -> float:
    """Latitude (degrees) of the centre of a geographic extent."""
    return (extent[2] + extent[3]) / 2


def metres_per_degree_longitude(lat_deg: float) -> float:
    """Length (m) of one degree along the parallel at ``lat_deg`` on the WGS 84 ellipsoid."""
    phi = math.radians(lat_deg)
    radius = WGS84_A_M * math.cos(phi) / math.sqrt(1 - WGS84_E2 * math.sin(phi) ** 2)
    return math.pi / 180 * radius


def map_aspect(extent: Extent, geographic: bool) -> float:
    """Axes aspect (y unit / x unit): 1, or 1/cos(centre latitude) for degrees."""
    return 1 / math.cos(math.radians(centre_latitude(extent))) if geographic else 1.0


def metres_per_unit(extent: Extent, width_m: float | None, geographic: bool) -> float:
    """Metres per x unit of the map: along the centre parallel for degrees, else width_m/width."""
    if geographic:
        return metres_per_degree_longitude(centre_latitude(extent))
    return 1.0 if width_m is None else width_m / (extent[1] - extent[0])


def _wrapped(text: str) -> list[str]:
    return textwrap.wrap(text, FOOTER_CHARS) if text else []


def _layout(extent: Extent, title: str, info: MapInfo) -> _Layout:
    """Figure with the map axes at the map's aspect ratio, bands above and below it."""
    left, right, bottom, top = extent
    ratio = (top - bottom) * map_aspect(extent, info.geographic) / (right - left)
    map_w = FIG_WIDTH_IN - 2 * MARGIN_IN
    map_h = map_w * ratio
    if map_h > MAX_MAP_HEIGHT_IN:
        map_h = MAX_MAP_HEIGHT_IN
        map_w = map_h / ratio
    subtitle, footer = info.subtitle(), _wrapped(info.footer())
    head = TITLE_IN + (SUBTITLE_IN if subtitle else 0.0)
    foot_in = FOOTER_LINE_IN * len(footer) + (0.12 if footer else 0.0)
    height = head + map_h + LEGEND_IN + foot_in + MARGIN_IN
    fig = Figure(figsize=(FIG_WIDTH_IN, height), dpi=DPI)
    FigureCanvasAgg(fig)
    x0 = (FIG_WIDTH_IN - map_w) / 2 / FIG_WIDTH_IN
    y0 = (LEGEND_IN + foot_in + MARGIN_IN) / height
    ax = fig.add_axes((x0, y0, map_w / FIG_WIDTH_IN, map_h / height))
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_linewidth(0.6)
        spine.set_color("0.35")
    title_text = fig.text(
        0.5, 1 - 0.5 * TITLE_IN / height, title, ha="center", va="center", fontsize=12
    )
    subtitle_text = None
    if subtitle:
        y = 1 - (TITLE_IN + 0.4 * SUBTITLE_IN) / height
        subtitle_text = fig.text(
            0.5, y, subtitle, ha="center", va="center", fontsize=9, color="0.2"
        )
    for i, line in enumerate(footer):
        y = (MARGIN_IN + foot_in - (i + 0.7) * FOOTER_LINE_IN) / height
        fig.text(0.5, y, line, ha="center", va="center", fontsize=6.5, color="0.3")
    _north_arrow(fig, x0 + map_w / FIG_WIDTH_IN, 1 - head / height, head / height)
    foot = (x0, (MARGIN_IN + foot_in) / height, map_w / FIG_WIDTH_IN, (LEGEND_IN - 0.08) / height)
    return _Layout(fig, ax, foot, title_text, subtitle_text)


def draw_background(ax: Axes, extent: Extent) -> None:
    """The hatched light-grey rectangle (outside the DEM) under every map image."""
    ax.add_patch(
        Rectangle(
            (extent[0], extent[2]),
            extent[1] - extent[0],
            extent[3] - extent[2],
            facecolor=_rgba(OUTSIDE_COLOUR),
            edgecolor="0.6",
            hatch="////",
            linewidth=0,
            zorder=-1,
        )
    )


def draw_rgba(ax: Axes, rgba: npt.NDArray[np.float32], extent: Extent) -> AxesImage:
    """The hatched background and ONE pre-blended RGBA image over it (issue 13: one image
    instead of several overlaid with alpha draws ~3× faster, same colours)."""
    draw_background(ax, extent)
    image = ax.imshow(rgba, extent=extent, interpolation="nearest", aspect="auto")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    return image


def shade_rgba(shade: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """The hillshade as grey RGBA in [0, 1]: opaque where finite, transparent elsewhere."""
    finite = np.isfinite(shade)
    grey = np.clip(np.where(finite, shade, 0.0), 0.0, 1.0).astype(np.float32)
    return np.stack([grey, grey, grey, finite.astype(np.float32)], axis=-1)


def blend_over(
    base: npt.NDArray[np.float32], over: npt.NDArray[np.float32]
) -> npt.NDArray[np.float32]:
    """Porter–Duff "over" of two straight-alpha RGBA images in [0, 1], (y, x, 4).

    Issue 13: channel by channel into the result (the same float32 operations in the same
    order as the whole-array expression, so the same bits; ~2× faster, no concatenation)."""
    out = np.empty(np.broadcast_shapes(base.shape, over.shape), np.float32)
    a_o = over[..., 3]
    a_b = base[..., 3] * (1.0 - a_o)
    alpha = np.add(a_o, a_b, out=out[..., 3])
    divisor = np.where(alpha > 0, alpha, np.float32(1.0))
    for c in range(3):
        colour = over[..., c] * a_o
        colour += base[..., c] * a_b
        np.divide(colour, divisor, out=out[..., c])
    return out


def class_rgba(
    hazard: npt.NDArray[np.uint8], alpha: float = CLASS_ALPHA
) -> npt.NDArray[np.float32]:
    """Hazard classes as RGBA at ``alpha`` (catalogue colours); nodata transparent."""
    lut = np.zeros((256, 4), dtype=np.float32)
    for k in MAP_CLASSES:
        lut[k] = _rgba(CLASS_COLOURS[k])
        lut[k, 3] *= alpha
    return lut[np.asarray(hazard, dtype=np.uint8)]


def draw_classes(
    ax: Axes, shade: npt.NDArray[np.floating], hazard: npt.NDArray[np.uint8], extent: Extent
) -> None:
    """The hillshade and the hazard classes (at :data:`CLASS_ALPHA`, nodata left out) as one
    blended image over the hatched background."""
    draw_rgba(ax, blend_over(shade_rgba(shade), class_rgba(hazard)), extent)


def finish_map(ax: Axes, extent: Extent, width_m: float | None, geographic: bool) -> None:
    """Fix the map's aspect (after every image: imshow resets it) and draw the scale bar."""
    ax.set_aspect(map_aspect(extent, geographic))
    scale_bar(ax, extent, metres_per_unit(extent, width_m, geographic))


def class_legend_handles() -> list[Patch]:
    """Legend patches of the classes (opaque catalogue colours) and of "outside the DEM"."""
    handles = [
        Patch(facecolor=_rgba(CLASS_COLOURS[k])[:3], edgecolor="0.3", label=LEGEND_LABELS[k])
        for k in MAP_CLASSES
    ]
    outside = Patch(
        facecolor=_rgba(OUTSIDE_COLOUR)[:3], edgecolor="0.5", hatch="////", label=OUTSIDE_LABEL
    )
    return [*handles, outside]


def quicklook(
    shade: npt.NDArray[np.floating],
    hazard: npt.NDArray[np.uint8],
    extent: Extent,
    width_m: float,
    title: str,
    path: Path,
    *,
    info: MapInfo | None = None,
) -> Figure:
    """Write a quicklook PNG of the hazard classes over the hillshade.

    Args:
        shade: hillshade in [0, 1], (y, x).
        hazard: hazard classes (uint8, 255 nodata), (y, x).
        extent: (left, right, bottom, top) in CRS units.
        width_m: map width in metres (for the scale bar of a projected map).
        title: figure title.
        path: PNG path.
        info: parameters, CRS and attribution for subtitle, footer and PNG metadata, and
            whether the grid is geographic (see :func:`map_info`); default: none shown.

    Returns:
        The figure (already saved).
    """
    info = info or MapInfo()
    lay = _layout(extent, title, info)
    draw_classes(lay.ax, shade, hazard, extent)
    finish_map(lay.ax, extent, width_m, info.geographic)
    class_legend(lay.fig, lay.foot)
    save_png(lay.fig, path, info.png_metadata(title))
    return lay.fig


def class_legend(fig: Figure, foot: tuple[float, float, float, float]) -> None:
    """The classes' legend in the band ``foot`` (figure fraction) under the map."""
    legend_ax = fig.add_axes(foot)
    legend_ax.set_axis_off()
    legend_ax.legend(
        handles=class_legend_handles(),
        loc="center",
        ncol=3,
        fontsize=8,
        frameon=False,
        columnspacing=1.2,
    )


def save_png(fig: Figure, path: Path, metadata: dict[str, str] | None = None) -> None:
    """``fig`` as PNG with ``metadata`` text chunks (after matplotlib's Software chunk, as
    ``savefig`` writes them). Issue 13: ``savefig`` draws the pixels (``raw`` RGBA),
    :mod:`hazardmap.io.png_file` encodes them (~10× faster than Pillow, the same pixels)."""
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    fig.savefig(io.BytesIO(), format="raw")  # draws the canvas as savefig draws it
    write_canvas_png(canvas, path, metadata)


def write_canvas_png(
    canvas: FigureCanvasAgg, path: Path, metadata: dict[str, str] | None = None
) -> None:
    """The pixels the Agg ``canvas`` holds now as PNG, with matplotlib's Software chunk
    first and then ``metadata`` (as ``savefig`` writes them)."""
    rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[no-untyped-call]
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    write_png(path, rgba, canvas.figure.dpi, {"Software": software, **(metadata or {})})


def stress_ratio_cmap() -> Colormap:
    """Diverging colour map of τ/τ*, white at its centre (:data:`STRESS_RATIO_RAMP`)."""
    lo, hi = STRESS_RATIO_RAMP[0][0], STRESS_RATIO_RAMP[-1][0]
    stops = [((v - lo) / (hi - lo), tuple(c / 255 for c in rgb)) for v, rgb in STRESS_RATIO_RAMP]
    return LinearSegmentedColormap.from_list("stress_ratio", stops).with_extremes(
        bad=(0.0, 0.0, 0.0, 0.0)
    )


def _extend(values: npt.NDArray[np.floating], lo: float, hi: float) -> str:
    finite = values[np.isfinite(values)]
    below = bool(finite.size and finite.min() < lo)
    above = bool(finite.size and finite.max() > hi)
    return {(False, False): "neither", (True, False): "min", (False, True): "max"}.get(
        (below, above), "both"
    )


def stress_ratio_map(
    shade: npt.NDArray[np.floating],
    ratio: npt.NDArray[np.floating],
    extent: Extent,
    width_m: float,
    title: str,
    path: Path,
    *,
    info: MapInfo | None = None,
    ratio_range: tuple[float, float] | None = None,
) -> Figure:
    """Write a PNG of the stress ratio τ/τ* over the hillshade, diverging at τ = τ*.

    Args:
        shade: hillshade in [0, 1], (y, x).
        ratio: τ/τ* (dimensionless), NaN where unmapped, (y, x).
        extent: (left, right, bottom, top) in CRS units.
        width_m: map width in metres (for the scale bar of a projected map).
        title: figure title.
        path: PNG path.
        info: as for :func:`quicklook`.
        ratio_range: (lo, hi) of the colour ramp, 1 at its white centre; default fitted to
            ``ratio`` by :func:`~hazardmap.fields.layers.stress_ratio_range`.

    Returns:
        The figure (already saved).
    """
    info = info or MapInfo()
    lo, hi = ratio_range or stress_ratio_range(ratio)
    lay = _layout(extent, title, info)
    over, norm, cmap = ratio_overlay(ratio, lo, hi)
    image = draw_rgba(lay.ax, blend_over(shade_rgba(shade), over), extent)
    image.set_cmap(cmap)  # an RGBA image ignores both when drawn; the colour bar reads them
    image.set_norm(norm)
    finish_map(lay.ax, extent, width_m, info.geographic)
    ratio_colour_bar(lay.fig, lay.foot, image, ratio, lo, hi)
    save_png(lay.fig, path, info.png_metadata(title))
    return lay.fig


def ratio_overlay(
    ratio: npt.NDArray[np.floating], lo: float, hi: float
) -> tuple[npt.NDArray[np.float32], TwoSlopeNorm, Colormap]:
    """τ/τ* as RGBA at :data:`RATIO_ALPHA` on the diverging ramp from ``lo`` to ``hi``
    (white at 1), with the ramp's norm and colour map."""
    norm, cmap = TwoSlopeNorm(vcenter=1.0, vmin=lo, vmax=hi), stress_ratio_cmap()
    over = np.asarray(cmap(norm(np.ma.masked_invalid(ratio))), dtype=np.float32)
    over[..., 3] *= RATIO_ALPHA
    return over, norm, cmap


def ratio_colour_bar(
    fig: Figure,
    foot: tuple[float, float, float, float],
    image: AxesImage,
    ratio: npt.NDArray[np.floating],
    lo: float,
    hi: float,
) -> Colorbar:
    """The horizontal colour bar of ``image``'s ramp in the band ``foot``."""
    x, y, w, h = foot
    cax = fig.add_axes((x + 0.15 * w, y + 0.66 * h, 0.7 * w, 0.26 * h))
    extend = _extend(np.asarray(ratio, dtype=np.float64), lo, hi)
    bar = fig.colorbar(image, cax=cax, orientation="horizontal", extend=extend)
    bar.solids.set_alpha(1.0)  # type: ignore[union-attr]
    bar.set_ticks([value for value, _ in fitted_ramp(STRESS_RATIO_RAMP, lo, hi)])
    bar.ax.xaxis.set_major_formatter("{x:.2f}")
    bar.ax.tick_params(labelsize=8)
    bar.ax.axvline(1.0, color="black", lw=1.0)
    bar.set_label(
        "τ/τ*  (> 1: the collapsed weak layer stays fluid, the slab can glide)", fontsize=9
    )
    return bar


def _north_arrow(fig: Figure, right: float, top: float, band: float) -> None:
    """A north arrow in the title band at the map's right edge (outside the data)."""
    x = right - 0.02
    fig.text(x, top + 0.8 * band, "N", ha="center", va="center", fontsize=10, fontweight="bold")
    arrow = FancyArrowPatch(
        (x, top + 0.1 * band),
        (x, top + 0.62 * band),
        transform=fig.transFigure,
        arrowstyle="-|>",
        mutation_scale=10,
        color="black",
        lw=1.4,
        gid="north_arrow",
    )
    fig.add_artist(arrow)


def scale_bar(ax: Axes, extent: Extent, m_per_unit: float) -> None:
    """A scale bar of a round length at the lower left (gid ``scale_bar``)."""
    left, right, bottom, top = extent
    length_m = _nice_length((right - left) * m_per_unit)
    x0 = left + 0.04 * (right - left)
    y0 = bottom + 0.04 * (top - bottom)
    x1 = x0 + length_m / m_per_unit
    line_gid, label_gid = SCALE_BAR_GIDS
    ax.plot([x0, x1], [y0, y0], color="black", lw=3, solid_capstyle="butt", gid=line_gid)
    label = f"{length_m / 1000:g} km" if length_m >= 1000 else f"{length_m:g} m"
    ax.text(
        (x0 + x1) / 2,
        y0 + 0.015 * (top - bottom),
        label,
        ha="center",
        va="bottom",
        fontsize=9,
        gid=label_gid,
        bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none", "pad": 1.5},
    )
