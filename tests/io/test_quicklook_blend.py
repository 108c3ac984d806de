"""Issue 13: maps drawn as ONE pre-blended image look like the former overlaid images.

The reference is drawn here the way the maps were drawn before: the hillshade with the
``gray`` colour map (NaN transparent over the hatched background) and the classes or the
stress ratio as a second image at their opacity, composited by matplotlib. The blended
image must give the same pixels to within one (classes) or two (stress ratio) steps of
8-bit rounding.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.image import imread
from PIL import Image

from hazardmap.fields.layers import CLASS_ALPHA, CLASS_COLOURS
from hazardmap.io.quicklook import (
    MAP_CLASSES,
    RATIO_ALPHA,
    blend_over,
    class_rgba,
    draw_background,
    draw_classes,
    draw_rgba,
    save_png,
    shade_rgba,
    stress_ratio_cmap,
)

EXTENT = (0.0, 60.0, 0.0, 40.0)


def _grid() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.uint8]]:
    """Hillshade ramp with a NaN corner (outside the DEM) and every class, nodata too."""
    rng = np.random.default_rng(3)
    shade = np.linspace(0.0, 1.0, 40 * 60).reshape(40, 60)
    shade[:8, :10] = np.nan
    hazard = rng.integers(0, 4, size=(40, 60)).astype(np.uint8)
    hazard[:8, :10] = 255
    hazard[30:, 50:] = 255  # nodata inside the DEM: hillshade only
    return shade, hazard


def _render(draw: object) -> npt.NDArray[np.int64]:
    fig = Figure(figsize=(3, 2), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    draw(ax)  # type: ignore[operator]
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
    return rgba.astype(np.int64)


def _reference_base(ax: object, shade: npt.NDArray[np.float64]) -> None:
    draw_background(ax, EXTENT)  # type: ignore[arg-type]
    ax.imshow(  # type: ignore[attr-defined]
        shade, cmap="gray", vmin=0, vmax=1, extent=EXTENT, interpolation="nearest", aspect="auto"
    )


def test_class_map_as_one_image_matches_two_overlaid_images() -> None:
    shade, hazard = _grid()
    colours = [tuple(c / 255 for c in CLASS_COLOURS[k]) for k in MAP_CLASSES]

    def reference(ax: object) -> None:
        _reference_base(ax, shade)
        ax.imshow(  # type: ignore[attr-defined]
            np.ma.masked_where(hazard == 255, hazard),
            cmap=ListedColormap(colours),
            vmin=-0.5,
            vmax=len(colours) - 0.5,
            alpha=CLASS_ALPHA,
            extent=EXTENT,
            interpolation="nearest",
            aspect="auto",
        )

    old = _render(reference)
    new = _render(lambda ax: draw_classes(ax, shade, hazard, EXTENT))
    assert np.abs(old - new).max() <= 1
    assert len(np.unique(new.reshape(-1, 4), axis=0)) > 50  # a real picture, not blank


def test_stress_ratio_as_one_image_matches_the_overlay() -> None:
    shade, _ = _grid()
    ratio = np.linspace(0.2, 2.5, 40 * 60).reshape(40, 60)
    ratio[10:20, 20:30] = np.nan  # unmapped: the hillshade shows
    norm = TwoSlopeNorm(vcenter=1.0, vmin=0.5, vmax=2.0)

    def reference(ax: object) -> None:
        _reference_base(ax, shade)
        ax.imshow(  # type: ignore[attr-defined]
            np.ma.masked_invalid(ratio),
            cmap=stress_ratio_cmap(),
            norm=norm,
            alpha=RATIO_ALPHA,
            extent=EXTENT,
            interpolation="nearest",
            aspect="auto",
        )

    over = stress_ratio_cmap()(norm(np.ma.masked_invalid(ratio))).astype(np.float32)
    over[..., 3] *= RATIO_ALPHA
    new = _render(lambda ax: draw_rgba(ax, blend_over(shade_rgba(shade), over), EXTENT))
    assert np.abs(_render(reference) - new).max() <= 2  # two 8-bit roundings in matplotlib


def test_blend_over_is_porter_duff() -> None:
    base = np.array([[[0.2, 0.4, 0.6, 1.0], [0.0, 0.0, 0.0, 0.0]]], dtype=np.float32)
    over = np.array([[[1.0, 0.0, 0.0, 0.5], [0.0, 1.0, 0.0, 0.5]]], dtype=np.float32)
    out = blend_over(base, over)
    np.testing.assert_allclose(out[0, 0], [0.6, 0.2, 0.3, 1.0], atol=1e-6)
    np.testing.assert_allclose(out[0, 1], [0.0, 1.0, 0.0, 0.5], atol=1e-6)  # over nothing
    assert class_rgba(np.array([[255]], dtype=np.uint8))[0, 0, 3] == 0.0  # nodata transparent


def test_blend_over_has_the_bits_of_the_whole_array_expression() -> None:
    rng = np.random.default_rng(11)
    base = rng.random((37, 41, 4), dtype=np.float32)
    base[..., 3] = (base[..., 3] > 0.3).astype(np.float32)
    over = rng.random((37, 41, 4), dtype=np.float32)
    over[:5, :, 3] = 0.0
    base[:5, :7, 3] = 0.0  # nothing over nothing: alpha 0
    a_o = over[..., 3:]
    a_b = base[..., 3:] * (1.0 - a_o)
    alpha = a_o + a_b
    rgb = (over[..., :3] * a_o + base[..., :3] * a_b) / np.where(alpha > 0, alpha, 1.0)
    expected = np.concatenate([rgb, alpha], axis=-1).astype(np.float32)
    assert blend_over(base, over).tobytes() == expected.tobytes()


def test_save_png_is_savefig_png(tmp_path: Path) -> None:
    """The same pixels, text chunks and resolution as matplotlib's own PNG (Pillow's)."""
    fig = Figure(figsize=(2.3, 1.7), dpi=50)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    shade, hazard = _grid()
    draw_classes(ax, shade, hazard, EXTENT)
    fig.suptitle("τ/τ* ≥ 1, 30 °")  # not Latin-1: an iTXt chunk
    meta = {"Title": "hs40: hazard classes", "Description": "ρ 300 kg m⁻³", "Source": "DEM"}
    ours, theirs = tmp_path / "ours.png", tmp_path / "theirs.png"
    save_png(fig, ours, meta)
    fig.savefig(theirs, format="png", metadata=meta)
    with Image.open(ours) as a, Image.open(theirs) as b:
        assert (a.mode, a.size) == (b.mode, b.size) == ("RGBA", (115, 85))
        assert a.text == b.text  # type: ignore[attr-defined]
        assert a.text["Title"] == "hs40: hazard classes"  # type: ignore[attr-defined]
        assert a.info["dpi"] == b.info["dpi"]
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(imread(ours), imread(theirs))
