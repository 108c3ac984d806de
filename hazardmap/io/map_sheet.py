"""One map page drawn for every scenario of a run: its fixed parts rendered once (issue 13,
session 14).

A run's quicklooks share everything but the map image, the title and the subtitle: the
hatched background, the legend, the north arrow, the footer (CRS, attribution) and the
frame are the same on each page, and so are the stress-ratio maps' but for their colour
bar. matplotlib draws every text glyph by glyph on each ``savefig`` (~half of a page's
drawing), and a page's figure, axes and legend cost ~45-60 ms to build. A
:class:`MapSheet` builds the page once, renders it once without the parts that change
(matplotlib's "animated" artists), keeps those pixels, and for each scenario restores them
and draws the changing artists over them in the order a full draw takes them (the map
image, the scale bar, the frame, then the colour bar and the title lines). The fixed parts
drawn earlier than in a full draw (the legend, the arrow, the footer) do not touch the
changing ones, so each page has the pixels of the quicklook's full draw (by test).

A sheet only draws pages of its own layout (:func:`sheet_key`: extent, scale, subtitle
line, footer); the run's pictures keep one sheet per kind and build a new one when a
scenario's layout differs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.colorbar import Colorbar

from hazardmap.fields.layers import stress_ratio_range
from hazardmap.io.map_info import MapInfo
from hazardmap.io.quicklook import (
    SCALE_BAR_GIDS,
    Extent,
    _layout,
    blend_over,
    class_legend,
    class_rgba,
    draw_rgba,
    finish_map,
    ratio_colour_bar,
    ratio_overlay,
    shade_rgba,
    write_canvas_png,
)

Key = tuple[Extent, float, bool, bool, str]


def sheet_key(extent: Extent, width_m: float, info: MapInfo) -> Key:
    """What a page's fixed parts depend on besides the hillshade: two pages of one key
    differ only in the map image, the title lines and the colour bar."""
    return (extent, width_m, info.geographic, bool(info.subtitle()), info.footer())


class MapSheet:
    """A quicklook (``ratio=False``) or stress-ratio (``ratio=True``) page over ``shade``,
    drawn for one scenario at a time by :meth:`draw`."""

    def __init__(
        self,
        shade: npt.NDArray[np.floating],
        extent: Extent,
        width_m: float,
        info: MapInfo,
        ratio: bool,
    ) -> None:
        self.key, self.ratio = sheet_key(extent, width_m, info), ratio
        self._extent, self._width_m, self._shade = extent, width_m, shade_rgba(shade)
        lay = _layout(extent, "", info)
        self._lay = lay
        self._image = draw_rgba(lay.ax, np.zeros_like(self._shade), extent)
        finish_map(lay.ax, extent, width_m, info.geographic)
        if not ratio:
            class_legend(lay.fig, lay.foot)
        changing = {self._image, *_scale_bar(lay.ax), *lay.ax.spines.values()}
        # the map's changing artists in the order Axes.draw takes them (stable by zorder)
        in_map = sorted(
            (a for a in lay.ax.get_children() if a in changing), key=lambda a: a.get_zorder()
        )
        titles = [t for t in (lay.title, lay.subtitle) if t is not None]
        for artist in (*in_map, *titles):
            artist.set_animated(True)  # left out of the fixed parts' rendering
        self._in_map: list[Artist] = in_map
        self._titles: list[Artist] = list(titles)
        self._bar: Colorbar | None = None
        canvas = lay.fig.canvas
        canvas.draw()
        self._fixed = canvas.copy_from_bbox(lay.fig.bbox)  # type: ignore[attr-defined]

    def draw(
        self,
        values: npt.NDArray[Any],
        title: str,
        info: MapInfo,
        path: Path,
        ratio_range: tuple[float, float] | None = None,
    ) -> None:
        """Write the page of one scenario to ``path``: ``values`` are its hazard classes
        (uint8, 255 nodata) or, on a ratio sheet, its τ/τ* (``ratio_range`` as for
        :func:`~hazardmap.io.quicklook.stress_ratio_map`)."""
        if sheet_key(self._extent, self._width_m, info) != self.key:
            raise ValueError("this map's layout differs from the sheet's: make a new sheet")
        lay = self._lay
        if self.ratio:
            if self._bar is not None:  # the last scenario's (its axes and its callback)
                self._bar.remove()
            lo, hi = ratio_range or stress_ratio_range(values)
            over, norm, cmap = ratio_overlay(values, lo, hi)
            self._image.set_cmap(cmap)
            self._image.set_norm(norm)
        else:
            over = class_rgba(values)
        self._image.set_data(blend_over(self._shade, over))
        lay.title.set_text(title)
        if lay.subtitle is not None:
            lay.subtitle.set_text(info.subtitle())
        canvas = lay.fig.canvas
        canvas.restore_region(self._fixed)  # type: ignore[attr-defined]
        renderer = canvas.get_renderer()  # type: ignore[attr-defined]
        for artist in self._in_map:
            artist.draw(renderer)
        if self.ratio:  # a new colour bar (ramp, extension, ticks), where a full draw has it
            self._bar = ratio_colour_bar(lay.fig, lay.foot, self._image, values, lo, hi)
            self._bar.ax.draw(renderer)
        for artist in self._titles:
            artist.draw(renderer)
        write_canvas_png(canvas, path, info.png_metadata(title))  # type: ignore[arg-type]


def _scale_bar(ax: Axes) -> list[Artist]:
    """The scale bar's line and label (drawn over the map image)."""
    return [a for a in ax.get_children() if a.get_gid() in SCALE_BAR_GIDS]
