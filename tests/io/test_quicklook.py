"""Quicklook maps: catalogue colours, what the map says about itself, geographic grids."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch
from PIL import Image
from pyproj import Geod

from hazardmap.fields.layers import CLASS_COLOURS, STRESS_RATIO_RAMP
from hazardmap.io.map_info import MapInfo, map_info
from hazardmap.io.quicklook import (
    MAP_CLASSES,
    metres_per_degree_longitude,
    quicklook,
    stress_ratio_cmap,
    stress_ratio_map,
)

ATTRIBUTION = "DEM: Land Tirol, data.tirol.gv.at (Open Government Data, CC BY 4.0)"
INFO = MapInfo(
    depth="uniform 0.40 m",
    density_kg_m3=300.0,
    tau_star_pa=480.0,
    wind_from_deg=315.0,
    crs_name="ETRS89 / UTM zone 32N",
    attribution=ATTRIBUTION,
)


def _pixels(path: Path) -> set[tuple[int, int, int]]:
    rgb = np.round(imread(path)[..., :3] * 255).astype(int).reshape(-1, 3)
    return {(int(r), int(g), int(b)) for r, g, b in np.unique(rgb, axis=0)}


def _stripes(ny: int = 40, nx: int = 60) -> tuple[np.ndarray, np.ndarray]:
    shade = np.full((ny, nx), 0.5)
    hazard = np.repeat(np.arange(4, dtype=np.uint8), nx // 4)[None, :].repeat(ny, axis=0)
    return shade, hazard


def test_quicklook_legend_patches_have_the_class_colours(tmp_path: Path) -> None:
    shade, hazard = _stripes()
    path = tmp_path / "quicklook.png"
    quicklook(shade, hazard, (0.0, 300.0, 0.0, 200.0), 300.0, "test", path)
    pixels = _pixels(path)
    for value in MAP_CLASSES:
        assert CLASS_COLOURS[value][:3] in pixels, value


def test_no_snow_and_outside_the_dem_look_different(tmp_path: Path) -> None:
    shade, hazard = _stripes()
    hazard[:, :15] = 255  # the class-0 stripe's left neighbour: outside the DEM
    hazard[:, 15:30] = 0
    shade[:, :15] = np.nan
    path = tmp_path / "quicklook.png"
    fig = quicklook(shade, hazard, (0.0, 300.0, 0.0, 200.0), 300.0, "test", path)
    img = np.round(imread(path)[..., :3] * 255)
    x0, y0, x1, y1 = fig.axes[0].get_position().extents * np.array([*fig.bbox.size] * 2)
    height = img.shape[0]
    rows = slice(int(height - y1 + 0.3 * (y1 - y0)), int(height - y1 + 0.6 * (y1 - y0)))
    width = x1 - x0
    outside = img[rows, int(x0 + 0.05 * width) : int(x0 + 0.2 * width)].reshape(-1, 3)
    no_snow = img[rows, int(x0 + 0.3 * width) : int(x0 + 0.45 * width)].reshape(-1, 3)
    assert len(np.unique(no_snow, axis=0)) == 1  # a flat white wash over the hillshade
    assert no_snow[0].mean() > 200
    assert len(np.unique(outside, axis=0)) >= 2  # hatched
    assert not {tuple(c) for c in outside} & {tuple(c) for c in no_snow}


def test_title_subtitle_footer_and_png_metadata(tmp_path: Path) -> None:
    shade, hazard = _stripes()
    path = tmp_path / "quicklook.png"
    fig = quicklook(shade, hazard, (0.0, 300.0, 0.0, 200.0), 300.0, "hs40: hazard", path, info=INFO)
    texts = [t.get_text() for t in fig.texts]
    params = "depth uniform 0.40 m · ρ = 300 kg/m³ · τ* = 480 Pa · wind from 315°"
    assert "hs40: hazard" in texts and params in texts
    assert f"CRS: ETRS89 / UTM zone 32N · {ATTRIBUTION}" in texts
    with Image.open(path) as img:
        meta = dict(img.text)  # type: ignore[attr-defined]
    assert meta["Title"] == "hs40: hazard"
    assert params in meta["Description"] and "ETRS89 / UTM zone 32N" in meta["Description"]
    assert meta["Source"] == meta["Copyright"] == ATTRIBUTION
    assert meta["Software"].startswith("hazardmap ")


def test_defaults_keep_todays_callers_working(tmp_path: Path) -> None:
    shade, hazard = _stripes()
    fig = quicklook(shade, hazard, (0.0, 300.0, 0.0, 200.0), 300.0, "t", tmp_path / "q.png")
    assert [t.get_text() for t in fig.texts if t.get_text() != "N"] == ["t"]
    assert MapInfo(depth="uniform 0.4 m").subtitle() == "depth uniform 0.4 m · no wind"


def test_map_info_reads_the_scenario_coordinates_attribution_and_crs() -> None:
    ds = xr.Dataset(
        {"hazard_class": (("scenario", "y", "x"), np.zeros((2, 2, 2), np.uint8))},
        coords={
            "scenario": ["hs40", "hs30_nw"],
            "y": [1.5, 0.5],
            "x": [0.5, 1.5],
            "depth_source": ("scenario", np.array(["uniform 0.40 m", "uniform 0.30 m"], object)),
            "density_kg_m3": ("scenario", [300.0, 250.0]),
            "tau_star_pa": ("scenario", [480.0, 480.0]),
            "wind_from_deg": ("scenario", [np.nan, 315.0]),
        },
        attrs={"data_attribution": ATTRIBUTION},
    ).rio.write_crs("EPSG:25832")
    calm, windy = map_info(ds, "hs40"), map_info(ds, "hs30_nw")
    assert calm.subtitle() == "depth uniform 0.40 m · ρ = 300 kg/m³ · τ* = 480 Pa · no wind"
    assert windy.wind_from_deg == 315.0 and windy.density_kg_m3 == 250.0
    assert calm.crs_name == "ETRS89 / UTM zone 32N" and calm.attribution == ATTRIBUTION
    assert not calm.geographic
    assert map_info(ds.rio.write_crs("EPSG:4326"), "hs40").geographic


def _scale_bar_m(fig: Figure) -> tuple[float, float]:
    """(length in map units, labelled length in m) of the scale bar on the map axes."""
    ax = fig.axes[0]
    (line,) = [a for a in ax.get_children() if isinstance(a, Line2D) and a.get_gid() == "scale_bar"]
    xs = np.asarray(line.get_xdata(), dtype=float)
    (label,) = [t.get_text() for t in ax.texts if t.get_gid() == "scale_bar_label"]
    value, unit = label.split()
    return float(xs[1] - xs[0]), float(value) * (1000.0 if unit == "km" else 1.0)


def test_geographic_quicklook_has_true_aspect_and_scale(tmp_path: Path) -> None:
    """Regression (issue 14): degrees were drawn 1:1 (stretched 1/cos φ) with a wrong bar."""
    extent = (11.0, 11.2, 47.0, 47.12)  # 0.2° × 0.12° at 47.06° N
    shade, hazard = _stripes(48, 80)
    info = MapInfo(geographic=True, crs_name="WGS 84")
    fig = quicklook(shade, hazard, extent, 15000.0, "geo", tmp_path / "g.png", info=info)
    ax = fig.axes[0]
    lat = 47.06
    assert ax.get_aspect() == pytest.approx(1 / math.cos(math.radians(lat)))
    box = ax.get_position()
    fig_w, fig_h = fig.get_size_inches()
    shown = (box.height * fig_h) / (box.width * fig_w)
    assert shown == pytest.approx(0.12 / (0.2 * math.cos(math.radians(lat))), rel=0.01)
    degrees, metres = _scale_bar_m(fig)
    geod = Geod(ellps="WGS84")
    arc = sum(geod.inv(11.0 + i * 0.001, lat, 11.0 + (i + 1) * 0.001, lat)[2] for i in range(1000))
    assert metres_per_degree_longitude(lat) == pytest.approx(arc, rel=1e-6)
    assert degrees * arc == pytest.approx(metres, rel=1e-6)
    assert metres == 2000.0  # a round length near a fifth of the 15.2 km width


def test_projected_scale_bar_uses_the_map_width(tmp_path: Path) -> None:
    shade, hazard = _stripes()
    fig = quicklook(shade, hazard, (0.0, 300.0, 0.0, 200.0), 600.0, "t", tmp_path / "q.png")
    assert fig.axes[0].get_aspect() == 1.0
    units, metres = _scale_bar_m(fig)
    assert (units, metres) == (50.0, 100.0)  # 2 m per map unit


def test_north_arrow_is_outside_the_map(tmp_path: Path) -> None:
    shade, hazard = _stripes()
    fig = quicklook(shade, hazard, (0.0, 300.0, 0.0, 200.0), 300.0, "t", tmp_path / "q.png")
    (arrow,) = [p for p in fig.artists if isinstance(p, FancyArrowPatch)]
    fig.canvas.draw()
    top = fig.axes[0].get_window_extent().y1
    assert arrow.get_window_extent().y0 >= top


def test_stress_ratio_ramp_is_fitted_to_the_data_with_one_at_the_centre(tmp_path: Path) -> None:
    """Regression (issue 14): the ramp was fixed to 0–2 when the data top out at 1.23."""
    shade = np.full((40, 60), 0.5)
    ratio = np.linspace(0.0, 1.23, 2400).reshape(40, 60)
    fig = stress_ratio_map(shade, ratio, (0.0, 300.0, 0.0, 200.0), 300.0, "t", tmp_path / "s.png")
    norm = fig.axes[0].images[-1].norm
    assert norm.vmin == pytest.approx(np.percentile(ratio, 2))
    assert norm.vmax == pytest.approx(np.percentile(ratio, 98))
    assert float(np.asarray(norm(np.array([1.0])))[0]) == pytest.approx(0.5)  # white at τ = τ*
    fixed = stress_ratio_map(
        shade, ratio, (0.0, 300.0, 0.0, 200.0), 300.0, "t", tmp_path / "f.png", ratio_range=(0, 2)
    )
    assert (fixed.axes[0].images[-1].norm.vmin, fixed.axes[0].images[-1].norm.vmax) == (0, 2)


def test_stress_ratio_cmap_passes_through_the_catalogue_ramp() -> None:
    cmap = stress_ratio_cmap()
    lo, hi = STRESS_RATIO_RAMP[0][0], STRESS_RATIO_RAMP[-1][0]
    for value, rgb in STRESS_RATIO_RAMP:
        got = np.round(np.array(cmap((value - lo) / (hi - lo))[:3]) * 255)
        np.testing.assert_allclose(got, rgb, atol=2.5)  # a 256-entry lookup table
