"""Map pages drawn by a MapSheet (issue 13, session 14): the fixed parts rendered once, each
scenario's page the same pixels and text chunks as the map drawn whole."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hazardmap.io.map_info import MapInfo
from hazardmap.io.map_sheet import MapSheet
from hazardmap.io.pictures import MapBase, ScenarioMaps, _Drawer
from hazardmap.io.quicklook import quicklook, stress_ratio_map

ATTRIBUTION = "DEM: Land Tirol, data.tirol.gv.at (Open Government Data, CC BY 4.0)"


def _scenes(ny: int = 70, nx: int = 90, n: int = 3) -> tuple[np.ndarray, list[tuple]]:
    """A hillshade with nodata corners, and n scenarios (classes, τ/τ*, info) that differ
    in classes, ratio range (and so the colour bar's extension) and subtitle."""
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:ny, 0:nx]
    shade = 0.5 + 0.4 * np.sin(xx / 7.0) * np.cos(yy / 5.0)
    shade[:6, :9] = np.nan
    scenes = []
    for k in range(n):
        classes = rng.integers(0, 4, size=(ny, nx)).astype(np.uint8)
        classes[:6, :9] = 255
        ratio = (0.4 + 0.5 * k) * np.exp(rng.normal(0.0, 0.35, size=(ny, nx)))
        ratio[:6, :9] = np.nan
        info = MapInfo(
            depth=f"uniform {0.3 + 0.15 * k:.2f} m",
            density_kg_m3=300.0,
            tau_star_pa=480.0,
            wind_from_deg=315.0 if k == 2 else None,
            crs_name="ETRS89 / UTM zone 32N",
            attribution=ATTRIBUTION,
        )
        scenes.append((f"s{k}", classes, ratio, info))
    return shade, scenes


def _same_png(a: Path, b: Path) -> None:
    ia, ib = Image.open(a), Image.open(b)
    assert ia.size == ib.size
    assert np.array_equal(np.asarray(ia), np.asarray(ib))
    assert ia.text == ib.text
    assert ia.info.get("dpi") == ib.info.get("dpi")


@pytest.mark.parametrize("geographic", [False, True])
def test_sheet_pages_are_the_pixels_of_each_map_drawn_whole(
    tmp_path: Path, geographic: bool
) -> None:
    shade, scenes = _scenes()
    extent = (11.0, 11.09, 47.0, 47.07) if geographic else (0.0, 450.0, 0.0, 350.0)
    width_m = 6800.0 if geographic else 450.0
    sheets: dict[bool, MapSheet] = {}
    for name, classes, ratio, info in scenes:
        info = MapInfo(**{**info.__dict__, "geographic": geographic})
        for kind in (False, True):
            whole, page = tmp_path / f"{name}_{kind}_whole.png", tmp_path / f"{name}_{kind}.png"
            title = f"{name}: {'stress ratio' if kind else 'hazard classes'}"
            if kind:
                stress_ratio_map(shade, ratio, extent, width_m, title, whole, info=info)
            else:
                quicklook(shade, classes, extent, width_m, title, whole, info=info)
            sheet = sheets.setdefault(kind, MapSheet(shade, extent, width_m, info, ratio=kind))
            sheet.draw(ratio if kind else classes, title, info, page)
            _same_png(whole, page)


def test_a_fixed_ratio_range_is_the_maps(tmp_path: Path) -> None:
    shade, scenes = _scenes(n=1)
    _, _, ratio, info = scenes[0]
    extent = (0.0, 450.0, 0.0, 350.0)
    kw = {"info": info, "ratio_range": (0.5, 2.0)}
    stress_ratio_map(shade, ratio, extent, 450.0, "t", tmp_path / "whole.png", **kw)
    sheet = MapSheet(shade, extent, 450.0, info, ratio=True)
    sheet.draw(ratio, "t", info, tmp_path / "page.png", ratio_range=(0.5, 2.0))
    _same_png(tmp_path / "whole.png", tmp_path / "page.png")


def test_a_page_of_another_layout_is_refused(tmp_path: Path) -> None:
    shade, scenes = _scenes(n=1)
    _, classes, _, info = scenes[0]
    sheet = MapSheet(shade, (0.0, 450.0, 0.0, 350.0), 450.0, info, ratio=False)
    other = MapInfo(crs_name="WGS 84")  # another footer, no subtitle line
    with pytest.raises(ValueError, match="layout differs"):
        sheet.draw(classes, "t", other, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_the_drawer_makes_a_new_sheet_where_the_layout_changes(tmp_path: Path) -> None:
    shade, scenes = _scenes(n=2)
    extent = (0.0, 450.0, 0.0, 350.0)
    drawer = _Drawer()
    drawer.add(MapBase(tmp_path, shade, extent, 450.0, False))
    name, classes, ratio, info = scenes[0]
    drawer.add(ScenarioMaps(name, classes, ratio, info))
    first = drawer.sheets[False]
    name, classes, ratio, _ = scenes[1]
    bare = MapInfo()  # no subtitle, no footer: another layout
    drawer.add(ScenarioMaps(name, classes, ratio, bare))
    assert drawer.sheets[False] is not first
    quicklook(
        shade, classes, extent, 450.0, f"{name}: hazard classes", tmp_path / "w.png", info=bare
    )
    _same_png(tmp_path / "w.png", tmp_path / name / "quicklook.png")
    stress_ratio_map(
        shade, ratio, extent, 450.0, f"{name}: stress ratio τ/τ*", tmp_path / "r.png", info=bare
    )
    _same_png(tmp_path / "r.png", tmp_path / name / "stress_ratio.png")
