"""Legends and QGIS styles: class colours and labels, and ``.qml`` files beside GeoTIFFs.

One source for the colours and labels of every categorical layer, used by the GeoTIFF
colour tables and category names (:mod:`hazardmap.io.writers`), the QGIS styles written
here and the quicklook maps (:mod:`hazardmap.io.quicklook`).

QGIS loads ``<layer>.qml`` automatically when ``<layer>.tif`` is added to a project:

- categorical layers (CF ``flag_values``/``flag_meanings``) get a *paletted* renderer with
  one entry (value, colour, label) per class;
- ``stress_ratio`` (τ/τ*, dimensionless) gets a *singleband pseudocolor* renderer with a
  diverging ramp from 0 to 2 centred on 1 (τ = τ*, the fluid–solid threshold);
- ``trigger_probability`` (0–1) gets a sequential ramp.

Other float layers get no style (QGIS stretches them itself).
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import xarray as xr

from hazardmap.kernels.classification import CLASS_COLOURS, HazardClass

log = logging.getLogger(__name__)

RGBA = tuple[int, int, int, int]

#: Human-readable labels of the ``hazard_class`` values (legends, QGIS styles).
HAZARD_CLASS_LABELS: dict[int, str] = {
    HazardClass.NO_SNOW: "no collapse domain (no snow)",
    HazardClass.STABLE: "stable: clots, whumpf only",
    HazardClass.REMOTE_TRIGGER: "remote-trigger zone",
    HazardClass.TRIGGERABLE: "triggerable (τ > τ*)",
}

#: Colours of 0/1 flag layers (``triggerable``, ``remote_trigger``): 0 transparent.
FLAG_COLOURS: dict[int, RGBA] = {
    0: (255, 255, 255, 0),
    1: (220, 30, 30, 255),
}

#: Colours of other categorical layers (values beyond 0/1, e.g. scenario-change layers):
#: the Okabe–Ito colour-blind-safe qualitative palette, cycled.
QUALITATIVE: tuple[RGBA, ...] = (
    (230, 159, 0, 255),
    (86, 180, 233, 255),
    (0, 158, 115, 255),
    (240, 228, 66, 255),
    (0, 114, 178, 255),
    (213, 94, 0, 255),
    (204, 121, 167, 255),
    (0, 0, 0, 255),
)

#: Diverging ramp of τ/τ* (value, RGB): ColorBrewer RdBu (5 classes), white at τ = τ*.
STRESS_RATIO_RAMP: tuple[tuple[float, tuple[int, int, int]], ...] = (
    (0.0, (5, 113, 176)),
    (0.5, (146, 197, 222)),
    (1.0, (247, 247, 247)),
    (1.5, (244, 165, 130)),
    (2.0, (202, 0, 32)),
)

#: Sequential ramp of a probability (value, RGB): ColorBrewer YlOrRd (5 classes).
PROBABILITY_RAMP: tuple[tuple[float, tuple[int, int, int]], ...] = (
    (0.0, (255, 255, 178)),
    (0.25, (254, 204, 92)),
    (0.5, (253, 141, 60)),
    (0.75, (240, 59, 32)),
    (1.0, (189, 0, 38)),
)

#: Float layers with a QGIS colour ramp: name → (ramp, legend label of the centre value).
RAMP_LAYERS: dict[str, tuple[tuple[tuple[float, tuple[int, int, int]], ...], str]] = {
    "stress_ratio": (STRESS_RATIO_RAMP, "τ = τ*"),
    "trigger_probability": (PROBABILITY_RAMP, "P = 0.5"),
}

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
    """Class value → human-readable label (``hazard_class`` has its own wording)."""
    if da.name == "hazard_class":
        return {v: HAZARD_CLASS_LABELS.get(v, m) for v, m in class_meanings(da).items()}
    return {v: m.replace("_", " ") for v, m in class_meanings(da).items()}


def class_colours(da: xr.DataArray) -> dict[int, RGBA]:
    """Class value → RGBA colour.

    ``hazard_class`` uses :data:`CLASS_COLOURS`, 0/1 flags :data:`FLAG_COLOURS`; other
    layers take ``flag_colors`` from their attributes if given (space-separated
    ``#rrggbb``, one per flag value), else 0 is transparent (no change / nothing) and the
    other values cycle through :data:`QUALITATIVE`.
    """
    values = class_values(da)
    if da.name == "hazard_class":
        return {v: CLASS_COLOURS.get(v, QUALITATIVE[i % 8]) for i, v in enumerate(values)}
    if set(values) <= set(FLAG_COLOURS):
        return {v: FLAG_COLOURS[v] for v in values}
    given = str(da.attrs.get("flag_colors", "")).split()
    if len(given) == len(values):
        return {v: _rgba_from_hex(c) for v, c in zip(values, given, strict=True)}
    others = iter(QUALITATIVE * (len(values) // len(QUALITATIVE) + 1))
    return {v: (255, 255, 255, 0) if v == 0 else next(others) for v in values}


def _rgba_from_hex(colour: str) -> RGBA:
    c = colour.lstrip("#")
    return (int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16), 255)


def qml_path(tif_path: Path) -> Path:
    """The QGIS style path QGIS looks for beside a raster (``name.qml``)."""
    return Path(tif_path).with_suffix(".qml")


def write_qml(da: xr.DataArray, tif_path: Path) -> Path | None:
    """Write the QGIS style of a layer beside its GeoTIFF, if the layer has one.

    Args:
        da: the layer as written (categorical with CF flags, or a float layer).
        tif_path: the GeoTIFF path; the style goes to the same name with ``.qml``.

    Returns:
        The ``.qml`` path, or None for float layers without a ramp.
    """
    if is_categorical(da):
        renderer = _paletted_renderer(da)
    elif da.name in RAMP_LAYERS:
        ramp, centre_label = RAMP_LAYERS[str(da.name)]
        renderer = _pseudocolor_renderer(ramp, centre_label, str(da.attrs.get("units", "")))
    else:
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
    pipe = ET.SubElement(root, "pipe")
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
    ET.SubElement(root, "blendMode").text = "0"
    ET.indent(root)
    return root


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


def _pseudocolor_renderer(
    ramp: tuple[tuple[float, tuple[int, int, int]], ...], centre_label: str, units: str
) -> ET.Element:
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
        label = f"{value:g}{suffix}" + (f" ({centre_label})" if value == centre else "")
        ET.SubElement(shader, "item", value=f"{value:g}", color=_hex(rgb), alpha="255", label=label)
    return el


def _gradient_stops(ramp: tuple[tuple[float, tuple[int, int, int]], ...]) -> str:
    """QGIS gradient stops ``offset;r,g,b,a:offset;r,g,b,a`` of the inner ramp points."""
    lo, hi = ramp[0][0], ramp[-1][0]
    return ":".join(f"{(v - lo) / (hi - lo):g};{r},{g},{b},255" for v, (r, g, b) in ramp[1:-1])
