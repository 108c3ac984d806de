"""Legends and QGIS styles: class colours and labels, and ``.qml`` files beside GeoTIFFs.

Colours, labels and ramps come from the layer catalogue (:mod:`hazardmap.fields.layers`),
the same as the GeoTIFF colour tables and category names (:mod:`hazardmap.io.geotiff`;
the names go to GDAL's PAM sidecar ``<name>.tif.aux.xml``, :func:`write_category_names`)
and the quicklook maps (:mod:`hazardmap.io.quicklook`).

QGIS loads ``<layer>.qml`` automatically when ``<layer>.tif`` is added to a project:

- categorical layers (CF ``flag_values``/``flag_meanings``) get a *paletted* renderer with
  one entry (value, colour, label) per class;
- ``stress_ratio`` (τ/τ*, dimensionless) gets a *singleband pseudocolor* renderer with a
  diverging ramp centred on 1 (τ = τ*, the fluid–solid threshold), from 0 to 2 or over a
  range fitted to the data (``ramp_range``, see
  :func:`~hazardmap.fields.layers.stress_ratio_range`), white staying at 1;
- ``trigger_probability`` (0–1) gets a sequential ramp.

Other float layers get no style (QGIS stretches them itself). :func:`layer_renderer` gives
the same ``<rasterrenderer>`` element for embedding in a QGIS project
(:mod:`hazardmap.io.qgis_project`).
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from hazardmap.fields.layers import (
    FLAG_ON_COLOUR,
    HAZARD_CLASS_LABELS,
    LAYERS,
    PROBABILITY_RAMP,
    QUALITATIVE,
    RGBA,
    STRESS_RATIO_RAMP,
    TRANSPARENT,
    Ramp,
    fitted_ramp,
)

log = logging.getLogger(__name__)

__all__ = [
    "HAZARD_CLASS_LABELS",
    "PROBABILITY_RAMP",
    "QUALITATIVE",
    "RGBA",
    "STRESS_RATIO_RAMP",
    "class_colours",
    "class_labels",
    "class_meanings",
    "class_values",
    "is_categorical",
    "layer_renderer",
    "qml_path",
    "write_qml",
    "zones_qml",
    "zones_renderer",
]

QGIS_VERSION = "3.28.0"
QML_DOCTYPE = "<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>"


def is_categorical(da: xr.DataArray) -> bool:
    """True for categorical layers (CF ``flag_values`` and ``flag_meanings``)."""
    return "flag_values" in da.attrs and "flag_meanings" in da.attrs


def class_values(da: xr.DataArray) -> list[int]:
    """The class values of a categorical layer (its CF ``flag_values``)."""
    return [int(v) for v in np.atleast_1d(da.attrs["flag_values"])]


def class_meanings(da: xr.DataArray) -> dict[int, str]:
    """Class value → CF flag meaning (machine name, e.g. ``remote_trigger_zone``)."""
    meanings = str(da.attrs["flag_meanings"]).split()
    return dict(zip(class_values(da), meanings, strict=True))


def class_labels(da: xr.DataArray) -> dict[int, str]:
    """Class value → legend label: the catalogue's, else the flag meaning with spaces."""
    known = LAYERS[str(da.name)].labels() if da.name in LAYERS else {}
    return {v: known.get(v, m.replace("_", " ")) for v, m in class_meanings(da).items()}


def class_colours(da: xr.DataArray) -> dict[int, RGBA]:
    """Class value → RGBA colour.

    ``flag_colors`` in the layer's attributes (space-separated ``#rrggbb``, one per flag
    value) wins; else layers in the catalogue (:mod:`hazardmap.fields.layers`) use its class
    colours, other 0/1 flags those of ``triggerable``, and other layers have 0 transparent
    (no change / nothing) and the other values cycling through :data:`QUALITATIVE`.
    """
    values = class_values(da)
    given = str(da.attrs.get("flag_colors", "")).split()
    if len(given) == len(values):
        return {v: _rgba_from_hex(c) for v, c in zip(values, given, strict=True)}
    known = LAYERS[str(da.name)].colours() if da.name in LAYERS else {}
    if set(values) <= set(known):
        return {v: known[v] for v in values}
    if set(values) <= {0, 1}:
        return {v: FLAG_ON_COLOUR if v else TRANSPARENT for v in values}
    others = iter(QUALITATIVE * (len(values) // len(QUALITATIVE) + 1))
    return {v: TRANSPARENT if v == 0 else next(others) for v in values}


def _rgba_from_hex(colour: str) -> RGBA:
    c = colour.lstrip("#")
    return (int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16), 255)


def qml_path(tif_path: Path) -> Path:
    """The QGIS style path QGIS looks for beside a raster (``name.qml``)."""
    return Path(tif_path).with_suffix(".qml")


def layer_renderer(
    da: xr.DataArray, ramp_range: tuple[float, float] | None = None
) -> ET.Element | None:
    """The QGIS ``<rasterrenderer>`` of a layer, or None for float layers without a ramp.

    Args:
        da: the layer as written (categorical with CF flags, or a float layer).
        ramp_range: (lo, hi) to stretch a centred ramp onto (its centre value kept), e.g.
            :func:`~hazardmap.fields.layers.stress_ratio_range` of the data; default the
            catalogue's fixed ramp.
    """
    lay = LAYERS.get(str(da.name))
    if is_categorical(da):
        return _paletted_renderer(da)
    if lay is None or lay.ramp is None:
        return None
    ramp = lay.ramp
    if ramp_range is not None:
        ramp = fitted_ramp(ramp, *ramp_range, centre=ramp[len(ramp) // 2][0])
    return _pseudocolor_renderer(ramp, lay.ramp_centre_label, str(da.attrs.get("units", "")))


def write_qml(
    da: xr.DataArray, tif_path: Path, *, ramp_range: tuple[float, float] | None = None
) -> Path | None:
    """Write the QGIS style of a layer beside its GeoTIFF, if the layer has one.

    Args:
        da: the layer as written (categorical with CF flags, or a float layer).
        tif_path: the GeoTIFF path; the style goes to the same name with ``.qml``.
        ramp_range: as for :func:`layer_renderer`.

    Returns:
        The ``.qml`` path, or None for float layers without a ramp.
    """
    renderer = layer_renderer(da, ramp_range)
    if renderer is None:
        return None
    path = qml_path(tif_path)
    text = ET.tostring(_qml_document(renderer), encoding="unicode")
    path.write_text(f"{QML_DOCTYPE}\n{text}\n", encoding="utf-8")
    log.debug("QGIS style %s", path)
    return path


def _hex(rgb: tuple[int, ...]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb[:3])


def _qml_document(renderer: ET.Element) -> ET.Element:
    root = ET.Element(
        "qgis",
        version=QGIS_VERSION,
        styleCategories="AllStyleCategories",
        hasScaleBasedVisibilityFlag="0",
        minScale="1e+08",
        maxScale="0",
    )
    root.append(raster_pipe(renderer))
    ET.SubElement(root, "blendMode").text = "0"
    ET.indent(root)
    return root


def raster_pipe(renderer: ET.Element) -> ET.Element:
    """A raster layer's QGIS ``<pipe>``: provider resampling, ``renderer``, the usual filters
    (one construction for the ``.qml`` files and the project ``hazardmap.qgs``)."""
    pipe = ET.Element("pipe")
    provider = ET.SubElement(pipe, "provider")
    ET.SubElement(
        provider,
        "resampling",
        enabled="false",
        zoomedInResamplingMethod="nearestNeighbour",
        zoomedOutResamplingMethod="nearestNeighbour",
        maxOversampling="2",
    )
    pipe.append(renderer)
    ET.SubElement(pipe, "brightnesscontrast", brightness="0", contrast="0", gamma="1")
    ET.SubElement(pipe, "huesaturation", saturation="0", grayscaleMode="0", colorizeOn="0")
    ET.SubElement(pipe, "rasterresampler", maxOversampling="2")
    ET.SubElement(pipe, "resamplingStage").text = "resamplingFilter"
    return pipe


def _renderer(kind: str, **attrs: str) -> ET.Element:
    el = ET.Element(
        "rasterrenderer", type=kind, band="1", opacity="1", alphaBand="-1", nodataColor=""
    )
    el.attrib.update(attrs)
    ET.SubElement(el, "rasterTransparency")
    mmo = ET.SubElement(el, "minMaxOrigin")
    for tag, text in (("limits", "None"), ("extent", "WholeRaster"), ("statAccuracy", "Exact")):
        ET.SubElement(mmo, tag).text = text
    return el


def _paletted_renderer(da: xr.DataArray) -> ET.Element:
    el = _renderer("paletted")
    palette = ET.SubElement(el, "colorPalette")
    labels = class_labels(da)
    for value, rgba in class_colours(da).items():
        ET.SubElement(
            palette,
            "paletteEntry",
            value=str(value),
            color=_hex(rgba),
            alpha=str(rgba[3]),
            label=labels[value],
        )
    return el


def _pseudocolor_renderer(ramp: Ramp, centre_label: str, units: str) -> ET.Element:
    lo, hi = ramp[0][0], ramp[-1][0]
    el = _renderer(
        "singlebandpseudocolor", classificationMin=f"{lo:g}", classificationMax=f"{hi:g}"
    )
    shader = ET.SubElement(ET.SubElement(el, "rastershader"), "colorrampshader")
    shader.attrib.update(
        colorRampType="INTERPOLATED",
        classificationMode="1",
        clip="0",
        minimumValue=f"{lo:g}",
        maximumValue=f"{hi:g}",
        labelPrecision="2",
    )
    colorramp = ET.SubElement(shader, "colorramp", type="gradient", name="[source]")
    options = ET.SubElement(colorramp, "Option", type="Map")
    for name, text in (
        ("color1", "{},{},{},255".format(*ramp[0][1])),
        ("color2", "{},{},{},255".format(*ramp[-1][1])),
        ("discrete", "0"),
        ("rampType", "gradient"),
        ("stops", _gradient_stops(ramp)),
    ):
        ET.SubElement(options, "Option", type="QString", name=name, value=text)
    centre = ramp[len(ramp) // 2][0]
    suffix = f" {units}" if units and units != "1" else ""
    for value, rgb in ramp:
        label = f"{value:.3g}{suffix}" + (f" ({centre_label})" if value == centre else "")
        ET.SubElement(shader, "item", value=f"{value:g}", color=_hex(rgb), alpha="255", label=label)
    return el


def _gradient_stops(ramp: Ramp) -> str:
    """QGIS gradient stops ``offset;r,g,b,a:offset;r,g,b,a`` of the inner ramp points."""
    lo, hi = ramp[0][0], ramp[-1][0]
    return ":".join(f"{(v - lo) / (hi - lo):g};{r},{g},{b},255" for v, (r, g, b) in ramp[1:-1])


#: Zones of ``zones.gpkg`` drawn (field ``class``): remote-trigger zones, triggerable.
ZONE_CLASSES = (2, 3)


def zones_renderer(
    field: str = "class", layer: str = "hazard_class", classes: Sequence[int] = ZONE_CLASSES
) -> ET.Element:
    """QGIS ``<renderer-v2>`` of a ``zones.gpkg`` layer: filled by ``field`` in class colours.

    A *categorized* renderer with one semi-opaque fill per zone class (value, catalogue
    colour and legend label of the raster ``layer``: ``hazard_class`` zones, or
    ``exposure_class`` zones with ``classes`` (3, 2, 1)).
    """
    el = ET.Element(
        "renderer-v2",
        type="categorizedSymbol",
        attr=field,
        forceraster="0",
        symbollevels="0",
        enableorderby="0",
        referencescale="-1",
    )
    categories = ET.SubElement(el, "categories")
    symbols = ET.SubElement(el, "symbols")
    colours, labels = LAYERS[layer].colours(), LAYERS[layer].labels()
    for i, value in enumerate(classes):
        ET.SubElement(
            categories,
            "category",
            render="true",
            symbol=str(i),
            value=str(value),
            label=labels[value],
            type="integer",
        )
        symbols.append(_fill_symbol(str(i), colours[value]))
    ET.SubElement(el, "rotation")
    ET.SubElement(el, "sizescale")
    return el


def _fill_symbol(name: str, rgba: RGBA) -> ET.Element:
    symbol = ET.Element(
        "symbol", type="fill", name=name, alpha="0.7", clip_to_extent="1", force_rhr="0"
    )
    layer = ET.SubElement(
        symbol, "layer", {"class": "SimpleFill", "enabled": "1", "locked": "0", "pass": "0"}
    )
    r, g, b, _ = rgba
    for key, value in (
        ("color", f"{r},{g},{b},255"),
        ("outline_color", f"{r // 2},{g // 2},{b // 2},255"),
        ("outline_style", "solid"),
        ("outline_width", "0.2"),
        ("outline_width_unit", "MM"),
        ("style", "solid"),
    ):
        ET.SubElement(layer, "prop", k=key, v=value)
    return symbol


def zones_qml(
    field: str = "class", layer: str = "hazard_class", classes: Sequence[int] = ZONE_CLASSES
) -> str:
    """A complete QGIS style document of a zones layer (e.g. for a GeoPackage ``layer_styles``);
    arguments as :func:`zones_renderer`."""
    root = ET.Element("qgis", version=QGIS_VERSION, styleCategories="Symbology")
    root.append(zones_renderer(field, layer, classes))
    ET.SubElement(root, "blendMode").text = "0"
    ET.SubElement(root, "layerOpacity").text = "1"
    ET.indent(root)
    return f"{QML_DOCTYPE}\n{ET.tostring(root, encoding='unicode')}\n"


def aux_xml_path(path: Path) -> Path:
    """GDAL's PAM sidecar of a raster: ``<name>.tif.aux.xml``."""
    return Path(f"{path}.aux.xml")


def write_category_names(path: Path, names: list[str], band: int = 1) -> Path:
    """Add GDAL category names of ``band`` to the raster's PAM sidecar (merging if present).

    rasterio has no ``SetCategoryNames``; GDAL keeps GeoTIFF category names in the PAM
    ``.aux.xml`` anyway, so writing it directly is what GDAL itself would do.
    """
    aux = aux_xml_path(path)
    root = ET.parse(aux).getroot() if aux.exists() else ET.Element("PAMDataset")
    el = next(
        (b for b in root.iter("PAMRasterBand") if b.get("band") == str(band)),
        None,
    )
    if el is None:
        el = ET.SubElement(root, "PAMRasterBand", band=str(band))
    for old in el.findall("CategoryNames"):
        el.remove(old)
    cats = ET.SubElement(el, "CategoryNames")
    for name in names:
        ET.SubElement(cats, "Category").text = name
    tree = ET.ElementTree(root)
    ET.indent(tree)
    tree.write(aux, encoding="utf-8", xml_declaration=False)
    return aux
